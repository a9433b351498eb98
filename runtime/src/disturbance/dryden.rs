//! Dryden turbulence, MIL-F-8785C forms, driven by unit white noise and
//! discretised exactly (the sampled process has the continuous one's
//! covariance at every sample):
//!
//! - longitudinal `H_u(s) = sigma_u sqrt(2 T_u) / (1 + T_u s)`,
//! - lateral and vertical `H(s) = sigma sqrt(T) (1 + sqrt(3) T s) / (1 + T s)^2`,
//!
//! with `T = L / V` (length scale over airspeed). These are the standard's
//! `sigma sqrt(2 L / (pi V))` and `sigma sqrt(L / (pi V))` for noise of
//! spectral density `1 / pi`. Their autocorrelations are
//! `R_u(tau) = sigma_u^2 exp(-V tau / L_u)` and
//! `R_v(tau) = sigma_v^2 (1 - V tau / (2 L_v)) exp(-V tau / L_v)`.

use super::rng::Rng;

/// The longitudinal, first-order filter: an exact AR(1) at step `h`.
#[derive(Debug, Clone, PartialEq)]
struct FirstOrder {
    sigma: f64,
    time_constant: f64,
    gust: f64,
    /// The step's coefficients `(h, [a, b])` of the last `h`: the plant
    /// steps by a constant `h`, and recomputing them was most of a run's time.
    coef: Option<(f64, [f64; 2])>,
}

impl FirstOrder {
    fn step(&mut self, h: f64, rng: &mut Rng) {
        let [a, b] = match self.coef {
            Some((last, c)) if last == h => c,
            _ => {
                let r = h / self.time_constant;
                let c = [(-r).exp(), self.sigma * (-(-2.0 * r).exp_m1()).sqrt()];
                self.coef = Some((h, c));
                c
            }
        };
        self.gust = a * self.gust + b * rng.normal();
    }
}

/// `int_0^h tau^n exp(-c tau) dtau` for `n` = 0, 1, 2, without cancellation
/// (a series when `c h <= 1`).
fn moments(c: f64, h: f64) -> [f64; 3] {
    let ch = c * h;
    if ch > 1.0 {
        let e = (-ch).exp();
        [
            -(-ch).exp_m1() / c,
            (1.0 - e * (1.0 + ch)) / (c * c),
            (2.0 - e * (2.0 + 2.0 * ch + ch * ch)) / (c * c * c),
        ]
    } else {
        let mut out = [0.0; 3];
        for (n, o) in out.iter_mut().enumerate() {
            // sum_k (-c h)^k h^(n+1) / (k! (n + k + 1))
            let mut term = h.powi(n as i32 + 1); // (-ch)^k / k! h^(n+1)
            let mut sum = 0.0;
            for k in 0..40 {
                sum += term / (n + k + 1) as f64;
                term *= -ch / (k + 1) as f64;
            }
            *o = sum;
        }
        out
    }
}

/// The lateral or vertical, second-order filter as the cascade
/// `x1' = -x1 / T + eta`, `x2' = -x2 / T + x1`,
/// `gust = sigma / T^(3/2) (sqrt(3) T x1 + (1 - sqrt(3)) x2)`.
#[derive(Debug, Clone, PartialEq)]
struct SecondOrder {
    sigma: f64,
    time_constant: f64,
    x: [f64; 2],
    /// The step's coefficients `(h, [e, l11, l21, l22])` of the last `h` (as
    /// [`FirstOrder::coef`]).
    coef: Option<(f64, [f64; 4])>,
}

impl SecondOrder {
    /// The stationary covariance of `x` (unit white noise).
    fn stationary(t: f64) -> [[f64; 2]; 2] {
        let p12 = t * t / 4.0;
        [[t / 2.0, p12], [p12, t * t * t / 4.0]]
    }

    fn gust(&self) -> f64 {
        let t = self.time_constant;
        let s3 = 3f64.sqrt();
        self.sigma / (t * t.sqrt()) * (s3 * t * self.x[0] + (1.0 - s3) * self.x[1])
    }

    fn step(&mut self, h: f64, rng: &mut Rng) {
        let [e, l11, l21, l22] = match self.coef {
            Some((last, c)) if last == h => c,
            _ => {
                let t = self.time_constant;
                let e = (-h / t).exp();
                // discrete noise covariance int_0^h e^(A s) B B' e^(A' s) ds,
                // e^(A s) B = exp(-s / T) [1, s]
                let [q11, q12, q22] = moments(2.0 / t, h);
                let l11 = q11.sqrt();
                let l21 = q12 / l11;
                let l22 = (q22 - l21 * l21).max(0.0).sqrt();
                self.coef = Some((h, [e, l11, l21, l22]));
                [e, l11, l21, l22]
            }
        };
        let (n1, n2) = (rng.normal(), rng.normal());
        let [x1, x2] = self.x;
        self.x = [e * x1 + l11 * n1, e * (h * x1 + x2) + l21 * n1 + l22 * n2];
    }
}

/// Dryden turbulence: gust velocities `[u_g, v_g, w_g]` (m/s) along the
/// longitudinal, lateral and vertical axes, stationary from the start.
#[derive(Debug, Clone, PartialEq)]
pub struct Dryden {
    u: FirstOrder,
    v: SecondOrder,
    w: SecondOrder,
    rng: Rng,
}

impl Dryden {
    /// Turbulence of intensities `sigma` (m/s) and length scales `length`
    /// (m) at airspeed `airspeed` (m/s), its initial state drawn from the
    /// stationary distribution with `rng`.
    pub fn new(sigma: [f64; 3], length: [f64; 3], airspeed: f64, mut rng: Rng) -> Dryden {
        let t = length.map(|l| l / airspeed);
        let u = FirstOrder {
            sigma: sigma[0],
            time_constant: t[0],
            gust: sigma[0] * rng.normal(),
            coef: None,
        };
        let second = |sigma: f64, t: f64, rng: &mut Rng| {
            let p = SecondOrder::stationary(t);
            let l11 = p[0][0].sqrt();
            let l21 = p[1][0] / l11;
            let l22 = (p[1][1] - l21 * l21).sqrt();
            let (n1, n2) = (rng.normal(), rng.normal());
            SecondOrder {
                sigma,
                time_constant: t,
                x: [l11 * n1, l21 * n1 + l22 * n2],
                coef: None,
            }
        };
        let v = second(sigma[1], t[1], &mut rng);
        let w = second(sigma[2], t[2], &mut rng);
        Dryden { u, v, w, rng }
    }

    /// The current gust velocities `[u_g, v_g, w_g]` (m/s).
    pub fn gust(&self) -> [f64; 3] {
        [self.u.gust, self.v.gust(), self.w.gust()]
    }

    /// Advances the filters by `h` seconds (exact discretisation).
    pub fn step(&mut self, h: f64) {
        self.u.step(h, &mut self.rng);
        self.v.step(h, &mut self.rng);
        self.w.step(h, &mut self.rng);
    }

    /// Number of random words drawn so far.
    pub fn draws(&self) -> u64 {
        self.rng.draws
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moments_agree_across_the_switch() {
        let c = 2.0;
        let below = moments(c, 0.5 - 1e-12);
        let above = moments(c, 0.5 + 1e-12);
        for i in 0..3 {
            assert!((below[i] - above[i]).abs() < 1e-10 * above[i].abs());
        }
    }

    #[test]
    fn stationary_output_variance_is_sigma_squared() {
        let t = 3.0;
        let p = SecondOrder::stationary(t);
        let s3 = 3f64.sqrt();
        let c = [s3 * t / (t * t.sqrt()), (1.0 - s3) / (t * t.sqrt())];
        let var = c[0] * c[0] * p[0][0] + 2.0 * c[0] * c[1] * p[0][1] + c[1] * c[1] * p[1][1];
        assert!((var - 1.0).abs() < 1e-12);
    }
}
