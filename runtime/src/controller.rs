//! The controllers' common interface.
//!
//! A controller maps the measured state, the time and the reference (with
//! its preview `r_k = ref(t + k Ts)`) to a wrench `(T, Mphi, Mtheta, Mpsi)`.
//! The simulator ([`crate::sim::simulate`]) calls [`Controller::step`] every
//! [`Controller::period`] seconds and holds the resulting rotor speeds over
//! the interval. A multi-rate controller (an outer loop at 50 ms over an
//! inner one at 10 ms, as MPC-PID) reports the inner period and runs its
//! outer loop every few calls, e.g. with a [`RateDivider`]; only the steps
//! in which an optimisation ran carry a [`SolveInfo`].
//!
//! New controllers plug in by implementing [`Controller`] and adding one arm
//! to the factory beside them, [`crate::controllers::build`].

use std::time::Duration;

use serde::Serialize;

use crate::scenario::Reference;
use crate::state::{wrench::Wrench, State};

/// Outcome of one optimisation (or one closed-form control law).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SolveStatus {
    /// Converged to the requested tolerance.
    #[default]
    Solved,
    /// Stopped at the iteration limit; the last iterate is used.
    MaxIterations,
    /// Reported infeasible; a fallback input is used.
    Infeasible,
    /// A numerical failure (non-finite values, singular system).
    NumericalError,
    /// No optimisation: a closed-form law such as the PID baseline.
    ClosedForm,
}

/// Per-step report of the optimisation(s) run in one control step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SolveInfo {
    /// Wall time of the optimisation in this step (for DNMPC the sum over
    /// the agents).
    pub time: Duration,
    /// Wall time along the critical path when independent agents run in
    /// parallel (equal to `time` for a centralised solver).
    pub critical_path: Duration,
    /// Solver iterations (summed over agents).
    pub iterations: u32,
    /// The worst status of this step.
    pub status: SolveStatus,
}

/// What a controller returns each step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControlOutput {
    /// `[T, Mphi, Mtheta, Mpsi]` (N, N m, N m, N m), to be allocated to the
    /// rotors by the plant.
    pub wrench: Wrench,
    /// The optimisation run in this step; `None` when none ran (the inner
    /// steps of a multi-rate controller).
    pub solve: Option<SolveInfo>,
}

/// A feedback controller of the quadrotor.
pub trait Controller {
    /// Short name, as on the command line (`pid`, `dnmpc`, ...).
    fn name(&self) -> &str;

    /// Period at which [`Controller::step`] is called (s); a multiple of the
    /// plant's RK4 step.
    fn period(&self) -> f64;

    /// Clears the internal state (integrators, warm starts) before a run
    /// starting at time `t0` in `state`.
    fn reset(&mut self, t0: f64, state: &State);

    /// One control step at time `t` from the measured `state`; `reference`
    /// gives `ref(t + k Ts)` for any preview the controller needs.
    fn step(&mut self, t: f64, state: &State, reference: &dyn Reference) -> ControlOutput;
}

/// Runs an outer loop once every `ratio` calls of an inner loop (the first
/// call included).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RateDivider {
    ratio: usize,
    count: usize,
}

impl RateDivider {
    /// An outer loop of period `outer` over an inner loop of period `inner`
    /// (`outer` a multiple of `inner`, checked by the settings).
    pub fn new(outer: f64, inner: f64) -> RateDivider {
        RateDivider {
            ratio: crate::settings::ratio(outer, inner),
            count: 0,
        }
    }

    /// Whether the outer loop runs at this inner step; advances the counter.
    pub fn tick(&mut self) -> bool {
        let run = self.count == 0;
        self.count = (self.count + 1) % self.ratio;
        run
    }

    /// Restarts so that the next [`RateDivider::tick`] runs the outer loop.
    pub fn reset(&mut self) {
        self.count = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn divider_runs_every_fifth() {
        let mut d = RateDivider::new(0.05, 0.01);
        let runs: Vec<bool> = (0..11).map(|_| d.tick()).collect();
        assert_eq!(
            runs,
            [true, false, false, false, false, true, false, false, false, false, true]
        );
    }
}
