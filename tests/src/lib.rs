//! Cross-crate tests, and the models of the schema version 2 instances
//! they share with the benches, among them the cart-pole swing-up
//! (`tests/tests/cart_pole_swingup.rs`, `tests/benches/cold_start.rs`).
#![allow(non_snake_case)]

/// The declarations `ocp/models/*.ocp` (the schema version 2 instances,
/// `ocp/README.md`), each in an `ocp!` call (`build.rs`): a module per
/// model, named after its declared name in snake case.
pub mod ocp_models {
    include!(concat!(env!("OUT_DIR"), "/ocp_models.rs"));
}

/// A cart-pole (`theta = 0` upright) over a horizon long enough to swing the
/// pole up from hanging (`ocp/models/cart_pole_swing_up.ocp`).
pub use ocp_models::cart_pole_swing_up;

/// The parameters of the swing-up's instance 0 in
/// `tests/ocp/cart_pole_swing_up.json` (`SWING_UP` in `make_instances.py`;
/// the test `params_are_instance_0s` compares them): 1.5 s of horizon,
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
