//! PID control: the reusable attitude PID of MPC-PID (SPEC "PID of
//! MPC-PID") and the cascaded-PID baseline (position -> velocity ->
//! attitude -> moments, the structure PX4 and the Crazyflie fly).

use std::time::Instant;

use crate::controller::{ControlOutput, Controller, RateDivider, SolveInfo, SolveStatus};
use crate::scenario::Reference;
use crate::settings::{AttitudePidGains, Derived, PidBaseline, Settings};
use crate::state::{State, P, PHI, PSI, Q, R, THETA, U, V, W, X, Y, Z};

/// PID on one attitude angle whose output is an angular-acceleration
/// command, scaled by the inertia:
/// `M = I (KP e + KI int(e) dt + KD de/dt)`, `e = angle_d - angle`, with the
/// derivative taken on the measured rate (`de/dt = -rate` since
/// `d(angle)/dt = rate` in (15): no derivative kick), clipped to `±m_max`.
#[derive(Debug, Clone, PartialEq)]
pub struct AttitudePid {
    /// Gains and period.
    pub gains: AttitudePidGains,
    /// Inertia about the axis (Ixx or Iyy) (kg m^2).
    pub inertia: f64,
    /// Moment bound (N m).
    pub m_max: f64,
    integral: f64,
}

impl AttitudePid {
    /// A PID with zero integral.
    pub fn new(gains: AttitudePidGains, inertia: f64, m_max: f64) -> AttitudePid {
        AttitudePid {
            gains,
            inertia,
            m_max,
            integral: 0.0,
        }
    }

    /// Clears the integral.
    pub fn reset(&mut self) {
        self.integral = 0.0;
    }

    /// The moment (N m) for the commanded angle `angle_d`, the measured
    /// `angle` and its rate `rate`; integrates over one period. The
    /// integral is frozen while the output saturates (anti-windup).
    pub fn step(&mut self, angle_d: f64, angle: f64, rate: f64) -> f64 {
        let g = &self.gains;
        let e = angle_d - angle;
        let unclipped = self.inertia * (g.kp * e + g.ki * self.integral - g.kd * rate);
        let m = unclipped.clamp(-self.m_max, self.m_max);
        if m == unclipped {
            self.integral += e * g.period;
        }
        m
    }
}

/// The cascaded-PID baseline controller (`--controller pid`).
///
/// Outer loop (every `pid.position_period`, 50 ms by default): velocity
/// setpoint `v_sp = v_ref + Kp (r - p)`, limited; acceleration setpoint
/// `a = a_ref + Kv (v_sp - v) + Ki int(v_sp - v)`. Thrust direction from `a`
/// and the measured yaw, the tilt command limited to `pid.max_tilt_command`.
/// Inner loop (every `attitude_pid.period`, 10 ms): [`AttitudePid`] on roll
/// and pitch, a PD on yaw, and the thrust `m (g + a_z) / (cos phi cos theta)`
/// (tilt compensation); all clipped to the input box.
#[derive(Debug, Clone)]
pub struct CascadedPid {
    cfg: PidBaseline,
    derived: Derived,
    m: f64,
    g: f64,
    izz: f64,
    roll: AttitudePid,
    pitch: AttitudePid,
    divider: RateDivider,
    vel_integral: [f64; 3],
    // outer-loop outputs held over the inner steps
    phi_d: f64,
    theta_d: f64,
    az_d: f64,
}

impl CascadedPid {
    /// The baseline configured from the settings.
    pub fn new(s: &Settings) -> CascadedPid {
        let derived = s.derived();
        let q = &s.quadrotor;
        CascadedPid {
            cfg: s.pid.clone(),
            derived,
            m: q.m,
            g: q.g,
            izz: q.izz,
            roll: AttitudePid::new(s.attitude_pid.clone(), q.ixx, derived.input_max[1]),
            pitch: AttitudePid::new(s.attitude_pid.clone(), q.iyy, derived.input_max[2]),
            divider: RateDivider::new(s.pid.position_period, s.attitude_pid.period),
            vel_integral: [0.0; 3],
            phi_d: 0.0,
            theta_d: 0.0,
            az_d: 0.0,
        }
    }

    fn outer(&mut self, x: &State, reference: &dyn Reference, t: f64) {
        let c = &self.cfg;
        let r = reference.sample(t);
        let ff = if c.feedforward { 1.0 } else { 0.0 };
        let pos = [x[X], x[Y], x[Z]];
        let vel = [x[U], x[V], x[W]];
        let mut v_sp = [0.0; 3];
        for i in 0..3 {
            let kp = if i < 2 { c.pos_kp_xy } else { c.pos_kp_z };
            v_sp[i] = ff * r.velocity[i] + kp * (r.position[i] - pos[i]);
        }
        // horizontal limit on the norm, vertical on the value
        let h = (v_sp[0] * v_sp[0] + v_sp[1] * v_sp[1]).sqrt();
        if h > c.vel_max_xy {
            v_sp[0] *= c.vel_max_xy / h;
            v_sp[1] *= c.vel_max_xy / h;
        }
        v_sp[2] = v_sp[2].clamp(-c.vel_max_z, c.vel_max_z);
        let dt = c.position_period;
        let mut a = [0.0; 3];
        for i in 0..3 {
            let (kv, ki) = if i < 2 {
                (c.vel_kp_xy, c.vel_ki_xy)
            } else {
                (c.vel_kp_z, c.vel_ki_z)
            };
            let e = v_sp[i] - vel[i];
            let lim = c.integral_limit;
            if ki > 0.0 {
                self.vel_integral[i] = (self.vel_integral[i] + ki * e * dt).clamp(-lim, lim);
            }
            a[i] = ff * r.acceleration[i] + kv * e + self.vel_integral[i];
        }
        // thrust direction: with f = T/m, from (4)
        //   cos(psi) ax + sin(psi) ay = f cos(phi) sin(theta)
        //   sin(psi) ax - cos(psi) ay = f sin(phi)
        let (spsi, cpsi) = x[PSI].sin_cos();
        let fz = (self.g + a[2]).max(0.1 * self.g);
        let lim = c.max_tilt_command;
        let theta_d = ((cpsi * a[0] + spsi * a[1]) / fz).atan().clamp(-lim, lim);
        let phi_d = ((spsi * a[0] - cpsi * a[1]) * theta_d.cos() / fz)
            .atan()
            .clamp(-lim, lim);
        self.phi_d = phi_d;
        self.theta_d = theta_d;
        self.az_d = a[2];
    }
}

impl Controller for CascadedPid {
    fn name(&self) -> &str {
        "pid"
    }

    fn period(&self) -> f64 {
        self.roll.gains.period
    }

    fn reset(&mut self, _t0: f64, _state: &State) {
        self.roll.reset();
        self.pitch.reset();
        self.divider.reset();
        self.vel_integral = [0.0; 3];
        self.phi_d = 0.0;
        self.theta_d = 0.0;
        self.az_d = 0.0;
    }

    fn step(&mut self, t: f64, x: &State, reference: &dyn Reference) -> ControlOutput {
        let start = Instant::now();
        if self.divider.tick() {
            self.outer(x, reference, t);
        }
        let tilt = (x[PHI].cos() * x[THETA].cos()).max(0.5);
        let thrust = self.m * (self.g + self.az_d) / tilt;
        let mphi = self.roll.step(self.phi_d, x[PHI], x[P]);
        let mtheta = self.pitch.step(self.theta_d, x[THETA], x[Q]);
        let psi_d = reference.sample(t).psi;
        let e_psi = wrap_angle(psi_d - x[PSI]);
        let mpsi = self.izz * (self.cfg.yaw_kp * e_psi - self.cfg.yaw_kd * x[R]);
        let wrench = self.derived.clamp_to_box([thrust, mphi, mtheta, mpsi]);
        let elapsed = start.elapsed();
        ControlOutput {
            wrench,
            solve: Some(SolveInfo {
                time: elapsed,
                critical_path: elapsed,
                iterations: 0,
                status: SolveStatus::ClosedForm,
            }),
        }
    }
}

/// Wraps an angle to `(-pi, pi]`.
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = 2.0 * std::f64::consts::PI;
    let r = a.rem_euclid(two_pi);
    if r > std::f64::consts::PI {
        r - two_pi
    } else {
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn attitude_pid_is_pd_on_measured_rate() {
        let g = AttitudePidGains::default();
        let mut pid = AttitudePid::new(g.clone(), 7.5e-3, 10.0);
        // no kick: the derivative acts on the rate only
        let m = pid.step(0.1, 0.0, 0.0);
        assert!((m - 7.5e-3 * 400.0 * 0.1).abs() < 1e-12);
        let m = pid.step(0.0, 0.0, 1.0);
        assert!((m - 7.5e-3 * (-36.0 + 0.1 * 0.1 * 0.01)).abs() < 1e-12);
        assert_eq!(AttitudePidGains::PRINTED.kp, 25.0);
    }

    #[test]
    fn wraps() {
        assert!((wrap_angle(3.5) - (3.5 - 2.0 * std::f64::consts::PI)).abs() < 1e-12);
        assert!((wrap_angle(-0.2) + 0.2).abs() < 1e-12);
    }
}
