//! The discussion of the report: where dnmpc's numbers differ from the
//! paper's and why. Every claim about the numbers is computed from the runs
//! (orderings, ratios, counts; the computations over traces are in
//! `facts`) and stated only when the numbers hold it; the explanations are
//! SPEC.md's readings, with the values actually used, read from the typed
//! settings of the plan.

mod facts;

use crate::compare::result::{Comparison, RunResult};
use crate::report::doc::Doc;
use crate::report::paper::{self, display_name};
use crate::report::{num, sig};
use facts::{agreement, order, paper_configs, range, PROBLEM_SIZE_ORDER};

/// A number as TOML writes it (as in `settings.toml`).
fn toml_number(v: f64) -> String {
    toml::Value::Float(v).to_string()
}

fn fmt_order(o: &[(&str, f64)], fmt: impl Fn(f64) -> String) -> String {
    o.iter()
        .map(|(c, v)| format!("{} ({})", display_name(c), fmt(*v)))
        .collect::<Vec<_>>()
        .join(" < ")
}

fn compare_orders(
    what: &str,
    paper_o: &[(&str, f64)],
    ours: &[(&str, f64)],
    fmt: impl Fn(f64) -> String + Copy,
) -> String {
    let (same, total) = agreement(paper_o, ours);
    let verdict = if total == 0 {
        "nothing to compare".to_string()
    } else if same == total {
        "**the same ordering**".to_string()
    } else {
        format!("a different ordering ({same} of {total} pairs ordered as in the paper)")
    };
    format!(
        "{what}: the paper has {}; dnmpc has {} — {verdict}.",
        fmt_order(paper_o, fmt),
        fmt_order(ours, fmt),
    )
}

fn times(ours: f64, theirs: f64) -> String {
    if !(ours > 0.0 && theirs > 0.0) {
        return "not comparable".into();
    }
    if ours <= theirs {
        format!("{} times lower than", sig(theirs / ours))
    } else {
        format!("{} times higher than", sig(ours / theirs))
    }
}

fn run<'a>(cmp: &'a Comparison, c: &str, s: &str) -> Option<&'a RunResult> {
    cmp.get(c, s)
}

/// Appends the discussion to `doc`.
pub(super) fn write(doc: &mut Doc, cmp: &Comparison) {
    let pc = paper_configs(cmp);
    doc.h(
        1,
        "Discussion: where dnmpc's numbers differ from the paper's, and why",
    );
    if !cmp.full_length() {
        doc.p(format!(
            "The scenarios were shortened (durations x {}); the statements below are computed from these shortened runs and say nothing about the paper's experiment.",
            cmp.plan.duration_scale
        ));
    }
    if pc.is_empty() {
        doc.p(
            "None of the paper's configurations was flown, so nothing is compared with the paper.",
        );
    }
    health(doc, cmp);
    if !pc.is_empty() {
        solve_times(doc, cmp, &pc);
        tracking(doc, cmp, &pc);
        step(doc, cmp, &pc);
        heading(doc, cmp);
    }
    baseline(doc, cmp);
    readings(doc, cmp);
    if cmp.plan.profile.name == "literal" {
        literal(doc, cmp);
    }
}

fn health(doc: &mut Doc, cmp: &Comparison) {
    doc.h(2, "1. Health");
    let p = &cmp.plan;
    let mut div = Vec::new();
    let mut failed = Vec::new();
    let mut tilt = Vec::new();
    let mut clip = Vec::new();
    for c in &p.configs {
        for s in &p.scenarios {
            let Some(r) = run(cmp, c, s) else { continue };
            let h = &r.run.metrics.health;
            let name = format!("{} / {s}", display_name(c));
            if h.diverged {
                div.push(format!(
                    "{name} (at t = {:.2} s)",
                    r.run.metrics.simulated_time
                ));
            }
            if h.failed_solves > 0 {
                failed.push(format!(
                    "{name} ({} of {})",
                    h.failed_solves, r.run.metrics.solve_time.count
                ));
            }
            if !h.within_tilt_bound {
                tilt.push(format!("{name} ({:.2} deg)", h.max_tilt.to_degrees()));
            }
            if h.rotor_clipped_steps > 0 {
                clip.push(format!(
                    "{name} ({} of {} steps)",
                    h.rotor_clipped_steps, r.run.metrics.samples
                ));
            }
        }
    }
    let n = cmp.runs.len();
    let list = |v: &[String], none: &str, some: &str| {
        if v.is_empty() {
            none.to_string()
        } else {
            format!("{some} {}.", v.join(", "))
        }
    };
    doc.list(vec![
        list(
            &div,
            &format!("No run diverged ({n} of {n} flew to the end)."),
            "Diverged, and kept in every table:",
        ),
        list(
            &failed,
            "Every optimisation reported `solved`.",
            "Solver failures (steps not `solved`):",
        ),
        list(
            &tilt,
            &format!(
                "Every run kept |phi|, |theta| within the {:.1} deg bound.",
                p.settings.constraints.max_tilt.to_degrees()
            ),
            "Tilt beyond the bound:",
        ),
        list(
            &clip,
            "No rotor speed was ever clipped: every wrench was realisable by the rotors.",
            "Rotor clipping:",
        ),
    ]);
}

fn solve_times(doc: &mut Doc, cmp: &Comparison, pc: &[&str]) {
    doc.h(2, "2. Solve time");
    let mut items = Vec::new();
    for c in pc {
        let (Some(r), Some(pp)) = (run(cmp, c, "infinity"), paper::infinity(c)) else {
            continue;
        };
        let st = &r.run.metrics.solve_time;
        items.push(format!(
            "{}: mean {} ms per solve on the infinity shape (median {}, p99 {}, max {} ms), {} the paper's {} ms; total {} s against the paper's {} s.",
            display_name(c),
            sig(st.mean_ms),
            sig(st.median_ms),
            sig(st.p99_ms),
            sig(st.max_ms),
            times(st.mean_ms, pp.mean_solve_ms),
            sig(pp.mean_solve_ms),
            sig(st.total_ms * 1e-3),
            sig(pp.total_solve_s)
        ));
    }
    if let Some(r) = run(cmp, "dnmpc", "infinity") {
        let (sum, cp) = (
            r.run.metrics.solve_time.mean_ms,
            r.run.metrics.critical_path.mean_ms,
        );
        if sum > 0.0 && cp > 0.0 {
            items.push(format!(
                "DNMPC's time is the sum over its five agents ({} ms mean); along the critical path (agents of one group in parallel) it is {} ms, {} % of the sum.",
                sig(sum),
                sig(cp),
                num(100.0 * cp / sum, 0)
            ));
        }
    }
    let paper_o = order(pc, |c| paper::infinity(c).map(|p| p.mean_solve_ms));
    let ours = order(pc, |c| {
        run(cmp, c, "infinity").map(|r| r.run.metrics.solve_time.mean_ms)
    });
    if ours.len() >= 2 {
        items.push(compare_orders(
            "Ordering by mean solve time (infinity)",
            &paper_o,
            &ours,
            sig,
        ));
    }
    let mean = |c: &str| run(cmp, c, "infinity").map(|r| r.run.metrics.solve_time.mean_ms);
    let paper_mean = |c: &str| paper::infinity(c).map(|p| p.mean_solve_ms);
    let (paper_f, paper_d, paper_m) = (
        paper_mean("cnmpc-f").unwrap_or(f64::NAN),
        paper_mean("dnmpc").unwrap_or(f64::NAN),
        paper_mean("mpc-pid").unwrap_or(f64::NAN),
    );
    if let (Some(f), Some(d)) = (mean("cnmpc-f"), mean("dnmpc")) {
        if f > 0.0 && d > 0.0 {
            items.push(format!(
                "The paper's claim that decomposing the dynamics cuts the computation (DNMPC {} ms against CNMPC-F {} ms, {} times less) {}: dnmpc's DNMPC takes {} ms against CNMPC-F's {} ms ({}).",
                sig(paper_d),
                sig(paper_f),
                sig(paper_f / paper_d),
                if d < f { "holds here too" } else { "does not hold here" },
                sig(d),
                sig(f),
                if d < f {
                    format!("{} times less", sig(f / d))
                } else {
                    format!("{} times more", sig(d / f))
                }
            ));
        }
    }
    if let (Some(f), Some(m)) = (mean("cnmpc-f"), mean("mpc-pid")) {
        if f > 0.0 {
            items.push(format!(
                "The paper finds MPC-PID's solve {} % shorter than CNMPC-F's ({paper_m} against {paper_f} ms); here it is {} % {} ({} against {} ms).",
                num(100.0 * (1.0 - paper_m / paper_f), 0),
                num(100.0 * (1.0 - m / f).abs(), 0),
                if m <= f { "shorter" } else { "longer" },
                sig(m),
                sig(f)
            ));
        }
    }
    doc.list(items);
    let mode = cmp.plan.settings.mpc.solver_mode;
    doc.p(format!(
        "Why the times differ: the paper solves each OCP with Ipopt (a general-purpose interior-point method) through CasADi from MATLAB; dnmpc solves it with a solver generated for each model: condensed Gauss-Newton SQP with a dual active-set QP, warm-started from the previous plan, compiled Rust that allocates nothing (solver mode `{mode}`). The machines differ too. The absolute times are therefore not comparable; the ordering of the configurations is the comparable part. By problem size the order is DNMPC (five problems of 2 states and 1 input) < MPC-PID (6 states, 3 inputs) < CNMPC-R (10, 3) < CNMPC-F (12, 4){}."
    , size_order_note(cmp, pc)));
}

/// Whether dnmpc's solve-time ordering is the problem-size ordering, and a
/// note on the paper's DNMPC.
fn size_order_note(cmp: &Comparison, pc: &[&str]) -> String {
    let size: Vec<(&str, f64)> = PROBLEM_SIZE_ORDER
        .into_iter()
        .filter(|(c, _)| pc.contains(c))
        .collect();
    let ours = order(pc, |c| {
        run(cmp, c, "infinity").map(|r| r.run.metrics.solve_time.mean_ms)
    });
    let (same, total) = agreement(&size, &ours);
    if total == 0 {
        return String::new();
    }
    let mut s = if same == total {
        "; dnmpc's solve times follow it exactly".to_string()
    } else {
        format!("; dnmpc's solve times follow it in {same} of {total} pairs")
    };
    let p = |c| {
        paper::infinity(c)
            .map(|p| p.mean_solve_ms)
            .unwrap_or(f64::NAN)
    };
    if pc.contains(&"dnmpc") && pc.contains(&"mpc-pid") && p("dnmpc") > p("mpc-pid") {
        s.push_str(", while the paper's DNMPC is slower than its MPC-PID and CNMPC-R: five Ipopt calls per step, each with its fixed set-up cost, are a plausible cause, which this comparison cannot measure");
    }
    s
}

fn tracking(doc: &mut Doc, cmp: &Comparison, pc: &[&str]) {
    doc.h(2, "3. Tracking (Table 4)");
    let mut items = Vec::new();
    for (axis, name) in ["x", "y", "z"].iter().enumerate() {
        let paper_o = order(pc, |c| paper::infinity(c).map(|p| p.rmse[axis]));
        let ours = order(pc, |c| {
            run(cmp, c, "infinity").map(|r| {
                [
                    r.run.metrics.rmse.x,
                    r.run.metrics.rmse.y,
                    r.run.metrics.rmse.z,
                ][axis]
            })
        });
        if ours.len() >= 2 {
            items.push(compare_orders(
                &format!("Infinity shape, RMSE {name}"),
                &paper_o,
                &ours,
                |v| num(v, 3),
            ));
        }
    }
    // ratios ours / paper
    let mut ratios = Vec::new();
    for c in pc {
        if let (Some(r), Some(pp)) = (run(cmp, c, "infinity"), paper::infinity(c)) {
            let m = &r.run.metrics.rmse;
            for (o, t) in [m.x, m.y, m.z].iter().zip(pp.rmse) {
                if t > 0.0 && o.is_finite() {
                    ratios.push(o / t);
                }
            }
        }
    }
    if let Some((lo, hi)) = range(&ratios) {
        items.push(format!(
            "On the infinity shape dnmpc's per-axis RMSE are between {} and {} times the paper's.",
            sig(lo),
            sig(hi)
        ));
    }
    // z the largest axis?
    let z_largest = |m: [f64; 3]| m[2] > m[0] && m[2] > m[1];
    let paper_z: Vec<&str> = pc
        .iter()
        .copied()
        .filter(|c| {
            paper::infinity(c)
                .map(|p| z_largest(p.rmse))
                .unwrap_or(false)
        })
        .collect();
    let ours_z: Vec<&str> = pc
        .iter()
        .copied()
        .filter(|c| {
            run(cmp, c, "infinity")
                .map(|r| {
                    let m = &r.run.metrics.rmse;
                    z_largest([m.x, m.y, m.z])
                })
                .unwrap_or(false)
        })
        .collect();
    let flown: Vec<&str> = pc
        .iter()
        .copied()
        .filter(|c| run(cmp, c, "infinity").is_some())
        .collect();
    if !flown.is_empty() {
        let shares: Vec<String> = flown
            .iter()
            .filter_map(|c| {
                let r = run(cmp, c, "infinity")?;
                let s = facts::early_z_share(&r.run, 5.0);
                s.is_finite()
                    .then(|| format!("{} {} %", display_name(c), num(100.0 * s, 1)))
            })
            .collect();
        items.push(format!(
            "In the paper z has the largest RMSE of the three axes for {} of its four configurations on the infinity shape; here for {} of {}. Share of the squared z error accrued in the first 5 s (the climb from the ground to {} m, our reading of the unprinted start): {}.",
            paper_z.len(),
            ours_z.len(),
            flown.len(),
            num(cmp.plan.settings.scenario.infinity.z, 1),
            if shares.is_empty() { "n/a".to_string() } else { shares.join(", ") }
        ));
    }
    for (axis, name) in ["x", "y"].iter().enumerate() {
        let paper_o = order(pc, |c| paper::rectangles(c).map(|p| p.rmse_xy[axis]));
        let ours = order(pc, |c| {
            run(cmp, c, "rectangles").map(|r| [r.run.metrics.rmse.x, r.run.metrics.rmse.y][axis])
        });
        if ours.len() >= 2 {
            items.push(compare_orders(
                &format!("Rectangles, RMSE {name}"),
                &paper_o,
                &ours,
                |v| num(v, 3),
            ));
        }
    }
    for sc in ["infinity", "rectangles"] {
        let ours = order(pc, |c| run(cmp, c, sc).map(|r| r.rotor_variation()));
        if ours.len() >= 2 {
            let least = ours.first().map(|x| x.0);
            let most = ours.last().map(|x| x.0);
            let verdict = match (least, most) {
                (Some("dnmpc"), Some("mpc-pid")) => "as the paper says".to_string(),
                _ => format!(
                    "the paper's statement {} here",
                    if least == Some("dnmpc") || most == Some("mpc-pid") {
                        "holds only in part"
                    } else {
                        "does not hold"
                    }
                ),
            };
            items.push(format!(
                "Rotor speeds, {sc}: the paper says (Figures 6 and 7) that DNMPC's rotor speeds change least and MPC-PID's most. Variation here (rad/s per s): {} — {verdict}.",
                fmt_order(&ours, sig)
            ));
        }
    }
    doc.list(items);
    let i = &cmp.plan.settings.scenario.infinity;
    let r = &cmp.plan.settings.scenario.rectangles;
    doc.p(format!(
        "Why the RMSE differ: the paper prints neither trajectory. dnmpc's readings are the infinity shape x = {} sin(2 pi t / {}), y = {} sin(4 pi t / {}) at z = {} m, and {} rectangles of {} m x {} m side by side along +x, each corner a piecewise-constant reference held {} s; both start at rest at ({}, {}, {}) with the z reference at {} m from t = 0. A sharper or slower trajectory, another start, or a reference the paper may have smoothed, all move the RMSE. The corners of the rectangles are steps of the reference{}",
        num(i.ax, 2),
        num(i.period, 2),
        num(i.ay, 2),
        num(i.period, 2),
        num(i.z, 2),
        r.count,
        num(r.width, 2),
        num(r.height, 2),
        sig(facts::corner_hold(r)),
        num(i.start[0], 1),
        num(i.start[1], 1),
        num(i.start[2], 1),
        num(i.z, 1),
        transit_note(cmp, pc)
    ));
}

/// What the rectangles' RMSE is made of: the share of the squared x-y
/// error in the first half of each corner's hold (the transit to it).
fn transit_note(cmp: &Comparison, pc: &[&str]) -> String {
    let r = &cmp.plan.settings.scenario.rectangles;
    let hold = facts::corner_hold(r);
    let shares: Vec<String> = pc
        .iter()
        .filter_map(|c| {
            let share = facts::transit_percent(&run(cmp, c, "rectangles")?.run, hold)?;
            Some(format!("{} {} %", display_name(c), num(share, 0)))
        })
        .collect();
    let px: Vec<f64> = pc
        .iter()
        .filter_map(|c| paper::rectangles(c).map(|p| p.rmse_xy[0]))
        .collect();
    let spread = if let (true, Some((lo, hi))) = (px.len() >= 2, range(&px)) {
        format!(
            "; the paper's x RMSE of the four configurations differ by {} % at most",
            num(100.0 * (hi - lo) / lo, 1)
        )
    } else {
        String::new()
    };
    let mut out = if shares.is_empty() {
        format!(" (every configuration has to fly the same transits){spread}.")
    } else {
        format!(
            ": the share of the squared x-y error accrued in the first half of each corner's hold, the transit every configuration has to fly, is {}{spread}.",
            shares.join(", ")
        )
    };
    out.push_str(&preview_note(cmp, pc, hold));
    out
}

/// The MPCs see the corners coming (`r_k = ref(t + k Ts)`); where they are
/// at the first switch, and the PID baseline (no preview) against the
/// paper's x RMSE.
fn preview_note(cmp: &Comparison, pc: &[&str], hold: f64) -> String {
    let start = cmp.plan.settings.scenario.rectangles.start[0];
    let at_switch: Vec<String> = pc
        .iter()
        .filter_map(|c| {
            let x = facts::x_at(&run(cmp, c, "rectangles")?.run, hold)?;
            Some(format!("{} {} m", display_name(c), num(x - start, 2)))
        })
        .collect();
    if at_switch.is_empty() {
        return String::new();
    }
    let horizon = cmp.plan.settings.mpc.horizon as f64 * cmp.plan.settings.mpc.ts;
    let mut s = format!(
        " The MPCs see each corner coming over their {} s horizon (r_k = ref(t + k Ts)); by the first switch of the reference (t = {} s) they have already moved x by {}.",
        sig(horizon),
        sig(hold),
        at_switch.join(", ")
    );
    if let Some(b) = cmp.plan.baseline.as_deref() {
        if let Some(rb) = run(cmp, b, "rectangles") {
            let px: Vec<f64> = pc
                .iter()
                .filter_map(|c| paper::rectangles(c).map(|p| p.rmse_xy[0]))
                .collect();
            if let Some((lo, hi)) = range(&px) {
                let x = rb.run.metrics.rmse.x;
                let near = x >= 0.85 * lo && x <= 1.15 * hi;
                s.push_str(&format!(
                    " The PID baseline, which sees only the current corner, has an x RMSE of {} m, {} the paper's {}-{} m{}",
                    num(x, 3),
                    if near { "close to" } else { "unlike" },
                    num(lo, 3),
                    num(hi, 3),
                    if near {
                        "; the paper does not say whether its MPCs previewed the reference, and a reference held constant over the horizon would be one explanation of the gap between its RMSE and dnmpc's."
                    } else {
                        "."
                    }
                ));
            }
        }
    }
    s
}

fn step(doc: &mut Doc, cmp: &Comparison, pc: &[&str]) {
    let si = |c: &str| run(cmp, c, "step").and_then(|r| r.run.metrics.stepinfo);
    if pc.iter().all(|c| si(c).is_none()) {
        return;
    }
    doc.h(2, "4. Step response (Table 3)");
    let mut items = Vec::new();
    let paper_o = order(pc, |c| paper::step(c).map(|p| p.rise_time));
    let ours = order(pc, |c| si(c).map(|s| s.rise_time));
    if ours.len() >= 2 {
        items.push(compare_orders("Rise time", &paper_o, &ours, |v| num(v, 3)));
    }
    let paper_o = order(pc, |c| paper::step(c).map(|p| p.settling_time));
    let ours = order(pc, |c| si(c).map(|s| s.settling_time));
    if ours.len() >= 2 {
        items.push(compare_orders(
            "Settling time (2 %)",
            &paper_o,
            &ours,
            |v| num(v, 3),
        ));
    }
    let os = order(pc, |c| si(c).map(|s| s.overshoot));
    let paper_os = order(&paper::CONFIGS, |c| paper::step(c).map(|p| p.overshoot));
    if let (Some((worst, v)), Some((paper_worst, paper_v))) = (os.last(), paper_os.last()) {
        items.push(format!(
            "Overshoot: the paper's largest is {}'s {paper_v} %; dnmpc's largest is {}'s {} % ({}).",
            display_name(paper_worst),
            display_name(worst),
            num(*v, 4),
            if *v < 1.0 {
                "all responses practically without overshoot, as in the paper"
            } else {
                "unlike the paper's, not negligible"
            }
        ));
    }
    if let (Some(d), true) = (si("dnmpc"), pc.len() >= 2) {
        let slowest = ours_slowest(pc, &si);
        items.push(format!(
            "The paper finds DNMPC slower than the centralised configurations but steadier (rise {} s against CNMPC-F's {} s, no overshoot). Here DNMPC rises in {} s{}; its overshoot is {} %.",
            num(paper::step("dnmpc").map_or(f64::NAN, |p| p.rise_time), 3),
            num(paper::step("cnmpc-f").map_or(f64::NAN, |p| p.rise_time), 3),
            num(d.rise_time, 3),
            match (slowest, si("cnmpc-f")) {
                (Some(s), Some(f)) => format!(
                    " ({} CNMPC-F's {} s; the slowest rise is {}'s)",
                    if d.rise_time > f.rise_time { "slower than" } else { "not slower than" },
                    num(f.rise_time, 3),
                    display_name(s)
                ),
                _ => String::new(),
            },
            num(d.overshoot, 4)
        ));
    }
    items.push("Peak time: in the paper the overshoot is at most 0.32 % and three of the four peaks lie within 1e-4 m of the target, after the settling time; such a peak time marks where a practically flat response is highest, not how fast it is, so it is comparable only where a response clearly overshoots.".into());
    doc.list(items);
    let st = &cmp.plan.settings.scenario.step;
    doc.p(format!(
        "Why: the step starts hovering at rest at ({}, {}, {}) with the reference at ({}, {}, {}) from t = 0, as the paper describes. The speed of the response is set by the weights of Table 2 (our reading of a garbled table) against the input and tilt limits, which the paper does not print: the rotor-feasible input box and the {:.1} deg tilt bound cap the horizontal acceleration at g tan(15 deg) = {} m/s^2, and tighter or looser limits than the paper's make the rise slower or faster.",
        num(st.start[0], 1), num(st.start[1], 1), num(st.start[2], 1),
        num(st.target[0], 1), num(st.target[1], 1), num(st.target[2], 1),
        cmp.plan.settings.constraints.max_tilt.to_degrees(),
        num(cmp.plan.settings.quadrotor.g * cmp.plan.settings.constraints.max_tilt.tan(), 2)
    ));
}

fn ours_slowest<'a>(
    pc: &[&'a str],
    si: &impl Fn(&str) -> Option<crate::metrics::StepInfo>,
) -> Option<&'a str> {
    order(pc, |c| si(c).map(|s| s.rise_time))
        .last()
        .map(|x| x.0)
}

fn heading(doc: &mut Doc, cmp: &Comparison) {
    let psi: Vec<String> = cmp
        .plan
        .scenarios
        .iter()
        .filter_map(|s| {
            run(cmp, "cnmpc-f", s)
                .map(|r| format!("{s} {} rad", num(r.run.metrics.health.max_abs_psi, 2)))
        })
        .collect();
    if psi.is_empty() {
        return;
    }
    let q_psi = toml_number(cmp.plan.settings.cnmpc_f.q_psi);
    doc.h(2, "5. CNMPC-F's heading");
    doc.p(format!(
        "Max |psi| of CNMPC-F: {}. Its weights Q, P act on x, y, z only (yaw weight `cnmpc_f.q_psi = {q_psi}`), so the optimiser is free to yaw; SPEC.md's explanation is that it turns to tilt along the body diagonal, where the per-angle bounds allow more tilt. The paper does not report the heading.",
        psi.join(", ")
    ));
}

fn baseline(doc: &mut Doc, cmp: &Comparison) {
    let Some(b) = cmp.plan.baseline.as_deref() else {
        return;
    };
    let mut items = Vec::new();
    for s in ["infinity", "rectangles"] {
        let Some(rb) = run(cmp, b, s) else { continue };
        let all: Vec<&str> = cmp.plan.configs.iter().map(|c| c.as_str()).collect();
        let o = order(&all, |c| run(cmp, c, s).map(|r| r.run.metrics.rmse.xyz));
        let rank = o.iter().position(|x| x.0 == b).map(|i| i + 1);
        items.push(format!(
            "{s}: the cascaded-PID baseline has a 3-D RMSE of {} m{}.",
            num(rb.run.metrics.rmse.xyz, 3),
            rank.map(|k| format!(", rank {k} of {} (1 = smallest)", o.len()))
                .unwrap_or_default()
        ));
    }
    if items.is_empty() {
        return;
    }
    doc.h(2, "6. The PID baseline (not in the paper)");
    doc.list(items);
}

fn readings(doc: &mut Doc, cmp: &Comparison) {
    let s = &cmp.plan.settings;
    let d = s.derived();
    let c = &s.constraints;
    doc.h(2, "7. The readings behind every number");
    doc.p("Where the paper is silent or ambiguous, SPEC.md fixes a reading; these are the values this comparison used.");
    doc.list(vec![
        format!(
            "Unprinted limits: w_max = {} rad/s (thrust-to-weight {}; not printed). Input set `{}`: T in [{}, {}] N, |Mphi|, |Mtheta| <= {} N m, |Mpsi| <= {} N m. The obvious reading of the paper (0 <= T <= 4 b w_max^2, |M| <= l b w_max^2) cannot be realised by the rotors: full moment needs one rotor at w_max and its opposite at 0, so the allocation clips, and clipping makes a yaw torque (see `--profile literal`).",
            sig(d.w_max),
            num(s.quadrotor.thrust_to_weight, 2),
            c.input_set,
            sig(d.input_min[0]),
            sig(d.input_max[0]),
            sig(d.input_max[1]),
            sig(d.input_max[3])
        ),
        format!(
            "Tilt: |phi|, |theta| <= {} rad; a hard input bound where the angle is an input (X and Y agents, MPC-PID), a `{}` state bound elsewhere (slack penalty c1 = {}, c2 = {}, from stage 2 on under Euler, where the stage-1 angle depends on no input and a hard bound makes the OCP infeasible after any overshoot, from stage 1 on under RK4, where it does).",
            c.max_tilt,
            c.tilt_bound,
            sig(c.slack_c1),
            sig(c.slack_c2)
        ),
        format!(
            "Attitude PID of MPC-PID: `{}` gains; the tuned ones are KP = {}, KI = {}, KD = {} (natural frequency 20 rad/s, damping 0.9). The printed 25, 0.1, 15 put the attitude loop's slow pole (the slow root of s^2 + KD s + KP) at -1.9 rad/s, slower than the outer MPC that assumes the angles follow at once; in SPEC.md's reference run that cascade oscillates with growing amplitude (`--profile literal` flies it).",
            s.mpc_pid.pid_gains,
            s.attitude_pid.kp,
            s.attitude_pid.ki,
            s.attitude_pid.kd
        ),
        format!(
            "Gyroscopic term: `{}` sign (standard rigid-body form -Jr wT Q in the P row, +Jr wT P in the Q row; the print has a minus in both rows). CNMPC-F holds wT at its last value over the horizon (the paper does not say).",
            s.plant.gyroscopic_sign
        ),
        format!(
            "Cost (13) with the `{}` input term (the paper penalises the absolute input, not its deviation from hover), `{}` prediction models, horizon N = {}, Ts = {} s; weights of Table 2 as SPEC.md reads the garbled table.",
            s.mpc.cost,
            s.mpc.discretization,
            s.mpc.horizon,
            s.mpc.ts
        ),
        "Trajectories: not printed by the paper; the definitions above are SPEC.md's. Their z errors, the largest of the three axes in the paper, fit a climb from the ground, hence the start at rest at (0, 0, 0).".into(),
        format!(
            "Plant: the full dynamics (4) with RK4 at {} s, the rotor speeds held over each control interval; the paper's own simulation set-up is not printed.",
            s.plant.dt
        ),
    ]);
}

fn literal(doc: &mut Doc, cmp: &Comparison) {
    let p = &cmp.plan;
    doc.h(1, "What goes wrong under the literal reading");
    doc.p(format!(
        "This comparison ran the profile `literal`: {}. SPEC.md explains why the defaults differ; below, what these runs show.",
        if p.profile_sets.is_empty() {
            "no override applied".to_string()
        } else {
            p.profile_sets.iter().map(|s| format!("`{s}`")).collect::<Vec<_>>().join(", ")
        }
    ));
    let mpc: Vec<&str> = paper::CONFIGS
        .iter()
        .copied()
        .filter(|c| p.configs.iter().any(|x| x == c))
        .collect();
    let mut rows = Vec::new();
    let mut clip_runs = 0;
    let mut drift_runs = 0;
    let mut decoupled_fail = Vec::new();
    for c in &mpc {
        for s in &p.scenarios {
            let Some(r) = run(cmp, c, s) else { continue };
            let h = &r.run.metrics.health;
            if h.rotor_clipped_steps > 0 {
                clip_runs += 1;
            }
            if h.max_abs_psi > 0.5 {
                drift_runs += 1;
            }
            if h.diverged && *c != "cnmpc-f" && h.rotor_clipped_steps > 0 {
                decoupled_fail.push(format!("{} / {s}", display_name(c)));
            }
            let f = r.failures_by_kind();
            let (mi, inf, ne) = (f.max_iterations, f.infeasible, f.numerical_error);
            rows.push(format!(
                "{} / {s}: rotors clipped in {} of {} steps, max |psi| {} rad, {} failed solves (infeasible {inf}, iteration limit {mi}, numerical {ne}), {}.",
                display_name(c),
                h.rotor_clipped_steps,
                r.run.metrics.samples,
                num(h.max_abs_psi, 2),
                h.failed_solves,
                if h.diverged {
                    format!("**diverged at t = {:.2} s**", r.run.metrics.simulated_time)
                } else {
                    "flew to the end".into()
                }
            ));
        }
    }
    doc.list(rows);
    let n = mpc.len() * p.scenarios.len();
    let mut items = Vec::new();
    if p.profile_sets
        .iter()
        .any(|s| s == "constraints.input_set=literal")
    {
        let seen = if clip_runs > 0 && drift_runs > 0 && !decoupled_fail.is_empty() {
            format!(
                "Seen here: the rotors clip in {clip_runs} of {n} runs, the heading passes 0.5 rad in {drift_runs}, and the decoupled models fail in {}.",
                decoupled_fail.join(", ")
            )
        } else {
            format!(
                "Here only part of that chain shows: clipping in {clip_runs} of {n} runs, |psi| above 0.5 rad in {drift_runs}, {} run(s) of a decoupled configuration diverged after clipping.",
                decoupled_fail.len()
            )
        };
        items.push(format!(
            "Literal input box. SPEC.md's account: full moment needs one rotor at w_max and its opposite at 0, so at T = 0, at T = T_max or at full moment the allocation clips; clipping changes the rotor-speed pattern and with it the yaw torque d(-w1^2 + w2^2 - w3^2 + w4^2); with no yaw controller (Mpsi = 0 in CNMPC-R, DNMPC and MPC-PID) the heading drifts until the decoupled models, which assume psi = 0, steer the wrong way. {seen}"
        ));
    }
    if p.profile_sets
        .iter()
        .any(|s| s == "mpc_pid.pid_gains=printed")
    {
        if let Some(r) = run(cmp, "mpc-pid", "step") {
            let m = &r.run.metrics;
            let os = m.stepinfo.map(|s| s.overshoot).unwrap_or(f64::NAN);
            items.push(format!(
                "Printed PID gains (KP = 25, KI = 0.1, KD = 15). SPEC.md's account: the attitude loop is slower than the MPC above it, which assumes the angles follow at once, and the cascade oscillates with growing amplitude (566 % overshoot on the step in its reference run). Seen here: MPC-PID's step overshoots by {} %, its tilt reaches {} deg, and it {}.",
                num(os, 1),
                num(m.health.max_tilt.to_degrees(), 1),
                if m.health.diverged {
                    format!("diverges at t = {:.2} s", m.simulated_time)
                } else {
                    "does not diverge within the run".into()
                }
            ));
        }
    }
    if p.profile_sets
        .iter()
        .any(|s| s == "constraints.tilt_bound=hard")
    {
        let (mut failed, mut infeasible, mut solves) = (0u64, 0u64, 0usize);
        for r in mpc
            .iter()
            .flat_map(|c| p.scenarios.iter().filter_map(move |s| run(cmp, c, s)))
        {
            failed += r.run.metrics.health.failed_solves;
            infeasible += r.failures_by_kind().infeasible;
            solves += r.run.metrics.solve_time.count;
        }
        items.push(format!(
            "Hard tilt bound. SPEC.md's account: under forward Euler the stage-1 angle depends on no input, so after any overshoot beyond the bound the OCP is infeasible. Seen here: {failed} of {solves} solves over the MPC runs failed, {infeasible} of them reported infeasible."
        ));
    }
    if p.profile_sets
        .iter()
        .any(|s| s == "plant.gyroscopic_sign=printed")
    {
        let wt = mpc
            .iter()
            .flat_map(|c| p.scenarios.iter().filter_map(move |s| run(cmp, c, s)))
            .map(|r| r.max_abs_wt())
            .fold(0.0, f64::max);
        items.push(format!(
            "Printed gyroscopic sign: a minus in both rows of (4), not the rigid-body form; it acts through Jr wT with wT = -w1 + w2 - w3 + w4, which reaches {} rad/s here (max over the MPC runs; Jr wT = {} N m s).",
            sig(wt),
            sig(cmp.plan.settings.quadrotor.jr * wt)
        ));
    }
    if p.profile_sets.len() > 1 {
        items.push(format!(
            "The {} overrides act together in these runs, so this section cannot say which one caused a failure; to separate them, fly one at a time, e.g. `dnmpc compare --set constraints.input_set=literal`.",
            p.profile_sets.len()
        ));
    }
    for s in &p.profile_skipped {
        items.push(format!("Not applied: `{}` ({}).", s.set, s.reason));
    }
    doc.list(items);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agreement_counts_pairs() {
        let a = [("a", 1.0), ("b", 2.0), ("c", 3.0)];
        let b = [("a", 1.0), ("c", 2.0), ("b", 3.0)];
        assert_eq!(agreement(&a, &b), (2, 3));
        assert_eq!(agreement(&a, &a), (3, 3));
        assert_eq!(times(1.0, 10.0), "10.00 times lower than");
    }
}
