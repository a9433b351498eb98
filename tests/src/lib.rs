//! Cross-crate tests, and a user's model they share with the benches: the
//! cart-pole swing-up (`tests/tests/cart_pole_swingup.rs`,
//! `tests/benches/cold_start.rs`).
#![allow(non_snake_case)]

dnmpc_codegen_macro::ocp! {
    /// A cart-pole (`theta = 0` upright) over a horizon long enough to swing
    /// the pole up from hanging.
    name: CartPoleSwingUp,
    states: [s, theta, v, omega],
    inputs: [F],
    params: [mc, mp, l, g, ts, q_s, q_theta, q_v, q_omega, p_s, p_theta, p_v, p_omega, r_F, F_max, s_max, c1, c2],
    dynamics: {
        d(s)/dt = v;
        d(theta)/dt = omega;
        d(v)/dt = (F + mp * sin(theta) * (l * powi(omega, 2) - g * cos(theta)))
            / (mc + mp * powi(sin(theta), 2));
        d(omega)/dt = (-F * cos(theta) - mp * l * powi(omega, 2) * cos(theta) * sin(theta)
            + (mc + mp) * g * sin(theta)) / (l * (mc + mp * powi(sin(theta), 2)));
    },
    discretization: rk4(ts),
    horizon: 50,
    outputs: [s, theta, v, omega],
    cost: { q: [q_s, q_theta, q_v, q_omega], r: [r_F], p: [p_s, p_theta, p_v, p_omega] },
    bounds: {
        F: [-F_max, F_max],
        s: soft [-s_max, s_max] penalty(c1, c2),
    },
}

/// The values of `tests/ocp/cart_pole_swingup.py`'s `PARAMS` (the test
/// `reference_matches_the_declaration` compares them): 1.5 s of horizon,
/// |F| <= 10, the cart held to |s| <= 0.5 by its soft bound.
pub fn params() -> cart_pole_swing_up::Params {
    cart_pole_swing_up::Params {
        mc: 1.0,
        mp: 0.1,
        l: 0.5,
        g: 9.81,
        ts: 0.03,
        q_s: 0.1,
        q_theta: 0.1,
        q_v: 0.01,
        q_omega: 0.01,
        p_s: 100.0,
        p_theta: 1000.0,
        p_v: 100.0,
        p_omega: 100.0,
        r_F: 0.01,
        F_max: 10.0,
        s_max: 0.5,
        c1: 100.0,
        c2: 100.0,
    }
}

/// Hanging at rest: `theta = pi` (`theta = 0` is upright).
pub const X0: [f64; cart_pole_swing_up::NX] = [0.0, core::f64::consts::PI, 0.0, 0.0];
