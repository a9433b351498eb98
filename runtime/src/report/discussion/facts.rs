//! The numbers the discussion states: orderings of configurations, their
//! agreement with the paper's, and shares and positions read from the
//! traces. No prose here.

use crate::compare::result::Comparison;
use crate::report::paper;
use crate::settings::RectanglesScenario;
use crate::sim::Run;
use crate::state::{X, Y, Z};

/// The paper's configurations by problem size (smallest first): DNMPC (five
/// problems of 2 states and 1 input) < MPC-PID (6, 3) < CNMPC-R (10, 3) <
/// CNMPC-F (12, 4).
pub(super) const PROBLEM_SIZE_ORDER: [(&str, f64); 4] = [
    ("dnmpc", 1.0),
    ("mpc-pid", 2.0),
    ("cnmpc-r", 3.0),
    ("cnmpc-f", 4.0),
];

/// The paper's configurations present in this comparison, in paper order.
pub(super) fn paper_configs(cmp: &Comparison) -> Vec<&'static str> {
    paper::CONFIGS
        .iter()
        .copied()
        .filter(|c| cmp.plan.configs.iter().any(|x| x == c))
        .collect()
}

/// `configs` sorted by `f` ascending (configurations without a finite
/// value left out).
pub(super) fn order<'a>(
    configs: &[&'a str],
    f: impl Fn(&str) -> Option<f64>,
) -> Vec<(&'a str, f64)> {
    let mut v: Vec<(&str, f64)> = configs
        .iter()
        .filter_map(|c| f(c).filter(|x| x.is_finite()).map(|x| (*c, x)))
        .collect();
    v.sort_by(|a, b| a.1.total_cmp(&b.1));
    v
}

/// Pairs ordered the same way in both lists, and pairs compared (ties in
/// either count as disagreement).
pub(super) fn agreement(a: &[(&str, f64)], b: &[(&str, f64)]) -> (usize, usize) {
    let mut same = 0;
    let mut total = 0;
    for (i, (ci, ai)) in a.iter().enumerate() {
        for (cj, aj) in a.iter().skip(i + 1) {
            let (Some(bi), Some(bj)) = (
                b.iter().find(|x| x.0 == *ci).map(|x| x.1),
                b.iter().find(|x| x.0 == *cj).map(|x| x.1),
            ) else {
                continue;
            };
            total += 1;
            if (ai - aj) * (bi - bj) > 0.0 {
                same += 1;
            }
        }
    }
    (same, total)
}

/// Smallest and largest of `v`, `None` if empty.
pub(super) fn range(v: &[f64]) -> Option<(f64, f64)> {
    if v.is_empty() {
        return None;
    }
    let lo = v.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    Some((lo, hi))
}

/// Share of the squared z error accumulated in the first `t1` seconds (NaN
/// without error).
pub(super) fn early_z_share(run: &Run, t1: f64) -> f64 {
    let mut early = 0.0;
    let mut all = 0.0;
    for row in &run.trace {
        let e = (row.state[Z] - row.reference.position[2]).powi(2);
        all += e;
        if row.t < t1 {
            early += e;
        }
    }
    if all > 0.0 {
        early / all
    } else {
        f64::NAN
    }
}

/// How long each corner of the rectangles is held (s).
pub(super) fn corner_hold(r: &RectanglesScenario) -> f64 {
    r.duration / (4.0 * r.count as f64)
}

/// Share (%) of the squared x-y error accrued in the first half of each
/// corner's hold of `hold` seconds (the transit to the corner); `None`
/// without error.
pub(super) fn transit_percent(run: &Run, hold: f64) -> Option<f64> {
    let (mut early, mut all) = (0.0, 0.0);
    for row in &run.trace {
        let e = (row.state[X] - row.reference.position[0]).powi(2)
            + (row.state[Y] - row.reference.position[1]).powi(2);
        all += e;
        if (row.t % hold) < 0.5 * hold {
            early += e;
        }
    }
    (all > 0.0).then(|| 100.0 * early / all)
}

/// x at the last control step at or before `t`.
pub(super) fn x_at(run: &Run, t: f64) -> Option<f64> {
    let row = run.trace.iter().rev().find(|row| row.t <= t)?;
    Some(row.state[X])
}
