//! CNMPC-R with keep-out cylinders: the agent on
//! `generated/models/cnmpc_r_obstacles.ocp`, model (15) plus
//! [`MAX_OBSTACLES`] soft path constraints
//! `(x - xo_i)^2 + (y - yo_i)^2 >= (r_i + margin)^2` (penalty
//! `scenario.obstacles.slack_c1 s + slack_c2 s^2`, soft whatever
//! `constraints.tilt_bound` says: a hard nonlinear row can make the QP
//! infeasible). Unused rows have radius 0 and are never active; with
//! `scenario.obstacles.avoid = false` every row is unused, so the same
//! model flies blind. Forward Euler only (the model has no RK4 variant).

use dnmpc_generated::{cnmpc_r as plain, cnmpc_r_obstacles as g};

use super::common::{same_names, MpcAgent, MpcSetup};
use crate::error::{Error, Result};
use crate::scenario::Cylinder;
use crate::settings::{Discretization, Settings};

/// The generated CNMPC-R solver with keep-out rows (forward Euler only).
pub type CnmpcRObstaclesAgent = MpcAgent<
    g::Solver,
    g::Solver,
    { g::NX },
    { g::NU },
    { g::NY },
    { g::NSP },
    { g::NSB },
    { g::NIC },
>;

/// Keep-out rows of the model (`keep_out_1` .. `keep_out_3`).
pub const MAX_OBSTACLES: usize = 3;

/// Parameters after model (15)'s: `xo_i, yo_i, r_i` per cylinder, then
/// `c1_obs, c2_obs`.
const EXTRA_PARAMS: usize = 3 * MAX_OBSTACLES + 2;

/// `PARAM_NAMES` of the obstacle model begin with model (15)'s, so its
/// parameters are (15)'s followed by the cylinders'.
const PREFIX: () = {
    let (head, _) = g::PARAM_NAMES.split_at(plain::NP);
    assert!(
        same_names(head, &plain::PARAM_NAMES) && g::NP == plain::NP + EXTRA_PARAMS,
        "cnmpc_r_obstacles.ocp's parameters are not cnmpc_r.ocp's followed by the cylinders'"
    );
    assert!(g::NSB == plain::NSB + MAX_OBSTACLES);
};

/// The agent for model (15)'s `base` parameters and `cylinders`, with
/// `hover` as the input of last resort and the per-rotor rows' `bounds`.
pub(super) fn agent(
    s: &Settings,
    setup: &MpcSetup,
    base: &plain::Params,
    cylinders: &[Cylinder],
    hover: [f64; 3],
    bounds: Option<([f64; 4], [f64; 4])>,
) -> Result<Box<CnmpcRObstaclesAgent>> {
    #[allow(clippy::let_unit_value)]
    let () = PREFIX;
    if setup.discretization == Discretization::Rk4 {
        return Err(Error::invalid(
            "mpc.discretization",
            "got \"rk4\"; allowed with keep-out cylinders (the obstacles scenario): \"euler\" (generated/models/cnmpc_r_obstacles.ocp has no RK4 variant)",
        ));
    }
    if cylinders.len() > MAX_OBSTACLES {
        return Err(Error::invalid(
            "scenario.obstacles.cylinders",
            format!(
                "got {} cylinders; allowed: at most {MAX_OBSTACLES} (the model's keep-out rows)",
                cylinders.len()
            ),
        ));
    }
    let o = &s.scenario.obstacles;
    let mut values = [0.0; g::NP];
    values[..plain::NP].copy_from_slice(&base.to_array());
    for i in 0..MAX_OBSTACLES {
        let row = match cylinders.get(i) {
            Some(c) if o.avoid => [c.x, c.y, c.r + o.margin],
            Some(c) => [c.x, c.y, 0.0],
            None => [0.0; 3],
        };
        values[plain::NP + 3 * i..plain::NP + 3 * i + 3].copy_from_slice(&row);
    }
    values[g::NP - 2] = o.slack_c1;
    values[g::NP - 1] = o.slack_c2;
    let Some(params) = g::Params::from_slice(&values) else {
        unreachable!("values has NP entries")
    };
    let mut agent = CnmpcRObstaclesAgent::new(params, setup, hover);
    if let Some((lower, upper)) = bounds {
        agent.set_input_constraint_bounds(lower, upper);
    }
    let mut soft = [true; g::NSB];
    soft[..plain::NSB].fill(setup.soft);
    agent.set_soft(soft);
    Ok(agent)
}
