//! DNMPC: the cascade of the five agents of (16) exchanging their plans as
//! in the paper's Figure 3 and section 4.1 (no yaw control, `Mpsi = 0`,
//! assumption 7). Every step, with the reference preview
//! `r_k = ref(t + k Ts)`, `k = 0..N`:
//!
//! 1. **Z** (16a)-(16b), state `(z, W)`, input `T`, tracks `z_ref,k`. Its
//!    planned thrust `T_0 .. T_{N-1}` is the stage parameter `T` of X and Y
//!    (stage `k` of X and Y uses `T_k`).
//! 2. **X** (16c)-(16d), state `(x, U)`, input `theta`, tracks `x_ref,k`;
//!    **Y** (16e)-(16f), state `(y, V)`, input `phi`, tracks `y_ref,k`.
//!    Their signs are the plant's at `psi = 0`: `dU = sin(theta) T / m`,
//!    `dV = -sin(phi) T / m`, so the planned angles are references as they
//!    are, no sign change.
//! 3. **Pitch** (16i)-(16j), state `(theta, Q)`, input `Mtheta`, tracks
//!    `theta_ref,k = theta^X_min(k, N-1)`; **roll** (16g)-(16h), state
//!    `(phi, P)`, input `Mphi`, tracks `phi_ref,k = phi^Y_min(k, N-1)`: at
//!    stage `k` the angle X or Y plans to hold over `[t_k, t_k+1)`, the last
//!    one held at the terminal stage.
//!
//! The wrench applied is `(T_0, Mphi_0, Mtheta_0, 0)`. A failed agent
//! passes on its shifted previous plan (see the agents' `solve`). The agents
//! predict with the forward-Euler models (16) or, with
//! `mpc.discretization = rk4`, their one-step RK4 variants (exact for these
//! double integrators), all five alike.
//!
//! The agents of one group are independent: with `dnmpc.threads` Y and roll
//! run on one persistent worker thread (created at set-up, fed through
//! bounded channels that do not allocate) while X and pitch run on the
//! caller's thread. Each agent's arithmetic is the same either way, so
//! threaded and sequential runs give bit-identical trajectories. Each step
//! reports `time` = the sum of the five solve times and `critical_path` =
//! `Z + max(X, Y) + max(roll, pitch)`.
//!
//! With `mpc.offset_free` each of Z, X and Y estimates its own disturbance
//! acceleration, `d_W`, `d_U`, `d_V` ([`super::offset_free`]; X and Y
//! predict from the measured pitch and roll angles and the applied thrust),
//! held over the horizon as its stage parameter, and shifts its input
//! reference by the input that cancels it at hover (`-m d_W`, the tilt of
//! [`super::offset_free::tilt_shift`]); the attitude agents are unchanged.

use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::thread::JoinHandle;
use std::time::Duration;

use dnmpc_generated::{pitch_agent, roll_agent, x_agent, y_agent, z_agent};

use super::common::{fill_reference, worst, AgentSolve, MpcAgent, MpcSetup, Predictor, N};
use super::offset_free::{thrust_shift, tilt_shift, DisturbanceEstimate};
use crate::controller::{ControlOutput, Controller, SolveInfo, SolveStatus};
use crate::error::Result;
use crate::scenario::{RefSample, Reference};
use crate::settings::Settings;
use crate::state::{State, P, PHI, Q, THETA, U, V, W, X, Y, Z};

/// The Z agent (16a)-(16b).
pub type ZAgentMpc = MpcAgent<
    dnmpc_generated::z_agent::Solver,
    dnmpc_generated::z_agent_rk4::Solver,
    { dnmpc_generated::z_agent::NX },
    { dnmpc_generated::z_agent::NU },
    { dnmpc_generated::z_agent::NY },
    { dnmpc_generated::z_agent::NSP },
    { dnmpc_generated::z_agent::NSB },
    { dnmpc_generated::z_agent::NIC },
>;
/// The X agent (16c)-(16d).
pub type XAgentMpc = MpcAgent<
    dnmpc_generated::x_agent::Solver,
    dnmpc_generated::x_agent_rk4::Solver,
    { dnmpc_generated::x_agent::NX },
    { dnmpc_generated::x_agent::NU },
    { dnmpc_generated::x_agent::NY },
    { dnmpc_generated::x_agent::NSP },
    { dnmpc_generated::x_agent::NSB },
    { dnmpc_generated::x_agent::NIC },
>;
/// The Y agent (16e)-(16f).
pub type YAgentMpc = MpcAgent<
    dnmpc_generated::y_agent::Solver,
    dnmpc_generated::y_agent_rk4::Solver,
    { dnmpc_generated::y_agent::NX },
    { dnmpc_generated::y_agent::NU },
    { dnmpc_generated::y_agent::NY },
    { dnmpc_generated::y_agent::NSP },
    { dnmpc_generated::y_agent::NSB },
    { dnmpc_generated::y_agent::NIC },
>;
/// The roll agent (16g)-(16h).
pub type RollAgentMpc = MpcAgent<
    dnmpc_generated::roll_agent::Solver,
    dnmpc_generated::roll_agent_rk4::Solver,
    { dnmpc_generated::roll_agent::NX },
    { dnmpc_generated::roll_agent::NU },
    { dnmpc_generated::roll_agent::NY },
    { dnmpc_generated::roll_agent::NSP },
    { dnmpc_generated::roll_agent::NSB },
    { dnmpc_generated::roll_agent::NIC },
>;
/// The pitch agent (16i)-(16j).
pub type PitchAgentMpc = MpcAgent<
    dnmpc_generated::pitch_agent::Solver,
    dnmpc_generated::pitch_agent_rk4::Solver,
    { dnmpc_generated::pitch_agent::NX },
    { dnmpc_generated::pitch_agent::NU },
    { dnmpc_generated::pitch_agent::NY },
    { dnmpc_generated::pitch_agent::NSP },
    { dnmpc_generated::pitch_agent::NSB },
    { dnmpc_generated::pitch_agent::NIC },
>;

/// A plan of one scalar input over the horizon.
type Plan1 = [[f64; 1]; N];
/// A scalar reference over the horizon, stages `0..=N`.
type Ref1 = [[f64; 1]; N + 1];
/// X's and Y's stage parameters over the horizon: Z's thrust plan and the
/// disturbance estimate.
type Stage2 = [[f64; 2]; N];
/// The disturbance estimate of a two-state agent with `NSP` stage parameters.
type Estimate<const NSP: usize> = DisturbanceEstimate<2, 1, NSP, 1>;
/// The Y agent's prediction model.
type YPredictor = Predictor<
    dnmpc_generated::y_agent::Solver,
    dnmpc_generated::y_agent_rk4::Solver,
    2,
    1,
    1,
    { dnmpc_generated::y_agent::NSP },
    0,
    0,
>;

/// Work for the agents of the second thread (Y, then roll). Sent by value
/// through a bounded channel: no allocation per step.
#[allow(clippy::large_enum_variant)]
enum Job {
    /// Solve Y from `(y, V)` with the reference, its stage parameters and,
    /// under offset-free tracking, its input reference.
    Y([f64; 2], Ref1, Stage2, Option<[f64; 1]>),
    /// Solve roll from `(phi, P)` with Y's roll plan as reference.
    Roll([f64; 2], Ref1),
    /// Forget the warm starts.
    Reset,
}

/// The answer to a [`Job`]: the solve and the agent's plan.
type Reply = (AgentSolve, Plan1);

/// The Y and roll agents, wherever they run.
struct Side {
    y: Box<YAgentMpc>,
    roll: Box<RollAgentMpc>,
}

impl Side {
    fn run(&mut self, job: &Job) -> Reply {
        match job {
            Job::Y(x0, r, t, u_ref) => {
                if let Some(u_ref) = u_ref {
                    self.y.set_input_reference(*u_ref);
                }
                let s = self.y.solve(x0, r, t);
                (s, *self.y.plan())
            }
            Job::Roll(x0, r) => {
                let s = self.roll.solve(x0, r, &[[]; N]);
                (s, *self.roll.plan())
            }
            Job::Reset => {
                self.y.reset();
                self.roll.reset();
                (AgentSolve::default(), [[0.0]; N])
            }
        }
    }
}

/// The persistent worker thread running a [`Side`].
struct Worker {
    jobs: Option<SyncSender<Job>>,
    replies: Receiver<Reply>,
    handle: Option<JoinHandle<()>>,
}

impl Worker {
    /// Starts the worker thread owning `side`.
    fn spawn(mut side: Side) -> std::io::Result<Worker> {
        let (job_tx, job_rx) = sync_channel::<Job>(1);
        let (reply_tx, reply_rx) = sync_channel::<Reply>(1);
        let handle = std::thread::Builder::new()
            .name("dnmpc-agents".into())
            .spawn(move || {
                while let Ok(job) = job_rx.recv() {
                    if reply_tx.send(side.run(&job)).is_err() {
                        return;
                    }
                }
            })?;
        // The first blocking receive of a thread allocates the channel's
        // wait context and its waiter list, once: block here, at set-up, so
        // that no later step's first wait for the worker allocates.
        let _ = reply_rx.recv_timeout(std::time::Duration::from_millis(1));
        Ok(Worker {
            jobs: Some(job_tx),
            replies: reply_rx,
            handle: Some(handle),
        })
    }

    /// Hands `job` to the worker.
    fn send(&self, job: Job) -> bool {
        self.jobs.as_ref().is_some_and(|tx| tx.send(job).is_ok())
    }

    /// Waits for the worker's answer.
    fn receive(&self) -> Option<Reply> {
        self.replies.recv().ok()
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        // closing the job channel ends the worker's loop
        self.jobs = None;
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// Where the Y and roll agents run.
enum SideRunner {
    /// On the caller's thread, after X and pitch.
    Local(Side),
    /// On the persistent worker thread, beside X and pitch.
    Thread(Worker),
}

/// The DNMPC controller (`--controller dnmpc`).
pub struct Dnmpc {
    setup: MpcSetup,
    z: Box<ZAgentMpc>,
    x: Box<XAgentMpc>,
    pitch: Box<PitchAgentMpc>,
    side: SideRunner,
    /// The last plans of Y and roll (the fallback if the worker is lost).
    y_plan: Plan1,
    roll_plan: Plan1,
    preview: [RefSample; N + 1],
    /// Offset-free tracking: Z's, X's and Y's disturbance estimates, Y's
    /// prediction model (Y runs on the worker), the model's mass, gravity
    /// and thrust reference.
    dz: Estimate<{ z_agent::NSP }>,
    dx: Estimate<{ x_agent::NSP }>,
    dy: Estimate<{ y_agent::NSP }>,
    y_predictor: YPredictor,
    m: f64,
    g: f64,
    t_ref: f64,
}

impl Dnmpc {
    /// DNMPC configured from `[dnmpc]`, `[mpc]`, `[constraints]` and the
    /// quadrotor's parameters.
    pub fn new(s: &Settings) -> Result<Dnmpc> {
        MpcSetup::reject_per_rotor(s, "dnmpc")?;
        let setup = MpcSetup::new(s)?;
        let q = &s.quadrotor;
        let d = &s.dnmpc;
        let (t_min, t_max) = setup.thrust_bounds();
        let m_max = setup.moment_max();
        let zp = z_agent::Params {
            g: q.g,
            m: q.m,
            Az: q.az,
            ts: setup.ts,
            q_z: d.z[0],
            p_z: d.z[1],
            r_T: d.z[2],
            T_ref: setup.t_ref,
            T_min: t_min,
            T_max: t_max,
        };
        let xp = x_agent::Params {
            m: q.m,
            Ax: q.ax,
            ts: setup.ts,
            q_x: d.x[0],
            p_x: d.x[1],
            r_theta: d.x[2],
            theta_max: setup.tilt_max,
        };
        let yp = y_agent::Params {
            m: q.m,
            Ay: q.ay,
            ts: setup.ts,
            q_y: d.y[0],
            p_y: d.y[1],
            r_phi: d.y[2],
            phi_max: setup.tilt_max,
        };
        let rp = roll_agent::Params {
            Ixx: q.ixx,
            Ar: q.ar,
            ts: setup.ts,
            q_phi: d.roll[0],
            p_phi: d.roll[1],
            r_M: d.roll[2],
            M_max: m_max,
            tilt_max: setup.tilt_max,
            c1: setup.c1,
            c2: setup.c2,
        };
        let pp = pitch_agent::Params {
            Iyy: q.iyy,
            Ar: q.ar,
            ts: setup.ts,
            q_theta: d.pitch[0],
            p_theta: d.pitch[1],
            r_M: d.pitch[2],
            M_max: m_max,
            tilt_max: setup.tilt_max,
            c1: setup.c1,
            c2: setup.c2,
        };
        let hover_t = setup.derived.hover_thrust;
        let (z, x, y, roll, pitch) = (
            ZAgentMpc::new(zp, &setup, [hover_t]),
            XAgentMpc::new(xp, &setup, [0.0]),
            YAgentMpc::new(yp, &setup, [0.0]),
            RollAgentMpc::new(rp, &setup, [0.0]),
            PitchAgentMpc::new(pp, &setup, [0.0]),
        );
        let y_predictor = y.predictor().clone();
        let side = Side { y, roll };
        let side = if d.threads {
            SideRunner::Thread(Worker::spawn(side).map_err(|e| {
                crate::error::Error::invalid(
                    "dnmpc.threads",
                    format!("cannot start the worker thread ({e}); set dnmpc.threads = false"),
                )
            })?)
        } else {
            SideRunner::Local(side)
        };
        Ok(Dnmpc {
            setup,
            z,
            x,
            pitch,
            side,
            y_plan: [[0.0]; N],
            roll_plan: [[0.0]; N],
            preview: [RefSample::default(); N + 1],
            dz: DisturbanceEstimate::new(&setup, [1]),
            dx: DisturbanceEstimate::new(&setup, [1]),
            dy: DisturbanceEstimate::new(&setup, [1]),
            y_predictor,
            m: q.m,
            g: q.g,
            t_ref: setup.t_ref,
        })
    }

    /// Whether Y and roll run on the worker thread.
    pub fn threaded(&self) -> bool {
        matches!(self.side, SideRunner::Thread(_))
    }

    /// Runs `job` for Y or roll beside `local` (X or pitch): on the worker
    /// while `local` runs here, or after it.
    fn beside<T>(&mut self, job: Job, local: impl FnOnce(&mut Self) -> T) -> (T, Reply) {
        match &self.side {
            SideRunner::Thread(w) => {
                let sent = w.send(job);
                let out = local(self);
                let reply = match (&self.side, sent) {
                    (SideRunner::Thread(w), true) => w.receive(),
                    _ => None,
                };
                (out, reply.unwrap_or_else(lost_worker))
            }
            SideRunner::Local(_) => {
                let out = local(self);
                let reply = match &mut self.side {
                    SideRunner::Local(side) => side.run(&job),
                    SideRunner::Thread(_) => lost_worker(),
                };
                (out, reply)
            }
        }
    }
}

/// The reply standing in for a worker that died (a panic in a solver): a
/// numerical error; the caller keeps the previous plan.
fn lost_worker() -> Reply {
    (
        AgentSolve {
            time: Duration::ZERO,
            iterations: 0,
            status: SolveStatus::NumericalError,
        },
        [[f64::NAN]; N],
    )
}

/// `r_k = plan_min(k, N-1)`, `k = 0..=N`: the angle planned over
/// `[t_k, t_k+1)`, the last one held at the terminal stage.
fn plan_as_reference(plan: &Plan1) -> Ref1 {
    let mut r = [[0.0]; N + 1];
    fill_reference(&mut r, |k| plan[k.min(N - 1)]);
    r
}

/// Keeps `plan` if it is finite, else the previous one shifted by a stage.
fn accept(previous: &mut Plan1, plan: &Plan1) {
    if plan.iter().all(|u| u[0].is_finite()) {
        *previous = *plan;
    } else {
        let last = previous[N - 1];
        previous.copy_within(1.., 0);
        previous[N - 1] = last;
    }
}

impl Controller for Dnmpc {
    fn name(&self) -> &str {
        "dnmpc"
    }

    fn period(&self) -> f64 {
        self.setup.ts
    }

    fn reset(&mut self, _t0: f64, _state: &State) {
        self.z.reset();
        self.x.reset();
        self.pitch.reset();
        match &mut self.side {
            SideRunner::Local(side) => {
                side.run(&Job::Reset);
            }
            SideRunner::Thread(w) => {
                if w.send(Job::Reset) {
                    let _ = w.receive();
                }
            }
        }
        self.y_plan = [[0.0]; N];
        self.roll_plan = [[0.0]; N];
        self.dz.reset();
        self.dx.reset();
        self.dy.reset();
    }

    fn step(&mut self, t: f64, s: &State, reference: &dyn Reference) -> ControlOutput {
        reference.preview(t, self.setup.ts, &mut self.preview);
        let mut r = [[0.0]; N + 1];

        // offset-free tracking: each translational agent's estimate
        let (xz, xx, xy) = ([s[Z], s[W]], [s[X], s[U]], [s[Y], s[V]]);
        let (z, x) = (&self.z, &self.x);
        self.dz.correct(&xz, |a, b, c| z.predictor().step(a, b, c));
        self.dx.correct(&xx, |a, b, c| x.predictor().step(a, b, c));
        let yp = &self.y_predictor;
        self.dy.correct(&xy, |a, b, c| yp.step(a, b, c));
        let ([d_w], [d_u], [d_v]) = (self.dz.estimate(), self.dx.estimate(), self.dy.estimate());
        let mut y_ref = None;
        if self.dz.is_on() {
            let tilt = self.setup.tilt_max;
            self.z
                .set_input_reference([self.t_ref + thrust_shift(self.m, d_w)]);
            self.x
                .set_input_reference([tilt_shift(self.m, self.g, d_w, d_u, tilt)]);
            y_ref = Some([-tilt_shift(self.m, self.g, d_w, d_v, tilt)]);
        }

        // 1. Z: its thrust plan is X's and Y's stage parameter
        fill_reference(&mut r, |k| [self.preview[k].position[2]]);
        let sz = self.z.solve(&xz, &r, &[[d_w]; N]);
        let thrust_plan = *self.z.plan();
        let x_stage: Stage2 = std::array::from_fn(|k| [thrust_plan[k][0], d_u]);
        let y_stage: Stage2 = std::array::from_fn(|k| [thrust_plan[k][0], d_v]);

        // 2. X here, Y beside it
        let mut rx = [[0.0]; N + 1];
        let mut ry = [[0.0]; N + 1];
        fill_reference(&mut rx, |k| [self.preview[k].position[0]]);
        fill_reference(&mut ry, |k| [self.preview[k].position[1]]);
        let (sx, (sy, y_plan)) = self.beside(Job::Y(xy, ry, y_stage, y_ref), |c| {
            c.x.solve(&xx, &rx, &x_stage)
        });
        accept(&mut self.y_plan, &y_plan);
        let theta_ref = plan_as_reference(self.x.plan());
        let phi_ref = plan_as_reference(&self.y_plan);

        // 3. pitch here, roll beside it
        let (sp, (sr, roll_plan)) = self.beside(Job::Roll([s[PHI], s[P]], phi_ref), |c| {
            c.pitch.solve(&[s[THETA], s[Q]], &theta_ref, &[[]; N])
        });
        accept(&mut self.roll_plan, &roll_plan);

        let wrench = self.setup.derived.clamp_to_box([
            thrust_plan[0][0],
            self.roll_plan[0][0],
            self.pitch.plan()[0][0],
            0.0,
        ]);
        self.dz.record(xz, [wrench[0]], [d_w]);
        self.dx.record(xx, [s[THETA]], [wrench[0], d_u]);
        self.dy.record(xy, [s[PHI]], [wrench[0], d_v]);
        let time = sz.time + sx.time + sy.time + sp.time + sr.time;
        let critical_path = sz.time + sx.time.max(sy.time) + sp.time.max(sr.time);
        let status = [sx.status, sy.status, sp.status, sr.status]
            .into_iter()
            .fold(sz.status, worst);
        ControlOutput {
            wrench,
            solve: Some(SolveInfo {
                time,
                critical_path,
                iterations: sz.iterations
                    + sx.iterations
                    + sy.iterations
                    + sp.iterations
                    + sr.iterations,
                status,
            }),
        }
    }
}
