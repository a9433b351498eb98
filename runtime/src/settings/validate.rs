//! Validation: every value against its allowed range; an error is one line
//! naming the field and what is allowed.

use super::schema::Settings;
use crate::error::{Error, Result};
use toml::Value;

use super::overlay::join;

/// Longest scenario accepted (s): one hour of simulated flight.
pub const MAX_DURATION: f64 = 3600.0;

/// Largest `mpc.lifted_iterations`.
pub const MAX_LIFTED_ITERATIONS: u32 = 1000;

impl Settings {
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
        // ordinary magnitudes, so that b, d, w_max and the inverse of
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
        // scenario geometry of ordinary magnitudes, so that the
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
        self.validate_disturbances()?;
        self.validate_montecarlo()?;
        within(
            "yaw_hold.kp",
            &[self.yaw_hold.kp],
            0.0,
            1e4,
            "(1/s^2)",
            false,
        )?;
        within("yaw_hold.kd", &[self.yaw_hold.kd], 0.0, 1e3, "(1/s)", false)?;
        within(
            "yaw_hold.q_psi",
            &[self.yaw_hold.q_psi],
            0.0,
            1e4,
            "(1/rad^2)",
            false,
        )?;
        if self.mpc.lifted_iterations > MAX_LIFTED_ITERATIONS {
            return Err(Error::invalid(
                "mpc.lifted_iterations",
                format!(
                    "got {}; allowed: 0 (single shooting) to {MAX_LIFTED_ITERATIONS}",
                    self.mpc.lifted_iterations
                ),
            ));
        }
        let tau = self.mpc.disturbance_time_constant;
        if !(tau >= self.mpc.ts && tau <= 100.0) {
            return Err(Error::invalid(
                "mpc.disturbance_time_constant",
                format!("got {tau}; allowed: mpc.ts = {} to 100 s", self.mpc.ts),
            ));
        }
        if self.mpc.tilt_first_stage > self.mpc.horizon {
            return Err(Error::invalid(
                "mpc.tilt_first_stage",
                format!(
                    "got {}; allowed: 0 (the generated default) to mpc.horizon = {}",
                    self.mpc.tilt_first_stage, self.mpc.horizon
                ),
            ));
        }
        self.validate_obstacles()?;
        // every number of an ordinary magnitude, so that the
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
        positive("cnmpc_f.r_mpsi_per_rotor", f.r_mpsi_per_rotor)?;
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
}

impl Settings {
    /// The `[disturbances]` section: standard deviations and unmodelled drag
    /// `>= 0`, scale factors and length scales `> 0`, the rest within bounds.
    fn validate_disturbances(&self) -> Result<()> {
        let d = &self.disturbances;
        for (k, v) in [
            ("disturbances.noise_position", d.noise_position),
            ("disturbances.noise_velocity", d.noise_velocity),
            ("disturbances.noise_angle", d.noise_angle),
            ("disturbances.noise_rate", d.noise_rate),
        ] {
            non_negative(k, v)?;
        }
        positive("disturbances.mass_scale", d.mass_scale)?;
        for (k, v, lo, hi, unit) in [
            (
                "disturbances.motor_time_constant",
                [d.motor_time_constant],
                0.0,
                1.0,
                "s",
            ),
            (
                "disturbances.turbulence_airspeed",
                [d.turbulence_airspeed],
                0.0,
                100.0,
                "m/s",
            ),
        ] {
            within(k, &v, lo, hi, unit, false)?;
        }
        for (k, v) in [
            ("disturbances.inertia_scale", d.inertia_scale),
            ("disturbances.drag_scale", d.drag_scale),
            (
                "disturbances.turbulence_length_scale",
                d.turbulence_length_scale,
            ),
        ] {
            for (i, x) in v.iter().enumerate() {
                positive(&format!("{k}[{i}]"), *x)?;
            }
        }
        for (i, x) in d.unmodelled_drag.iter().enumerate() {
            non_negative(&format!("disturbances.unmodelled_drag[{i}]"), *x)?;
        }
        within(
            "disturbances.mean_wind",
            &d.mean_wind,
            -50.0,
            50.0,
            "m/s",
            true,
        )?;
        within(
            "disturbances.turbulence_intensity",
            &d.turbulence_intensity,
            0.0,
            50.0,
            "m/s",
            true,
        )
    }
}

impl Settings {
    /// The `[montecarlo]` section: ranges of the draws and the success criteria.
    fn validate_montecarlo(&self) -> Result<()> {
        let m = &self.montecarlo;
        if !(1..=1_000_000).contains(&m.draws) {
            return Err(Error::invalid(
                "montecarlo.draws",
                format!("got {}; allowed: 1 to 1000000", m.draws),
            ));
        }
        for (k, v, lo, hi, unit, indexed) in [
            (
                "montecarlo.mass_error",
                &[m.mass_error][..],
                0.0,
                0.9,
                "(-)",
                false,
            ),
            (
                "montecarlo.inertia_error",
                &[m.inertia_error][..],
                0.0,
                0.9,
                "(-)",
                false,
            ),
            (
                "montecarlo.wind_speed_max",
                &[m.wind_speed_max][..],
                0.0,
                50.0,
                "m/s",
                false,
            ),
            (
                "montecarlo.turbulence_per_wind",
                &m.turbulence_per_wind[..],
                0.0,
                1.0,
                "(-)",
                true,
            ),
            (
                "montecarlo.unmodelled_drag",
                &m.unmodelled_drag[..],
                0.0,
                10.0,
                "N s/m",
                true,
            ),
            (
                "montecarlo.noise",
                &m.noise[..],
                0.0,
                1.0,
                "(SI units)",
                true,
            ),
            (
                "montecarlo.motor_time_constant_max",
                &[m.motor_time_constant_max][..],
                0.0,
                1.0,
                "s",
                false,
            ),
            (
                "montecarlo.tilt_margin",
                &[m.tilt_margin][..],
                0.0,
                1.0,
                "rad",
                false,
            ),
        ] {
            within(k, v, lo, hi, unit, indexed)?;
        }
        positive("montecarlo.max_rmse", m.max_rmse)?;
        positive("montecarlo.max_rmse_step", m.max_rmse_step)?;
        positive("montecarlo.max_rmse_rectangles", m.max_rmse_rectangles)
    }
}

impl Settings {
    /// The `[scenario.obstacles]` section: the line and the cylinders of
    /// ordinary magnitudes, the speed and margin within bounds, the start
    /// and the goal outside every cylinder and its margin.
    fn validate_obstacles(&self) -> Result<()> {
        let o = &self.scenario.obstacles;
        let key = "scenario.obstacles";
        positive(&format!("{key}.duration"), o.duration)?;
        if o.duration > MAX_DURATION {
            return Err(Error::invalid(
                format!("{key}.duration"),
                format!("got {}; allowed: at most {MAX_DURATION} s", o.duration),
            ));
        }
        within(&format!("{key}.start"), &o.start, -1e6, 1e6, "m", true)?;
        within(&format!("{key}.goal"), &o.goal, -1e6, 1e6, "m", true)?;
        within(
            &format!("{key}.speed"),
            &[o.speed],
            0.01,
            100.0,
            "m/s",
            false,
        )?;
        within(&format!("{key}.margin"), &[o.margin], 0.0, 10.0, "m", false)?;
        for (k, v) in [("slack_c1", o.slack_c1), ("slack_c2", o.slack_c2)] {
            within(&format!("{key}.{k}"), &[v], 0.0, 1e12, "(-)", false)?;
        }
        for (i, c) in o.cylinders.iter().enumerate() {
            let k = format!("{key}.cylinders[{i}]");
            within(&k, &c[..2], -1e6, 1e6, "m", true)?;
            within(&format!("{k}[2]"), &c[2..], 0.0, 1e3, "m", false)?;
            if c[2] == 0.0 {
                continue;
            }
            for (name, p) in [("start", o.start), ("goal", o.goal)] {
                let d = (p[0] - c[0]).hypot(p[1] - c[1]);
                if d <= c[2] + o.margin {
                    return Err(Error::invalid(
                        k,
                        format!(
                            "the {name} is {d:.3} m from its centre, within its radius plus the margin ({:.3} m); allowed: a cylinder the start and the goal lie outside",
                            c[2] + o.margin
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// Each of `v` finite and within `[lo, hi]`; `indexed` names the element.
fn within(key: &str, v: &[f64], lo: f64, hi: f64, unit: &str, indexed: bool) -> Result<()> {
    for (i, x) in v.iter().enumerate() {
        if !(x.is_finite() && (lo..=hi).contains(x)) {
            let key = if indexed {
                format!("{key}[{i}]")
            } else {
                key.to_string()
            };
            return Err(Error::invalid(
                key,
                format!("got {x}; allowed: {lo} to {hi} {unit}"),
            ));
        }
    }
    Ok(())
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

/// The largest magnitude of any number of the settings (so that the arithmetic stays finite).
pub const MAX_MAGNITUDE: f64 = 1e9;

/// The first number of a settings tree above [`MAX_MAGNITUDE`] or below
/// 1e-300 but not 0 (subnormal, or nearly), with its dotted key (so that the arithmetic stays finite).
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
