//! Metrics: MATLAB-exact `stepinfo` for sampled data, RMSE, solve-time
//! statistics, health counters, and the per-run figures the comparison
//! reports (failures by kind, mean iterations, rotor-speed variation), the
//! clearance to the obstacles scenario's cylinders.

use serde::Serialize;

use crate::controller::SolveStatus;
use crate::scenario::Cylinder;

/// Step-response characteristics, as MATLAB's `stepinfo(y, t, yfinal,
/// yinit)` defines them for sampled data. NaN (JSON `null`) where undefined
/// (no step, not settled, never risen).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "PascalCase")]
pub struct StepInfo {
    /// Time from 10 % to 90 % of `yfinal - yinit`, each crossing interpolated
    /// linearly between samples (s).
    pub rise_time: f64,
    /// First time after which `|y - yfinal| <= ST max|y - yfinal|` (s).
    pub transient_time: f64,
    /// First time after which `|y - yfinal| <= ST |yfinal - yinit|` (s).
    pub settling_time: f64,
    /// Minimum of `y` once it has risen (from the 90 % crossing on).
    pub settling_min: f64,
    /// Maximum of `y` once it has risen.
    pub settling_max: f64,
    /// `100 (max y - yfinal) / |yfinal - yinit|` for a rising step, >= 0 (%).
    pub overshoot: f64,
    /// `100 (yinit - min y) / |yfinal - yinit|` for a rising step, >= 0 (%).
    pub undershoot: f64,
    /// Peak `max |y - yinit|`.
    pub peak: f64,
    /// Time of the (first) peak (s).
    pub peak_time: f64,
}

/// `stepinfo(y, t, yfinal, yinit, 'SettlingTimeThreshold', st)` with the
/// default rise-time limits 10 % and 90 %.
pub fn stepinfo(t: &[f64], y: &[f64], yfinal: f64, yinit: f64, st: f64) -> StepInfo {
    let nan = f64::NAN;
    let mut info = StepInfo {
        rise_time: nan,
        transient_time: nan,
        settling_time: nan,
        settling_min: nan,
        settling_max: nan,
        overshoot: nan,
        undershoot: nan,
        peak: nan,
        peak_time: nan,
    };
    let n = t.len().min(y.len());
    if n == 0 || !yfinal.is_finite() || y[..n].iter().any(|v| !v.is_finite()) {
        return info;
    }
    let (t, y) = (&t[..n], &y[..n]);
    // peak
    let mut ipk = 0;
    for i in 0..n {
        if (y[i] - yinit).abs() > (y[ipk] - yinit).abs() {
            ipk = i;
        }
    }
    info.peak = (y[ipk] - yinit).abs();
    info.peak_time = t[ipk];
    let dy = yfinal - yinit;
    // settling and transient times
    let err: Vec<f64> = y.iter().map(|v| (v - yfinal).abs()).collect();
    let emax = err.iter().cloned().fold(0.0, f64::max);
    info.transient_time = settle(t, y, yfinal, st * emax);
    if dy == 0.0 {
        return info;
    }
    info.settling_time = settle(t, y, yfinal, st * dy.abs());
    let s = dy.signum();
    let ymax = y.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let ymin = y.iter().cloned().fold(f64::INFINITY, f64::min);
    let (hi, lo) = if s > 0.0 { (ymax, ymin) } else { (ymin, ymax) };
    info.overshoot = (100.0 * s * (hi - yfinal) / dy.abs()).max(0.0);
    info.undershoot = (100.0 * s * (yinit - lo) / dy.abs()).max(0.0);
    // rise time: first reaching of 90 %, last time below 10 % before it
    let y_low = yinit + 0.1 * dy;
    let y_high = yinit + 0.9 * dy;
    let Some(ih) = (0..n).find(|&i| s * (y[i] - y_high) >= 0.0) else {
        return info;
    };
    let t_high = if ih == 0 {
        t[0]
    } else {
        cross(t[ih - 1], y[ih - 1], t[ih], y[ih], y_high)
    };
    let t_low = match (0..ih).rev().find(|&i| s * (y[i] - y_low) < 0.0) {
        Some(il) => cross(t[il], y[il], t[il + 1], y[il + 1], y_low),
        None => t[0],
    };
    info.rise_time = t_high - t_low;
    let after = &y[ih..];
    info.settling_min = after.iter().cloned().fold(f64::INFINITY, f64::min);
    info.settling_max = after.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    info
}

/// Linear interpolation of the time where the segment crosses `level`.
fn cross(t0: f64, y0: f64, t1: f64, y1: f64, level: f64) -> f64 {
    if y1 == y0 {
        t1
    } else {
        t0 + (level - y0) / (y1 - y0) * (t1 - t0)
    }
}

/// First time after which `|y - yfinal| <= tol` for good: the crossing of
/// the band after the last sample outside it, interpolated linearly; NaN if
/// the last sample is outside.
fn settle(t: &[f64], y: &[f64], yfinal: f64, tol: f64) -> f64 {
    let n = t.len();
    match (0..n).rev().find(|&i| (y[i] - yfinal).abs() > tol) {
        None => t[0],
        Some(i) if i + 1 == n => f64::NAN,
        Some(i) => {
            let level = if y[i] > yfinal {
                yfinal + tol
            } else {
                yfinal - tol
            };
            cross(t[i], y[i], t[i + 1], y[i + 1], level)
        }
    }
}

/// Root-mean-square tracking errors (m) over the control samples.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Rmse {
    /// RMSE in x.
    pub x: f64,
    /// RMSE in y.
    pub y: f64,
    /// RMSE in z.
    pub z: f64,
    /// 3-D RMSE, `sqrt(mean(|p - r|^2))`.
    pub xyz: f64,
}

/// RMSE of positions against references, per axis and in 3-D.
pub fn rmse(position: &[[f64; 3]], reference: &[[f64; 3]]) -> Rmse {
    let n = position.len().min(reference.len());
    if n == 0 {
        return Rmse::default();
    }
    let mut s = [0.0; 3];
    for (p, r) in position.iter().zip(reference) {
        for k in 0..3 {
            s[k] += (p[k] - r[k]).powi(2);
        }
    }
    let nf = n as f64;
    Rmse {
        x: (s[0] / nf).sqrt(),
        y: (s[1] / nf).sqrt(),
        z: (s[2] / nf).sqrt(),
        xyz: ((s[0] + s[1] + s[2]) / nf).sqrt(),
    }
}

/// Statistics of per-step solve times, in milliseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct TimeStats {
    /// Number of solves.
    pub count: usize,
    /// Total (ms).
    pub total_ms: f64,
    /// Mean per solve (ms).
    pub mean_ms: f64,
    /// Median (ms).
    pub median_ms: f64,
    /// 99th percentile, linear interpolation between order statistics (ms).
    pub p99_ms: f64,
    /// Maximum (ms).
    pub max_ms: f64,
}

/// Statistics of a list of times in seconds.
pub fn time_stats(seconds: &[f64]) -> TimeStats {
    if seconds.is_empty() {
        return TimeStats::default();
    }
    let mut v: Vec<f64> = seconds.iter().map(|s| s * 1e3).collect();
    v.sort_by(f64::total_cmp);
    let total: f64 = v.iter().sum();
    TimeStats {
        count: v.len(),
        total_ms: total,
        mean_ms: total / v.len() as f64,
        median_ms: percentile(&v, 50.0),
        p99_ms: percentile(&v, 99.0),
        max_ms: v[v.len() - 1],
    }
}

/// Percentile `p` (0..100) of sorted data, linear interpolation (numpy's
/// default).
pub fn percentile(sorted: &[f64], p: f64) -> f64 {
    let n = sorted.len();
    if n == 0 {
        return f64::NAN;
    }
    let pos = p / 100.0 * (n - 1) as f64;
    let i = pos.floor() as usize;
    let f = pos - i as f64;
    if i + 1 < n {
        sorted[i] + f * (sorted[i + 1] - sorted[i])
    } else {
        sorted[n - 1]
    }
}

/// Health counters of a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Health {
    /// Control steps in which a rotor speed was clipped to `[0, w_max]`.
    pub rotor_clipped_steps: u64,
    /// Maximum of `max(|phi|, |theta|)` over the run (rad).
    pub max_tilt: f64,
    /// Whether `max_tilt` stayed within `constraints.max_tilt` (plus 1e-6).
    pub within_tilt_bound: bool,
    /// Maximum `|psi|` (rad).
    pub max_abs_psi: f64,
    /// Whether the run diverged (non-finite state or position error beyond
    /// `sim.divergence_distance`) and was stopped.
    pub diverged: bool,
    /// Steps whose solver did not report `solved` (or `closed-form`).
    pub failed_solves: u64,
}

/// Failed solves of a run by kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Failures {
    /// Stopped at the iteration limit.
    pub max_iterations: u64,
    /// Reported infeasible.
    pub infeasible: u64,
    /// Numerical failures.
    pub numerical_error: u64,
}

/// Counts the failed solves among the statuses of the steps that ran an
/// optimisation.
pub fn failures_by_kind(statuses: impl IntoIterator<Item = SolveStatus>) -> Failures {
    let mut out = Failures::default();
    for s in statuses {
        match s {
            SolveStatus::MaxIterations => out.max_iterations += 1,
            SolveStatus::Infeasible => out.infeasible += 1,
            SolveStatus::NumericalError => out.numerical_error += 1,
            SolveStatus::Solved | SolveStatus::ClosedForm => {}
        }
    }
    out
}

/// Mean of the iteration counts of the steps that ran an optimisation (0
/// when none did).
pub fn mean_iterations(iterations: impl IntoIterator<Item = u32>) -> f64 {
    let (n, sum) = iterations
        .into_iter()
        .fold((0usize, 0u64), |(n, s), i| (n + 1, s + i as u64));
    if n == 0 {
        0.0
    } else {
        sum as f64 / n as f64
    }
}

/// Total variation of the four rotor speeds per second of flight,
/// `sum_k sum_i |w_i(k) - w_i(k-1)| / duration` (rad/s per s): how much the
/// rotor commands move. NaN with fewer than two samples or no duration.
pub fn rotor_variation(speeds: impl IntoIterator<Item = [f64; 4]>, duration: f64) -> f64 {
    let mut it = speeds.into_iter();
    let Some(mut prev) = it.next() else {
        return f64::NAN;
    };
    let mut steps = 0usize;
    let tv: f64 = it
        .map(|w| {
            let d = (0..4).map(|i| (w[i] - prev[i]).abs()).sum::<f64>();
            prev = w;
            steps += 1;
            d
        })
        .sum();
    if steps == 0 || duration <= 0.0 {
        return f64::NAN;
    }
    tv / duration
}

/// Maximum `|w_T|`, `w_T = -w1 + w2 - w3 + w4` (rad/s), the rotor-speed
/// imbalance of the gyroscopic term.
pub fn max_abs_wt(speeds: impl IntoIterator<Item = [f64; 4]>) -> f64 {
    speeds
        .into_iter()
        .map(|w| (-w[0] + w[1] - w[2] + w[3]).abs())
        .fold(0.0, f64::max)
}

/// Clearance of a flight to one keep-out cylinder.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CylinderClearance {
    /// The cylinder (its true radius, without the controller's margin).
    pub cylinder: Cylinder,
    /// Smallest distance of the sampled x-y path to its surface (m);
    /// negative when the path entered it.
    pub min_clearance: f64,
    /// Time of that smallest distance (s).
    pub at: f64,
    /// Control samples inside it.
    pub samples_inside: usize,
}

/// How a flight went around the obstacles scenario's cylinders.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObstacleMetrics {
    /// Per cylinder, in the settings' order (unused ones left out).
    pub cylinders: Vec<CylinderClearance>,
    /// Smallest clearance over all cylinders (m).
    pub min_clearance: f64,
    /// Control samples inside any cylinder (penetration).
    pub samples_inside: usize,
    /// Distance of the last sample's position to the last reference (m).
    pub final_goal_distance: f64,
}

/// The clearance of the sampled positions `(t, [x, y, z])` to each of
/// `cylinders`, and the last position's distance to `goal`; `None` without
/// cylinders or samples.
pub fn obstacle_metrics(
    samples: &[(f64, [f64; 3])],
    cylinders: &[Cylinder],
    goal: [f64; 3],
) -> Option<ObstacleMetrics> {
    let (_, last) = samples.last()?;
    if cylinders.is_empty() {
        return None;
    }
    let per: Vec<CylinderClearance> = cylinders
        .iter()
        .map(|c| {
            let mut out = CylinderClearance {
                cylinder: *c,
                min_clearance: f64::INFINITY,
                at: 0.0,
                samples_inside: 0,
            };
            for (t, p) in samples {
                let d = c.clearance(p[0], p[1]);
                if d < out.min_clearance {
                    out.min_clearance = d;
                    out.at = *t;
                }
                out.samples_inside += usize::from(d < 0.0);
            }
            out
        })
        .collect();
    let inside = samples
        .iter()
        .filter(|(_, p)| cylinders.iter().any(|c| c.clearance(p[0], p[1]) < 0.0))
        .count();
    Some(ObstacleMetrics {
        min_clearance: per
            .iter()
            .map(|c| c.min_clearance)
            .fold(f64::INFINITY, f64::min),
        samples_inside: inside,
        final_goal_distance: (0..3)
            .map(|i| (last[i] - goal[i]).powi(2))
            .sum::<f64>()
            .sqrt(),
        cylinders: per,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentile_linear() {
        let v = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(percentile(&v, 50.0), 2.5);
        assert_eq!(percentile(&v, 100.0), 4.0);
        let s = time_stats(&[0.001, 0.003]);
        assert!((s.mean_ms - 2.0).abs() < 1e-12 && s.count == 2);
    }

    #[test]
    fn settle_interpolates() {
        let t = [0.0, 1.0, 2.0, 3.0];
        let y = [0.0, 0.5, 0.99, 1.0];
        let i = stepinfo(&t, &y, 1.0, 0.0, 0.02);
        // leaves the band between t=1 (0.5) and t=2 (0.99): crossing 0.98
        assert!((i.settling_time - (1.0 + 0.48 / 0.49)).abs() < 1e-12);
        assert!((i.rise_time - ((1.0 + 0.4 / 0.49) - 0.2)).abs() < 1e-12);
    }

    #[test]
    fn obstacle_clearance_and_penetration() {
        let c = [
            Cylinder {
                x: 1.0,
                y: 0.0,
                r: 0.5,
            },
            Cylinder {
                x: 3.0,
                y: 1.0,
                r: 0.2,
            },
        ];
        let samples = [
            (0.0, [0.0, 0.0, 4.0]),
            (1.0, [1.2, 0.0, 4.0]),
            (2.0, [2.0, 0.0, 4.0]),
            (3.0, [3.0, 0.0, 4.0]),
        ];
        let m = obstacle_metrics(&samples, &c, [3.0, 0.0, 4.0]).unwrap();
        assert!((m.cylinders[0].min_clearance + 0.3).abs() < 1e-12);
        assert_eq!((m.cylinders[0].at, m.cylinders[0].samples_inside), (1.0, 1));
        assert!((m.cylinders[1].min_clearance - 0.8).abs() < 1e-12);
        assert_eq!(m.cylinders[1].samples_inside, 0);
        assert_eq!(m.samples_inside, 1);
        assert!((m.min_clearance + 0.3).abs() < 1e-12 && m.final_goal_distance == 0.0);
        assert!(obstacle_metrics(&samples, &[], [0.0; 3]).is_none());
    }
}
