//! The heading hold `[yaw_hold]`: CNMPC-R, DNMPC and MPC-PID apply no yaw
//! moment (`Mpsi = 0`, the paper's assumption 7); with the plant's
//! `Ixx != Iyy` the roll and pitch rates then drive the heading away and the
//! models, which assume `psi = 0`, steer the wrong way. [`YawHold`] adds
//! `Mpsi = Izz (kp wrap(psi_ref - psi) - kd R)`, `psi_ref = 0` (the paper's
//! references, and what the reduced models assume), clamped to the input
//! set's `|Mpsi|` bound, to the wrapped controller's wrench before the
//! allocation.

use crate::controller::{ControlOutput, Controller};
use crate::pid::wrap_angle;
use crate::scenario::Reference;
use crate::settings::{Settings, YawHold as YawHoldSettings};
use crate::state::{wrench::MPSI, State, PSI, R};

/// The configurations that fly the heading hold when `yaw_hold.enabled`:
/// those whose controller leaves `Mpsi = 0`.
pub const WITHOUT_YAW_CONTROL: &[&str] = &["cnmpc-r", "dnmpc", "mpc-pid"];

/// A controller without yaw control plus the heading hold.
pub struct YawHold {
    inner: Box<dyn Controller>,
    gains: YawHoldSettings,
    /// The controllers' model `Izz` (kg m^2), Table 1.
    izz: f64,
    /// Bounds of `Mpsi` of the input set (N m).
    mpsi_min: f64,
    mpsi_max: f64,
}

impl YawHold {
    /// `inner` with the heading hold of `settings.yaw_hold`.
    pub fn new(inner: Box<dyn Controller>, settings: &Settings) -> YawHold {
        let derived = settings.derived();
        YawHold {
            inner,
            gains: settings.yaw_hold.clone(),
            izz: settings.quadrotor.izz,
            mpsi_min: derived.input_min[MPSI],
            mpsi_max: derived.input_max[MPSI],
        }
    }
}

impl Controller for YawHold {
    fn name(&self) -> &str {
        self.inner.name()
    }

    fn period(&self) -> f64 {
        self.inner.period()
    }

    fn reset(&mut self, t0: f64, state: &State) {
        self.inner.reset(t0, state);
    }

    fn step(&mut self, t: f64, state: &State, reference: &dyn Reference) -> ControlOutput {
        let mut out = self.inner.step(t, state, reference);
        let e_psi = wrap_angle(0.0 - state[PSI]);
        let mpsi = self.izz * (self.gains.kp * e_psi - self.gains.kd * state[R]);
        out.wrench[MPSI] = (out.wrench[MPSI] + mpsi).clamp(self.mpsi_min, self.mpsi_max);
        out
    }
}
