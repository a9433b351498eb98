//! Offset-free tracking (`mpc.offset_free`, off by default): a constant
//! disturbance acceleration `d = (d_U, d_V, d_W)` (world frame, m/s^2)
//! added to the translational rows of each prediction model (the stage
//! parameters `d_U`, `d_V`, `d_W` of `generated/models/*.ocp`), estimated
//! from the measured velocity against the model's own one-step prediction,
//!
//! ```text
//! d <- d + (v_meas,k - v_pred,k) / tau,   v_pred,k = F(x_(k-1), u_(k-1), s_(k-1); d)
//! ```
//!
//! (a Luenberger update: under a constant disturbance the error of the
//! forward-Euler step is `Ts (d_true - d)`, so each step closes `Ts / tau`
//! of the gap). At a fixed point the model with `d` predicts what the plant
//! did, whatever the cause (a wrong mass, wind through unmodelled drag, a
//! wrong drag or the reduced model's neglected terms). The input reference
//! of the cost is shifted by the input that cancels `d` at hover
//! ([`thrust_shift`], [`tilt_shift`]), so that the disturbance adds no
//! offset to the nominal model's steady state. What each configuration
//! estimates is in docs/montecarlo.md, "Offset-free tracking".

use super::common::MpcSetup;

/// Bound on each estimated acceleration (m/s^2): half of g, beyond any
/// model error the campaign draws; keeps a diverging flight's estimate from
/// taking over the prediction model.
pub const DISTURBANCE_MAX: f64 = 4.9;

/// The disturbance estimate of one prediction model with `NX` states,
/// `NU` inputs and `NSP` stage parameters: `ND` accelerations, one per
/// velocity state of the model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DisturbanceEstimate<const NX: usize, const NU: usize, const NSP: usize, const ND: usize>
{
    /// `1 / tau` (1/s); `None`: off, the estimate stays 0.
    rate: Option<f64>,
    /// The model's velocity states, one per estimated acceleration.
    velocity: [usize; ND],
    /// The estimate `d`.
    d: [f64; ND],
    /// The last step's model state, input and stage parameters.
    last: Option<([f64; NX], [f64; NU], [f64; NSP])>,
}

impl<const NX: usize, const NU: usize, const NSP: usize, const ND: usize>
    DisturbanceEstimate<NX, NU, NSP, ND>
{
    /// The estimate of `setup.offset_free` (off when `None`) for the model
    /// whose velocity states are `velocity`.
    pub fn new(setup: &MpcSetup, velocity: [usize; ND]) -> Self {
        DisturbanceEstimate {
            rate: setup.offset_free,
            velocity,
            d: [0.0; ND],
            last: None,
        }
    }

    /// Whether offset-free tracking is on.
    pub fn is_on(&self) -> bool {
        self.rate.is_some()
    }

    /// The estimate `d` (m/s^2); 0 when off.
    pub fn estimate(&self) -> [f64; ND] {
        self.d
    }

    /// Corrects the estimate with the measured model state `x` against
    /// `predict` from the last recorded step (nothing when off or without
    /// one). A non-finite error (a diverged flight) leaves it unchanged.
    pub fn correct(
        &mut self,
        x: &[f64; NX],
        predict: impl FnOnce(&[f64; NX], &[f64; NU], &[f64; NSP]) -> [f64; NX],
    ) {
        let (Some(rate), Some((x0, u0, s0))) = (self.rate, self.last) else {
            return;
        };
        let predicted = predict(&x0, &u0, &s0);
        for (d, &i) in self.d.iter_mut().zip(&self.velocity) {
            let e = x[i] - predicted[i];
            if e.is_finite() {
                *d = (*d + rate * e).clamp(-DISTURBANCE_MAX, DISTURBANCE_MAX);
            }
        }
    }

    /// Records the step just taken: the model state it started from, the
    /// input applied and the stage parameters of its first stage.
    pub fn record(&mut self, x: [f64; NX], u: [f64; NU], s: [f64; NSP]) {
        if self.is_on() {
            self.last = Some((x, u, s));
        }
    }

    /// Forgets the estimate and the last step.
    pub fn reset(&mut self) {
        self.d = [0.0; ND];
        self.last = None;
    }
}

/// The thrust (N) that cancels a vertical disturbance `d_w` on the mass
/// `m` at hover: `-m d_W`.
pub fn thrust_shift(m: f64, d_w: f64) -> f64 {
    -m * d_w
}

/// The tilt (rad) whose horizontal thrust component `T sin(tilt) / m`
/// cancels the horizontal disturbance `d` at hover, `asin(-m d / T)` with
/// the hover thrust `T = m (g - d_W)`, within `[-tilt_max, tilt_max]`.
/// The pitch angle for `d_U`; the roll angle is `-tilt_shift(.., d_V, ..)`
/// (a positive roll accelerates towards -y, (15)).
pub fn tilt_shift(m: f64, g: f64, d_w: f64, d: f64, tilt_max: f64) -> f64 {
    let thrust = m * (g - d_w);
    let s = (-m * d / thrust).clamp(-tilt_max.sin(), tilt_max.sin());
    if s.is_finite() {
        s.asin()
    } else {
        0.0
    }
}
