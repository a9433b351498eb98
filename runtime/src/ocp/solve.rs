//! `dnmpc ocp solve FILE.json [--out RESULT.json]`: solves the open-loop
//! optimal control problems of an instance file (schema version 1 of
//! `shared/ocp-examples/README.md`) with the generated solver of their type.

use std::path::Path;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::adapter::{self, Data, Mode, OcpSolver, Status};

/// The model part of an instance file.
#[derive(Debug, Deserialize)]
pub struct ModelSpec {
    /// State names, in order.
    pub states: Vec<String>,
    /// Input names, in order.
    pub inputs: Vec<String>,
    /// Output names.
    pub outputs: Vec<String>,
    /// Horizon.
    #[serde(rename = "N")]
    pub n: usize,
    /// Sampling time.
    #[serde(rename = "Ts")]
    pub ts: f64,
    /// Physical parameters by name.
    pub params: std::collections::BTreeMap<String, f64>,
    /// Stage output weights.
    #[serde(rename = "Q")]
    pub q: Vec<f64>,
    /// Terminal output weights.
    #[serde(rename = "P")]
    pub p: Vec<f64>,
    /// Input weights.
    #[serde(rename = "R")]
    pub r: Vec<f64>,
    /// Input reference.
    pub u_ref: Vec<f64>,
    /// Input lower bounds.
    pub u_lb: Vec<f64>,
    /// Input upper bounds.
    pub u_ub: Vec<f64>,
    /// Hard state bounds.
    pub state_bounds: StateBounds,
}

/// The state bounds of an instance file (hard, the same for every bounded
/// component).
#[derive(Debug, Deserialize)]
pub struct StateBounds {
    /// Bounded state indices.
    pub index: Vec<usize>,
    /// Lower bound.
    pub lb: f64,
    /// Upper bound.
    pub ub: f64,
    /// The stages, `k = 1..N` in words.
    pub stages: String,
}

/// The stored solution of an instance.
#[derive(Debug, Deserialize)]
pub struct StoredSolution {
    /// Optimal cost.
    pub cost: f64,
}

/// One instance.
#[derive(Debug, Deserialize)]
pub struct Instance {
    /// Identifier.
    pub id: serde_json::Value,
    /// Initial state.
    pub x0: Vec<f64>,
    /// Output reference `r_0 .. r_N`.
    #[serde(rename = "ref")]
    pub reference: Vec<Vec<f64>>,
    /// X and Y: the thrust sequence `T_0 .. T_{N-1}`.
    #[serde(default)]
    pub thrust: Option<Vec<f64>>,
    /// CNMPC-F: the gyroscopic rotor speed sum, held over the horizon.
    #[serde(default, rename = "wT")]
    pub w_t: Option<f64>,
    /// The stored optimum, when the file has one.
    #[serde(default)]
    pub solution: Option<StoredSolution>,
}

/// An instance file.
#[derive(Debug, Deserialize)]
pub struct OcpFile {
    /// Problem type.
    pub name: String,
    /// Schema version (1).
    pub schema_version: u32,
    /// The model.
    pub model: ModelSpec,
    /// The instances.
    pub instances: Vec<Instance>,
}

/// dnmpc's answer for one instance.
#[derive(Debug, Serialize)]
pub struct InstanceResult {
    /// The instance's identifier.
    pub id: serde_json::Value,
    /// Cost as the schema defines it (k = 0 term included), recomputed from
    /// `u` and the forward-Euler rollout.
    pub cost: f64,
    /// Optimal inputs, one row per stage.
    pub u: Vec<Vec<f64>>,
    /// Predicted states, `x_0 .. x_N`.
    pub x: Vec<Vec<f64>>,
    /// Solver outcome.
    pub status: Status,
    /// SQP iterations (of the start kept).
    pub iterations: usize,
    /// Wall time of the solve (all starts), microseconds.
    pub solve_time_us: f64,
    /// The stored optimum, when the file has one.
    pub reference_cost: Option<f64>,
    /// `(cost - reference_cost) / |reference_cost|`.
    pub relative_gap: Option<f64>,
    /// Largest violation of an input or state bound.
    pub max_bound_violation: f64,
}

/// The whole answer.
#[derive(Debug, Serialize)]
pub struct SolveOutput {
    /// Problem type.
    pub name: String,
    /// Per instance.
    pub instances: Vec<InstanceResult>,
}

/// SQP iteration limit of `ocp solve` (a closed loop uses the solver's own,
/// smaller, default).
const OFFLINE_SQP_ITERATIONS: usize = 500;

fn model_error(file: &str, msg: impl std::fmt::Display) -> String {
    format!("{file}: {msg}")
}

/// The stages the file's state bounds start at (`k = 1..N` gives 1).
fn first_stage(stages: &str) -> Option<usize> {
    let rest = stages
        .trim()
        .strip_prefix('k')?
        .trim_start()
        .strip_prefix('=')?;
    let digits: String = rest
        .trim_start()
        .chars()
        .take_while(char::is_ascii_digit)
        .collect();
    digits.parse().ok()
}

/// Builds the solver of the file's type with its parameters, weights and
/// bounds (hard state bounds, as the files state them).
fn build(file: &str, f: &OcpFile) -> Result<Box<dyn OcpSolver>, String> {
    let m = &f.model;
    let lookup = |name: &str| -> Option<f64> {
        match name {
            "ts" => Some(m.ts),
            "gyro_p" => m.params.get("gyro_sign_p").copied(),
            "gyro_q" => m.params.get("gyro_sign_q").copied(),
            // Weights, bounds and penalties are set through the data below.
            _ => Some(m.params.get(name).copied().unwrap_or(0.0)),
        }
    };
    let mut solver = adapter::by_name(&f.name, &lookup).map_err(|e| model_error(file, e))?;
    let info = solver.info();
    if m.n != info.n {
        return Err(model_error(
            file,
            format!(
                "model.N = {}, but the generated {} solver has N = {}",
                m.n, info.name, info.n
            ),
        ));
    }
    if m.states
        .iter()
        .map(String::as_str)
        .ne(info.states.iter().copied())
    {
        return Err(model_error(
            file,
            format!(
                "model.states {:?} differ from the generated {:?}",
                m.states, info.states
            ),
        ));
    }
    if m.inputs
        .iter()
        .map(String::as_str)
        .ne(info.inputs.iter().copied())
    {
        return Err(model_error(
            file,
            format!(
                "model.inputs {:?} differ from the generated {:?}",
                m.inputs, info.inputs
            ),
        ));
    }
    let nu = info.nu;
    for (field, v) in [
        ("R", &m.r),
        ("u_ref", &m.u_ref),
        ("u_lb", &m.u_lb),
        ("u_ub", &m.u_ub),
    ] {
        if v.len() != nu {
            return Err(model_error(
                file,
                format!("model.{field} needs {nu} entries"),
            ));
        }
    }
    if m.q.len() != m.outputs.len() || m.p.len() != m.outputs.len() {
        return Err(model_error(
            file,
            "model.Q and model.P need one entry per output",
        ));
    }
    // Outputs by name: a generated output the file does not track weighs 0.
    let mut q = vec![0.0; info.ny];
    let mut p = vec![0.0; info.ny];
    for (i, name) in m.outputs.iter().enumerate() {
        let Some(j) = info.outputs.iter().position(|&s| info.states[s] == name) else {
            return Err(model_error(
                file,
                format!("output `{name}` is not an output of {}", info.name),
            ));
        };
        q[j] = m.q[i];
        p[j] = m.p[i];
    }
    let nsb = info.nsb;
    let sb = &m.state_bounds;
    let mut x_lb = vec![f64::NEG_INFINITY; nsb];
    let mut x_ub = vec![f64::INFINITY; nsb];
    for &idx in &sb.index {
        let Some(j) = info.bounded.iter().position(|&b| b == idx) else {
            return Err(model_error(
                file,
                format!(
                    "state {idx} is bounded in the file but not in the generated {}",
                    info.name
                ),
            ));
        };
        x_lb[j] = sb.lb;
        x_ub[j] = sb.ub;
    }
    let data = Data {
        q,
        p_term: p,
        r: m.r.clone(),
        u_ref: m.u_ref.clone(),
        u_lb: m.u_lb.clone(),
        u_ub: m.u_ub.clone(),
        x_lb,
        x_ub,
        soft: vec![false; nsb],
        soft_l1: vec![0.0; nsb],
        soft_l2: vec![0.0; nsb],
        first_bounded_stage: first_stage(&sb.stages).unwrap_or(1).clamp(1, info.n),
        // The schema has no general input constraints: the generated defaults
        // (off for the paper's models).
        ic_lb: solver.data().ic_lb,
        ic_ub: solver.data().ic_ub,
    };
    solver.set_data(&data).map_err(|e| model_error(file, e))?;
    solver.set_mode(Mode::Converged);
    // Offline: no deadline, so let a cold start of the nonconvex CNMPC-F
    // take the iterations it needs.
    solver.set_max_iterations(OFFLINE_SQP_ITERATIONS);
    Ok(solver)
}

/// The cost of the schema from inputs and the rollout of the prediction
/// model, and the largest bound violation.
fn evaluate(
    solver: &dyn OcpSolver,
    f: &OcpFile,
    x0: &[f64],
    reference: &[f64],
    stage: &[f64],
    u: &[f64],
) -> (f64, Vec<Vec<f64>>, f64) {
    let info = solver.info();
    let data = solver.data();
    let (nx, nu, ny, nsp) = (info.nx, info.nu, info.ny, info.nsp);
    let mut x = x0.to_vec();
    let mut xs = vec![x.clone()];
    let mut cost = 0.0;
    let mut viol: f64 = 0.0;
    let mut next = vec![0.0; nx];
    let first = first_stage(&f.model.state_bounds.stages).unwrap_or(1);
    for k in 0..=info.n {
        let w = if k < info.n { &data.q } else { &data.p_term };
        for i in 0..ny {
            let e = x[info.outputs[i]] - reference[k * ny + i];
            cost += w[i] * e * e;
        }
        if k >= first {
            for (j, &b) in info.bounded.iter().enumerate() {
                viol = viol.max(data.x_lb[j] - x[b]).max(x[b] - data.x_ub[j]);
            }
        }
        if k == info.n {
            break;
        }
        let uk = &u[k * nu..(k + 1) * nu];
        for (i, &ui) in uk.iter().enumerate() {
            let e = ui - data.u_ref[i];
            cost += data.r[i] * e * e;
            viol = viol.max(data.u_lb[i] - ui).max(ui - data.u_ub[i]);
        }
        solver.discrete(&x, uk, &stage[k * nsp..(k + 1) * nsp], &mut next);
        x.copy_from_slice(&next);
        xs.push(x.clone());
    }
    (cost, xs, viol.max(0.0))
}

/// Initial guesses tried for nonconvex problems, besides the solver's own
/// (the input reference clipped to the bounds).
fn starts(solver: &dyn OcpSolver, f: &OcpFile) -> Vec<Vec<f64>> {
    let info = solver.info();
    let data = solver.data();
    let mut out = Vec::new();
    if info.nu >= 1 && info.inputs.first() == Some(&"T") {
        // Hover thrust, zero moments: the natural guess for a quadrotor.
        let hover = f.model.params.get("m").copied().unwrap_or(0.0)
            * f.model.params.get("g").copied().unwrap_or(0.0);
        let mut u = vec![0.0; info.n * info.nu];
        for k in 0..info.n {
            u[k * info.nu] = hover.clamp(data.u_lb[0], data.u_ub[0]);
        }
        out.push(u);
    }
    out
}

/// Solves every instance of `file`.
pub fn solve_file(path: &Path) -> Result<SolveOutput, String> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| format!("{file}: {e}"))?;
    solve_str(&file, &text)
}

/// Checks the numbers of the model part: the step positive, every value
/// finite, weights `Q, P >= 0` and `R > 0` (the condensed Hessian must be
/// positive definite), bounds ordered.
fn check_model(file: &str, m: &ModelSpec) -> Result<(), String> {
    let bad = |field: &str, allowed: &str| {
        model_error(file, format!("model.{field}: allowed: {allowed}"))
    };
    if !(m.ts.is_finite() && m.ts > 0.0) {
        return Err(bad("Ts", "a finite number > 0"));
    }
    if let Some((k, _)) = m.params.iter().find(|(_, v)| !v.is_finite()) {
        return Err(bad(&format!("params.{k}"), "a finite number"));
    }
    for (field, v, min_r) in [("Q", &m.q, false), ("P", &m.p, false), ("R", &m.r, true)] {
        if let Some(i) = v
            .iter()
            .position(|&w| !(w.is_finite() && if min_r { w > 0.0 } else { w >= 0.0 }))
        {
            let allowed = if min_r {
                "a finite number > 0"
            } else {
                "a finite number >= 0"
            };
            return Err(bad(&format!("{field}[{i}]"), allowed));
        }
    }
    for (field, v) in [("u_ref", &m.u_ref), ("u_lb", &m.u_lb), ("u_ub", &m.u_ub)] {
        if let Some(i) = v.iter().position(|w| !w.is_finite()) {
            return Err(bad(&format!("{field}[{i}]"), "a finite number"));
        }
    }
    if let Some(i) = (0..m.u_lb.len().min(m.u_ub.len())).find(|&i| m.u_lb[i] > m.u_ub[i]) {
        return Err(bad(&format!("u_lb[{i}]"), "at most u_ub"));
    }
    let sb = &m.state_bounds;
    if !(sb.lb.is_finite() && sb.ub.is_finite() && sb.lb <= sb.ub) {
        return Err(bad("state_bounds", "finite lb <= ub"));
    }
    Ok(())
}

/// Whether every number of a result is finite (a result with a NaN or an
/// infinity is not written: it is an error naming the instance).
fn all_finite(r: &InstanceResult) -> bool {
    r.cost.is_finite()
        && r.max_bound_violation.is_finite()
        && r.u.iter().chain(&r.x).flatten().all(|v| v.is_finite())
}

/// Solves every instance of an instance file's text; `file` names it in
/// the errors.
pub fn solve_str(file: &str, text: &str) -> Result<SolveOutput, String> {
    let file = file.to_string();
    // The version first: a version 2 file (models declared in the DSL,
    // tests/ocp/README.md) does not parse as version 1.
    #[derive(Deserialize)]
    struct Version {
        schema_version: serde_json::Value,
    }
    let version: Version = serde_json::from_str(text).map_err(|e| format!("{file}: {e}"))?;
    match version.schema_version.as_u64() {
        Some(1) => {}
        Some(2) => {
            return Err(format!(
                "{file}: schema_version 2 (a model declared in the DSL) is not solved by \
                 `dnmpc ocp solve`, which reads version 1; tests/tests/ocp_instances_v2.rs checks it"
            ))
        }
        _ => {
            return Err(format!(
                "{file}: schema_version {} (only 1 is known)",
                version.schema_version
            ))
        }
    }
    let f: OcpFile = serde_json::from_str(text).map_err(|e| format!("{file}: {e}"))?;
    check_model(&file, &f.model)?;
    let mut solver = build(&file, &f)?;
    let info = solver.info();
    let mut results = Vec::new();
    for (n, inst) in f.instances.iter().enumerate() {
        let at = |what: &str| format!("{file}: instance {n} ({}): {what}", inst.id);
        if inst.x0.len() != info.nx {
            return Err(at(&format!("x0 needs {} entries", info.nx)));
        }
        if inst.reference.len() != info.n + 1 {
            return Err(at(&format!("ref needs {} rows (r_0 .. r_N)", info.n + 1)));
        }
        // The reference by output name; untracked generated outputs get 0.
        let mut reference = vec![0.0; (info.n + 1) * info.ny];
        for (k, row) in inst.reference.iter().enumerate() {
            if row.len() != f.model.outputs.len() {
                return Err(at(&format!(
                    "ref row {k} needs {} entries",
                    f.model.outputs.len()
                )));
            }
            for (i, name) in f.model.outputs.iter().enumerate() {
                if let Some(j) = info.outputs.iter().position(|&s| info.states[s] == name) {
                    reference[k * info.ny + j] = row[i];
                }
            }
        }
        // The stage parameters by name: X's and Y's thrust plan `T`, CNMPC-F's
        // `wT`; the rest (offset-free tracking's disturbances) 0.
        let mut stage = vec![0.0; info.n * info.nsp];
        let column = |name: &str| info.stage_params.iter().position(|&p| p == name);
        if let Some(j) = column("T") {
            let Some(t) = &inst.thrust else {
                return Err(at("this problem type needs `thrust`"));
            };
            if t.len() != info.n {
                return Err(at(&format!("thrust needs {} entries", info.n)));
            }
            for (k, v) in t.iter().enumerate() {
                stage[k * info.nsp + j] = *v;
            }
        }
        if let Some(j) = column("wT") {
            let Some(w) = inst.w_t else {
                return Err(at("this problem type needs `wT`"));
            };
            for k in 0..info.n {
                stage[k * info.nsp + j] = w;
            }
        }
        let clock = Instant::now();
        // The best start: a converged, feasible one before any other, then the
        // lowest cost.
        struct Candidate {
            acceptable: bool,
            cost: f64,
            u: Vec<f64>,
            x: Vec<Vec<f64>>,
            viol: f64,
            status: Status,
            iterations: usize,
        }
        let mut best: Option<Candidate> = None;
        let mut candidates = vec![None];
        candidates.extend(starts(solver.as_ref(), &f).into_iter().map(Some));
        for guess in candidates {
            solver.reset();
            if let Some(u) = &guess {
                solver.set_initial_guess(u);
            }
            let report = solver.solve(&inst.x0, &reference, &stage);
            let u = solver.inputs().to_vec();
            let (cost, x, viol) = evaluate(solver.as_ref(), &f, &inst.x0, &reference, &stage, &u);
            let c = Candidate {
                acceptable: report.status == Status::Converged && viol <= 1e-8,
                cost,
                u,
                x,
                viol,
                status: report.status,
                iterations: report.sqp_iterations,
            };
            let better = best
                .as_ref()
                .is_none_or(|b| (c.acceptable, -c.cost) > (b.acceptable, -b.cost));
            if better {
                best = Some(c);
            }
        }
        let solve_time_us = clock.elapsed().as_secs_f64() * 1e6;
        let Some(Candidate {
            cost,
            u,
            x,
            viol,
            status,
            iterations,
            ..
        }) = best
        else {
            return Err(at("no start was tried"));
        };
        let reference_cost = inst.solution.as_ref().map(|s| s.cost);
        let result = InstanceResult {
            id: inst.id.clone(),
            cost,
            u: u.chunks(info.nu).map(<[f64]>::to_vec).collect(),
            x,
            status,
            iterations,
            solve_time_us,
            reference_cost,
            // undefined (None) for a stored optimum of 0
            relative_gap: reference_cost
                .map(|r| (cost - r) / r.abs())
                .filter(|g| g.is_finite()),
            max_bound_violation: viol,
        };
        if !all_finite(&result) {
            return Err(at(
                "the solution is not finite (NaN or infinity): x0, ref and model.params too large for the model",
            ));
        }
        results.push(result);
    }
    Ok(SolveOutput {
        name: f.name.clone(),
        instances: results,
    })
}

#[cfg(test)]
mod tests {
    use super::first_stage;

    #[test]
    fn reads_the_first_bounded_stage() {
        assert_eq!(first_stage("k = 1..N (x_0, x_1 strictly inside)"), Some(1));
        assert_eq!(first_stage("k = 2..N"), Some(2));
        assert_eq!(first_stage("all"), None);
    }
}
