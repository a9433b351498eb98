//! CNMPC-R: one centralised NMPC on the reduced, decoupled model (15)
//! (state `x U y V z W phi P theta Q`; inputs `T, Mphi, Mtheta`; no yaw
//! control, `Mpsi = 0`, assumption 7), cost (13) with Table 2's weights
//! (our reading, `[cnmpc_r]`).
//!
//! With `constraints.input_set = "per-rotor"` the model's four input
//! constraints `0 <= w_i^2 <= w_max^2` (the inverse of (5) at `Mpsi = 0`,
//! declared in `generated/models/cnmpc_r.ocp`) are on, with the bounds of
//! the plant's [`crate::plant::PerRotorSet`]; the input box is then the
//! literal box, the set's bounding box (see [`MpcSetup::per_rotor`]).
//!
//! With keep-out cylinders ([`CnmpcR::with_obstacles`], the obstacles
//! scenario) it solves the same model with three keep-out rows more
//! ([`super::cnmpc_r_obstacles`]).
//!
//! With `mpc.offset_free` the stage parameters `d_U, d_V, d_W` of (15)'s
//! translational rows are the disturbance estimate
//! ([`super::offset_free`]) and the thrust reference is shifted by
//! `-m d_W`.

use dnmpc_generated::cnmpc_r as g;

use super::cnmpc_r_obstacles::{self as obstacles, CnmpcRObstaclesAgent};
use super::common::{fill_reference, MpcAgent, MpcSetup, N};
use super::offset_free::{thrust_shift, DisturbanceEstimate};
use crate::controller::{ControlOutput, Controller, SolveInfo};
use crate::error::Result;
use crate::scenario::{Cylinder, RefSample, Reference};
use crate::settings::Settings;
use crate::state::{State, P, PHI, Q, THETA, U, V, W, X, Y, Z};

/// The generated CNMPC-R solver (model (15), Euler or RK4) with its fallback plan.
pub type CnmpcRAgent = MpcAgent<
    dnmpc_generated::cnmpc_r::Solver,
    dnmpc_generated::cnmpc_r_rk4::Solver,
    { dnmpc_generated::cnmpc_r::NX },
    { dnmpc_generated::cnmpc_r::NU },
    { dnmpc_generated::cnmpc_r::NY },
    { dnmpc_generated::cnmpc_r::NSP },
    { dnmpc_generated::cnmpc_r::NSB },
    { dnmpc_generated::cnmpc_r::NIC },
>;

/// CNMPC-R's agent: on model (15), or on its variant with keep-out rows.
enum Agent {
    /// `cnmpc_r` (or `cnmpc_r_rk4`).
    Plain(Box<CnmpcRAgent>),
    /// `cnmpc_r_obstacles`.
    Obstacles(Box<CnmpcRObstaclesAgent>),
}

/// The CNMPC-R controller (`--controller cnmpc-r`).
pub struct CnmpcR {
    agent: Agent,
    setup: MpcSetup,
    preview: [RefSample; N + 1],
    reference: [[f64; g::NY]; N + 1],
    stage: [[f64; g::NSP]; N],
    disturbance: DisturbanceEstimate<{ g::NX }, { g::NU }, { g::NSP }, 3>,
    /// The model's mass and thrust reference (the offset-free shift's).
    m: f64,
    t_ref: f64,
}

impl CnmpcR {
    /// CNMPC-R configured from `[cnmpc_r]`, `[mpc]`, `[constraints]` and the
    /// quadrotor's parameters.
    pub fn new(s: &Settings) -> Result<CnmpcR> {
        Self::with_obstacles(s, &[])
    }

    /// CNMPC-R as [`CnmpcR::new`], and with `obstacles` (at most
    /// [`obstacles::MAX_OBSTACLES`]) as soft keep-out rows of radius
    /// `r + scenario.obstacles.margin` (see [`super::cnmpc_r_obstacles`]);
    /// none: model (15) alone, as `new`.
    pub fn with_obstacles(s: &Settings, cylinders: &[Cylinder]) -> Result<CnmpcR> {
        let setup = MpcSetup::new(s)?;
        let params = model_params(s, &setup);
        let hover = [setup.derived.hover_thrust, 0.0, 0.0];
        let bounds = per_rotor_bounds(&setup, &params);
        let agent = if cylinders.is_empty() {
            let mut agent = CnmpcRAgent::new(params, &setup, hover);
            if let Some((lower, upper)) = bounds {
                agent.set_input_constraint_bounds(lower, upper);
            }
            Agent::Plain(agent)
        } else {
            Agent::Obstacles(obstacles::agent(
                s, &setup, &params, cylinders, hover, bounds,
            )?)
        };
        Ok(CnmpcR {
            agent,
            setup,
            preview: [RefSample::default(); N + 1],
            reference: [[0.0; g::NY]; N + 1],
            stage: [[0.0; g::NSP]; N],
            disturbance: DisturbanceEstimate::new(&setup, [1, 3, 5]),
            m: params.m,
            t_ref: params.T_ref,
        })
    }
}

/// Model (15)'s parameters from the settings.
fn model_params(s: &Settings, setup: &MpcSetup) -> g::Params {
    let q = &s.quadrotor;
    let c = &s.cnmpc_r;
    let (t_min, t_max) = setup.thrust_bounds();
    g::Params {
        g: q.g,
        m: q.m,
        Ax: q.ax,
        Ay: q.ay,
        Az: q.az,
        Ar: q.ar,
        Ixx: q.ixx,
        Iyy: q.iyy,
        ts: setup.ts,
        q_x: c.q[0],
        q_y: c.q[1],
        q_z: c.q[2],
        p_x: c.p[0],
        p_y: c.p[1],
        p_z: c.p[2],
        r_T: c.r[0],
        r_Mphi: c.r[1],
        r_Mtheta: c.r[2],
        T_ref: setup.t_ref,
        T_min: t_min,
        T_max: t_max,
        M_max: setup.moment_max(),
        tilt_max: setup.tilt_max,
        c1: setup.c1,
        c2: setup.c2,
        b: setup.derived.b,
        l: q.l,
        w2_max: setup.derived.w_max * setup.derived.w_max,
    }
}

/// The bounds of the four per-rotor rows with `constraints.input_set =
/// "per-rotor"` (else `None`), the plant's set as it is.
fn per_rotor_bounds(setup: &MpcSetup, params: &g::Params) -> Option<([f64; 4], [f64; 4])> {
    let set = setup.per_rotor?;
    // The generated rows are the plant's inverse of (5) without its
    // Mpsi column (Mpsi = 0).
    debug_assert!(g::input_constraints(params)
        .rows
        .iter()
        .zip(&set.rows)
        .all(|(a, b)| a
            .iter()
            .zip(b)
            .all(|(x, y)| (x - y).abs() <= 1e-9 * y.abs().max(1.0))));
    // With Mpsi = 0 the four rows live in three inputs and are dependent
    // (w1^2 + w3^2 = w2^2 + w4^2): at full (and zero) thrust all four are
    // active at one vertex, which the dual active-set QP handles.
    Some((set.lower, set.upper))
}

impl Controller for CnmpcR {
    fn name(&self) -> &str {
        "cnmpc-r"
    }

    fn period(&self) -> f64 {
        self.setup.ts
    }

    fn reset(&mut self, _t0: f64, _state: &State) {
        match &mut self.agent {
            Agent::Plain(a) => a.reset(),
            Agent::Obstacles(a) => a.reset(),
        }
        self.disturbance.reset();
        self.stage = [[0.0; g::NSP]; N];
    }

    fn step(&mut self, t: f64, x: &State, reference: &dyn Reference) -> ControlOutput {
        reference.preview(t, self.setup.ts, &mut self.preview);
        let preview = &self.preview;
        fill_reference(&mut self.reference, |k| preview[k].position);
        // the state of (15), in its order
        let x0 = [
            x[X], x[U], x[Y], x[V], x[Z], x[W], x[PHI], x[P], x[THETA], x[Q],
        ];
        if self.disturbance.is_on() {
            let agent = &self.agent;
            self.disturbance.correct(&x0, |x, u, s| match agent {
                Agent::Plain(a) => a.predictor().step(x, u, s),
                Agent::Obstacles(a) => a.predictor().step(x, u, s),
            });
            let d = self.disturbance.estimate();
            self.stage = [d; N];
            let u_ref = [self.t_ref + thrust_shift(self.m, d[2]), 0.0, 0.0];
            match &mut self.agent {
                Agent::Plain(a) => a.set_input_reference(u_ref),
                Agent::Obstacles(a) => a.set_input_reference(u_ref),
            }
        }
        let (out, u) = match &mut self.agent {
            Agent::Plain(a) => (a.solve(&x0, &self.reference, &self.stage), a.plan()[0]),
            Agent::Obstacles(a) => (a.solve(&x0, &self.reference, &self.stage), a.plan()[0]),
        };
        let wrench = self.setup.derived.clamp_to_box([u[0], u[1], u[2], 0.0]);
        self.disturbance
            .record(x0, [wrench[0], wrench[1], wrench[2]], self.stage[0]);
        ControlOutput {
            wrench,
            solve: Some(SolveInfo {
                time: out.time,
                critical_path: out.time,
                iterations: out.iterations,
                status: out.status,
            }),
        }
    }
}
