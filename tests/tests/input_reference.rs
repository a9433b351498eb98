//! `Solver::set_input_reference` (offset-free tracking's per-step update)
//! keeps the set-up (the constant-A agents' factor and tables) yet solves
//! exactly as a rebuild would: bitwise the same closed loop as `set_data`
//! with the new `u_ref`, bitwise the same cold solve as a solver freshly
//! built with it, and every solve passes the independent KKT check.
#[macro_use]
mod common;

use common::Ocp;
use dnmpc_generated::{cnmpc_r, x_agent, z_agent};
use dnmpc_solver::{OcpData, Status};

const G: f64 = 9.806;
const M: f64 = 0.65;
const DRAG: f64 = 0.3;
const TS: f64 = 0.05;

/// Flies `steps` closed-loop steps of two solvers from `make(None)`: one
/// updated by `set_input_reference(uref(t))`, the other by `set_data` with
/// that `u_ref`; both must agree bit for bit and pass the KKT check. Then a
/// new reference after `reset` must solve as `make(Some(data))` does.
#[allow(clippy::too_many_arguments)]
fn check<
    S: Ocp<NX, NU, NY, NSP, NSB, NIC, N, N1>,
    const NX: usize,
    const NU: usize,
    const NY: usize,
    const NSP: usize,
    const NSB: usize,
    const NIC: usize,
    const N: usize,
    const N1: usize,
>(
    make: impl Fn(Option<OcpData<NU, NY, NSB, NIC>>) -> Box<S>,
    params: S::Params,
    x0: [f64; NX],
    reference: [[f64; NY]; N1],
    stage: impl Fn(&[[f64; NU]; N], usize) -> [[f64; NSP]; N],
    uref: impl Fn(usize) -> [f64; NU],
    steps: usize,
) {
    let (mut a, mut b) = (make(None), make(None));
    let mut x = x0;
    for t in 0..steps {
        let u = uref(t);
        a.set_input_reference(u);
        let mut d = *b.data();
        d.u_ref = u;
        b.set_data(d);
        assert_eq!(a.data().u_ref, u);
        let sp = stage(a.inputs(), t);
        let (ra, rb) = (a.solve(&x, &reference, &sp), b.solve(&x, &reference, &sp));
        assert_eq!(ra.status, Status::Converged, "{} step {t}: {ra:?}", S::NAME);
        assert_eq!(
            (ra.sqp_iterations, ra.qp_iterations, ra.status),
            (rb.sqp_iterations, rb.qp_iterations, rb.status),
            "{} step {t}",
            S::NAME
        );
        assert_eq!(a.inputs(), b.inputs(), "{} step {t}: inputs", S::NAME);
        assert_eq!(a.states(), b.states(), "{} step {t}: states", S::NAME);
        let (st, fe, co) = common::kkt_check(&*a, &x, &reference, &sp, &params);
        assert!(
            st <= 1e-8 && fe <= 1e-8 && co <= 1e-8,
            "{} step {t}: KKT {st:e} {fe:e} {co:e}",
            S::NAME
        );
        x = S::discrete(&x, &a.inputs()[0], &sp[0], &params);
    }
    // A new reference on the flown solver, cold, against a fresh one.
    let u = uref(steps);
    a.set_input_reference(u);
    a.reset();
    let mut d = *a.data();
    d.u_ref = u;
    let mut c = make(Some(d));
    let sp = stage(c.inputs(), steps);
    let (ra, rc) = (a.solve(&x, &reference, &sp), c.solve(&x, &reference, &sp));
    assert_eq!(ra.status, Status::Converged, "{}: {ra:?}", S::NAME);
    assert_eq!(
        (ra.sqp_iterations, ra.qp_iterations),
        (rc.sqp_iterations, rc.qp_iterations),
        "{}",
        S::NAME
    );
    assert_eq!(
        a.inputs(),
        c.inputs(),
        "{}: against a fresh solver",
        S::NAME
    );
    assert_eq!(
        a.states(),
        c.states(),
        "{}: against a fresh solver",
        S::NAME
    );
}

/// An input reference that moves every step, as offset-free tracking's does.
fn wobble(t: usize, centre: f64, amplitude: f64) -> f64 {
    centre + amplitude * (0.7 * t as f64).sin()
}

#[test]
fn z_agent_keeps_its_factor_and_solves_as_rebuilt() {
    let params = z_agent::Params {
        g: G,
        m: M,
        Az: DRAG,
        ts: TS,
        q_z: 10.0,
        p_z: 10.0,
        r_T: 0.09,
        T_ref: M * G,
        T_min: 0.0,
        T_max: 12.0,
    };
    let opts = z_agent::default_options();
    check(
        |d| match d {
            Some(d) => z_agent::Solver::boxed_with_data(params, d, opts),
            None => z_agent::Solver::boxed(params, opts),
        },
        params,
        [0.0, 0.0],
        [[1.0]; z_agent::N + 1],
        |_, t| [[0.3 * (0.3 * t as f64).cos()]; z_agent::N],
        |t| [wobble(t, M * G, 1.5)],
        30,
    );
}

#[test]
fn x_agent_keeps_its_factor_and_solves_as_rebuilt() {
    let params = x_agent::Params {
        m: M,
        Ax: DRAG,
        ts: TS,
        q_x: 35.0,
        p_x: 35.0,
        r_theta: 50.0,
        theta_max: 0.2618,
    };
    let opts = x_agent::default_options();
    check(
        |d| match d {
            Some(d) => x_agent::Solver::boxed_with_data(params, d, opts),
            None => x_agent::Solver::boxed(params, opts),
        },
        params,
        [0.0, 0.0],
        [[2.0]; x_agent::N + 1],
        |_, t| [[M * G, 0.4 * (0.2 * t as f64).sin()]; x_agent::N],
        |t| [wobble(t, 0.0, 0.1)],
        30,
    );
}

#[test]
fn cnmpc_r_solves_as_rebuilt() {
    let params = cnmpc_r::Params {
        g: G,
        m: M,
        Ax: DRAG,
        Ay: 0.8 * DRAG,
        Az: 1.1 * DRAG,
        Ar: 0.5 * DRAG,
        Ixx: 7.5e-3,
        Iyy: 7.5e-3,
        ts: TS,
        q_x: 5.0,
        q_y: 5.0,
        q_z: 80.0,
        p_x: 5.0,
        p_y: 5.0,
        p_z: 80.0,
        r_T: 0.1,
        r_Mphi: 7.0,
        r_Mtheta: 7.0,
        T_ref: M * G,
        T_min: 3.0,
        T_max: 9.5,
        M_max: 0.3,
        tilt_max: 0.2618,
        c1: 1e4,
        c2: 1e4,
        b: 1.0,
        l: 1.0,
        w2_max: 1.0,
    };
    let opts = cnmpc_r::default_options();
    check(
        |d| match d {
            Some(d) => cnmpc_r::Solver::boxed_with_data(params, d, opts),
            None => cnmpc_r::Solver::boxed(params, opts),
        },
        params,
        [0.0; 10],
        [[1.0, -0.5, 1.0]; cnmpc_r::N + 1],
        |_, t| [[0.2, -0.1, 0.3 * (0.3 * t as f64).cos()]; cnmpc_r::N],
        |t| [wobble(t, M * G, 0.8), 0.0, 0.0],
        12,
    );
}
