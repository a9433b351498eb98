//! MPC-PID: an NMPC at `mpc.ts` on the translational rows of (15) (state
//! `x U y V z W`; inputs `T, phi_d, theta_d`, the tilt a hard input bound)
//! over the attitude PID ([`AttitudePid`]) at `attitude_pid.period` on
//! `phi` and `theta` (SPEC "PID of MPC-PID"); no yaw control, `Mpsi = 0`.
//! The thrust and the angle commands of the MPC are held between its
//! solves.
//!
//! With `mpc.offset_free` the stage parameters `d_U, d_V, d_W` of the
//! translational rows are the disturbance estimate
//! ([`super::offset_free`]; predicted from the measured roll and pitch
//! angles and the applied thrust at each solve), and the input reference
//! is shifted by the inputs that cancel it at hover (`-m d_W` and the tilts
//! of [`super::offset_free::tilt_shift`]).

use dnmpc_generated::mpc_pid as g;

use super::common::{fill_reference, MpcAgent, MpcSetup, N};
use super::offset_free::{thrust_shift, tilt_shift, DisturbanceEstimate};
use crate::controller::{ControlOutput, Controller, RateDivider, SolveInfo};
use crate::error::{Error, Result};
use crate::pid::AttitudePid;
use crate::scenario::{RefSample, Reference};
use crate::settings::{AttitudePidGains, PidGainsChoice, Settings};
use crate::state::{State, P, PHI, Q, THETA, U, V, W, X, Y, Z};

/// The generated MPC-PID outer solver (Euler or RK4) with its fallback plan.
pub type MpcPidAgent = MpcAgent<
    dnmpc_generated::mpc_pid::Solver,
    dnmpc_generated::mpc_pid_rk4::Solver,
    { dnmpc_generated::mpc_pid::NX },
    { dnmpc_generated::mpc_pid::NU },
    { dnmpc_generated::mpc_pid::NY },
    { dnmpc_generated::mpc_pid::NSP },
    { dnmpc_generated::mpc_pid::NSB },
    { dnmpc_generated::mpc_pid::NIC },
>;

/// The MPC-PID controller (`--controller mpc-pid`).
pub struct MpcPid {
    agent: Box<MpcPidAgent>,
    setup: MpcSetup,
    roll: AttitudePid,
    pitch: AttitudePid,
    divider: RateDivider,
    period: f64,
    /// `[T, phi_d, theta_d]` of the last MPC solve.
    command: [f64; g::NU],
    preview: [RefSample; N + 1],
    reference: [[f64; g::NY]; N + 1],
    stage: [[f64; g::NSP]; N],
    disturbance: DisturbanceEstimate<{ g::NX }, { g::NU }, { g::NSP }, 3>,
    /// The model's parameters (the offset-free shift's).
    params: g::Params,
}

impl MpcPid {
    /// MPC-PID configured from `[mpc_pid]`, `[attitude_pid]`, `[mpc]`,
    /// `[constraints]` and the quadrotor's parameters.
    pub fn new(s: &Settings) -> Result<MpcPid> {
        MpcSetup::reject_per_rotor(s, "mpc-pid")?;
        let setup = MpcSetup::new(s)?;
        let period = s.attitude_pid.period;
        let ratio = setup.ts / period;
        if (ratio - ratio.round()).abs() > 1e-6 || ratio.round() < 1.0 {
            return Err(Error::invalid(
                "mpc.ts",
                format!(
                    "got {}; allowed for mpc-pid: a positive integer multiple of attitude_pid.period = {period}",
                    setup.ts
                ),
            ));
        }
        let q = &s.quadrotor;
        let c = &s.mpc_pid;
        let (t_min, t_max) = setup.thrust_bounds();
        let params = g::Params {
            g: q.g,
            m: q.m,
            Ax: q.ax,
            Ay: q.ay,
            Az: q.az,
            ts: setup.ts,
            q_x: c.q[0],
            q_y: c.q[1],
            q_z: c.q[2],
            p_x: c.p[0],
            p_y: c.p[1],
            p_z: c.p[2],
            r_T: c.r[0],
            r_phi: c.r[1],
            r_theta: c.r[2],
            T_ref: setup.t_ref,
            T_min: t_min,
            T_max: t_max,
            tilt_max: setup.tilt_max,
        };
        let gains = match c.pid_gains {
            PidGainsChoice::Tuned => s.attitude_pid.clone(),
            PidGainsChoice::Printed => AttitudePidGains {
                period,
                ..AttitudePidGains::PRINTED
            },
        };
        let hover = [setup.derived.hover_thrust, 0.0, 0.0];
        let agent = MpcPidAgent::new(params, &setup, hover);
        let m_max = setup.moment_max();
        Ok(MpcPid {
            agent,
            setup,
            roll: AttitudePid::new(gains.clone(), q.ixx, m_max),
            pitch: AttitudePid::new(gains, q.iyy, m_max),
            divider: RateDivider::new(setup.ts, period),
            period,
            command: hover,
            preview: [RefSample::default(); N + 1],
            reference: [[0.0; g::NY]; N + 1],
            stage: [[0.0; g::NSP]; N],
            disturbance: DisturbanceEstimate::new(&setup, [1, 3, 5]),
            params,
        })
    }
}

impl Controller for MpcPid {
    fn name(&self) -> &str {
        "mpc-pid"
    }

    fn period(&self) -> f64 {
        self.period
    }

    fn reset(&mut self, _t0: f64, _state: &State) {
        self.agent.reset();
        self.roll.reset();
        self.pitch.reset();
        self.divider.reset();
        self.command = [self.setup.derived.hover_thrust, 0.0, 0.0];
        self.disturbance.reset();
        self.stage = [[0.0; g::NSP]; N];
    }

    fn step(&mut self, t: f64, x: &State, reference: &dyn Reference) -> ControlOutput {
        let mut solve = None;
        if self.divider.tick() {
            reference.preview(t, self.setup.ts, &mut self.preview);
            let preview = &self.preview;
            fill_reference(&mut self.reference, |k| preview[k].position);
            let x0 = [x[X], x[U], x[Y], x[V], x[Z], x[W]];
            if self.disturbance.is_on() {
                let agent = &self.agent;
                self.disturbance
                    .correct(&x0, |a, b, c| agent.predictor().step(a, b, c));
                let d = self.disturbance.estimate();
                self.stage = [d; N];
                let p = &self.params;
                let tilt = |a: f64| tilt_shift(p.m, p.g, d[2], a, p.tilt_max);
                self.agent.set_input_reference([
                    p.T_ref + thrust_shift(p.m, d[2]),
                    -tilt(d[1]),
                    tilt(d[0]),
                ]);
            }
            let out = self.agent.solve(&x0, &self.reference, &self.stage);
            self.command = self.agent.plan()[0];
            solve = Some(SolveInfo {
                time: out.time,
                critical_path: out.time,
                iterations: out.iterations,
                status: out.status,
            });
        }
        let [thrust, phi_d, theta_d] = self.command;
        let mphi = self.roll.step(phi_d, x[PHI], x[P]);
        let mtheta = self.pitch.step(theta_d, x[THETA], x[Q]);
        let wrench = self.setup.derived.clamp_to_box([thrust, mphi, mtheta, 0.0]);
        if solve.is_some() {
            let x0 = [x[X], x[U], x[Y], x[V], x[Z], x[W]];
            self.disturbance
                .record(x0, [wrench[0], x[PHI], x[THETA]], self.stage[0]);
        }
        ControlOutput { wrench, solve }
    }
}
