//! CNMPC-F: one centralised NMPC on the full dynamics (4) (12 states;
//! inputs `T, Mphi, Mtheta, Mpsi`), cost (13) with Table 2's weights (our
//! reading, `[cnmpc_f]`).
//!
//! The gyroscopic term needs `wT = -w1 + w2 - w3 + w4`, which the model
//! holds over the horizon at its measured value (SPEC: our choice). The
//! [`Controller`] interface does not pass the rotor speeds, so the
//! controller recomputes the speeds the plant applied over the last
//! interval from its own last command, through the inverse of the
//! allocation (5) and the plant's clipping `w_i^2 in [0, w_max^2]` (the
//! same arithmetic as [`crate::plant::Plant::rotor_speeds`]); at reset the
//! command is the hover wrench, `wT = 0`.
//!
//! With `constraints.input_set = "per-rotor"` the model's four input
//! constraints `0 <= w_i^2 <= w_max^2` (the inverse of (5), declared in
//! `generated/models/cnmpc_f.ocp`) are on, with the bounds of the plant's
//! [`crate::plant::PerRotorSet`]; the input box is then the literal box,
//! the set's bounding box (see [`MpcSetup::per_rotor`]).
//! The yaw moment's weight is then `cnmpc_f.r_mpsi_per_rotor` instead of
//! `r[3]`: on the set's faces `Mpsi` moves thrust between the rotor pairs
//! (1, 3) and (2, 4), and at Table 2's 0.01 the optimiser spends it on roll
//! and pitch authority, spinning the free heading, and the SQP stalls
//! (docs/benchmarks.md, "Failed solves with the per-rotor input set").
//!
//! With `mpc.offset_free` the stage parameters `d_U, d_V, d_W` of (4)'s
//! translational rows are the disturbance estimate
//! ([`super::offset_free`]) and the thrust reference is shifted by
//! `-m d_W`.

use dnmpc_generated::cnmpc_f as g;

use super::common::{fill_reference, MpcAgent, MpcSetup, N};
use super::offset_free::{thrust_shift, DisturbanceEstimate};
use crate::controller::{ControlOutput, Controller, SolveInfo};
use crate::error::Result;
use crate::pid::wrap_angle;
use crate::plant::Allocation;
use crate::scenario::{RefSample, Reference};
use crate::settings::{GyroscopicModel, GyroscopicSign, Settings};
use crate::state::{wrench::Wrench, State, PSI};

/// The generated CNMPC-F solver (model (4), Euler or RK4) with its fallback plan.
pub type CnmpcFAgent = MpcAgent<
    dnmpc_generated::cnmpc_f::Solver,
    dnmpc_generated::cnmpc_f_rk4::Solver,
    { dnmpc_generated::cnmpc_f::NX },
    { dnmpc_generated::cnmpc_f::NU },
    { dnmpc_generated::cnmpc_f::NY },
    { dnmpc_generated::cnmpc_f::NSP },
    { dnmpc_generated::cnmpc_f::NSB },
    { dnmpc_generated::cnmpc_f::NIC },
>;

/// The CNMPC-F controller (`--controller cnmpc-f`).
pub struct CnmpcF {
    agent: Box<CnmpcFAgent>,
    setup: MpcSetup,
    allocation: Allocation,
    last_wrench: Wrench,
    preview: [RefSample; N + 1],
    reference: [[f64; g::NY]; N + 1],
    stage: [[f64; g::NSP]; N],
    disturbance: DisturbanceEstimate<{ g::NX }, { g::NU }, { g::NSP }, 3>,
    /// The model's mass and thrust reference (the offset-free shift's).
    m: f64,
    t_ref: f64,
}

impl CnmpcF {
    /// CNMPC-F configured from `[cnmpc_f]`, `[mpc]`, `[constraints]` and
    /// the quadrotor's parameters.
    pub fn new(s: &Settings) -> Result<CnmpcF> {
        let setup = MpcSetup::new(s)?;
        let q = &s.quadrotor;
        let c = &s.cnmpc_f;
        let printed = match c.gyroscopic_sign {
            GyroscopicModel::Plant => s.plant.gyroscopic_sign == GyroscopicSign::Printed,
            GyroscopicModel::Standard => false,
            GyroscopicModel::Printed => true,
        };
        let (t_min, t_max) = setup.thrust_bounds();
        // The heading hold: a yaw weight where CNMPC-F has none of its own
        // (its free yaw is SPEC's reading of the paper).
        let q_psi = if s.yaw_hold.enabled && c.q_psi == 0.0 {
            s.yaw_hold.q_psi
        } else {
            c.q_psi
        };
        let params = g::Params {
            g: q.g,
            m: q.m,
            Ax: q.ax,
            Ay: q.ay,
            Az: q.az,
            Ar: q.ar,
            Jr: q.jr,
            Ixx: q.ixx,
            Iyy: q.iyy,
            Izz: q.izz,
            gyro_p: -1.0,
            gyro_q: if printed { -1.0 } else { 1.0 },
            ts: setup.ts,
            q_x: c.q[0],
            q_y: c.q[1],
            q_z: c.q[2],
            q_psi,
            p_x: c.p[0],
            p_y: c.p[1],
            p_z: c.p[2],
            p_psi: q_psi,
            r_T: c.r[0],
            r_Mphi: c.r[1],
            r_Mtheta: c.r[2],
            r_Mpsi: if setup.per_rotor.is_some() {
                c.r_mpsi_per_rotor
            } else {
                c.r[3]
            },
            T_ref: setup.t_ref,
            T_min: t_min,
            T_max: t_max,
            M_max: setup.moment_max(),
            Mpsi_max: setup.yaw_moment_max(),
            tilt_max: setup.tilt_max,
            c1: setup.c1,
            c2: setup.c2,
            b: setup.derived.b,
            l: q.l,
            d_m: setup.derived.d,
            w2_max: setup.derived.w_max * setup.derived.w_max,
        };
        let hover = [setup.derived.hover_thrust, 0.0, 0.0, 0.0];
        let mut agent = CnmpcFAgent::new(params, &setup, hover);
        if let Some(set) = setup.per_rotor {
            // The generated rows are the plant's inverse of (5).
            debug_assert!(g::input_constraints(&params)
                .rows
                .iter()
                .flatten()
                .zip(set.rows.iter().flatten())
                .all(|(a, b)| (a - b).abs() <= 1e-9 * b.abs().max(1.0)));
            agent.set_input_constraint_bounds(set.lower, set.upper);
        }
        Ok(CnmpcF {
            agent,
            setup,
            allocation: Allocation::new(setup.derived.b, setup.derived.d, q.l),
            last_wrench: hover,
            preview: [RefSample::default(); N + 1],
            reference: [[0.0; g::NY]; N + 1],
            stage: [[0.0; g::NSP]; N],
            disturbance: DisturbanceEstimate::new(&setup, [3, 4, 5]),
            m: params.m,
            t_ref: params.T_ref,
        })
    }

    /// `wT = -w1 + w2 - w3 + w4` (rad/s) of the rotor speeds the plant
    /// applied for the last command (inverse allocation (5), clipping).
    fn measured_wt(&self) -> f64 {
        let w2max = self.setup.derived.w_max * self.setup.derived.w_max;
        let w = self.allocation.squared_speeds(self.last_wrench).map(|s| {
            if s.is_nan() {
                0.0
            } else {
                s.clamp(0.0, w2max).sqrt()
            }
        });
        -w[0] + w[1] - w[2] + w[3]
    }
}

impl Controller for CnmpcF {
    fn name(&self) -> &str {
        "cnmpc-f"
    }

    fn period(&self) -> f64 {
        self.setup.ts
    }

    fn reset(&mut self, _t0: f64, _state: &State) {
        self.agent.reset();
        self.last_wrench = [self.setup.derived.hover_thrust, 0.0, 0.0, 0.0];
        self.disturbance.reset();
    }

    fn step(&mut self, t: f64, x: &State, reference: &dyn Reference) -> ControlOutput {
        reference.preview(t, self.setup.ts, &mut self.preview);
        // the yaw reference unwrapped next to the measured heading, so that a
        // yaw weight turns the short way
        let psi = x[PSI];
        let preview = &self.preview;
        fill_reference(&mut self.reference, |k| {
            let r = &preview[k];
            [
                r.position[0],
                r.position[1],
                r.position[2],
                psi + wrap_angle(r.psi - psi),
            ]
        });
        let wt = self.measured_wt();
        let agent = &self.agent;
        self.disturbance
            .correct(x, |x, u, s| agent.predictor().step(x, u, s));
        let [d_u, d_v, d_w] = self.disturbance.estimate();
        for s in self.stage.iter_mut() {
            *s = [wt, d_u, d_v, d_w];
        }
        if self.disturbance.is_on() {
            let u_ref = [self.t_ref + thrust_shift(self.m, d_w), 0.0, 0.0, 0.0];
            self.agent.set_input_reference(u_ref);
        }
        let out = self.agent.solve(x, &self.reference, &self.stage);
        let wrench = self.setup.derived.clamp_to_box(self.agent.plan()[0]);
        self.last_wrench = wrench;
        self.disturbance.record(*x, wrench, self.stage[0]);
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
