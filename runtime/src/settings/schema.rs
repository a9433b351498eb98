//! The schema of the settings: every section, its defaults, and one doc
//! comment per field, which is also the comment `dnmpc config --print`
//! writes above the field (unit, meaning, equation).
//!
//! The fields' comments are plain text as that command prints them, so
//! rustdoc is not to read `[...]` or `<...>` in them as links or tags.
#![allow(rustdoc::broken_intra_doc_links, rustdoc::invalid_html_tags)]

use std::fmt;

use serde::{Deserialize, Serialize};

/// A settings section's fields' doc comments, by dotted path below it.
pub(crate) trait Documented {
    /// The doc comment of the field at `path` (one key per element) below
    /// this type, if it is a section holding such a field.
    fn field_doc(path: &[&str]) -> Option<&'static str> {
        let _ = path;
        None
    }
}

impl Documented for f64 {}
impl Documented for u32 {}
impl Documented for u64 {}
impl Documented for bool {}
impl Documented for String {}
impl<const N: usize> Documented for [f64; N] {}
impl<const N: usize, const M: usize> Documented for [[f64; M]; N] {}

/// Declares a settings section: the struct (serde, unknown keys refused,
/// missing keys from the defaults), its `Default` from each field's
/// `= value`, and [`Documented`] from each field's doc comment (its lines
/// joined by spaces).
macro_rules! section {
    (
        $(#[$attr:meta])*
        pub struct $name:ident {
            $(
                $(#[doc = $doc:literal])+
                pub $field:ident: $ty:ty = $default:expr,
            )*
        }
    ) => {
        $(#[$attr])*
        #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
        #[serde(deny_unknown_fields, default)]
        pub struct $name {
            $(
                $(#[doc = $doc])+
                pub $field: $ty,
            )*
        }

        impl Default for $name {
            fn default() -> Self {
                $name {
                    $($field: $default,)*
                }
            }
        }

        impl Documented for $name {
            fn field_doc(path: &[&str]) -> Option<&'static str> {
                let (first, rest) = path.split_first()?;
                $(
                    if *first == stringify!($field) {
                        return if rest.is_empty() {
                            Some(concat!($($doc),+).trim())
                        } else {
                            <$ty as Documented>::field_doc(rest)
                        };
                    }
                )*
                None
            }
        }
    };
}

/// Names of the settings' enums as TOML writes them (`rotor-feasible`,
/// `real-time`, ...), for `Display`.
macro_rules! named_enums {
    ($($t:ty),* $(,)?) => {
        $(
            impl Documented for $t {}

            impl fmt::Display for $t {
                fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                    match toml::Value::try_from(self) {
                        Ok(toml::Value::String(name)) => f.write_str(&name),
                        _ => Err(fmt::Error),
                    }
                }
            }
        )*
    };
}

named_enums!(
    GyroscopicSign,
    InputSetKind,
    TiltBound,
    CostForm,
    Discretization,
    SolverMode,
    GyroscopicModel,
    PidGainsChoice,
    InertiaDraw,
);

section! {
    /// The complete configuration.
    pub struct Settings {
        /// Quadrotor parameters, Table 1 of the paper (SI units).
        pub quadrotor: Quadrotor = Quadrotor::default(),
        /// Plant simulation: full dynamics (4) with allocation (5).
        pub plant: Plant = Plant::default(),
        /// Input set and tilt bound, the same for every configuration (section 4.2).
        pub constraints: Constraints = Constraints::default(),
        /// Common to every MPC configuration (section 5).
        pub mpc: Mpc = Mpc::default(),
        /// Attitude PID, M = I (KP e + KI int e + KD de/dt), derivative on the measured rate;
        /// printed gains 25, 0.1, 15 are unstable (SPEC).
        pub attitude_pid: AttitudePidGains = AttitudePidGains::default(),
        /// Cascaded-PID baseline (not MPC): position -> velocity -> attitude -> moments.
        pub pid: PidBaseline = PidBaseline::default(),
        /// Scenarios (SPEC "Scenarios"); references r_k = ref(t + k Ts).
        pub scenario: Scenarios = Scenarios::default(),
        /// Simulation loop.
        pub sim: Sim = Sim::default(),
        /// CNMPC-F: centralised NMPC on the full model (4), inputs T, Mphi, Mtheta, Mpsi; cost
        /// (13), weights of Table 2 (our reading). wT of the gyroscopic term is held over the
        /// horizon at the value of the rotor speeds applied last step (the last command through the
        /// inverse allocation (5) and the plant's clipping).
        pub cnmpc_f: CnmpcFSettings = CnmpcFSettings::default(),
        /// CNMPC-R: centralised NMPC on the reduced model (15), state x U y V z W phi P theta Q,
        /// inputs T, Mphi, Mtheta (Mpsi = 0); cost (13), Table 2 (our reading).
        pub cnmpc_r: CnmpcRSettings = CnmpcRSettings::default(),
        /// DNMPC: five agents (16), Figure 3: Z first, its thrust plan T_0..T_{N-1} is the stage
        /// parameter of X and Y; X's theta plan and Y's phi plan are the references of pitch and
        /// roll (Mpsi = 0). Each agent [Q, P, R] of cost (13), Table 2 (our reading).
        pub dnmpc: DnmpcSettings = DnmpcSettings::default(),
        /// MPC-PID: NMPC at mpc.ts on the translational rows of (15), inputs T, phi_d,
        /// theta_d (hard tilt bound), over the attitude PID at attitude_pid.period (Mpsi
        /// = 0); Table 2 (our reading).
        pub mpc_pid: MpcPidSettings = MpcPidSettings::default(),
        /// Disturbances and model error of the plant: wind, turbulence, sensor noise, plant
        /// parameters against the controllers' model, motor lag, computation delay; all off by
        /// default (the paper's experiment).
        pub disturbances: Disturbances = Disturbances::default(),
        /// The Monte Carlo campaign of `dnmpc montecarlo`: what each draw varies (an overlay of
        /// [disturbances] per draw) and what counts as a success.
        pub montecarlo: MonteCarlo = MonteCarlo::default(),
        /// Heading hold for the configurations without yaw control (CNMPC-R, DNMPC, MPC-PID:
        /// Mpsi = 0 in the paper): Mpsi = Izz (kp wrap(psi_ref - psi) - kd R), psi_ref = 0 as the
        /// paper's references, added before the allocation within the input set's |Mpsi| bound;
        /// off by default (the paper's experiment). CNMPC-F, which has Mpsi as an input, holds the
        /// heading by the yaw weight q_psi in its cost; pid has pid.yaw_kp.
        pub yaw_hold: YawHold = YawHold::default(),
    }
}

section! {
    /// The heading hold of CNMPC-R, DNMPC and MPC-PID.
    pub struct YawHold {
        /// add the heading hold to CNMPC-R, DNMPC and MPC-PID (true/false)
        pub enabled: bool = false,
        /// heading gain kp (1/s^2), Mpsi = Izz (kp e - kd R); 0 to 10000
        pub kp: f64 = 16.0,
        /// yaw rate gain kd (1/s); 0 to 1000
        pub kd: f64 = 8.0,
        /// CNMPC-F's yaw weight on psi in Q and P (1/rad^2), cost (13), where cnmpc_f.q_psi is 0: it then tracks psi_ref = 0 itself; 0 to 10000, 0 = CNMPC-F keeps its free yaw
        pub q_psi: f64 = 10.0,
    }
}

section! {
    /// Table 1 of the paper, plus the thrust-to-weight ratio that fixes `w_max`.
    pub struct Quadrotor {
        /// gravity g (m/s^2), eq. (4)
        pub g: f64 = 9.806,
        /// mass m (kg), eq. (4); > 0
        pub m: f64 = 0.65,
        /// arm length l, centre of mass to rotor axis (m), eq. (5)
        pub l: f64 = 0.232,
        /// linear drag Ax (N s/m), eq. (4); printed 10e-15
        pub ax: f64 = 10e-15,
        /// linear drag Ay (N s/m), eq. (4); printed 10e-15
        pub ay: f64 = 10e-15,
        /// linear drag Az (N s/m), eq. (4); printed 10e-15
        pub az: f64 = 10e-15,
        /// rotational drag Ar (N m s/rad), eq. (4); printed 10e-15
        pub ar: f64 = 10e-15,
        /// rotor inertia Jr (kg m^2), gyroscopic term of eq. (4)
        pub jr: f64 = 4e-4,
        /// inertia Ixx (kg m^2), eq. (4)
        pub ixx: f64 = 7.5e-3,
        /// inertia Iyy (kg m^2), eq. (4)
        pub iyy: f64 = 7.5e-3,
        /// inertia Izz (kg m^2), eq. (4)
        pub izz: f64 = 1.3e-2,
        /// air density rho (kg/m^3); b = CT rho A r^2, eq. (2)
        pub rho: f64 = 1.293,
        /// propeller radius r (m); disc area A = pi r^2
        pub r: f64 = 0.15,
        /// thrust coefficient CT (-); b = CT rho A r^2 (N s^2)
        pub ct: f64 = 0.055,
        /// torque coefficient CP (-); d = CP rho A r^3 (N m s^2), eq. (3c)
        pub cp: f64 = 0.024,
        /// thrust-to-weight ratio at w_max (-); w_max = sqrt(ratio) w_hover (not
        /// printed; SPEC default 2)
        pub thrust_to_weight: f64 = 2.0,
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

section! {
    /// Plant simulation options.
    pub struct Plant {
        /// RK4 integration step (s); rotor speeds held over each control interval
        pub dt: f64 = 0.001,
        /// gyroscopic term of (4): "standard" (-Jr wT Q in P row, +Jr wT P in Q row) or
        /// "printed" (minus in both)
        pub gyroscopic_sign: GyroscopicSign = GyroscopicSign::Standard,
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

section! {
    /// Input set and tilt bound, the same for every configuration.
    pub struct Constraints {
        /// "rotor-feasible" (box inside 0 <= w_i <= w_max), "literal" (0..4 b w_max^2, l b w_max^2,
        /// 2 d w_max^2) or "per-rotor" (0 <= w_i^2 <= w_max^2 as linear constraints on the wrench;
        /// cnmpc-f and cnmpc-r only, their solver box the literal box widened by 5 %; dnmpc and
        /// mpc-pid refuse it)
        pub input_set: InputSetKind = InputSetKind::RotorFeasible,
        /// rotor-feasible box: T_min as a fraction of 4 b w_max^2 (-)
        pub thrust_min_fraction: f64 = 0.25,
        /// rotor-feasible box: T_max as a fraction of 4 b w_max^2 (-)
        pub thrust_max_fraction: f64 = 0.75,
        /// rotor-feasible box: |Mphi|, |Mtheta| bound as a fraction of l b w_max^2 (-)
        pub roll_pitch_moment_fraction: f64 = 0.4,
        /// rotor-feasible box: |Mpsi| bound as a fraction of d w_max^2 (-)
        pub yaw_moment_fraction: f64 = 0.2,
        /// tilt bound |phi|, |theta| <= max_tilt (rad), validity range of model (15)
        pub max_tilt: f64 = 0.2618,
        /// linear penalty c1 of the soft tilt bound (-)
        pub slack_c1: f64 = 1e4,
        /// quadratic penalty c2 of the soft tilt bound (-)
        pub slack_c2: f64 = 1e4,
        /// tilt bound where the angle is an MPC state (CNMPC-F, CNMPC-R, roll and pitch agents):
        /// "soft" (slack, penalty c1 s + c2 s^2) or "hard"
        pub tilt_bound: TiltBound = TiltBound::Soft,
    }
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

section! {
    /// Settings common to every MPC configuration.
    pub struct Mpc {
        /// prediction horizon N (stages), cost (13); >= 1; the MPC controllers need the
        /// generated solvers' N = 40
        pub horizon: u32 = 40,
        /// sampling time Ts (s); a multiple of plant.dt
        pub ts: f64 = 0.05,
        /// input term of cost (13): "paper" (||u||^2_R, u_ref = 0) or "deviation"
        /// (||u - u_ref||^2_R, u_ref = m g for T)
        pub cost: CostForm = CostForm::Paper,
        /// prediction models (4)/(15)/(16): "euler" (forward Euler, as printed) or "rk4" (one RK4
        /// step under zero-order hold, the generated <model>_rk4 solvers; exact for the
        /// double-integrator agents)
        pub discretization: Discretization = Discretization::Euler,
        /// "converged" (SQP to KKT residuals 1e-8) or "real-time" (one SQP iteration per solve)
        pub solver_mode: SolverMode = SolverMode::Converged,
        /// first stage k of the tilt state bounds (-); 0 = the generated default (2 under Euler:
        /// phi_1 does not depend on any input; 1 under RK4); <= N
        pub tilt_first_stage: u32 = 0,
        /// lifted (multiple-shooting) Gauss-Newton iterations of a cold solve, the first of a
        /// run, before single shooting (-); converged mode only; 0 (single shooting) to 1000
        pub lifted_iterations: u32 = 0,
        /// offset-free tracking (true/false): constant disturbance accelerations d_U, d_V, d_W
        /// in each prediction model, estimated from the measured velocity against the model's
        /// one-step prediction, and the input reference shifted to cancel them
        /// (docs/montecarlo.md "Offset-free tracking"); false: d = 0, the paper's models
        pub offset_free: bool = false,
        /// time constant tau of the disturbance estimate (s): each step corrects it by Ts / tau
        /// of the prediction error; mpc.ts to 100 s
        pub disturbance_time_constant: f64 = 0.5,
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

section! {
    /// CNMPC-F's weights (Table 2, our reading) and options.
    pub struct CnmpcFSettings {
        /// stage weights Q on [x, y, z] (1/m^2), cost (13); >= 0
        pub q: [f64; 3] = [15.0, 15.0, 150.0],
        /// terminal weights P on [x, y, z] (1/m^2), cost (13); >= 0
        pub p: [f64; 3] = [15.0, 15.0, 150.0],
        /// input weights R on [T, Mphi, Mtheta, Mpsi] (1/N^2, 1/(N m)^2), cost (13); > 0
        pub r: [f64; 4] = [0.5, 8.0, 8.0, 0.01],
        /// yaw weight on psi in Q and P (1/rad^2), cost (13); 0 as printed (no yaw control); >= 0
        pub q_psi: f64 = 0.0,
        /// input weight on Mpsi (1/(N m)^2) in place of r[3] with constraints.input_set = "per-rotor",
        /// where the yaw moment moves thrust between the rotor pairs and buys roll and pitch
        /// authority at the set's faces (docs/benchmarks.md); > 0
        pub r_mpsi_per_rotor: f64 = 1.0,
        /// gyroscopic term of the prediction model (4): "plant" (as plant.gyroscopic_sign),
        /// "standard" (gyro_p = -1, gyro_q = +1) or "printed" (-1, -1)
        pub gyroscopic_sign: GyroscopicModel = GyroscopicModel::Plant,
    }
}

section! {
    /// CNMPC-R's weights (Table 2, our reading).
    pub struct CnmpcRSettings {
        /// stage weights Q on [x, y, z] (1/m^2), cost (13); >= 0
        pub q: [f64; 3] = [5.0, 5.0, 80.0],
        /// terminal weights P on [x, y, z] (1/m^2), cost (13); >= 0
        pub p: [f64; 3] = [5.0, 5.0, 80.0],
        /// input weights R on [T, Mphi, Mtheta] (1/N^2, 1/(N m)^2), cost (13); > 0
        pub r: [f64; 3] = [0.1, 7.0, 7.0],
    }
}

section! {
    /// DNMPC's agent weights (Table 2, our reading) and threading.
    pub struct DnmpcSettings {
        /// Z agent (16a)-(16b): [Q, P, R] on z (1/m^2) and T (1/N^2); Q, P >= 0, R > 0
        pub z: [f64; 3] = [10.0, 10.0, 0.09],
        /// X agent (16c)-(16d): [Q, P, R] on x (1/m^2) and theta (1/rad^2); Q, P >= 0, R > 0
        pub x: [f64; 3] = [35.0, 35.0, 50.0],
        /// Y agent (16e)-(16f): [Q, P, R] on y (1/m^2) and phi (1/rad^2); Q, P >= 0, R > 0
        pub y: [f64; 3] = [35.0, 35.0, 50.0],
        /// roll agent (16g)-(16h): [Q, P, R] on phi (1/rad^2) and Mphi (1/(N m)^2);
        /// Q, P >= 0, R > 0
        pub roll: [f64; 3] = [200.0, 200.0, 20.0],
        /// pitch agent (16i)-(16j): [Q, P, R] on theta (1/rad^2) and Mtheta (1/(N m)^2);
        /// Q, P >= 0, R > 0
        pub pitch: [f64; 3] = [200.0, 200.0, 20.0],
        /// true: Y and roll run on one persistent worker thread beside X and pitch (bit-identical
        /// to false, sequential)
        pub threads: bool = true,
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

section! {
    /// MPC-PID's weights (Table 2, our reading) and its attitude PID.
    pub struct MpcPidSettings {
        /// stage weights Q on [x, y, z] (1/m^2), cost (13); >= 0
        pub q: [f64; 3] = [10.0, 10.0, 10.0],
        /// terminal weights P on [x, y, z] (1/m^2), cost (13); >= 0
        pub p: [f64; 3] = [10.0, 10.0, 10.0],
        /// input weights R on [T, phi_d, theta_d] (1/N^2, 1/rad^2), cost (13); > 0
        pub r: [f64; 3] = [0.09, 0.09, 0.09],
        /// attitude PID gains: "tuned" (the [attitude_pid] section, default 400, 0.1, 36) or
        /// "printed" (the paper's 25, 0.1, 15: unstable in this cascade, SPEC)
        pub pid_gains: PidGainsChoice = PidGainsChoice::Tuned,
    }
}

section! {
    /// Gains of the attitude PID `M = I (KP e + KI int(e) + KD de/dt)`, derivative
    /// on the measured rate. The paper prints `KP = 25, KI = 0.1, KD = 15`
    /// ([`AttitudePidGains::PRINTED`]), which is unstable in this cascade (SPEC).
    pub struct AttitudePidGains {
        /// proportional gain KP (1/s^2)
        pub kp: f64 = 400.0,
        /// integral gain KI (1/s^3)
        pub ki: f64 = 0.1,
        /// derivative gain KD (1/s)
        pub kd: f64 = 36.0,
        /// attitude loop period (s); a multiple of plant.dt
        pub period: f64 = 0.01,
    }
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

section! {
    /// The cascaded-PID baseline: position -> velocity -> acceleration ->
    /// attitude -> moments, as PX4 and the Crazyflie fly.
    pub struct PidBaseline {
        /// outer (position/velocity) loop period (s); a multiple of attitude_pid.period
        pub position_period: f64 = 0.05,
        /// horizontal position gain (1/s)
        pub pos_kp_xy: f64 = 1.0,
        /// horizontal velocity gain (1/s)
        pub vel_kp_xy: f64 = 3.0,
        // the paper plant has no disturbance to reject (drag ~ 0): the
        // horizontal integrator is off, as it only winds up while the
        // tilt command saturates
        /// horizontal velocity integral gain (1/s^2)
        pub vel_ki_xy: f64 = 0.0,
        /// horizontal velocity setpoint limit (m/s)
        pub vel_max_xy: f64 = 3.0,
        /// vertical position gain (1/s)
        pub pos_kp_z: f64 = 2.0,
        /// vertical velocity gain (1/s)
        pub vel_kp_z: f64 = 4.0,
        /// vertical velocity integral gain (1/s^2)
        pub vel_ki_z: f64 = 0.2,
        /// vertical velocity setpoint limit (m/s)
        pub vel_max_z: f64 = 3.0,
        /// limit of each velocity integrator's output (m/s^2)
        pub integral_limit: f64 = 2.0,
        /// tilt command limit (rad); <= constraints.max_tilt; 0.25 leaves a margin for the attitude
        /// loop's overshoot under the 15 deg bound
        pub max_tilt_command: f64 = 0.25,
        /// yaw angle gain (1/s^2), Mpsi = Izz (kp e - kd R)
        pub yaw_kp: f64 = 16.0,
        /// yaw rate gain (1/s)
        pub yaw_kd: f64 = 8.0,
        /// feed the reference's velocity and acceleration forward (true/false)
        pub feedforward: bool = true,
    }
}

section! {
    /// Scenario parameters.
    pub struct Scenarios {
        /// Step: start hovering at start, reference steps to target at t = 0 (Table 3).
        pub step: StepScenario = StepScenario::default(),
        /// Infinity: x = ax sin(2 pi t / period), y = ay sin(4 pi t / period), z = z (Table 4).
        pub infinity: InfinityScenario = InfinityScenario::default(),
        /// Rectangles: corners of count width x height rectangles along +x, counter-clockwise from
        /// the lower-left, each held duration / (4 count).
        pub rectangles: RectanglesScenario = RectanglesScenario::default(),
        /// User trajectory: CSV with header t,x,y,z[,psi], strictly increasing t, linear
        /// interpolation; starts at rest at ref(0).
        pub trajectory: TrajectoryScenario = TrajectoryScenario::default(),
        /// Obstacles: a straight line at constant speed from start to goal, through and beside
        /// vertical keep-out cylinders; cnmpc-r holds them as soft constraints (not in compare).
        pub obstacles: ObstaclesScenario = ObstaclesScenario::default(),
    }
}

section! {
    /// The 5 m step in x (Table 3).
    pub struct StepScenario {
        /// duration (s)
        pub duration: f64 = 10.0,
        /// initial position [x, y, z], at rest (m)
        pub start: [f64; 3] = [0.0, 0.0, 4.0],
        /// reference position [x, y, z] from t = 0 (m)
        pub target: [f64; 3] = [5.0, 0.0, 4.0],
    }
}

section! {
    /// The infinity shape `x = ax sin(2 pi t / period)`, `y = ay sin(4 pi t / period)`.
    pub struct InfinityScenario {
        /// duration (s)
        pub duration: f64 = 40.0,
        /// initial position [x, y, z], at rest (m)
        pub start: [f64; 3] = [0.0, 0.0, 0.0],
        /// amplitude in x (m)
        pub ax: f64 = 4.0,
        /// amplitude in y (m)
        pub ay: f64 = 2.0,
        /// period of one figure eight (s)
        pub period: f64 = 20.0,
        /// altitude reference (m)
        pub z: f64 = 4.0,
    }
}

section! {
    /// Rectangles side by side along +x, each visited counter-clockwise from its
    /// lower-left corner, each corner held `duration / (4 count)`.
    pub struct RectanglesScenario {
        /// duration (s)
        pub duration: f64 = 26.0,
        /// initial position [x, y, z], at rest (m)
        pub start: [f64; 3] = [0.0, 0.0, 0.0],
        /// width along x (m)
        pub width: f64 = 2.0,
        /// height along y (m)
        pub height: f64 = 1.0,
        /// number of rectangles; >= 1
        pub count: u32 = 3,
        /// altitude reference (m)
        pub z: f64 = 4.0,
    }
}

section! {
    /// A user trajectory: CSV with header `t,x,y,z` and optional `psi`.
    pub struct TrajectoryScenario {
        /// path of the CSV file ("": none; also --trajectory FILE)
        pub file: String = String::new(),
        /// duration (s); 0 = up to the last time in the file
        pub duration: f64 = 0.0,
    }
}

section! {
    /// The obstacles scenario: the reference runs along the straight line from `start` to
    /// `goal` at `speed`, then holds `goal`; the cylinders stand on and beside that line.
    pub struct ObstaclesScenario {
        /// duration (s)
        pub duration: f64 = 10.0,
        /// initial position [x, y, z], at rest, and the line's first point (m)
        pub start: [f64; 3] = [0.0, 0.0, 4.0],
        /// goal [x, y, z], the line's last point (m)
        pub goal: [f64; 3] = [6.0, 0.0, 4.0],
        /// speed of the reference along the line (m/s); 0.01 to 100
        pub speed: f64 = 1.0,
        /// vertical keep-out cylinders [x, y, r]: centre and radius (m); r = 0: unused; r from 0
        /// to 1000 m; three at most (the rows of generated/models/cnmpc_r_obstacles.ocp)
        pub cylinders: [[f64; 3]; 3] = [[2.0, 0.1, 0.5], [4.0, -0.3, 0.4], [4.6, 0.9, 0.3]],
        /// safety margin (m) cnmpc-r adds to every radius in its keep-out rows, so that the soft
        /// rows' small violations stay outside the true cylinder; 0 to 10 m
        pub margin: f64 = 0.15,
        /// cnmpc-r holds the keep-out rows (true) or flies the same model with every row
        /// inactive (false, radius 0); the clearance is measured either way
        pub avoid: bool = true,
        /// linear penalty c1 of a keep-out row's slack s (m^2), c1 s + c2 s^2; >= 0
        pub slack_c1: f64 = 1e4,
        /// quadratic penalty c2 of a keep-out row's slack s (m^2); >= 0
        pub slack_c2: f64 = 1e4,
    }
}

section! {
    /// Simulation-loop options.
    pub struct Sim {
        /// position error (m) beyond which the run is marked diverged and stops
        pub divergence_distance: f64 = 100.0,
        /// settling-time threshold of stepinfo (fraction), MATLAB default 0.02
        pub settling_threshold: f64 = 0.02,
    }
}

section! {
    /// Disturbances and model error of the plant; every one off at its default, so that a
    /// run is the paper's experiment bit for bit.
    pub struct Disturbances {
        /// seed of the random generator (-): turbulence and sensor noise each draw from their
        /// own xoshiro256++ stream seeded from it; the same seed, the same trace bit for bit
        pub seed: u64 = 0,
        /// sensor noise: standard deviation of the measured x, y, z (m), Gaussian, white at the
        /// control rate; the controllers see the measured state, the plant integrates the true
        /// one and the trace records the true one; >= 0, 0 = off
        pub noise_position: f64 = 0.0,
        /// sensor noise: standard deviation of the measured U, V, W (m/s); >= 0, 0 = off
        pub noise_velocity: f64 = 0.0,
        /// sensor noise: standard deviation of the measured phi, theta, psi (rad); >= 0, 0 = off
        pub noise_angle: f64 = 0.0,
        /// sensor noise: standard deviation of the measured P, Q, R (rad/s); >= 0, 0 = off
        pub noise_rate: f64 = 0.0,
        /// model error: the plant's mass as a factor of quadrotor.m (-); the controllers keep
        /// quadrotor.m; > 0, 1 = none
        pub mass_scale: f64 = 1.0,
        /// model error: the plant's [Ixx, Iyy, Izz] as factors of quadrotor.ixx, iyy, izz (-);
        /// > 0, 1 = none
        pub inertia_scale: [f64; 3] = [1.0, 1.0, 1.0],
        /// model error: the plant's linear drag [Ax, Ay, Az] as factors of quadrotor.ax, ay, az
        /// (-); > 0, 1 = none
        pub drag_scale: [f64; 3] = [1.0, 1.0, 1.0],
        /// model error: linear drag [x, y, z] the plant adds on its air-relative velocity (N s/m),
        /// which the controllers do not model (rotor drag; Table 1's drag of 1e-14 leaves wind
        /// nothing to act through); >= 0, 0 = none
        pub unmodelled_drag: [f64; 3] = [0.0, 0.0, 0.0],
        /// motor time constant tau (s): first-order lag of each rotor speed on its command,
        /// dw/dt = (w_cmd - w) / tau, from the hover speed at t = 0; 0 to 1 s, 0 = off
        pub motor_time_constant: f64 = 0.0,
        /// mean wind [x, y, z] in the earth frame (m/s), acting through the drag terms on the
        /// air-relative velocity; each component within +-50 m/s
        pub mean_wind: [f64; 3] = [0.0, 0.0, 0.0],
        /// Dryden turbulence (MIL-F-8785C) intensities [sigma_u, sigma_v, sigma_w] (m/s): u along
        /// the mean wind's horizontal direction (earth x if none), v lateral, w vertical; 0 to
        /// 50 m/s, 0 = off
        pub turbulence_intensity: [f64; 3] = [0.0, 0.0, 0.0],
        /// Dryden length scales [L_u, L_v, L_w] (m); default MIL-F-8785C low altitude at h = 4 m
        /// (13.1 ft): L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2 (h in ft); > 0
        pub turbulence_length_scale: [f64; 3] = [29.76, 29.76, 4.0],
        /// airspeed V (m/s) turning the length scales into the filters' time constants L / V
        /// (frozen turbulence); 0 = the mean wind's speed, at least 1 m/s; 0 to 100 m/s
        pub turbulence_airspeed: f64 = 0.0,
        /// computation delay: each controller output is applied one control period late (the
        /// nominal hover thrust over the first period); true/false
        pub computation_delay: bool = false,
    }
}

/// How a campaign draws the three inertia factors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum InertiaDraw {
    /// One factor per axis, independently (default).
    #[default]
    Independent,
    /// One factor for all three axes (the inertia's shape kept).
    Common,
}

section! {
    /// The Monte Carlo campaign of `dnmpc montecarlo`: draw i of the uncertain quantities is a
    /// function of (seed, i) alone, the same for every configuration and scenario, and becomes
    /// `--set disturbances.*=...` values over the settings of the campaign.
    pub struct MonteCarlo {
        /// campaign seed (-): draw i is a function of (seed, i) alone, whatever the order or
        /// --jobs; each draw's disturbances.seed (turbulence, noise) is drawn from it
        pub seed: u64 = 1,
        /// draws per configuration and scenario (-); 1 to 1000000
        pub draws: u32 = 1000,
        /// mass error e: the plant's disturbances.mass_scale uniform in [1 - e, 1 + e] (-); 0 to 0.9
        pub mass_error: f64 = 0.2,
        /// inertia error e: the plant's disturbances.inertia_scale uniform in [1 - e, 1 + e] (-);
        /// 0 to 0.9
        pub inertia_error: f64 = 0.3,
        /// "independent" (each of Ixx, Iyy, Izz its own factor: Ixx != Iyy couples yaw to roll
        /// and pitch, (Ixx - Iyy) P Q / Izz) or "common" (one factor for all three)
        pub inertia_axes: InertiaDraw = InertiaDraw::Independent,
        /// mean wind: horizontal, speed uniform in [0, wind_speed_max] (m/s), direction uniform in
        /// [0, 2 pi); 0 to 50 m/s
        pub wind_speed_max: f64 = 5.0,
        /// Dryden intensities [sigma_u, sigma_v, sigma_w] per m/s of the drawn wind speed W (-);
        /// MIL-F-8785C low altitude at h = 4 m (13.1 ft): sigma_w = 0.1 W, sigma_u = sigma_v =
        /// sigma_w / (0.177 + 0.000823 h)^0.4; 0 to 1
        pub turbulence_per_wind: [f64; 3] = [0.195, 0.195, 0.1],
        /// disturbances.unmodelled_drag of every draw (N s/m): rotor drag the controllers do not
        /// model, through which the wind acts; >= 0, at most 10
        pub unmodelled_drag: [f64; 3] = [0.2, 0.2, 0.1],
        /// sensor noise of every draw, standard deviations [position (m), velocity (m/s),
        /// angle (rad), rate (rad/s)] (disturbances.noise_*): motion capture and IMU level;
        /// >= 0, at most 1
        pub noise: [f64; 4] = [0.002, 0.01, 0.005, 0.01],
        /// motor time constant uniform in [0, motor_time_constant_max] (s); 0 = no motor lag;
        /// 0 to 1 s
        pub motor_time_constant_max: f64 = 0.0,
        /// disturbances.computation_delay in every draw (true/false)
        pub computation_delay: bool = false,
        /// success: max(|phi|, |theta|) at most constraints.max_tilt + tilt_margin (rad); 0 to 1
        pub tilt_margin: f64 = 0.05,
        /// success on the infinity: 3-D position RMSE at most max_rmse (m); > 0
        pub max_rmse: f64 = 1.0,
        /// success on the step: 3-D position RMSE at most max_rmse_step (m), the step's own
        /// transient included; > 0
        pub max_rmse_step: f64 = 2.2,
        /// success on the rectangles: 3-D position RMSE at most max_rmse_rectangles (m), the
        /// climb included; > 0
        pub max_rmse_rectangles: f64 = 1.3,
        /// fly CNMPC-R, DNMPC and MPC-PID with the heading hold (yaw_hold.enabled = true in each
        /// run's sets): a real vehicle has a heading loop, and without one these configurations
        /// diverge under any Ixx != Iyy; false flies the paper's configurations as they are
        pub yaw_hold: bool = true,
    }
}
