//! A finished comparison: what the report and the results folder are made
//! from.

use super::plan::Plan;
use crate::metrics::{self, Failures};
use crate::sim::Run;

/// One finished run with its wall time.
#[derive(Debug, Clone)]
pub struct RunResult {
    /// The run.
    pub run: Run,
    /// Wall time of the simulation (s).
    pub wall_time_s: f64,
}

impl RunResult {
    /// Mean solver iterations over the steps that ran an optimisation.
    pub fn mean_iterations(&self) -> f64 {
        metrics::mean_iterations(
            self.run
                .trace
                .iter()
                .filter(|r| r.status.is_some())
                .map(|r| r.iterations),
        )
    }

    /// Failed solves by kind.
    pub fn failures_by_kind(&self) -> Failures {
        metrics::failures_by_kind(self.run.trace.iter().filter_map(|r| r.status))
    }

    /// Total variation of the four rotor speeds per second of flight (rad/s
    /// per s), see [`metrics::rotor_variation`]; the paper's Figures 6 and 7
    /// compare it by eye.
    pub fn rotor_variation(&self) -> f64 {
        metrics::rotor_variation(
            self.run.trace.iter().map(|r| r.rotor_speeds),
            self.run.metrics.simulated_time,
        )
    }

    /// Maximum `|w_T|` over the run (rad/s), see [`metrics::max_abs_wt`].
    pub fn max_abs_wt(&self) -> f64 {
        metrics::max_abs_wt(self.run.trace.iter().map(|r| r.rotor_speeds))
    }
}

/// A finished comparison.
#[derive(Debug, Clone)]
pub struct Comparison {
    /// What was flown.
    pub plan: Plan,
    /// `runs[c * scenarios.len() + s]` is configuration `c` in scenario `s`.
    pub runs: Vec<RunResult>,
    /// Wall time of all runs (s).
    pub wall_time_s: f64,
}

impl Comparison {
    /// The run of `config` in `scenario`.
    pub fn get(&self, config: &str, scenario: &str) -> Option<&RunResult> {
        let c = self.plan.configs.iter().position(|x| x == config)?;
        let s = self.plan.scenarios.iter().position(|x| x == scenario)?;
        self.runs.get(c * self.plan.scenarios.len() + s)
    }

    /// Whether the scenarios ran at their full (paper) durations.
    pub fn full_length(&self) -> bool {
        self.plan.duration_scale == 1.0
    }
}
