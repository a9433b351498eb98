//! The plant's derived constants (b, d, hover, `w_max`, the input box),
//! computed in one place from the settings.

use serde::Serialize;

use super::schema::{InputSetKind, Settings};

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
}
