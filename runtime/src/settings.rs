//! Settings: every value of SPEC.md, with the paper's defaults, settable from
//! a TOML file and from `--set key=value` (dotted keys).
//!
//! # Adding a section
//! 1. Write a `#[derive(Serialize, Deserialize)] #[serde(deny_unknown_fields,
//!    default)]` struct with a `Default` impl holding the paper's values.
//! 2. Add it as a field of [`Settings`].
//! 3. Add one line per field to [`FIELD_DOCS`] (unit, meaning, equation);
//!    a test fails if a field has no comment.
//! 4. Add range checks to [`Settings::validate`].
//!
//! Configuration layers, last wins: defaults, then `--config FILE`, then each
//! `--set key=value` in order. Unknown keys are errors at every layer.

use std::path::Path;

use serde::{Deserialize, Serialize};
use toml::Value;

use crate::error::{Error, Result};

/// Longest scenario accepted (s): one hour of simulated flight.
pub const MAX_DURATION: f64 = 3600.0;

/// The complete configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Settings {
    /// Table 1 parameters of the quadrotor.
    pub quadrotor: Quadrotor,
    /// Plant simulation options.
    pub plant: Plant,
    /// Input set and tilt bound, shared by every configuration.
    pub constraints: Constraints,
    /// Settings common to every MPC configuration.
    pub mpc: Mpc,
    /// The attitude PID (inner loop of MPC-PID and of the PID baseline).
    pub attitude_pid: AttitudePidGains,
    /// The cascaded-PID baseline.
    pub pid: PidBaseline,
    /// The scenarios.
    pub scenario: Scenarios,
    /// Simulation-loop options.
    pub sim: Sim,
    /// CNMPC-F: the centralised MPC on the full model (4) (Table 2).
    pub cnmpc_f: CnmpcFSettings,
    /// CNMPC-R: the centralised MPC on the reduced model (15) (Table 2).
    pub cnmpc_r: CnmpcRSettings,
    /// DNMPC: the five agents of (16) (Table 2, Figure 3).
    pub dnmpc: DnmpcSettings,
    /// MPC-PID: the MPC on the translational rows of (15) over the attitude PID.
    pub mpc_pid: MpcPidSettings,
}

/// Table 1 of the paper, plus the thrust-to-weight ratio that fixes `w_max`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Quadrotor {
    /// Gravity `g` (m/s^2).
    pub g: f64,
    /// Mass `m` (kg).
    pub m: f64,
    /// Arm length `l` (m).
    pub l: f64,
    /// Linear drag `Ax` (N s/m).
    pub ax: f64,
    /// Linear drag `Ay` (N s/m).
    pub ay: f64,
    /// Linear drag `Az` (N s/m).
    pub az: f64,
    /// Rotational drag `Ar` (N m s/rad).
    pub ar: f64,
    /// Rotor inertia `Jr` (kg m^2).
    pub jr: f64,
    /// Inertia `Ixx` (kg m^2).
    pub ixx: f64,
    /// Inertia `Iyy` (kg m^2).
    pub iyy: f64,
    /// Inertia `Izz` (kg m^2).
    pub izz: f64,
    /// Air density `rho` (kg/m^3).
    pub rho: f64,
    /// Propeller radius `r` (m); disc area `A = pi r^2`.
    pub r: f64,
    /// Thrust coefficient `CT`.
    pub ct: f64,
    /// Torque coefficient `CP`.
    pub cp: f64,
    /// Thrust-to-weight ratio at `w_max` (not printed; SPEC default 2).
    pub thrust_to_weight: f64,
}

impl Default for Quadrotor {
    fn default() -> Self {
        Quadrotor {
            g: 9.806,
            m: 0.65,
            l: 0.232,
            ax: 10e-15,
            ay: 10e-15,
            az: 10e-15,
            ar: 10e-15,
            jr: 4e-4,
            ixx: 7.5e-3,
            iyy: 7.5e-3,
            izz: 1.3e-2,
            rho: 1.293,
            r: 0.15,
            ct: 0.055,
            cp: 0.024,
            thrust_to_weight: 2.0,
        }
    }
}

/// Sign of the gyroscopic term in the Q row of (4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum GyroscopicSign {
    /// The standard rigid-body form: `-Jr wT Q` in the P row, `+Jr wT P` in
    /// the Q row (SPEC default).
    #[default]
    Standard,
    /// As printed in (4): a minus in both rows.
    Printed,
}

/// Plant simulation options.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Plant {
    /// RK4 integration step (s).
    pub dt: f64,
    /// Gyroscopic sign reading of (4).
    pub gyroscopic_sign: GyroscopicSign,
}

impl Default for Plant {
    fn default() -> Self {
        Plant {
            dt: 0.001,
            gyroscopic_sign: GyroscopicSign::Standard,
        }
    }
}

/// Which input set the controllers respect (SPEC "Actuators and allocation").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum InputSetKind {
    /// A box that maps entirely into `0 <= w_i <= w_max` (default).
    #[default]
    RotorFeasible,
    /// The literal box `0 <= T <= 4 b w_max^2`, `|Mphi|,|Mtheta| <= l b w_max^2`,
    /// `|Mpsi| <= 2 d w_max^2`.
    Literal,
    /// The exact per-rotor set `0 <= w_i^2 <= w_max^2` (linear in the wrench);
    /// its bounding box is the literal box.
    PerRotor,
}

/// Input set and tilt bound, the same for every configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Constraints {
    /// The input set.
    pub input_set: InputSetKind,
    /// Rotor-feasible box: lower thrust as a fraction of `4 b w_max^2`.
    pub thrust_min_fraction: f64,
    /// Rotor-feasible box: upper thrust as a fraction of `4 b w_max^2`.
    pub thrust_max_fraction: f64,
    /// Rotor-feasible box: roll/pitch moment bound as a fraction of `l b w_max^2`.
    pub roll_pitch_moment_fraction: f64,
    /// Rotor-feasible box: yaw moment bound as a fraction of `d w_max^2`.
    pub yaw_moment_fraction: f64,
    /// Tilt bound `|phi|, |theta| <= max_tilt` (rad).
    pub max_tilt: f64,
    /// Linear penalty `c1` of the soft tilt bound.
    pub slack_c1: f64,
    /// Quadratic penalty `c2` of the soft tilt bound.
    pub slack_c2: f64,
    /// Where the tilt is a state of an MPC (CNMPC-F, CNMPC-R, roll and pitch
    /// agents): soft (slack with penalty `c1 s + c2 s^2`) or hard bound.
    pub tilt_bound: TiltBound,
}

/// Soft or hard tilt bound on the MPCs whose state holds the angles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum TiltBound {
    /// A slack `s_k >= 0` with penalty `c1 s_k + c2 s_k^2` (SPEC default).
    #[default]
    Soft,
    /// A hard state bound (may make the OCP infeasible after an overshoot).
    Hard,
}

impl Default for Constraints {
    fn default() -> Self {
        Constraints {
            input_set: InputSetKind::RotorFeasible,
            thrust_min_fraction: 0.25,
            thrust_max_fraction: 0.75,
            roll_pitch_moment_fraction: 0.4,
            yaw_moment_fraction: 0.2,
            max_tilt: 0.2618,
            slack_c1: 1e4,
            slack_c2: 1e4,
            tilt_bound: TiltBound::Soft,
        }
    }
}

/// Settings common to every MPC configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Mpc {
    /// Prediction horizon `N` (stages).
    pub horizon: u32,
    /// Sampling time `Ts` (s).
    pub ts: f64,
    /// Form of the input term of the cost (13).
    pub cost: CostForm,
    /// Discretisation of the prediction models.
    pub discretization: Discretization,
    /// Converged or real-time (one SQP iteration) solves.
    pub solver_mode: SolverMode,
    /// First stage `k` of the state (tilt) bounds; 0 = the generated
    /// model's `FIRST_BOUNDED_STAGE` (2 under forward Euler, 1 under RK4).
    pub tilt_first_stage: u32,
}

impl Default for Mpc {
    fn default() -> Self {
        Mpc {
            horizon: 40,
            ts: 0.05,
            cost: CostForm::Paper,
            discretization: Discretization::Euler,
            solver_mode: SolverMode::Converged,
            tilt_first_stage: 0,
        }
    }
}

/// The input term of the cost (13).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum CostForm {
    /// `||u_k||^2_R`, the absolute input as the paper penalises it
    /// (`u_ref = 0`).
    #[default]
    Paper,
    /// `||u_k - u_ref||^2_R` with `u_ref` the hover thrust `m g` for `T`
    /// (0 for moments and angles).
    Deviation,
}

/// Discretisation of the prediction models (SPEC "Discretisation").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Discretization {
    /// Forward Euler, as (15)/(16) are printed (default).
    #[default]
    Euler,
    /// One RK4 step under zero-order hold: the generated `<model>_rk4`
    /// solvers (`generated/models/*_rk4.ocp`).
    Rk4,
}

/// How far each MPC solve iterates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SolverMode {
    /// SQP to KKT residuals below 1e-8 (default).
    #[default]
    Converged,
    /// One SQP iteration per solve (real-time iteration).
    RealTime,
}

/// Sign convention of the gyroscopic term in CNMPC-F's prediction model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum GyroscopicModel {
    /// The plant's reading, `plant.gyroscopic_sign` (default).
    #[default]
    Plant,
    /// `-Jr wT Q` in the P row, `+Jr wT P` in the Q row.
    Standard,
    /// As printed in (4): a minus in both rows.
    Printed,
}

/// CNMPC-F's weights (Table 2, our reading) and options.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CnmpcFSettings {
    /// Stage weights `Q` on `(x, y, z)`, cost (13).
    pub q: [f64; 3],
    /// Terminal weights `P` on `(x, y, z)`.
    pub p: [f64; 3],
    /// Input weights `R` on `(T, Mphi, Mtheta, Mpsi)`.
    pub r: [f64; 4],
    /// Yaw weight on `psi` in `Q` and `P` (0 as printed: no yaw control).
    pub q_psi: f64,
    /// Sign convention of the gyroscopic term of the prediction model.
    pub gyroscopic_sign: GyroscopicModel,
}

impl Default for CnmpcFSettings {
    fn default() -> Self {
        CnmpcFSettings {
            q: [15.0, 15.0, 150.0],
            p: [15.0, 15.0, 150.0],
            r: [0.5, 8.0, 8.0, 0.01],
            q_psi: 0.0,
            gyroscopic_sign: GyroscopicModel::Plant,
        }
    }
}

/// CNMPC-R's weights (Table 2, our reading).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CnmpcRSettings {
    /// Stage weights `Q` on `(x, y, z)`, cost (13).
    pub q: [f64; 3],
    /// Terminal weights `P` on `(x, y, z)`.
    pub p: [f64; 3],
    /// Input weights `R` on `(T, Mphi, Mtheta)`.
    pub r: [f64; 3],
}

impl Default for CnmpcRSettings {
    fn default() -> Self {
        CnmpcRSettings {
            q: [5.0, 5.0, 80.0],
            p: [5.0, 5.0, 80.0],
            r: [0.1, 7.0, 7.0],
        }
    }
}

/// DNMPC's agent weights (Table 2, our reading) and threading.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DnmpcSettings {
    /// Z agent (16a)-(16b): `[Q, P, R]` on `z` and `T`.
    pub z: [f64; 3],
    /// X agent (16c)-(16d): `[Q, P, R]` on `x` and `theta`.
    pub x: [f64; 3],
    /// Y agent (16e)-(16f): `[Q, P, R]` on `y` and `phi`.
    pub y: [f64; 3],
    /// Roll agent (16g)-(16h): `[Q, P, R]` on `phi` and `Mphi`.
    pub roll: [f64; 3],
    /// Pitch agent (16i)-(16j): `[Q, P, R]` on `theta` and `Mtheta`.
    pub pitch: [f64; 3],
    /// Run Y and roll on a second, persistent worker thread while X and
    /// pitch run on the caller's (bit-identical results).
    pub threads: bool,
}

impl Default for DnmpcSettings {
    fn default() -> Self {
        DnmpcSettings {
            z: [10.0, 10.0, 0.09],
            x: [35.0, 35.0, 50.0],
            y: [35.0, 35.0, 50.0],
            roll: [200.0, 200.0, 20.0],
            pitch: [200.0, 200.0, 20.0],
            threads: true,
        }
    }
}

/// Which attitude-PID gains MPC-PID flies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum PidGainsChoice {
    /// The `[attitude_pid]` section (default 400, 0.1, 36).
    #[default]
    Tuned,
    /// The paper's printed 25, 0.1, 15 (unstable in this cascade, SPEC).
    Printed,
}

/// MPC-PID's weights (Table 2, our reading) and its attitude PID.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MpcPidSettings {
    /// Stage weights `Q` on `(x, y, z)`, cost (13).
    pub q: [f64; 3],
    /// Terminal weights `P` on `(x, y, z)`.
    pub p: [f64; 3],
    /// Input weights `R` on `(T, phi_d, theta_d)`.
    pub r: [f64; 3],
    /// Attitude PID gains: `tuned` (`[attitude_pid]`) or `printed`.
    pub pid_gains: PidGainsChoice,
}

impl Default for MpcPidSettings {
    fn default() -> Self {
        MpcPidSettings {
            q: [10.0, 10.0, 10.0],
            p: [10.0, 10.0, 10.0],
            r: [0.09, 0.09, 0.09],
            pid_gains: PidGainsChoice::Tuned,
        }
    }
}

/// Gains of the attitude PID `M = I (KP e + KI int(e) + KD de/dt)`, derivative
/// on the measured rate. The paper prints `KP = 25, KI = 0.1, KD = 15`
/// ([`AttitudePidGains::PRINTED`]), which is unstable in this cascade (SPEC).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AttitudePidGains {
    /// Proportional gain (1/s^2).
    pub kp: f64,
    /// Integral gain (1/s^3).
    pub ki: f64,
    /// Derivative gain (1/s).
    pub kd: f64,
    /// Period of the attitude loop (s).
    pub period: f64,
}

impl AttitudePidGains {
    /// The gains as printed in the paper (unstable in this cascade).
    pub const PRINTED: AttitudePidGains = AttitudePidGains {
        kp: 25.0,
        ki: 0.1,
        kd: 15.0,
        period: 0.01,
    };
}

impl Default for AttitudePidGains {
    fn default() -> Self {
        AttitudePidGains {
            kp: 400.0,
            ki: 0.1,
            kd: 36.0,
            period: 0.01,
        }
    }
}

/// The cascaded-PID baseline: position -> velocity -> acceleration ->
/// attitude -> moments, as PX4 and the Crazyflie fly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PidBaseline {
    /// Period of the position/velocity (outer) loop (s); a multiple of
    /// `attitude_pid.period`.
    pub position_period: f64,
    /// Horizontal position gain (1/s).
    pub pos_kp_xy: f64,
    /// Horizontal velocity gain (1/s).
    pub vel_kp_xy: f64,
    /// Horizontal velocity integral gain (1/s^2).
    pub vel_ki_xy: f64,
    /// Horizontal velocity setpoint limit (m/s).
    pub vel_max_xy: f64,
    /// Vertical position gain (1/s).
    pub pos_kp_z: f64,
    /// Vertical velocity gain (1/s).
    pub vel_kp_z: f64,
    /// Vertical velocity integral gain (1/s^2).
    pub vel_ki_z: f64,
    /// Vertical velocity setpoint limit (m/s).
    pub vel_max_z: f64,
    /// Limit of each velocity integrator's contribution (m/s^2).
    pub integral_limit: f64,
    /// Tilt command limit (rad); at most `constraints.max_tilt`.
    pub max_tilt_command: f64,
    /// Yaw angle gain (1/s^2); `Mpsi = Izz (kp e - kd R)`.
    pub yaw_kp: f64,
    /// Yaw rate gain (1/s).
    pub yaw_kd: f64,
    /// Use the reference's velocity and acceleration as feed-forward.
    pub feedforward: bool,
}

impl Default for PidBaseline {
    fn default() -> Self {
        PidBaseline {
            position_period: 0.05,
            pos_kp_xy: 1.0,
            vel_kp_xy: 3.0,
            // the paper plant has no disturbance to reject (drag ~ 0): the
            // horizontal integrator is off, as it only winds up while the
            // tilt command saturates
            vel_ki_xy: 0.0,
            vel_max_xy: 3.0,
            pos_kp_z: 2.0,
            vel_kp_z: 4.0,
            vel_ki_z: 0.2,
            vel_max_z: 3.0,
            integral_limit: 2.0,
            max_tilt_command: 0.25,
            yaw_kp: 16.0,
            yaw_kd: 8.0,
            feedforward: true,
        }
    }
}

/// Scenario parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Scenarios {
    /// The step in x.
    pub step: StepScenario,
    /// The infinity shape.
    pub infinity: InfinityScenario,
    /// The multiple short rectangles.
    pub rectangles: RectanglesScenario,
    /// A user trajectory file.
    pub trajectory: TrajectoryScenario,
}

/// The 5 m step in x (Table 3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StepScenario {
    /// Duration (s).
    pub duration: f64,
    /// Initial position, at rest (m).
    pub start: [f64; 3],
    /// Reference position from t = 0 (m).
    pub target: [f64; 3],
}

impl Default for StepScenario {
    fn default() -> Self {
        StepScenario {
            duration: 10.0,
            start: [0.0, 0.0, 4.0],
            target: [5.0, 0.0, 4.0],
        }
    }
}

/// The infinity shape `x = ax sin(2 pi t / period)`, `y = ay sin(4 pi t / period)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InfinityScenario {
    /// Duration (s).
    pub duration: f64,
    /// Initial position, at rest (m).
    pub start: [f64; 3],
    /// Amplitude in x (m).
    pub ax: f64,
    /// Amplitude in y (m).
    pub ay: f64,
    /// Period of one figure eight (s).
    pub period: f64,
    /// Altitude reference (m).
    pub z: f64,
}

impl Default for InfinityScenario {
    fn default() -> Self {
        InfinityScenario {
            duration: 40.0,
            start: [0.0, 0.0, 0.0],
            ax: 4.0,
            ay: 2.0,
            period: 20.0,
            z: 4.0,
        }
    }
}

/// Rectangles side by side along +x, each visited counter-clockwise from its
/// lower-left corner, each corner held `duration / (4 count)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RectanglesScenario {
    /// Duration (s).
    pub duration: f64,
    /// Initial position, at rest (m).
    pub start: [f64; 3],
    /// Width of one rectangle along x (m).
    pub width: f64,
    /// Height of one rectangle along y (m).
    pub height: f64,
    /// Number of rectangles.
    pub count: u32,
    /// Altitude reference (m).
    pub z: f64,
}

impl Default for RectanglesScenario {
    fn default() -> Self {
        RectanglesScenario {
            duration: 26.0,
            start: [0.0, 0.0, 0.0],
            width: 2.0,
            height: 1.0,
            count: 3,
            z: 4.0,
        }
    }
}

/// A user trajectory: CSV with header `t,x,y,z` and optional `psi`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct TrajectoryScenario {
    /// Path of the CSV file (empty: none).
    pub file: String,
    /// Duration (s); 0 means up to the file's last time.
    pub duration: f64,
}

/// Simulation-loop options.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sim {
    /// The run counts as diverged (and stops) when the position error
    /// exceeds this (m) or the state is not finite.
    pub divergence_distance: f64,
    /// Settling-time threshold of `stepinfo` (fraction).
    pub settling_threshold: f64,
}

impl Default for Sim {
    fn default() -> Self {
        Sim {
            divergence_distance: 100.0,
            settling_threshold: 0.02,
        }
    }
}

/// One comment per leaf key of [`Settings`] for `dnmpc config --print`:
/// (dotted key, comment with unit, meaning and equation).
pub const FIELD_DOCS: &[(&str, &str)] = &[
    ("quadrotor", "Quadrotor parameters, Table 1 of the paper (SI units)."),
    ("quadrotor.g", "gravity g (m/s^2), eq. (4)"),
    ("quadrotor.m", "mass m (kg), eq. (4); > 0"),
    ("quadrotor.l", "arm length l, centre of mass to rotor axis (m), eq. (5)"),
    ("quadrotor.ax", "linear drag Ax (N s/m), eq. (4); printed 10e-15"),
    ("quadrotor.ay", "linear drag Ay (N s/m), eq. (4); printed 10e-15"),
    ("quadrotor.az", "linear drag Az (N s/m), eq. (4); printed 10e-15"),
    ("quadrotor.ar", "rotational drag Ar (N m s/rad), eq. (4); printed 10e-15"),
    ("quadrotor.jr", "rotor inertia Jr (kg m^2), gyroscopic term of eq. (4)"),
    ("quadrotor.ixx", "inertia Ixx (kg m^2), eq. (4)"),
    ("quadrotor.iyy", "inertia Iyy (kg m^2), eq. (4)"),
    ("quadrotor.izz", "inertia Izz (kg m^2), eq. (4)"),
    ("quadrotor.rho", "air density rho (kg/m^3); b = CT rho A r^2, eq. (2)"),
    ("quadrotor.r", "propeller radius r (m); disc area A = pi r^2"),
    ("quadrotor.ct", "thrust coefficient CT (-); b = CT rho A r^2 (N s^2)"),
    ("quadrotor.cp", "torque coefficient CP (-); d = CP rho A r^3 (N m s^2), eq. (3c)"),
    ("quadrotor.thrust_to_weight", "thrust-to-weight ratio at w_max (-); w_max = sqrt(ratio) w_hover (not printed; SPEC default 2)"),
    ("plant", "Plant simulation: full dynamics (4) with allocation (5)."),
    ("plant.dt", "RK4 integration step (s); rotor speeds held over each control interval"),
    ("plant.gyroscopic_sign", "gyroscopic term of (4): \"standard\" (-Jr wT Q in P row, +Jr wT P in Q row) or \"printed\" (minus in both)"),
    ("constraints", "Input set and tilt bound, the same for every configuration (section 4.2)."),
    ("constraints.input_set", "\"rotor-feasible\" (box inside 0 <= w_i <= w_max), \"literal\" (0..4 b w_max^2, l b w_max^2, 2 d w_max^2) or \"per-rotor\" (0 <= w_i^2 <= w_max^2 as linear constraints on the wrench; cnmpc-f and cnmpc-r only, their solver box the literal box widened by 5 %; dnmpc and mpc-pid refuse it)"),
    ("constraints.thrust_min_fraction", "rotor-feasible box: T_min as a fraction of 4 b w_max^2 (-)"),
    ("constraints.thrust_max_fraction", "rotor-feasible box: T_max as a fraction of 4 b w_max^2 (-)"),
    ("constraints.roll_pitch_moment_fraction", "rotor-feasible box: |Mphi|, |Mtheta| bound as a fraction of l b w_max^2 (-)"),
    ("constraints.yaw_moment_fraction", "rotor-feasible box: |Mpsi| bound as a fraction of d w_max^2 (-)"),
    ("constraints.max_tilt", "tilt bound |phi|, |theta| <= max_tilt (rad), validity range of model (15)"),
    ("constraints.slack_c1", "linear penalty c1 of the soft tilt bound (-)"),
    ("constraints.slack_c2", "quadratic penalty c2 of the soft tilt bound (-)"),
    ("mpc", "Common to every MPC configuration (section 5)."),
    ("mpc.horizon", "prediction horizon N (stages), cost (13); >= 1; the MPC controllers need the generated solvers' N = 40"),
    ("mpc.ts", "sampling time Ts (s); a multiple of plant.dt"),
    ("mpc.cost", "input term of cost (13): \"paper\" (||u||^2_R, u_ref = 0) or \"deviation\" (||u - u_ref||^2_R, u_ref = m g for T)"),
    ("mpc.discretization", "prediction models (4)/(15)/(16): \"euler\" (forward Euler, as printed) or \"rk4\" (one RK4 step under zero-order hold, the generated <model>_rk4 solvers; exact for the double-integrator agents)"),
    ("mpc.solver_mode", "\"converged\" (SQP to KKT residuals 1e-8) or \"real-time\" (one SQP iteration per solve)"),
    ("mpc.tilt_first_stage", "first stage k of the tilt state bounds (-); 0 = the generated default (2 under Euler: phi_1 does not depend on any input; 1 under RK4); <= N"),
    ("constraints.tilt_bound", "tilt bound where the angle is an MPC state (CNMPC-F, CNMPC-R, roll and pitch agents): \"soft\" (slack, penalty c1 s + c2 s^2) or \"hard\""),
    ("cnmpc_f", "CNMPC-F: centralised NMPC on the full model (4), inputs T, Mphi, Mtheta, Mpsi; cost (13), weights of Table 2 (our reading). wT of the gyroscopic term is held over the horizon at the value of the rotor speeds applied last step (the last command through the inverse allocation (5) and the plant's clipping)."),
    ("cnmpc_f.q", "stage weights Q on [x, y, z] (1/m^2), cost (13); >= 0"),
    ("cnmpc_f.p", "terminal weights P on [x, y, z] (1/m^2), cost (13); >= 0"),
    ("cnmpc_f.r", "input weights R on [T, Mphi, Mtheta, Mpsi] (1/N^2, 1/(N m)^2), cost (13); > 0"),
    ("cnmpc_f.q_psi", "yaw weight on psi in Q and P (1/rad^2), cost (13); 0 as printed (no yaw control); >= 0"),
    ("cnmpc_f.gyroscopic_sign", "gyroscopic term of the prediction model (4): \"plant\" (as plant.gyroscopic_sign), \"standard\" (gyro_p = -1, gyro_q = +1) or \"printed\" (-1, -1)"),
    ("cnmpc_r", "CNMPC-R: centralised NMPC on the reduced model (15), state x U y V z W phi P theta Q, inputs T, Mphi, Mtheta (Mpsi = 0); cost (13), Table 2 (our reading)."),
    ("cnmpc_r.q", "stage weights Q on [x, y, z] (1/m^2), cost (13); >= 0"),
    ("cnmpc_r.p", "terminal weights P on [x, y, z] (1/m^2), cost (13); >= 0"),
    ("cnmpc_r.r", "input weights R on [T, Mphi, Mtheta] (1/N^2, 1/(N m)^2), cost (13); > 0"),
    ("dnmpc", "DNMPC: five agents (16), Figure 3: Z first, its thrust plan T_0..T_{N-1} is the stage parameter of X and Y; X's theta plan and Y's phi plan are the references of pitch and roll (Mpsi = 0). Each agent [Q, P, R] of cost (13), Table 2 (our reading)."),
    ("dnmpc.z", "Z agent (16a)-(16b): [Q, P, R] on z (1/m^2) and T (1/N^2); Q, P >= 0, R > 0"),
    ("dnmpc.x", "X agent (16c)-(16d): [Q, P, R] on x (1/m^2) and theta (1/rad^2); Q, P >= 0, R > 0"),
    ("dnmpc.y", "Y agent (16e)-(16f): [Q, P, R] on y (1/m^2) and phi (1/rad^2); Q, P >= 0, R > 0"),
    ("dnmpc.roll", "roll agent (16g)-(16h): [Q, P, R] on phi (1/rad^2) and Mphi (1/(N m)^2); Q, P >= 0, R > 0"),
    ("dnmpc.pitch", "pitch agent (16i)-(16j): [Q, P, R] on theta (1/rad^2) and Mtheta (1/(N m)^2); Q, P >= 0, R > 0"),
    ("dnmpc.threads", "true: Y and roll run on one persistent worker thread beside X and pitch (bit-identical to false, sequential)"),
    ("mpc_pid", "MPC-PID: NMPC at mpc.ts on the translational rows of (15), inputs T, phi_d, theta_d (hard tilt bound), over the attitude PID at attitude_pid.period (Mpsi = 0); Table 2 (our reading)."),
    ("mpc_pid.q", "stage weights Q on [x, y, z] (1/m^2), cost (13); >= 0"),
    ("mpc_pid.p", "terminal weights P on [x, y, z] (1/m^2), cost (13); >= 0"),
    ("mpc_pid.r", "input weights R on [T, phi_d, theta_d] (1/N^2, 1/rad^2), cost (13); > 0"),
    ("mpc_pid.pid_gains", "attitude PID gains: \"tuned\" (the [attitude_pid] section, default 400, 0.1, 36) or \"printed\" (the paper's 25, 0.1, 15: unstable in this cascade, SPEC)"),
    ("attitude_pid", "Attitude PID, M = I (KP e + KI int e + KD de/dt), derivative on the measured rate; printed gains 25, 0.1, 15 are unstable (SPEC)."),
    ("attitude_pid.kp", "proportional gain KP (1/s^2)"),
    ("attitude_pid.ki", "integral gain KI (1/s^3)"),
    ("attitude_pid.kd", "derivative gain KD (1/s)"),
    ("attitude_pid.period", "attitude loop period (s); a multiple of plant.dt"),
    ("pid", "Cascaded-PID baseline (not MPC): position -> velocity -> attitude -> moments."),
    ("pid.position_period", "outer (position/velocity) loop period (s); a multiple of attitude_pid.period"),
    ("pid.pos_kp_xy", "horizontal position gain (1/s)"),
    ("pid.vel_kp_xy", "horizontal velocity gain (1/s)"),
    ("pid.vel_ki_xy", "horizontal velocity integral gain (1/s^2)"),
    ("pid.vel_max_xy", "horizontal velocity setpoint limit (m/s)"),
    ("pid.pos_kp_z", "vertical position gain (1/s)"),
    ("pid.vel_kp_z", "vertical velocity gain (1/s)"),
    ("pid.vel_ki_z", "vertical velocity integral gain (1/s^2)"),
    ("pid.vel_max_z", "vertical velocity setpoint limit (m/s)"),
    ("pid.integral_limit", "limit of each velocity integrator's output (m/s^2)"),
    ("pid.max_tilt_command", "tilt command limit (rad); <= constraints.max_tilt; 0.25 leaves a margin for the attitude loop's overshoot under the 15 deg bound"),
    ("pid.yaw_kp", "yaw angle gain (1/s^2), Mpsi = Izz (kp e - kd R)"),
    ("pid.yaw_kd", "yaw rate gain (1/s)"),
    ("pid.feedforward", "feed the reference's velocity and acceleration forward (true/false)"),
    ("scenario", "Scenarios (SPEC \"Scenarios\"); references r_k = ref(t + k Ts)."),
    ("scenario.step", "Step: start hovering at start, reference steps to target at t = 0 (Table 3)."),
    ("scenario.step.duration", "duration (s)"),
    ("scenario.step.start", "initial position [x, y, z], at rest (m)"),
    ("scenario.step.target", "reference position [x, y, z] from t = 0 (m)"),
    ("scenario.infinity", "Infinity: x = ax sin(2 pi t / period), y = ay sin(4 pi t / period), z = z (Table 4)."),
    ("scenario.infinity.duration", "duration (s)"),
    ("scenario.infinity.start", "initial position [x, y, z], at rest (m)"),
    ("scenario.infinity.ax", "amplitude in x (m)"),
    ("scenario.infinity.ay", "amplitude in y (m)"),
    ("scenario.infinity.period", "period of one figure eight (s)"),
    ("scenario.infinity.z", "altitude reference (m)"),
    ("scenario.rectangles", "Rectangles: corners of count width x height rectangles along +x, counter-clockwise from the lower-left, each held duration / (4 count)."),
    ("scenario.rectangles.duration", "duration (s)"),
    ("scenario.rectangles.start", "initial position [x, y, z], at rest (m)"),
    ("scenario.rectangles.width", "width along x (m)"),
    ("scenario.rectangles.height", "height along y (m)"),
    ("scenario.rectangles.count", "number of rectangles; >= 1"),
    ("scenario.rectangles.z", "altitude reference (m)"),
    ("scenario.trajectory", "User trajectory: CSV with header t,x,y,z[,psi], strictly increasing t, linear interpolation; starts at rest at ref(0)."),
    ("scenario.trajectory.file", "path of the CSV file (\"\": none; also --trajectory FILE)"),
    ("scenario.trajectory.duration", "duration (s); 0 = up to the last time in the file"),
    ("sim", "Simulation loop."),
    ("sim.divergence_distance", "position error (m) beyond which the run is marked diverged and stops"),
    ("sim.settling_threshold", "settling-time threshold of stepinfo (fraction), MATLAB default 0.02"),
];

/// The plant's derived constants, computed in one place from [`Settings`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Derived {
    /// Lift constant `b = CT rho A r^2` (N s^2), eq. (2).
    pub b: f64,
    /// Drag constant `d = CP rho A r^3` (N m s^2), eq. (3c).
    pub d: f64,
    /// Hover thrust `m g` (N).
    pub hover_thrust: f64,
    /// Hover rotor speed `sqrt(m g / (4 b))` (rad/s).
    pub hover_rotor_speed: f64,
    /// Maximum rotor speed `sqrt(thrust_to_weight) w_hover` (rad/s).
    pub w_max: f64,
    /// The wrench box the controllers respect: lower bounds of
    /// `[T, Mphi, Mtheta, Mpsi]`.
    pub input_min: [f64; 4],
    /// Upper bounds of `[T, Mphi, Mtheta, Mpsi]`.
    pub input_max: [f64; 4],
}

impl Derived {
    /// Derives the constants from the settings.
    pub fn new(s: &Settings) -> Derived {
        let q = &s.quadrotor;
        let c = &s.constraints;
        let area = std::f64::consts::PI * q.r * q.r;
        let b = q.ct * q.rho * area * q.r * q.r;
        let d = q.cp * q.rho * area * q.r.powi(3);
        let hover_thrust = q.m * q.g;
        let hover_rotor_speed = (hover_thrust / (4.0 * b)).sqrt();
        let w_max = q.thrust_to_weight.sqrt() * hover_rotor_speed;
        let w2 = w_max * w_max;
        let t_full = 4.0 * b * w2;
        let (input_min, input_max) = match c.input_set {
            InputSetKind::RotorFeasible => {
                let m = c.roll_pitch_moment_fraction * q.l * b * w2;
                let y = c.yaw_moment_fraction * d * w2;
                (
                    [c.thrust_min_fraction * t_full, -m, -m, -y],
                    [c.thrust_max_fraction * t_full, m, m, y],
                )
            }
            InputSetKind::Literal | InputSetKind::PerRotor => {
                let m = q.l * b * w2;
                let y = 2.0 * d * w2;
                ([0.0, -m, -m, -y], [t_full, m, m, y])
            }
        };
        Derived {
            b,
            d,
            hover_thrust,
            hover_rotor_speed,
            w_max,
            input_min,
            input_max,
        }
    }

    /// Clamps a wrench into the input box `[input_min, input_max]`.
    pub fn clamp_to_box(&self, wrench: [f64; 4]) -> [f64; 4] {
        let mut out = wrench;
        for (i, v) in out.iter_mut().enumerate() {
            *v = v.clamp(self.input_min[i], self.input_max[i]);
        }
        out
    }
}

impl Settings {
    /// The derived constants (b, d, hover, `w_max`, input box).
    pub fn derived(&self) -> Derived {
        Derived::new(self)
    }

    /// Builds settings from the defaults, an optional TOML file and
    /// `key=value` overrides (in that order), then validates them.
    pub fn load(config: Option<&Path>, sets: &[String]) -> Result<Settings> {
        let mut tree = Value::try_from(Settings::default()).expect("defaults serialise");
        if let Some(path) = config {
            let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, &e))?;
            let file: toml::Table = text.parse().map_err(|e: toml::de::Error| {
                let line = e
                    .span()
                    .map(|s| text[..s.start.min(text.len())].matches('\n').count() + 1)
                    .unwrap_or(1);
                let reason = e.message().replace('\n', " ");
                Error::FileLine {
                    file: path.to_path_buf(),
                    line,
                    reason: format!("TOML syntax error: {}", reason.trim()),
                }
            })?;
            overlay(&mut tree, &Value::Table(file), "")?;
        }
        for arg in sets {
            let (key, raw) = arg
                .split_once('=')
                .ok_or_else(|| Error::BadSetArgument { arg: arg.clone() })?;
            let key = key.trim();
            if key.is_empty() {
                return Err(Error::BadSetArgument { arg: arg.clone() });
            }
            let value = parse_value(raw.trim());
            set_path(&mut tree, key, value)?;
        }
        let s = from_tree(&tree, "settings")?;
        s.validate()?;
        Ok(s)
    }

    /// Sets one dotted key (as `--set` does) and re-validates.
    pub fn with(&self, key: &str, value: &str) -> Result<Settings> {
        let mut tree = Value::try_from(self.clone()).expect("settings serialise");
        set_path(&mut tree, key, parse_value(value))?;
        let s = from_tree(&tree, key)?;
        s.validate()?;
        Ok(s)
    }

    /// Checks every value against its allowed range; the error names the
    /// field and what is allowed.
    pub fn validate(&self) -> Result<()> {
        let q = &self.quadrotor;
        for (k, v) in [
            ("quadrotor.g", q.g),
            ("quadrotor.m", q.m),
            ("quadrotor.l", q.l),
            ("quadrotor.ixx", q.ixx),
            ("quadrotor.iyy", q.iyy),
            ("quadrotor.izz", q.izz),
            ("quadrotor.rho", q.rho),
            ("quadrotor.r", q.r),
            ("quadrotor.ct", q.ct),
            ("quadrotor.cp", q.cp),
            ("plant.dt", self.plant.dt),
            ("mpc.ts", self.mpc.ts),
            ("attitude_pid.period", self.attitude_pid.period),
            ("pid.position_period", self.pid.position_period),
            ("constraints.max_tilt", self.constraints.max_tilt),
            ("pid.max_tilt_command", self.pid.max_tilt_command),
            ("pid.vel_max_xy", self.pid.vel_max_xy),
            ("pid.vel_max_z", self.pid.vel_max_z),
            ("scenario.step.duration", self.scenario.step.duration),
            (
                "scenario.infinity.duration",
                self.scenario.infinity.duration,
            ),
            ("scenario.infinity.period", self.scenario.infinity.period),
            (
                "scenario.rectangles.duration",
                self.scenario.rectangles.duration,
            ),
            ("sim.divergence_distance", self.sim.divergence_distance),
            ("sim.settling_threshold", self.sim.settling_threshold),
        ] {
            positive(k, v)?;
        }
        // fuzz fix: ordinary magnitudes, so that b, d, w_max and the inverse of
        // the allocation (5) are finite and nonsingular in f64
        for (k, v) in [
            ("quadrotor.g", q.g),
            ("quadrotor.m", q.m),
            ("quadrotor.l", q.l),
            ("quadrotor.ixx", q.ixx),
            ("quadrotor.iyy", q.iyy),
            ("quadrotor.izz", q.izz),
            ("quadrotor.rho", q.rho),
            ("quadrotor.r", q.r),
            ("quadrotor.ct", q.ct),
            ("quadrotor.cp", q.cp),
            ("quadrotor.thrust_to_weight", q.thrust_to_weight),
        ] {
            if !(1e-6..=1e6).contains(&v) {
                return Err(Error::invalid(k, format!("got {v}; allowed: 1e-6 to 1e6")));
            }
        }
        for (k, v) in [
            ("quadrotor.ax", q.ax),
            ("quadrotor.ay", q.ay),
            ("quadrotor.az", q.az),
            ("quadrotor.ar", q.ar),
            ("quadrotor.jr", q.jr),
            ("constraints.slack_c1", self.constraints.slack_c1),
            ("constraints.slack_c2", self.constraints.slack_c2),
            ("attitude_pid.kp", self.attitude_pid.kp),
            ("attitude_pid.ki", self.attitude_pid.ki),
            ("attitude_pid.kd", self.attitude_pid.kd),
            ("pid.pos_kp_xy", self.pid.pos_kp_xy),
            ("pid.vel_kp_xy", self.pid.vel_kp_xy),
            ("pid.vel_ki_xy", self.pid.vel_ki_xy),
            ("pid.pos_kp_z", self.pid.pos_kp_z),
            ("pid.vel_kp_z", self.pid.vel_kp_z),
            ("pid.vel_ki_z", self.pid.vel_ki_z),
            ("pid.integral_limit", self.pid.integral_limit),
            ("pid.yaw_kp", self.pid.yaw_kp),
            ("pid.yaw_kd", self.pid.yaw_kd),
            (
                "scenario.trajectory.duration",
                self.scenario.trajectory.duration,
            ),
        ] {
            non_negative(k, v)?;
        }
        for (k, v) in [
            ("scenario.step.start", self.scenario.step.start),
            ("scenario.step.target", self.scenario.step.target),
            ("scenario.infinity.start", self.scenario.infinity.start),
            ("scenario.rectangles.start", self.scenario.rectangles.start),
        ] {
            for (i, x) in v.iter().enumerate() {
                finite(&format!("{k}[{i}]"), *x)?;
            }
        }
        for (k, v) in [
            ("scenario.infinity.ax", self.scenario.infinity.ax),
            ("scenario.infinity.ay", self.scenario.infinity.ay),
            ("scenario.infinity.z", self.scenario.infinity.z),
            ("scenario.rectangles.width", self.scenario.rectangles.width),
            (
                "scenario.rectangles.height",
                self.scenario.rectangles.height,
            ),
            ("scenario.rectangles.z", self.scenario.rectangles.z),
        ] {
            finite(k, v)?;
        }
        // fuzz fix: scenario geometry of ordinary magnitudes, so that the
        // references and their derivatives stay finite
        let sc = &self.scenario;
        let mut lengths = vec![
            ("scenario.infinity.ax".to_string(), sc.infinity.ax),
            ("scenario.infinity.ay".to_string(), sc.infinity.ay),
            ("scenario.infinity.z".to_string(), sc.infinity.z),
            ("scenario.rectangles.width".to_string(), sc.rectangles.width),
            (
                "scenario.rectangles.height".to_string(),
                sc.rectangles.height,
            ),
            ("scenario.rectangles.z".to_string(), sc.rectangles.z),
        ];
        for (k, v) in [
            ("scenario.step.start", sc.step.start),
            ("scenario.step.target", sc.step.target),
            ("scenario.infinity.start", sc.infinity.start),
            ("scenario.rectangles.start", sc.rectangles.start),
        ] {
            lengths.extend(v.iter().enumerate().map(|(i, x)| (format!("{k}[{i}]"), *x)));
        }
        for (k, v) in lengths {
            if v.abs() > 1e6 {
                return Err(Error::invalid(
                    k,
                    format!("got {v}; allowed: -1e6 to 1e6 m"),
                ));
            }
        }
        if sc.infinity.period < 0.01 {
            return Err(Error::invalid(
                "scenario.infinity.period",
                format!("got {}; allowed: at least 0.01 s", sc.infinity.period),
            ));
        }
        for (k, v) in [
            ("scenario.step.duration", self.scenario.step.duration),
            (
                "scenario.infinity.duration",
                self.scenario.infinity.duration,
            ),
            (
                "scenario.rectangles.duration",
                self.scenario.rectangles.duration,
            ),
            (
                "scenario.trajectory.duration",
                self.scenario.trajectory.duration,
            ),
        ] {
            if v > MAX_DURATION {
                return Err(Error::invalid(
                    k,
                    format!("got {v}; allowed: at most {MAX_DURATION} s"),
                ));
            }
        }
        if !(1e-6..=0.1).contains(&self.plant.dt) {
            return Err(Error::invalid(
                "plant.dt",
                format!("got {}; allowed: 1e-6 to 0.1 s", self.plant.dt),
            ));
        }
        if self.sim.settling_threshold >= 1.0 {
            return Err(Error::invalid(
                "sim.settling_threshold",
                format!("got {}; allowed: (0, 1)", self.sim.settling_threshold),
            ));
        }
        if self.mpc.horizon > 10_000 {
            return Err(Error::invalid(
                "mpc.horizon",
                format!("got {}; allowed: 1 to 10000 stages", self.mpc.horizon),
            ));
        }
        if self.scenario.rectangles.count > 1000 {
            return Err(Error::invalid(
                "scenario.rectangles.count",
                format!("got {}; allowed: 1 to 1000", self.scenario.rectangles.count),
            ));
        }
        if self.mpc.horizon == 0 {
            return Err(Error::invalid(
                "mpc.horizon",
                "got 0; allowed: an integer >= 1 (stages)",
            ));
        }
        if self.scenario.rectangles.count == 0 {
            return Err(Error::invalid(
                "scenario.rectangles.count",
                "got 0; allowed: an integer >= 1",
            ));
        }
        if q.thrust_to_weight.is_nan()
            || q.thrust_to_weight <= 1.0
            || q.thrust_to_weight.is_infinite()
        {
            return Err(Error::invalid(
                "quadrotor.thrust_to_weight",
                format!(
                    "got {}; allowed: a finite number > 1 (must lift its weight)",
                    q.thrust_to_weight
                ),
            ));
        }
        let c = &self.constraints;
        for (k, v) in [
            ("constraints.thrust_min_fraction", c.thrust_min_fraction),
            ("constraints.thrust_max_fraction", c.thrust_max_fraction),
            (
                "constraints.roll_pitch_moment_fraction",
                c.roll_pitch_moment_fraction,
            ),
            ("constraints.yaw_moment_fraction", c.yaw_moment_fraction),
        ] {
            if !(v.is_finite() && (0.0..=1.0).contains(&v)) {
                return Err(Error::invalid(
                    k,
                    format!("got {v}; allowed: a number in [0, 1]"),
                ));
            }
        }
        let dv = self.derived();
        if !(dv.input_min[0] < dv.hover_thrust && dv.hover_thrust < dv.input_max[0]) {
            return Err(Error::invalid(
                "constraints.thrust_min_fraction",
                format!(
                    "the thrust box [{:.4}, {:.4}] N must contain the hover thrust {:.4} N",
                    dv.input_min[0], dv.input_max[0], dv.hover_thrust
                ),
            ));
        }
        if self.pid.max_tilt_command > c.max_tilt {
            return Err(Error::invalid(
                "pid.max_tilt_command",
                format!(
                    "got {}; allowed: (0, constraints.max_tilt = {}]",
                    self.pid.max_tilt_command, c.max_tilt
                ),
            ));
        }
        if c.max_tilt >= std::f64::consts::FRAC_PI_2 {
            return Err(Error::invalid(
                "constraints.max_tilt",
                format!("got {}; allowed: (0, pi/2) rad", c.max_tilt),
            ));
        }
        let dt = self.plant.dt;
        multiple_of("mpc.ts", self.mpc.ts, "plant.dt", dt)?;
        multiple_of(
            "attitude_pid.period",
            self.attitude_pid.period,
            "plant.dt",
            dt,
        )?;
        multiple_of(
            "pid.position_period",
            self.pid.position_period,
            "attitude_pid.period",
            self.attitude_pid.period,
        )?;
        self.validate_mpc_weights()?;
        if self.mpc.tilt_first_stage > self.mpc.horizon {
            return Err(Error::invalid(
                "mpc.tilt_first_stage",
                format!(
                    "got {}; allowed: 0 (the generated default) to mpc.horizon = {}",
                    self.mpc.tilt_first_stage, self.mpc.horizon
                ),
            ));
        }
        // fuzz fix: every number of an ordinary magnitude, so that the
        // controllers' arithmetic stays finite (pid.pos_kp_xy = 1e308 gave
        // NaN moments)
        let tree = Value::try_from(self.clone()).expect("settings serialise");
        if let Some((key, v)) = first_huge(&tree, "") {
            return Err(Error::invalid(
                key,
                format!("got {v:e}; allowed: 0 or a magnitude of 1e-300 to {MAX_MAGNITUDE:e} (not subnormal)"),
            ));
        }
        Ok(())
    }

    /// The weights of the MPC sections: `Q`, `P` finite and `>= 0`, `R`
    /// finite and `> 0` (the condensed Hessian of (13) must be positive
    /// definite).
    fn validate_mpc_weights(&self) -> Result<()> {
        let weights = |key: &str, v: &[f64], r_from: usize| -> Result<()> {
            for (i, w) in v.iter().enumerate() {
                if i >= r_from {
                    positive(&format!("{key}[{i}]"), *w)?;
                } else {
                    non_negative(&format!("{key}[{i}]"), *w)?;
                }
            }
            Ok(())
        };
        let f = &self.cnmpc_f;
        weights("cnmpc_f.q", &f.q, 3)?;
        weights("cnmpc_f.p", &f.p, 3)?;
        weights("cnmpc_f.r", &f.r, 0)?;
        non_negative("cnmpc_f.q_psi", f.q_psi)?;
        let r = &self.cnmpc_r;
        weights("cnmpc_r.q", &r.q, 3)?;
        weights("cnmpc_r.p", &r.p, 3)?;
        weights("cnmpc_r.r", &r.r, 0)?;
        let d = &self.dnmpc;
        for (key, v) in [
            ("dnmpc.z", &d.z),
            ("dnmpc.x", &d.x),
            ("dnmpc.y", &d.y),
            ("dnmpc.roll", &d.roll),
            ("dnmpc.pitch", &d.pitch),
        ] {
            weights(key, v, 2)?;
        }
        let m = &self.mpc_pid;
        weights("mpc_pid.q", &m.q, 3)?;
        weights("mpc_pid.p", &m.p, 3)?;
        weights("mpc_pid.r", &m.r, 0)?;
        Ok(())
    }

    /// The complete configuration as commented TOML (`dnmpc config --print`).
    pub fn to_commented_toml(&self) -> String {
        let tree = Value::try_from(self.clone()).expect("settings serialise");
        let mut out = String::from(
            "# dnmpc configuration: every value of SPEC.md with its default.\n\
             # Units SI, earth frame z up; state order x y z U V W phi theta psi P Q R.\n\
             # Use with `dnmpc run --config FILE`, or override one key with --set key=value.\n",
        );
        if let Value::Table(t) = &tree {
            emit_table(&mut out, t, "");
        }
        out
    }
}

fn doc_for(key: &str) -> Option<&'static str> {
    FIELD_DOCS.iter().find(|(k, _)| *k == key).map(|(_, d)| *d)
}

fn emit_table(out: &mut String, t: &toml::Table, prefix: &str) {
    // leaves first, then sub-tables (TOML requires it)
    for (k, v) in t {
        if v.is_table() {
            continue;
        }
        let path = join(prefix, k);
        if let Some(d) = doc_for(&path) {
            out.push_str(&format!("# {d}\n"));
        }
        out.push_str(&format!("{k} = {v}\n"));
    }
    for (k, v) in t {
        if let Value::Table(sub) = v {
            let path = join(prefix, k);
            out.push('\n');
            if let Some(d) = doc_for(&path) {
                out.push_str(&format!("# {d}\n"));
            }
            out.push_str(&format!("[{path}]\n"));
            emit_table(out, sub, &path);
        }
    }
}

fn join(prefix: &str, k: &str) -> String {
    if prefix.is_empty() {
        k.to_string()
    } else {
        format!("{prefix}.{k}")
    }
}

/// Every leaf key of a settings tree, dotted.
pub fn leaf_keys() -> Vec<String> {
    fn walk(v: &Value, prefix: &str, out: &mut Vec<String>) {
        if let Value::Table(t) = v {
            for (k, v) in t {
                let p = join(prefix, k);
                if v.is_table() {
                    out.push(p.clone());
                    walk(v, &p, out);
                } else {
                    out.push(p);
                }
            }
        }
    }
    let mut out = Vec::new();
    walk(
        &Value::try_from(Settings::default()).expect("defaults serialise"),
        "",
        &mut out,
    );
    out
}

fn parse_value(raw: &str) -> Value {
    // a TOML value if it parses as one (numbers, booleans, nan, arrays,
    // quoted strings), otherwise the raw text as a string
    match format!("v = {raw}").parse::<toml::Table>() {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or_else(|| Value::String(raw.to_string())),
        Err(_) => Value::String(raw.to_string()),
    }
}

fn allowed_keys(t: &toml::Table) -> String {
    t.keys().cloned().collect::<Vec<_>>().join(", ")
}

fn type_name(v: &Value) -> &'static str {
    match v {
        Value::String(_) => "a string",
        Value::Integer(_) => "an integer",
        Value::Float(_) => "a number",
        Value::Boolean(_) => "a boolean",
        Value::Datetime(_) => "a date",
        Value::Array(_) => "an array",
        Value::Table(_) => "a table",
    }
}

/// Replaces `slot` (a default) by `new`, checking the type against the
/// default's; integers are accepted where a number is expected.
fn assign(slot: &mut Value, new: &Value, path: &str) -> Result<()> {
    let coerced = match (&*slot, new) {
        (Value::Float(_), Value::Integer(i)) => Value::Float(*i as f64),
        (Value::Float(_), Value::Float(_))
        | (Value::Integer(_), Value::Integer(_))
        | (Value::String(_), Value::String(_))
        | (Value::Boolean(_), Value::Boolean(_)) => new.clone(),
        (Value::Array(old), Value::Array(items)) => {
            if old.len() != items.len() {
                return Err(Error::invalid(
                    path,
                    format!(
                        "expected an array of {} numbers, got {}",
                        old.len(),
                        items.len()
                    ),
                ));
            }
            let mut out = Vec::with_capacity(items.len());
            for (i, (o, n)) in old.iter().zip(items).enumerate() {
                let mut o = o.clone();
                assign(&mut o, n, &format!("{path}[{i}]"))?;
                out.push(o);
            }
            Value::Array(out)
        }
        (Value::Table(_), _) => {
            return Err(Error::invalid(
                path,
                format!("is a section, not a value; set one of its keys, e.g. {path}.KEY=VALUE"),
            ))
        }
        (Value::Integer(_), Value::Float(f)) => {
            return Err(Error::invalid(
                path,
                format!("got {f}; allowed: an integer"),
            ))
        }
        (old, new) => {
            let want = match old {
                Value::Float(_) => "a number".to_string(),
                Value::String(s) => format!("a string (like \"{s}\")"),
                other => type_name(other).to_string(),
            };
            return Err(Error::invalid(
                path,
                format!("got {} ({new}); allowed: {want}", type_name(new)),
            ));
        }
    };
    *slot = coerced;
    Ok(())
}

fn overlay(tree: &mut Value, new: &Value, prefix: &str) -> Result<()> {
    let (Value::Table(dst), Value::Table(src)) = (tree, new) else {
        unreachable!("overlay is called on tables")
    };
    for (k, v) in src {
        let path = join(prefix, k);
        let allowed = allowed_keys(dst);
        let Some(slot) = dst.get_mut(k) else {
            return Err(Error::UnknownKey { key: path, allowed });
        };
        if slot.is_table() {
            if !v.is_table() {
                return Err(Error::invalid(
                    &path,
                    format!(
                        "is a section; write [{path}] with keys {}",
                        allowed_keys(slot.as_table().expect("table"))
                    ),
                ));
            }
            overlay(slot, v, &path)?;
        } else {
            assign(slot, v, &path)?;
        }
    }
    Ok(())
}

fn set_path(tree: &mut Value, key: &str, value: Value) -> Result<()> {
    let mut node = tree;
    let parts: Vec<&str> = key.split('.').collect();
    let mut prefix = String::new();
    for (i, part) in parts.iter().enumerate() {
        let Value::Table(t) = node else {
            return Err(Error::UnknownKey {
                key: key.to_string(),
                allowed: format!("'{prefix}' is a value, not a section"),
            });
        };
        let allowed = allowed_keys(t);
        let path = join(&prefix, part);
        let Some(next) = t.get_mut(*part) else {
            return Err(Error::UnknownKey { key: path, allowed });
        };
        if i + 1 == parts.len() {
            return assign(next, &value, &path);
        }
        node = next;
        prefix = path;
    }
    Ok(())
}

/// Deserialises the tree; an error (an unknown enum name, a negative count)
/// is attributed to the leaf that fails on its own.
fn from_tree(tree: &Value, hint: &str) -> Result<Settings> {
    match tree.clone().try_into::<Settings>() {
        Ok(s) => Ok(s),
        Err(e) => {
            let reason = e
                .message()
                .replace('\n', " ")
                .replace("expected u32", "allowed: an integer >= 0");
            // find the leaf that fails on its own (an unknown name, an out-of-range integer)
            let default = Value::try_from(Settings::default()).expect("defaults serialise");
            let key = find_bad_leaf(tree, &default, "").unwrap_or_else(|| hint.to_string());
            Err(Error::invalid(key, reason.trim().to_string()))
        }
    }
}

fn find_bad_leaf(tree: &Value, default: &Value, prefix: &str) -> Option<String> {
    let (Value::Table(t), Value::Table(d)) = (tree, default) else {
        return None;
    };
    for (k, v) in t {
        let p = join(prefix, k);
        match (v, d.get(k)) {
            (Value::Table(_), Some(dv)) => {
                if let Some(found) = find_bad_leaf(v, dv, &p) {
                    return Some(found);
                }
            }
            (v, Some(dv)) if v != dv => {
                // try this single change on the defaults
                let mut probe = default_root();
                if set_path(&mut probe, &p, v.clone()).is_ok()
                    && probe.try_into::<Settings>().is_err()
                {
                    return Some(p);
                }
            }
            _ => {}
        }
    }
    None
}

/// The largest magnitude of any number of the settings (fuzz fix).
pub const MAX_MAGNITUDE: f64 = 1e9;

/// The first number of a settings tree above [`MAX_MAGNITUDE`] or below
/// 1e-300 but not 0 (subnormal, or nearly), with its dotted key (fuzz fix).
fn first_huge(v: &Value, key: &str) -> Option<(String, f64)> {
    match v {
        Value::Float(f) if f.abs() > MAX_MAGNITUDE || (*f != 0.0 && f.abs() < 1e-300) => {
            Some((key.to_string(), *f))
        }
        Value::Array(items) => items
            .iter()
            .enumerate()
            .find_map(|(i, x)| first_huge(x, &format!("{key}[{i}]"))),
        Value::Table(t) => t.iter().find_map(|(k, x)| first_huge(x, &join(key, k))),
        _ => None,
    }
}

fn default_root() -> Value {
    Value::try_from(Settings::default()).expect("defaults serialise")
}

fn positive(key: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(
            key,
            format!("got {v}; allowed: a finite number > 0"),
        ))
    }
}

fn non_negative(key: &str, v: f64) -> Result<()> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(
            key,
            format!("got {v}; allowed: a finite number >= 0"),
        ))
    }
}

fn finite(key: &str, v: f64) -> Result<()> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(Error::invalid(
            key,
            format!("got {v}; allowed: a finite number"),
        ))
    }
}

fn multiple_of(key: &str, v: f64, base_key: &str, base: f64) -> Result<()> {
    let ratio = v / base;
    if ratio.round() >= 1.0 && (ratio - ratio.round()).abs() < 1e-6 {
        Ok(())
    } else {
        Err(Error::invalid(
            key,
            format!("got {v}; allowed: a positive integer multiple of {base_key} = {base}"),
        ))
    }
}

/// Ratio `v / base` rounded to an integer (for periods validated by
/// [`Settings::validate`]).
pub fn ratio(v: f64, base: f64) -> usize {
    (v / base).round().max(1.0) as usize
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn derived_constants_match_spec() {
        let d = Settings::default().derived();
        assert_relative_eq!(d.b, 1.131035e-4, max_relative = 1e-6);
        assert_relative_eq!(d.d, 7.403140e-6, max_relative = 1e-6);
        assert_relative_eq!(d.hover_thrust, 6.3739, max_relative = 1e-5);
        assert_relative_eq!(d.hover_rotor_speed, 118.696, max_relative = 1e-5);
        assert_relative_eq!(d.w_max, 167.861, max_relative = 1e-5);
        assert_relative_eq!(d.input_min[0], 3.18695, max_relative = 1e-5);
        assert_relative_eq!(d.input_max[0], 9.56085, max_relative = 1e-5);
        assert_relative_eq!(d.input_max[1], 0.295749, max_relative = 1e-5);
        assert_relative_eq!(d.input_max[3], 0.041720, max_relative = 1e-4);
        let lit = Settings::default()
            .with("constraints.input_set", "literal")
            .unwrap();
        let d = lit.derived();
        assert_eq!(d.input_min[0], 0.0);
        assert_relative_eq!(d.input_max[0], 12.7478, max_relative = 1e-5);
        assert_relative_eq!(d.input_max[1], 0.739372, max_relative = 1e-5);
        assert_relative_eq!(d.input_max[3], 0.417201, max_relative = 1e-5);
    }

    #[test]
    fn every_field_has_a_comment_and_print_round_trips() {
        for k in leaf_keys() {
            assert!(doc_for(&k).is_some(), "no FIELD_DOCS entry for {k}");
        }
        let text = Settings::default().to_commented_toml();
        let back: Settings = toml::from_str(&text).unwrap();
        assert_eq!(back, Settings::default());
    }

    #[test]
    fn set_dotted_keys() {
        let s = Settings::load(None, &["quadrotor.m=0.7".into(), "mpc.horizon=20".into()]).unwrap();
        assert_eq!(s.quadrotor.m, 0.7);
        assert_eq!(s.mpc.horizon, 20);
        let s = Settings::default()
            .with("plant.gyroscopic_sign", "printed")
            .unwrap();
        assert_eq!(s.plant.gyroscopic_sign, GyroscopicSign::Printed);
        let s = Settings::default()
            .with("scenario.step.target", "[1, 2, 3]")
            .unwrap();
        assert_eq!(s.scenario.step.target, [1.0, 2.0, 3.0]);
    }

    #[test]
    fn bad_values_name_the_field() {
        let e = Settings::default()
            .with("quadrotor.m", "-1")
            .unwrap_err()
            .to_string();
        assert!(e.contains("quadrotor.m") && e.contains("> 0"), "{e}");
        let e = Settings::default()
            .with("quadrotor.mass", "1")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("quadrotor.mass") && e.contains("unknown key"),
            "{e}"
        );
        let e = Settings::default()
            .with("quadrotor.m", "nan")
            .unwrap_err()
            .to_string();
        assert!(e.contains("quadrotor.m") && e.contains("NaN"), "{e}");
        let e = Settings::default()
            .with("mpc.horizon", "0")
            .unwrap_err()
            .to_string();
        assert!(e.contains("mpc.horizon"), "{e}");
        let e = Settings::default()
            .with("plant.gyroscopic_sign", "odd")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("plant.gyroscopic_sign") && e.contains("printed"),
            "{e}"
        );
        let e = Settings::default()
            .with("quadrotor.m", "heavy")
            .unwrap_err()
            .to_string();
        assert!(e.contains("quadrotor.m") && e.contains("a number"), "{e}");
    }
}
