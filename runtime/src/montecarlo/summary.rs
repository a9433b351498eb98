//! The summary of a campaign: per configuration and scenario, the success
//! rate with its Wilson 95 % interval, the RMSE and tilt percentiles over
//! the runs (`summary.csv`, deterministic), and the measured solve-time
//! percentiles (`summary.md` only, in its last section).

use std::fmt::Write as _;

use super::runs::{max_rmse, max_rmse_key};
use super::store::Record;
use crate::metrics::percentile;
use crate::settings::Settings;

/// The normal quantile of a two-sided 95 % interval.
pub const Z95: f64 = 1.959_963_984_540_054;

/// The heading of `summary.md`'s last section, the measured solve times:
/// everything before it is a function of the seed alone.
pub const TIMING_HEADING: &str = "## Solve times (measured, not deterministic)";

/// Wilson score interval of `successes` out of `n` at normal quantile `z`:
/// `(p + z^2/2n -+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n)`; `(0, 1)`
/// when `n = 0`.
pub fn wilson(successes: u64, n: u64, z: f64) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let nf = n as f64;
    let p = successes as f64 / nf;
    let z2 = z * z;
    let den = 1.0 + z2 / nf;
    let centre = (p + z2 / (2.0 * nf)) / den;
    let half = z / den * (p * (1.0 - p) / nf + z2 / (4.0 * nf * nf)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// Percentiles 50, 90, 99 and the maximum of `v` (NaN sorted last, as the worst).
fn spread(mut v: Vec<f64>) -> [f64; 4] {
    v.sort_by(|a, b| a.total_cmp(b));
    [
        percentile(&v, 50.0),
        percentile(&v, 90.0),
        percentile(&v, 99.0),
        v.last().copied().unwrap_or(f64::NAN),
    ]
}

/// The summary of one configuration in one scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Configuration.
    pub config: String,
    /// Scenario.
    pub scenario: String,
    /// Runs.
    pub runs: u64,
    /// Successful runs.
    pub successes: u64,
    /// Wilson 95 % interval of the success rate.
    pub wilson: (f64, f64),
    /// Diverged runs.
    pub diverged: u64,
    /// Runs over the tilt bound plus the margin (not diverged).
    pub tilt_exceeded: u64,
    /// Runs over the RMSE threshold (not diverged).
    pub rmse_exceeded: u64,
    /// 3-D RMSE (m): p50, p90, p99, max.
    pub rmse: [f64; 4],
    /// Max tilt (rad): p50, p90, p99, max.
    pub max_tilt: [f64; 4],
    /// Max |psi| (rad): p50, p90, p99, max.
    pub max_abs_psi: [f64; 4],
    /// Failed solves over all runs.
    pub failed_solves: u64,
    /// Solve time (ms): median of the runs' medians, p99 of the runs' p99s,
    /// maximum of the maxima (measured).
    pub solve_ms: [f64; 3],
    /// Mean wall time of a run (s), measured.
    pub wall_s_mean: f64,
    /// Mean CPU time of a run (s), measured.
    pub cpu_s_mean: f64,
    /// CPU time of all the runs (s), measured.
    pub cpu_s_total: f64,
}

impl Row {
    /// The success rate.
    pub fn rate(&self) -> f64 {
        self.successes as f64 / self.runs.max(1) as f64
    }
}

/// A campaign's summary: one [`Row`] per configuration and scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Rows in report order.
    pub rows: Vec<Row>,
}

/// The columns of `summary.csv` (deterministic ones only).
pub const SUMMARY_COLUMNS: [&str; 23] = [
    "config",
    "scenario",
    "runs",
    "successes",
    "success_rate",
    "wilson95_low",
    "wilson95_high",
    "diverged",
    "tilt_exceeded",
    "rmse_exceeded",
    "rmse_p50",
    "rmse_p90",
    "rmse_p99",
    "rmse_max",
    "max_tilt_p50",
    "max_tilt_p90",
    "max_tilt_p99",
    "max_tilt_max",
    "max_abs_psi_p50",
    "max_abs_psi_p90",
    "max_abs_psi_p99",
    "max_abs_psi_max",
    "failed_solves",
];

impl Summary {
    /// The summary of `records` (in report order) under `settings`.
    pub fn new(records: &[Record], settings: &Settings) -> Summary {
        let bound = settings.constraints.max_tilt + settings.montecarlo.tilt_margin;
        let mut rows: Vec<Row> = Vec::new();
        let mut i = 0;
        while i < records.len() {
            let k = &records[i].key;
            let n = records[i..]
                .iter()
                .take_while(|r| r.key.config == k.config && r.key.scenario == k.scenario)
                .count();
            let group = &records[i..i + n];
            let count = |f: &dyn Fn(&Record) -> bool| group.iter().filter(|r| f(r)).count() as u64;
            let successes = count(&|r| r.success);
            let col = |f: &dyn Fn(&Record) -> f64| spread(group.iter().map(f).collect());
            let mut medians: Vec<f64> = group.iter().map(|r| r.solve_ms[0]).collect();
            medians.sort_by(f64::total_cmp);
            let mut p99s: Vec<f64> = group.iter().map(|r| r.solve_ms[1]).collect();
            p99s.sort_by(f64::total_cmp);
            rows.push(Row {
                config: k.config.clone(),
                scenario: k.scenario.clone(),
                runs: n as u64,
                successes,
                wilson: wilson(successes, n as u64, Z95),
                diverged: count(&|r| r.diverged),
                tilt_exceeded: count(&|r| !r.diverged && r.max_tilt > bound),
                rmse_exceeded: count(&|r| {
                    !r.diverged
                        && (r.rmse[3].is_nan() || r.rmse[3] > max_rmse(settings, &k.scenario))
                }),
                rmse: col(&|r| r.rmse[3]),
                max_tilt: col(&|r| r.max_tilt),
                max_abs_psi: col(&|r| r.max_abs_psi),
                failed_solves: group.iter().map(|r| r.failed_solves).sum(),
                solve_ms: [
                    percentile(&medians, 50.0),
                    percentile(&p99s, 99.0),
                    group.iter().map(|r| r.solve_ms[2]).fold(0.0, f64::max),
                ],
                wall_s_mean: group.iter().map(|r| r.wall_s).sum::<f64>() / n as f64,
                cpu_s_mean: group.iter().map(|r| r.cpu_s).sum::<f64>() / n as f64,
                cpu_s_total: group.iter().map(|r| r.cpu_s).sum::<f64>(),
            });
            i += n;
        }
        Summary { rows }
    }

    /// The rows of `summary.csv`.
    pub fn csv_rows(&self) -> Vec<Vec<String>> {
        self.rows
            .iter()
            .map(|r| {
                let mut v = vec![
                    r.config.clone(),
                    r.scenario.clone(),
                    r.runs.to_string(),
                    r.successes.to_string(),
                    r.rate().to_string(),
                    r.wilson.0.to_string(),
                    r.wilson.1.to_string(),
                    r.diverged.to_string(),
                    r.tilt_exceeded.to_string(),
                    r.rmse_exceeded.to_string(),
                ];
                for a in [r.rmse, r.max_tilt, r.max_abs_psi] {
                    v.extend(a.iter().map(f64::to_string));
                }
                v.push(r.failed_solves.to_string());
                v
            })
            .collect()
    }

    /// `summary.md`: the definitions, the success table, the RMSE and tilt
    /// percentiles, then (last, under [`TIMING_HEADING`]) the solve times
    /// and the runs' cost on `jobs` threads.
    pub fn markdown(
        &self,
        settings: &Settings,
        configs: &[String],
        scenarios: &[String],
        jobs: usize,
    ) -> String {
        let mc = &settings.montecarlo;
        let mut s = String::new();
        let _ = writeln!(s, "# Monte Carlo campaign\n");
        let _ = writeln!(
            s,
            "dnmpc {}: {} configurations ({}) x {} scenarios ({}) x {} draws, campaign seed {}.\n",
            crate::VERSION,
            configs.len(),
            configs.join(", "),
            scenarios.len(),
            scenarios.join(", "),
            mc.draws,
            mc.seed
        );
        let _ = writeln!(
            s,
            "Each draw (the same for every configuration and scenario): mass factor uniform in [{}, {}], \
             inertia factors uniform in [{}, {}] ({}), mean wind horizontal with speed uniform in [0, {}] m/s \
             and direction uniform, Dryden turbulence [sigma_u, sigma_v, sigma_w] = {:?} x the wind speed, \
             unmodelled drag {:?} N s/m, sensor noise {:?} (position m, velocity m/s, angle rad, rate rad/s), \
             motor time constant uniform in [0, {}] s, computation delay {}.\n",
            1.0 - mc.mass_error,
            1.0 + mc.mass_error,
            1.0 - mc.inertia_error,
            1.0 + mc.inertia_error,
            match mc.inertia_axes {
                crate::settings::InertiaDraw::Independent => "one per axis, independently",
                crate::settings::InertiaDraw::Common => "one for all three axes",
            },
            mc.wind_speed_max,
            mc.turbulence_per_wind,
            mc.unmodelled_drag,
            mc.noise,
            mc.motor_time_constant_max,
            if mc.computation_delay { "on" } else { "off" },
        );
        let _ = writeln!(
            s,
            "{}\n",
            if mc.yaw_hold {
                format!(
                    "Heading hold on (montecarlo.yaw_hold = true): CNMPC-R, DNMPC and MPC-PID, which apply no yaw \
                     moment in the paper, fly with Mpsi = Izz ({} wrap(0 - psi) - {} R) added before the allocation \
                     (yaw_hold.enabled = true in each run's sets); CNMPC-F {}.",
                    settings.yaw_hold.kp,
                    settings.yaw_hold.kd,
                    if settings.cnmpc_f.q_psi != 0.0 {
                        format!("tracks psi_ref = 0 by its own yaw weight cnmpc_f.q_psi = {}", settings.cnmpc_f.q_psi)
                    } else if settings.yaw_hold.q_psi > 0.0 {
                        format!(
                            "tracks psi_ref = 0 by the yaw weight yaw_hold.q_psi = {} in Q and P of its cost",
                            settings.yaw_hold.q_psi
                        )
                    } else {
                        "keeps its free yaw (yaw_hold.q_psi = 0)".to_string()
                    }
                )
            } else {
                "Heading hold off (montecarlo.yaw_hold = false): CNMPC-R, DNMPC and MPC-PID apply no yaw moment, \
                 as in the paper."
                    .to_string()
            }
        );
        let thresholds: Vec<String> = scenarios
            .iter()
            .map(|sc| {
                let (key, v) = (max_rmse_key(sc), max_rmse(settings, sc));
                format!("{v} m on the {sc} (montecarlo.{key})")
            })
            .collect();
        let _ = writeln!(
            s,
            "A run succeeds if it does not diverge, its tilt max(|phi|, |theta|) stays within \
             {} + {} = {:.4} rad and its 3-D position RMSE is at most {}. The interval is Wilson's 95 % score interval.\n",
            settings.constraints.max_tilt,
            mc.tilt_margin,
            settings.constraints.max_tilt + mc.tilt_margin,
            thresholds.join(", ")
        );
        let _ = writeln!(s, "## Success rates\n");
        let _ = writeln!(
            s,
            "| configuration | scenario | runs | successes | rate | Wilson 95 % | diverged | tilt exceeded | RMSE exceeded | failed solves |"
        );
        let _ = writeln!(
            s,
            "| --- | --- | ---: | ---: | ---: | --- | ---: | ---: | ---: | ---: |"
        );
        for r in &self.rows {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {:.1} % | [{:.1}, {:.1}] % | {} | {} | {} | {} |",
                r.config,
                r.scenario,
                r.runs,
                r.successes,
                100.0 * r.rate(),
                100.0 * r.wilson.0,
                100.0 * r.wilson.1,
                r.diverged,
                r.tilt_exceeded,
                r.rmse_exceeded,
                r.failed_solves
            );
        }
        let _ = writeln!(s, "\n## RMSE, tilt and heading over the runs\n");
        let _ = writeln!(
            s,
            "| configuration | scenario | RMSE p50 (m) | p90 | p99 | max | tilt p50 (rad) | p99 | max | max abs psi p50 (rad) | p99 | max |"
        );
        let _ = writeln!(
            s,
            "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"
        );
        for r in &self.rows {
            let _ = writeln!(
                s,
                "| {} | {} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} |",
                r.config,
                r.scenario,
                r.rmse[0],
                r.rmse[1],
                r.rmse[2],
                r.rmse[3],
                r.max_tilt[0],
                r.max_tilt[2],
                r.max_tilt[3],
                r.max_abs_psi[0],
                r.max_abs_psi[2],
                r.max_abs_psi[3]
            );
        }
        let _ = writeln!(
            s,
            "\nFigures: fig-rmse-SCENARIO.svg (RMSE distribution), fig-success-wind-SCENARIO.svg and \
             fig-success-mass-SCENARIO.svg, fig-success-inertia-SCENARIO.svg (success rate against wind speed, \
             mass error and inertia asymmetry), \
             fig-worst-SCENARIO.svg (the worst runs' x-y paths, re-flown). Re-fly a row of runs.csv with \
             `dnmpc run --controller CONFIG --scenario SCENARIO --config campaign.toml` and the row's `sets`.\n"
        );
        let _ = writeln!(s, "{TIMING_HEADING}\n");
        let _ = writeln!(
            s,
            "Per configuration and scenario: the median of the runs' median solve times, the 99th \
             percentile of their 99th percentiles, the maximum, the mean wall time of a run (as flown, \
             with other runs on the other threads) and its mean CPU time (the flying thread's: what a run \
             costs on a quiet core).\n"
        );
        let _ = writeln!(
            s,
            "| configuration | scenario | median (ms) | p99 (ms) | max (ms) | wall per run (s) | CPU per run (s) |"
        );
        let _ = writeln!(s, "| --- | --- | ---: | ---: | ---: | ---: | ---: |");
        for r in &self.rows {
            let _ = writeln!(
                s,
                "| {} | {} | {:.4} | {:.4} | {:.4} | {:.3} | {:.3} |",
                r.config,
                r.scenario,
                r.solve_ms[0],
                r.solve_ms[1],
                r.solve_ms[2],
                r.wall_s_mean,
                r.cpu_s_mean
            );
        }
        let cpu: f64 = self.rows.iter().map(|r| r.cpu_s_total).sum();
        let _ = writeln!(
            s,
            "\nThe runs' CPU time in all: {cpu:.1} s; on {jobs} threads at least {:.1} s ({:.1} min) of wall time.",
            cpu / jobs as f64,
            cpu / jobs as f64 / 60.0
        );
        s
    }
}
