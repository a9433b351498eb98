//! The paper's four MPC configurations (section 5, Table 2) on the
//! generated solvers: [`cnmpc_f::CnmpcF`] (full model (4)),
//! [`cnmpc_r::CnmpcR`] (reduced model (15)), [`dnmpc::Dnmpc`] (the five
//! agents of (16), Figure 3) and [`mpc_pid::MpcPid`] (MPC on the
//! translational rows of (15) over the attitude PID).
//!
//! Each is configured from its settings section (`[cnmpc_f]`, `[cnmpc_r]`,
//! `[dnmpc]`, `[mpc_pid]`: the weights of Table 2 in SPEC.md's reading) and
//! the shared `[mpc]` (horizon, `Ts`, cost form, discretisation, solver
//! mode, first bounded stage) and `[constraints]` (input set, tilt bound,
//! soft or hard, `c1`, `c2`) sections; [`common::MpcSetup`] reads those and
//! rejects what the generated solvers do not support. Every MPC sees the
//! reference preview `r_k = ref(t + k Ts)`, `k = 0..N`, and the measured
//! full state, of which it takes its model's components. Solving allocates
//! nothing: the solvers are boxed at set-up and every buffer is a fixed
//! array.
//!
//! [`build`] makes any of them, or the cascaded-PID baseline, by name,
//! and adds the heading hold [`yaw_hold::YawHold`] (`[yaw_hold]`, off by
//! default) to those without yaw control.
//!
//! `mpc.offset_free` (off by default) adds a disturbance estimate to each
//! configuration's prediction model ([`offset_free`]).

pub mod cnmpc_f;
pub mod cnmpc_r;
pub mod cnmpc_r_obstacles;
pub mod common;
pub mod dnmpc;
pub mod mpc_pid;
pub mod offset_free;
pub mod yaw_hold;

pub use cnmpc_f::CnmpcF;
pub use cnmpc_r::CnmpcR;
pub use dnmpc::Dnmpc;
pub use mpc_pid::MpcPid;
pub use yaw_hold::YawHold;

use crate::controller::Controller;
use crate::error::{Error, Result};
use crate::scenario::Scenario;
use crate::settings::Settings;

/// Names accepted by [`build`].
pub const CONTROLLER_NAMES: &[&str] = &["pid", "cnmpc-f", "cnmpc-r", "dnmpc", "mpc-pid"];

/// The controller called `name`, configured from `settings`; with
/// `yaw_hold.enabled`, those of [`yaw_hold::WITHOUT_YAW_CONTROL`] get the
/// heading hold.
pub fn build(name: &str, settings: &Settings) -> Result<Box<dyn Controller>> {
    let ctrl = build_paper(name, settings)?;
    if settings.yaw_hold.enabled && yaw_hold::WITHOUT_YAW_CONTROL.contains(&name) {
        Ok(Box::new(YawHold::new(ctrl, settings)))
    } else {
        Ok(ctrl)
    }
}

/// The controller called `name` for `scenario`: as [`build`], but
/// `cnmpc-r` holds the scenario's keep-out cylinders, if any, as soft
/// constraints ([`cnmpc_r_obstacles`]); the other controllers do not see
/// them.
pub fn build_for(
    name: &str,
    settings: &Settings,
    scenario: &Scenario,
) -> Result<Box<dyn Controller>> {
    if name != "cnmpc-r" || scenario.obstacles.is_empty() {
        return build(name, settings);
    }
    let ctrl: Box<dyn Controller> =
        Box::new(CnmpcR::with_obstacles(settings, &scenario.obstacles)?);
    if settings.yaw_hold.enabled {
        Ok(Box::new(YawHold::new(ctrl, settings)))
    } else {
        Ok(ctrl)
    }
}

/// The controller called `name` as the paper (or SPEC.md) defines it.
fn build_paper(name: &str, settings: &Settings) -> Result<Box<dyn Controller>> {
    match name {
        "pid" => Ok(Box::new(crate::pid::CascadedPid::new(settings))),
        "cnmpc-f" => Ok(Box::new(CnmpcF::new(settings)?)),
        "cnmpc-r" => Ok(Box::new(CnmpcR::new(settings)?)),
        "dnmpc" => Ok(Box::new(Dnmpc::new(settings)?)),
        "mpc-pid" => Ok(Box::new(MpcPid::new(settings)?)),
        _ => Err(Error::UnknownController {
            name: name.to_string(),
            allowed: CONTROLLER_NAMES.join(", "),
        }),
    }
}
