//! The report of `dnmpc compare`: Table 3 and Table 4 of the paper with the
//! paper's numbers beside dnmpc's, the health of every run, the figures, a
//! discussion generated from the numbers, and the settings that produced
//! them; rendered as `report.md` and as one self-contained `report.html`.
//!
//! - [`paper`]: the paper's own numbers (reference data, hard-coded);
//! - [`doc`]: the document model and its Markdown/HTML renderers;
//! - [`figures`]: the SVG figures;
//! - `discussion`: the point-by-point comparison, stated from the numbers.

pub mod doc;
pub mod figures;
pub mod obstacles;
pub mod paper;

mod discussion;

use crate::compare::result::{Comparison, RunResult};
use crate::metrics::StepInfo;
use doc::{Block, Doc, Table};
use figures::Figure;
use paper::display_name;

/// A rendered report: the document and the figures it shows.
#[derive(Debug, Clone)]
pub struct Report {
    /// The document (render with [`Doc::to_markdown`], [`Doc::to_html`]).
    pub doc: Doc,
    /// The figures, written beside the report as `fig-*.svg`.
    pub figures: Vec<Figure>,
}

/// Marks a diverged run in every table.
pub const DIVERGED_MARK: &str = "†";

/// Formats `v` with `dec` decimals; `—` for NaN (undefined).
pub fn num(v: f64, dec: usize) -> String {
    if v.is_nan() {
        "—".into()
    } else if v.is_infinite() {
        if v > 0.0 { "inf" } else { "-inf" }.into()
    } else {
        format!("{v:.dec$}")
    }
}

/// Formats `v` with about four significant digits (solve times, ratios).
pub fn sig(v: f64) -> String {
    if !v.is_finite() {
        return num(v, 0);
    }
    if v == 0.0 {
        return "0".into();
    }
    let mag = v.abs().log10().floor() as i32;
    if mag < -6 {
        return format!("{v:.3e}");
    }
    let dec = (3 - mag).clamp(0, 9) as usize;
    format!("{v:.dec$}")
}

/// The table columns: each configuration, followed by the paper's column
/// where the paper has one.
fn columns(cmp: &Comparison, has_paper: impl Fn(&str) -> bool) -> Vec<(String, bool)> {
    let mut out = Vec::new();
    for c in &cmp.plan.configs {
        out.push((c.clone(), false));
        if has_paper(c) {
            out.push((c.clone(), true));
        }
    }
    out
}

fn config_header(cmp: &Comparison, config: &str, scenario: &str) -> String {
    let mut h = display_name(config);
    if cmp.plan.baseline.as_deref() == Some(config) {
        h.push_str(" (baseline)");
    }
    h.push_str(" ours");
    if diverged(cmp.get(config, scenario)) {
        h.push(' ');
        h.push_str(DIVERGED_MARK);
    }
    h
}

fn diverged(r: Option<&RunResult>) -> bool {
    r.map(|r| r.run.metrics.health.diverged).unwrap_or(false)
}

fn header(cmp: &Comparison, cols: &[(String, bool)], scenario: &str, first: &str) -> Vec<String> {
    let mut h = vec![first.to_string()];
    for (c, is_paper) in cols {
        h.push(if *is_paper {
            format!("{} paper", display_name(c))
        } else {
            config_header(cmp, c, scenario)
        });
    }
    h
}

fn mark(cell: String, r: Option<&RunResult>) -> String {
    if diverged(r) {
        format!("{cell} {DIVERGED_MARK}")
    } else {
        cell
    }
}

fn diverged_notes(cmp: &Comparison, scenario: &str) -> Vec<String> {
    cmp.plan
        .configs
        .iter()
        .filter_map(|c| {
            let r = cmp.get(c, scenario)?;
            r.run.metrics.health.diverged.then(|| {
                format!(
                    "{DIVERGED_MARK} {} diverged in the {scenario} scenario at t = {:.2} s (of {:.2} s): the run was stopped there and its numbers cover the flown part only.",
                    display_name(c),
                    r.run.metrics.simulated_time,
                    scenario_duration(cmp, scenario)
                )
            })
        })
        .collect()
}

fn scenario_duration(cmp: &Comparison, scenario: &str) -> f64 {
    let s = &cmp.plan.settings.scenario;
    match scenario {
        "step" => s.step.duration,
        "infinity" => s.infinity.duration,
        "rectangles" => s.rectangles.duration,
        _ => f64::NAN,
    }
}

type StepField = fn(&StepInfo) -> f64;
type PaperStepField = fn(&paper::PaperStep) -> f64;

fn table3(cmp: &Comparison) -> Table {
    let cols = columns(cmp, |c| paper::step(c).is_some());
    let rows: [(&str, StepField, PaperStepField, usize); 8] = [
        ("rise time (s)", |s| s.rise_time, |p| p.rise_time, 4),
        (
            "transient time (s)",
            |s| s.transient_time,
            |p| p.transient_time,
            4,
        ),
        (
            "settling time (s)",
            |s| s.settling_time,
            |p| p.settling_time,
            4,
        ),
        (
            "settling min (m)",
            |s| s.settling_min,
            |p| p.settling_min,
            4,
        ),
        (
            "settling max (m)",
            |s| s.settling_max,
            |p| p.settling_max,
            4,
        ),
        ("overshoot (%)", |s| s.overshoot, |p| p.overshoot, 4),
        ("peak (m)", |s| s.peak, |p| p.peak, 4),
        ("peak time (s)", |s| s.peak_time, |p| p.peak_time, 2),
    ];
    let mut t = Table {
        header: header(cmp, &cols, "step", "step in x"),
        ..Table::default()
    };
    for (name, ours, theirs, dec) in rows {
        let mut row = vec![name.to_string()];
        for (c, is_paper) in &cols {
            row.push(if *is_paper {
                paper::step(c)
                    .map(|p| num(theirs(p), dec))
                    .unwrap_or_default()
            } else {
                let r = cmp.get(c, "step");
                let v = r
                    .and_then(|r| r.run.metrics.stepinfo.as_ref())
                    .map(ours)
                    .unwrap_or(f64::NAN);
                mark(num(v, dec), r)
            });
        }
        t.rows.push(row);
    }
    t.notes = diverged_notes(cmp, "step");
    t.notes.push(format!(
        "MATLAB `stepinfo` of x(t) on the control samples (yinit = the initial x, yfinal = the last sample, settling band {} %); — marks a value that is undefined for that response. The paper's peak is x at its maximum (yinit = 0).",
        cmp.plan.settings.sim.settling_threshold * 100.0
    ));
    t
}

/// Which rows of Table 4 the paper has for a scenario.
fn table4(cmp: &Comparison, scenario: &str) -> Table {
    let has_paper = |c: &str| match scenario {
        "infinity" => paper::infinity(c).is_some(),
        "rectangles" => paper::rectangles(c).is_some(),
        _ => false,
    };
    let cols = columns(cmp, has_paper);
    let mut t = Table {
        header: header(cmp, &cols, scenario, scenario),
        ..Table::default()
    };
    type Ours = fn(&RunResult) -> String;
    type Theirs = fn(&str, &str) -> Option<String>;
    let rows: Vec<(&str, Ours, Theirs)> = vec![
        (
            "RMSE x (m)",
            |r| num(r.run.metrics.rmse.x, 4),
            |c, s| paper_rmse(c, s, 0),
        ),
        (
            "RMSE y (m)",
            |r| num(r.run.metrics.rmse.y, 4),
            |c, s| paper_rmse(c, s, 1),
        ),
        (
            "RMSE z (m)",
            |r| num(r.run.metrics.rmse.z, 4),
            |c, s| paper_rmse(c, s, 2),
        ),
        (
            "RMSE 3-D (m)",
            |r| num(r.run.metrics.rmse.xyz, 4),
            |_, _| None,
        ),
        (
            "total solve time (s)",
            |r| sig(r.run.metrics.solve_time.total_ms * 1e-3),
            |c, s| {
                (s == "infinity")
                    .then(|| paper::infinity(c).map(|p| sig(p.total_solve_s)))
                    .flatten()
            },
        ),
        (
            "mean solve time (ms)",
            |r| sig(r.run.metrics.solve_time.mean_ms),
            |c, s| {
                (s == "infinity")
                    .then(|| paper::infinity(c).map(|p| sig(p.mean_solve_ms)))
                    .flatten()
            },
        ),
        (
            "median solve time (ms)",
            |r| sig(r.run.metrics.solve_time.median_ms),
            |_, _| None,
        ),
        (
            "p99 solve time (ms)",
            |r| sig(r.run.metrics.solve_time.p99_ms),
            |_, _| None,
        ),
        (
            "max solve time (ms)",
            |r| sig(r.run.metrics.solve_time.max_ms),
            |_, _| None,
        ),
        (
            "critical path, mean (ms)",
            |r| sig(r.run.metrics.critical_path.mean_ms),
            |_, _| None,
        ),
        (
            "mean iterations",
            |r| num(r.mean_iterations(), 2),
            |_, _| None,
        ),
        (
            "rotor-speed variation (rad/s per s)",
            |r| sig(r.rotor_variation()),
            |_, _| None,
        ),
        (
            "solves",
            |r| r.run.metrics.solve_time.count.to_string(),
            |c, s| {
                (s == "infinity" && paper::infinity(c).is_some())
                    .then(|| paper::SOLVES_INFINITY.to_string())
            },
        ),
        (
            "failed solves",
            |r| r.run.metrics.health.failed_solves.to_string(),
            |_, _| None,
        ),
    ];
    for (name, ours, theirs) in rows {
        let mut row = vec![name.to_string()];
        for (c, is_paper) in &cols {
            row.push(if *is_paper {
                theirs(c, scenario).unwrap_or_else(|| "n.p.".into())
            } else {
                let r = cmp.get(c, scenario);
                // a run stopped before its first sample has no metrics
                r.map(|x| {
                    let cell = if x.run.metrics.samples == 0 {
                        "—".to_string()
                    } else {
                        ours(x)
                    };
                    mark(cell, r)
                })
                .unwrap_or_default()
            });
        }
        t.rows.push(row);
    }
    t.notes = diverged_notes(cmp, scenario);
    if cmp.plan.jobs > 1 {
        t.notes.push(format!(
            "The runs were flown up to {} at a time on this machine's cores (DNMPC with its own worker thread alone), so the times include some contention; `--jobs 1` gives the cleanest timings.",
            cmp.plan.jobs
        ));
    }
    t.notes.push(
        "n.p.: not printed by the paper. Solve time: the wall time of the optimisation in each control step that ran one (for DNMPC the sum over its five agents; the critical path is the longest chain when groups run in parallel); \"total\" and \"mean\" are what the paper's Table 4 reports (its mean is the total over 800 solves). The paper timed MATLAB + CasADi + Ipopt on its machine, dnmpc the generated Rust solvers on this one. The PID baseline runs a closed-form law; its \"solve time\" is the time of that law. Rotor-speed variation: the summed absolute change of the four applied rotor speeds from one control step to the next, per second of flight."
            .into(),
    );
    t
}

fn paper_rmse(config: &str, scenario: &str, axis: usize) -> Option<String> {
    match scenario {
        "infinity" => paper::infinity(config).map(|p| num(p.rmse[axis], 4)),
        "rectangles" => paper::rectangles(config)
            .and_then(|p| p.rmse_xy.get(axis).copied())
            .map(|v| num(v, 4)),
        _ => None,
    }
}

fn health_table(cmp: &Comparison) -> Table {
    let mut t = Table {
        header: [
            "run",
            "flown (s)",
            "diverged",
            "failed solves",
            "max tilt (deg)",
            "within tilt bound",
            "rotor clipping (steps)",
            "max abs psi (rad)",
        ]
        .map(String::from)
        .to_vec(),
        ..Table::default()
    };
    let p = &cmp.plan;
    for c in &p.configs {
        for s in &p.scenarios {
            let Some(r) = cmp.get(c, s) else { continue };
            let m = &r.run.metrics;
            let h = &m.health;
            t.rows.push(vec![
                format!(
                    "{}{} / {s}",
                    display_name(c),
                    if p.baseline.as_deref() == Some(c.as_str()) {
                        " (baseline)"
                    } else {
                        ""
                    }
                ),
                format!(
                    "{} of {}",
                    num(m.simulated_time, 2),
                    num(scenario_duration(cmp, s), 2)
                ),
                if h.diverged {
                    format!("**YES** {DIVERGED_MARK}")
                } else {
                    "no".into()
                },
                format!("{} of {}", h.failed_solves, m.solve_time.count),
                num(h.max_tilt.to_degrees(), 2),
                if h.within_tilt_bound { "yes" } else { "**no**" }.into(),
                format!("{} of {}", h.rotor_clipped_steps, m.samples),
                num(h.max_abs_psi, 3),
            ]);
        }
    }
    t.notes.push(format!(
        "Tilt bound {:.4} rad ({:.1} deg). Rotor clipping: control steps in which a rotor speed from the inverse allocation (5) was clipped to [0, w_max = {:.3} rad/s]. A failed solve is a step whose solver did not report `solved`. A run diverges (and is stopped) when the state is not finite, a tilt angle passes 90 deg or the position error exceeds {} m.",
        p.settings.constraints.max_tilt,
        p.settings.constraints.max_tilt.to_degrees(),
        p.settings.derived().w_max,
        p.settings.sim.divergence_distance
    ));
    t
}

fn push_figure(doc: &mut Doc, figs: &mut Vec<Figure>, f: Option<&Result<Figure, String>>) {
    match f {
        Some(Ok(f)) => {
            doc.blocks.push(Block::Figure {
                file: f.file.clone(),
                caption: f.caption.clone(),
                svg: f.svg.clone(),
            });
            figs.push(f.clone());
        }
        Some(Err(e)) => doc.p(format!("({e})")),
        None => {}
    }
}

/// The command line that reproduces a comparison.
pub fn command_line(cmp: &Comparison) -> String {
    let p = &cmp.plan;
    let mut cmd = String::from("dnmpc compare");
    if p.profile.name != "default" {
        cmd.push_str(&format!(" --profile {}", p.profile.name));
    }
    let base = p.baseline.is_some();
    let configs: Vec<&String> = p
        .configs
        .iter()
        .filter(|c| p.baseline.as_ref() != Some(*c))
        .collect();
    let default: Vec<String> = crate::compare::DEFAULT_CONFIGS
        .iter()
        .map(|s| s.to_string())
        .collect();
    if configs
        .iter()
        .map(|s| s.as_str())
        .ne(default.iter().map(|s| s.as_str()))
    {
        cmd.push_str(&format!(
            " --configs {}",
            configs
                .iter()
                .map(|s| s.as_str())
                .collect::<Vec<_>>()
                .join(",")
        ));
    }
    if !base {
        cmd.push_str(" --no-baseline");
    }
    if p.duration_scale != 1.0 {
        cmd.push_str(&format!(" --duration-scale {}", p.duration_scale));
    }
    if let Some(f) = &p.config_file {
        cmd.push_str(&format!(" --config {}", f.display()));
    }
    for s in &p.user_sets {
        cmd.push_str(&format!(" --set {s}"));
    }
    cmd
}

/// Builds the report of a comparison.
pub fn build(cmp: &Comparison) -> Report {
    let p = &cmp.plan;
    let mut doc = Doc {
        title: "dnmpc: the paper's four NMPC configurations, compared".into(),
        blocks: Vec::new(),
    };
    let mut figs = Vec::new();
    let all = figures::all(cmp);
    let fig = |name: &str| {
        all.iter().find(|f| match f {
            Ok(f) => f.file == format!("fig-{name}.svg"),
            Err(e) => e.contains(&format!("figure {name} ")),
        })
    };
    doc.p(format!(
        "Reproduction of Mubdir & Prempain, \"Distributed Nonlinear Model Predictive Control for a Quadrotor UAV\", with dnmpc {} (generated allocation-free Rust solvers on a simulated quadrotor). Profile **{}**: {}. Configurations: {}. Scenarios: step ({} s), infinity ({} s), rectangles ({} s). {} runs flown in {:.1} s wall time on {} thread(s). Command: `{}`.",
        crate::VERSION,
        p.profile.name,
        p.profile.description,
        p.configs
            .iter()
            .map(|c| {
                let mut n = display_name(c);
                if p.baseline.as_deref() == Some(c.as_str()) {
                    n.push_str(" (cascaded-PID baseline, not in the paper)");
                }
                n
            })
            .collect::<Vec<_>>()
            .join(", "),
        num(p.settings.scenario.step.duration, 2),
        num(p.settings.scenario.infinity.duration, 2),
        num(p.settings.scenario.rectangles.duration, 2),
        cmp.runs.len(),
        cmp.wall_time_s,
        p.jobs,
        command_line(cmp)
    ));
    if !cmp.full_length() {
        doc.p(format!(
            "**Shortened scenarios** (durations x {}): these numbers are not comparable with the paper's, whose runs last 10 s, 40 s and 26 s.",
            p.duration_scale
        ));
    }
    doc.p("Each table gives dnmpc's number (\"ours\") and, beside it, the paper's (Tables 3 and 4 of the paper, MATLAB + CasADi + Ipopt; hard-coded reference data in `runtime/src/report/paper.rs`). A diverged run is marked † in every table and kept.");

    doc.h(1, "Health of every run");
    doc.table(health_table(cmp));

    if p.scenarios.iter().any(|s| s == "step") {
        doc.h(1, "Table 3: step response (5 m step in x)");
        doc.table(table3(cmp));
        push_figure(&mut doc, &mut figs, fig("step"));
    }
    for (s, title) in [
        ("infinity", "Table 4: infinity shape"),
        ("rectangles", "Table 4: multiple short rectangles"),
    ] {
        if !p.scenarios.iter().any(|x| x == s) {
            continue;
        }
        doc.h(
            1,
            format!("{title} ({} s)", num(scenario_duration(cmp, s), 2)),
        );
        doc.table(table4(cmp, s));
        push_figure(&mut doc, &mut figs, fig(&format!("xy-{s}")));
        push_figure(&mut doc, &mut figs, fig(&format!("xyz-{s}")));
        push_figure(&mut doc, &mut figs, fig(&format!("rotors-{s}")));
    }

    discussion::write(&mut doc, cmp);

    doc.h(1, "Settings");
    let mut items = Vec::new();
    items.push(format!(
        "profile `{}`: {}",
        p.profile.name,
        if p.profile_sets.is_empty() {
            "no overrides".to_string()
        } else {
            p.profile_sets
                .iter()
                .map(|s| format!("`{s}`"))
                .collect::<Vec<_>>()
                .join(", ")
        }
    ));
    for s in &p.profile_skipped {
        items.push(format!(
            "profile override `{}` skipped: {}",
            s.set, s.reason
        ));
    }
    if let Some(f) = &p.config_file {
        items.push(format!("configuration file `{}`", f.display()));
    }
    if !p.user_sets.is_empty() {
        items.push(format!(
            "--set (after the profile): {}",
            p.user_sets
                .iter()
                .map(|s| format!("`{s}`"))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    if p.duration_scale != 1.0 {
        items.push(format!(
            "scenario durations multiplied by {}",
            p.duration_scale
        ));
    }
    doc.list(items);
    doc.p("The effective settings of every run (also in `settings.toml`, usable with `dnmpc compare --config settings.toml`; durations as flown):");
    doc.blocks.push(Block::Code {
        lang: "toml".into(),
        text: p.settings.to_commented_toml(),
    });
    Report { doc, figures: figs }
}
