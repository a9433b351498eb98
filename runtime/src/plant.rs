//! The quadrotor plant, written by hand from the paper (independent of the
//! DSL and of the generated prediction models, so that it cross-checks them):
//! the allocation (5) and its inverse, rotor-speed saturation, the full
//! dynamics (4) with gyroscopic term and drag, and RK4 integration; the
//! model error of `[disturbances]` (mass, inertia, drag scaled), drag on the
//! air-relative velocity in a wind, and a first-order motor lag.

use nalgebra::{Matrix4, Vector4};

use crate::settings::{Derived, GyroscopicSign, Settings};
use crate::state::{wrench::Wrench, State, NX, P, PHI, PSI, Q, R, THETA, U, V, W};

/// The allocation matrix of equation (5): `[T, Mphi, Mtheta, Mpsi]^T =
/// A [w1^2, w2^2, w3^2, w4^2]^T`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Allocation {
    /// The matrix `A` of (5).
    pub matrix: Matrix4<f64>,
    /// Its inverse.
    pub inverse: Matrix4<f64>,
}

impl Allocation {
    /// Builds (5) from the lift constant `b`, the drag constant `d` and the
    /// arm length `l`.
    pub fn new(b: f64, d: f64, l: f64) -> Allocation {
        #[rustfmt::skip]
        let matrix = Matrix4::new(
            b,      b,      b,     b,
            0.0,    -l * b, 0.0,   l * b,
            -l * b, 0.0,    l * b, 0.0,
            -d,     d,      -d,    d,
        );
        let inverse = matrix
            .try_inverse()
            .expect("the allocation matrix (5) is invertible for b, d, l > 0");
        Allocation { matrix, inverse }
    }

    /// The wrench of squared rotor speeds, equation (5).
    pub fn wrench(&self, w_squared: [f64; 4]) -> Wrench {
        let v = self.matrix * Vector4::from(w_squared);
        [v[0], v[1], v[2], v[3]]
    }

    /// The exact per-rotor input set (`constraints.input_set = "per-rotor"`)
    /// as linear constraints on the wrench:
    /// `0 <= rows[i] . [T, Mphi, Mtheta, Mpsi] <= w_max^2`, `rows` being the
    /// inverse of (5).
    pub fn per_rotor_constraints(&self, w_max: f64) -> PerRotorSet {
        let mut rows = [[0.0; 4]; 4];
        for (i, row) in rows.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = self.inverse[(i, j)];
            }
        }
        PerRotorSet {
            rows,
            lower: [0.0; 4],
            upper: [w_max * w_max; 4],
        }
    }

    /// The squared rotor speeds that produce `wrench` (inverse of (5)),
    /// before any saturation.
    pub fn squared_speeds(&self, wrench: Wrench) -> [f64; 4] {
        let v = self.inverse * Vector4::from(wrench);
        [v[0], v[1], v[2], v[3]]
    }
}

/// The per-rotor input set `lower <= rows u <= upper` on the wrench `u`
/// (`w_i^2` in `[0, w_max^2]`), linear in `(T, Mphi, Mtheta, Mpsi)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PerRotorSet {
    /// Row `i` maps the wrench to `w_i^2` (inverse of (5)).
    pub rows: [[f64; 4]; 4],
    /// Lower bounds of `w_i^2` (0).
    pub lower: [f64; 4],
    /// Upper bounds of `w_i^2` (`w_max^2`).
    pub upper: [f64; 4],
}

/// The plant: parameters, allocation (5), saturation counter and the
/// dynamics (4); the state itself is passed in and returned.
#[derive(Debug, Clone)]
pub struct Plant {
    /// Mass `m` (kg): `quadrotor.m` times `disturbances.mass_scale`.
    pub m: f64,
    /// Gravity `g` (m/s^2).
    pub g: f64,
    /// Linear drag `[Ax, Ay, Az]` (N s/m) on the air-relative velocity: the
    /// scaled Table 1 values plus `disturbances.unmodelled_drag`.
    pub drag: [f64; 3],
    /// Rotational drag `Ar` (N m s/rad).
    pub ar: f64,
    /// Rotor inertia `Jr` (kg m^2).
    pub jr: f64,
    /// Inertia `[Ixx, Iyy, Izz]` (kg m^2), scaled by
    /// `disturbances.inertia_scale`.
    pub inertia: [f64; 3],
    /// Sign of the gyroscopic term in the Q row: +1 standard, -1 printed.
    pub gyro_q_sign: f64,
    /// RK4 step (s).
    pub dt: f64,
    /// Derived constants.
    pub derived: Derived,
    /// The allocation (5).
    pub allocation: Allocation,
    /// Number of [`Plant::rotor_speeds`] calls that clipped a rotor.
    pub clipped_steps: u64,
    /// Wind (m/s, earth frame) the drag acts against; zero by default.
    pub wind: [f64; 3],
    /// Motor time constant `tau` (s) of [`Plant::step`]; 0 = no lag.
    pub motor_time_constant: f64,
    /// The rotor speeds (rad/s) under motor lag, the hover speed at first.
    pub rotors: [f64; 4],
}

impl Plant {
    /// The plant of the settings (Table 1, SPEC options).
    pub fn new(s: &Settings) -> Plant {
        let q = &s.quadrotor;
        let derived = s.derived();
        let e = &s.disturbances;
        let nominal_drag = [q.ax, q.ay, q.az];
        let nominal_inertia = [q.ixx, q.iyy, q.izz];
        Plant {
            m: q.m * e.mass_scale,
            g: q.g,
            drag: std::array::from_fn(|i| nominal_drag[i] * e.drag_scale[i] + e.unmodelled_drag[i]),
            ar: q.ar,
            jr: q.jr,
            inertia: std::array::from_fn(|i| nominal_inertia[i] * e.inertia_scale[i]),
            gyro_q_sign: match s.plant.gyroscopic_sign {
                GyroscopicSign::Standard => 1.0,
                GyroscopicSign::Printed => -1.0,
            },
            dt: s.plant.dt,
            allocation: Allocation::new(derived.b, derived.d, q.l),
            derived,
            clipped_steps: 0,
            wind: [0.0; 3],
            motor_time_constant: e.motor_time_constant,
            rotors: [derived.hover_rotor_speed; 4],
        }
    }

    /// Rotor speeds for a commanded wrench: inverse allocation, `w_i^2`
    /// clipped to `[0, w_max^2]`, square root. Counts the call in
    /// [`Plant::clipped_steps`] when any rotor clipped.
    pub fn rotor_speeds(&mut self, wrench: Wrench) -> [f64; 4] {
        let w2max = self.derived.w_max * self.derived.w_max;
        let tol = 1e-9 * w2max;
        let mut clipped = false;
        let mut w = [0.0; 4];
        for (wi, s) in w.iter_mut().zip(self.allocation.squared_speeds(wrench)) {
            let s = if s.is_nan() { 0.0 } else { s };
            if s < -tol || s > w2max + tol {
                clipped = true;
            }
            *wi = s.clamp(0.0, w2max).sqrt();
        }
        if clipped {
            self.clipped_steps += 1;
        }
        w
    }

    /// The full dynamics (4) with the paper's angle kinematics
    /// `d(phi)/dt = P`, `d(theta)/dt = Q`, `d(psi)/dt = R` (15), for rotor
    /// speeds `w` (rad/s). Returns `dx/dt` in the state order.
    pub fn derivative(&self, x: &State, w: &[f64; 4]) -> State {
        let wsq = [w[0] * w[0], w[1] * w[1], w[2] * w[2], w[3] * w[3]];
        let [t, mphi, mtheta, mpsi] = self.allocation.wrench(wsq);
        // w_T = -w1 + w2 - w3 + w4 (gyroscopic term of (4))
        let w_t = -w[0] + w[1] - w[2] + w[3];
        let (sphi, cphi) = x[PHI].sin_cos();
        let (sth, cth) = x[THETA].sin_cos();
        let (spsi, cpsi) = x[PSI].sin_cos();
        let [ixx, iyy, izz] = self.inertia;
        let (pp, qq, rr) = (x[P], x[Q], x[R]);
        let mut dx = [0.0; NX];
        dx[0] = x[U];
        dx[1] = x[V];
        dx[2] = x[W];
        // drag on the air-relative velocity (the inertial one in calm air)
        let air = [
            x[U] - self.wind[0],
            x[V] - self.wind[1],
            x[W] - self.wind[2],
        ];
        dx[U] = (sphi * spsi + cphi * sth * cpsi) * t / self.m - self.drag[0] / self.m * air[0];
        dx[V] = (-sphi * cpsi + cphi * sth * spsi) * t / self.m - self.drag[1] / self.m * air[1];
        dx[W] = -self.g + cphi * cth * t / self.m - self.drag[2] / self.m * air[2];
        dx[PHI] = pp;
        dx[THETA] = qq;
        dx[PSI] = rr;
        dx[P] = ((iyy - izz) * qq * rr - self.jr * w_t * qq + mphi - self.ar * pp) / ixx;
        dx[Q] = ((izz - ixx) * pp * rr + self.gyro_q_sign * self.jr * w_t * pp + mtheta
            - self.ar * qq)
            / iyy;
        dx[R] = ((ixx - iyy) * pp * qq + mpsi - self.ar * rr) / izz;
        dx
    }

    /// One classical RK4 step of length `h` with the rotor speeds held.
    pub fn rk4_step(&self, x: &State, w: &[f64; 4], h: f64) -> State {
        self.rk4_nodes(x, [w, w, w], h)
    }

    /// One RK4 step with the rotor speeds `w[0]` at the start, `w[1]` at
    /// the midpoint and `w[2]` at the end of the step.
    fn rk4_nodes(&self, x: &State, w: [&[f64; 4]; 3], h: f64) -> State {
        let add = |a: &State, k: &State, s: f64| -> State {
            let mut o = *a;
            for i in 0..NX {
                o[i] += s * k[i];
            }
            o
        };
        let k1 = self.derivative(x, w[0]);
        let k2 = self.derivative(&add(x, &k1, h / 2.0), w[1]);
        let k3 = self.derivative(&add(x, &k2, h / 2.0), w[1]);
        let k4 = self.derivative(&add(x, &k3, h), w[2]);
        let mut o = *x;
        for i in 0..NX {
            o[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        o
    }

    /// One RK4 step of length `h` towards the commanded rotor speeds
    /// `w_cmd`: held without motor lag; under lag [`Plant::rotors`] follow
    /// the exact response `w_cmd + (w0 - w_cmd) exp(-t / tau)`, taken at
    /// the RK4 nodes.
    pub fn step(&mut self, x: &State, w_cmd: &[f64; 4], h: f64) -> State {
        if self.motor_time_constant > 0.0 {
            let at = |w0: &[f64; 4], t: f64| -> [f64; 4] {
                let decay = (-t / self.motor_time_constant).exp();
                std::array::from_fn(|i| w_cmd[i] + (w0[i] - w_cmd[i]) * decay)
            };
            let w0 = self.rotors;
            let (mid, end) = (at(&w0, h / 2.0), at(&w0, h));
            let out = self.rk4_nodes(x, [&w0, &mid, &end], h);
            self.rotors = end;
            out
        } else {
            self.rotors = *w_cmd;
            self.rk4_step(x, w_cmd, h)
        }
    }

    /// Integrates over `duration` with RK4 steps of [`Plant::dt`] (the last
    /// step shortened if needed), rotor speeds and [`Plant::wind`] held, no
    /// motor lag (the simulation loop steps with [`Plant::step`]).
    pub fn advance(&self, x: &State, w: &[f64; 4], duration: f64) -> State {
        let n = (duration / self.dt - 1e-9).ceil().max(1.0) as usize;
        let h = duration / n as f64;
        let mut s = *x;
        for _ in 0..n {
            s = self.rk4_step(&s, w, h);
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn hover_is_an_equilibrium() {
        let s = Settings::default();
        let mut plant = Plant::new(&s);
        let d = plant.derived;
        let w = plant.rotor_speeds([d.hover_thrust, 0.0, 0.0, 0.0]);
        for wi in w {
            assert_abs_diff_eq!(wi, d.hover_rotor_speed, epsilon = 1e-9);
        }
        let x = crate::state::at_rest([1.0, -2.0, 4.0], 0.3);
        let dx = plant.derivative(&x, &w);
        for v in dx {
            assert_abs_diff_eq!(v, 0.0, epsilon = 1e-12);
        }
        assert_eq!(plant.clipped_steps, 0);
    }

    #[test]
    fn per_rotor_set_contains_the_rotor_feasible_box() {
        let plant = Plant::new(&Settings::default());
        let d = plant.derived;
        let set = plant.allocation.per_rotor_constraints(d.w_max);
        // every corner of the default box is realisable by the rotors
        for k in 0..16 {
            let u: [f64; 4] = std::array::from_fn(|i| {
                if k >> i & 1 == 1 {
                    d.input_max[i]
                } else {
                    d.input_min[i]
                }
            });
            for (row, (lo, hi)) in set.rows.iter().zip(set.lower.iter().zip(&set.upper)) {
                let v: f64 = row.iter().zip(&u).map(|(a, b)| a * b).sum();
                assert!(*lo - 1e-9 <= v && v <= *hi + 1e-9, "corner {u:?}: {v}");
            }
        }
    }

    #[test]
    fn saturation_counts() {
        let mut plant = Plant::new(&Settings::default());
        plant.rotor_speeds([100.0, 0.0, 0.0, 0.0]);
        plant.rotor_speeds([-1.0, 0.0, 0.0, 0.0]);
        plant.rotor_speeds([6.0, 0.0, 0.0, 0.0]);
        assert_eq!(plant.clipped_steps, 2);
    }
}
