//! The generated prediction models of the paper against hand-written
//! evaluations of (4), (15) and (16), and their Jacobians against central
//! finite differences of the generated dynamics.

use std::marker::PhantomData;

use dnmpc_generated::{
    cnmpc_f, cnmpc_r, mpc_pid, pitch_agent, roll_agent, x_agent, y_agent, z_agent,
};
use dnmpc_solver::Model;

const G: f64 = 9.806;
const M: f64 = 0.65;
const DRAG: f64 = 0.3; // larger than Table 1's 1e-14, so that the drag terms are checked
const IXX: f64 = 7.5e-3;
const IYY: f64 = 7.5e-3;
const IZZ: f64 = 1.3e-2;
const JR: f64 = 4e-4;
const TS: f64 = 0.05;

#[path = "common/rng.rs"]
mod rng;
use rng::Rng;

fn close(got: &[f64], want: &[f64], rel: f64, what: &str) {
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= rel * w.abs().max(1.0),
            "{what}[{i}]: generated {g}, expected {w}"
        );
    }
}

fn euler<const K: usize>(x: [f64; K], f: [f64; K]) -> [f64; K] {
    core::array::from_fn(|i| x[i] + TS * f[i])
}

/// Checks `discrete_jacobians` against central differences of `discrete`.
fn check_jacobians<
    M: Model<NX, NU, NY, NSP, NSB, NIC, NZ>,
    const NX: usize,
    const NU: usize,
    const NY: usize,
    const NSP: usize,
    const NSB: usize,
    const NIC: usize,
    const NZ: usize,
>(
    _model: PhantomData<M>,
    p: M::Params,
    rng: &mut Rng,
    xs: f64,
    us: f64,
    sps: f64,
) {
    for _ in 0..50 {
        let x: [f64; NX] = rng.array(xs);
        let u: [f64; NU] = rng.array(us);
        let sp: [f64; NSP] = rng.array(sps);
        let mut a = [[0.0; NX]; NX];
        let mut b = [[0.0; NU]; NX];
        let f = M::discrete_jacobians(&x, &u, &sp, &p, &mut a, &mut b);
        assert_eq!(f, M::discrete(&x, &u, &sp, &p));
        for j in 0..NX + NU {
            let h = 1e-6
                * if j < NX {
                    x[j].abs().max(1.0)
                } else {
                    u[j - NX].abs().max(1.0)
                };
            let (mut xp, mut xm, mut up, mut um) = (x, x, u, u);
            if j < NX {
                xp[j] += h;
                xm[j] -= h;
            } else {
                up[j - NX] += h;
                um[j - NX] -= h;
            }
            let fp = M::discrete(&xp, &up, &sp, &p);
            let fm = M::discrete(&xm, &um, &sp, &p);
            for i in 0..NX {
                let fd = (fp[i] - fm[i]) / (2.0 * h);
                let exact = if j < NX { a[i][j] } else { b[i][j - NX] };
                assert!(
                    (fd - exact).abs() <= 1e-6 * exact.abs().max(1.0),
                    "{}: dF{i}/dv{j}: exact {exact}, central differences {fd}",
                    M::NAME
                );
            }
        }
    }
}

/// Checks `discrete_hessian` (sum_i adj_i d^2 F_i / dz^2) against central
/// differences of `adj' dF/dz` from `discrete_jacobians`.
fn check_hessian<
    M: Model<NX, NU, NY, NSP, NSB, NIC, NZ>,
    const NX: usize,
    const NU: usize,
    const NY: usize,
    const NSP: usize,
    const NSB: usize,
    const NIC: usize,
    const NZ: usize,
>(
    _model: PhantomData<M>,
    p: M::Params,
    rng: &mut Rng,
    xs: f64,
    us: f64,
    sps: f64,
) {
    for _ in 0..30 {
        let x: [f64; NX] = rng.array(xs);
        let u: [f64; NU] = rng.array(us);
        let sp: [f64; NSP] = rng.array(sps);
        let adj: [f64; NX] = rng.array(1.0);
        let mut w = [[0.0; NZ]; NZ];
        M::discrete_hessian(&x, &u, &sp, &p, &adj, &mut w);
        // g(z) = adj' dF/dz
        let grad = |x: &[f64; NX], u: &[f64; NU]| -> [f64; NZ] {
            let mut a = [[0.0; NX]; NX];
            let mut b = [[0.0; NU]; NX];
            M::discrete_jacobians(x, u, &sp, &p, &mut a, &mut b);
            core::array::from_fn(|j| {
                (0..NX)
                    .map(|i| adj[i] * if j < NX { a[i][j] } else { b[i][j - NX] })
                    .sum()
            })
        };
        for j in 0..NZ {
            let h = 1e-6;
            let (mut xp, mut xm, mut up, mut um) = (x, x, u, u);
            if j < NX {
                xp[j] += h;
                xm[j] -= h;
            } else {
                up[j - NX] += h;
                um[j - NX] -= h;
            }
            let (gp, gm) = (grad(&xp, &up), grad(&xm, &um));
            for a in 0..NZ {
                let fd = (gp[a] - gm[a]) / (2.0 * h);
                assert!(
                    (fd - w[a][j]).abs() <= 1e-6 * w[a][j].abs().max(1.0),
                    "{}: d2L/dz{a}dz{j}: exact {}, central differences {fd}",
                    M::NAME,
                    w[a][j]
                );
            }
        }
    }
}

fn z_params() -> z_agent::Params {
    z_agent::Params {
        g: G,
        m: M,
        Az: DRAG,
        ts: TS,
        q_z: 10.0,
        p_z: 10.0,
        r_T: 0.09,
        T_ref: 0.0,
        T_min: 0.0,
        T_max: 12.0,
    }
}
fn x_params() -> x_agent::Params {
    x_agent::Params {
        m: M,
        Ax: DRAG,
        ts: TS,
        q_x: 35.0,
        p_x: 35.0,
        r_theta: 50.0,
        theta_max: 0.2618,
    }
}
fn y_params() -> y_agent::Params {
    y_agent::Params {
        m: M,
        Ay: DRAG,
        ts: TS,
        q_y: 35.0,
        p_y: 35.0,
        r_phi: 50.0,
        phi_max: 0.2618,
    }
}
fn roll_params() -> roll_agent::Params {
    roll_agent::Params {
        Ixx: IXX,
        Ar: DRAG,
        ts: TS,
        q_phi: 200.0,
        p_phi: 200.0,
        r_M: 20.0,
        M_max: 0.3,
        tilt_max: 0.2618,
        c1: 1e4,
        c2: 1e4,
    }
}
fn pitch_params() -> pitch_agent::Params {
    pitch_agent::Params {
        Iyy: IYY,
        Ar: DRAG,
        ts: TS,
        q_theta: 200.0,
        p_theta: 200.0,
        r_M: 20.0,
        M_max: 0.3,
        tilt_max: 0.2618,
        c1: 1e4,
        c2: 1e4,
    }
}
fn r_params() -> cnmpc_r::Params {
    cnmpc_r::Params {
        g: G,
        m: M,
        Ax: DRAG,
        Ay: 0.8 * DRAG,
        Az: 1.1 * DRAG,
        Ar: 0.5 * DRAG,
        Ixx: IXX,
        Iyy: IYY,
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
        T_ref: 0.0,
        T_min: 3.0,
        T_max: 9.5,
        M_max: 0.3,
        tilt_max: 0.2618,
        c1: 1e4,
        c2: 1e4,
        // the rotor rows (off in these tests)
        b: 1.0,
        l: 1.0,
        w2_max: 1.0,
    }
}
fn f_params(gyro_q: f64) -> cnmpc_f::Params {
    cnmpc_f::Params {
        g: G,
        m: M,
        Ax: DRAG,
        Ay: 0.8 * DRAG,
        Az: 1.1 * DRAG,
        Ar: 0.5 * DRAG,
        Jr: JR,
        Ixx: IXX,
        Iyy: IYY,
        Izz: IZZ,
        gyro_p: -1.0,
        gyro_q,
        ts: TS,
        q_x: 15.0,
        q_y: 15.0,
        q_z: 150.0,
        q_psi: 0.0,
        p_x: 15.0,
        p_y: 15.0,
        p_z: 150.0,
        p_psi: 0.0,
        r_T: 0.5,
        r_Mphi: 8.0,
        r_Mtheta: 8.0,
        r_Mpsi: 0.01,
        T_ref: 0.0,
        T_min: 3.0,
        T_max: 9.5,
        M_max: 0.3,
        Mpsi_max: 0.04,
        tilt_max: 0.2618,
        c1: 1e4,
        c2: 1e4,
        // the rotor rows (off in these tests)
        b: 1.0,
        l: 1.0,
        d_m: 1.0,
        w2_max: 1.0,
    }
}
fn pid_params() -> mpc_pid::Params {
    mpc_pid::Params {
        g: G,
        m: M,
        Ax: DRAG,
        Ay: 0.8 * DRAG,
        Az: 1.1 * DRAG,
        ts: TS,
        q_x: 10.0,
        q_y: 10.0,
        q_z: 10.0,
        p_x: 10.0,
        p_y: 10.0,
        p_z: 10.0,
        r_T: 0.09,
        r_phi: 0.09,
        r_theta: 0.09,
        T_ref: 0.0,
        T_min: 3.0,
        T_max: 9.5,
        tilt_max: 0.2618,
    }
}

/// (16a)-(16j): the five agents, forward Euler.
#[test]
fn agents_match_equations_16() {
    let mut rng = Rng::new(7);
    for _ in 0..200 {
        let [z, w]: [f64; 2] = rng.array(3.0);
        let t = 6.0 + 3.0 * rng.next();
        let got = z_agent::discrete(&[z, w], &[t], &[0.0], &z_params());
        close(
            &got,
            &euler([z, w], [w, -G + (t - DRAG * w) / M]),
            1e-12,
            "Z (16b)",
        );

        let [x, u]: [f64; 2] = rng.array(3.0);
        let th = 0.3 * rng.next();
        let got = x_agent::discrete(&[x, u], &[th], &[t, 0.0], &x_params());
        close(
            &got,
            &euler([x, u], [u, (th.sin() * t - DRAG * u) / M]),
            1e-12,
            "X (16d)",
        );

        let got = y_agent::discrete(&[x, u], &[th], &[t, 0.0], &y_params());
        close(
            &got,
            &euler([x, u], [u, (-th.sin() * t - DRAG * u) / M]),
            1e-12,
            "Y (16f)",
        );

        let [phi, pr]: [f64; 2] = rng.array(0.5);
        let mm = 0.3 * rng.next();
        let got = roll_agent::discrete(&[phi, pr], &[mm], &[], &roll_params());
        close(
            &got,
            &euler([phi, pr], [pr, mm / IXX - DRAG * pr]),
            1e-12,
            "roll (16h)",
        );
        let got = pitch_agent::discrete(&[phi, pr], &[mm], &[], &pitch_params());
        close(
            &got,
            &euler([phi, pr], [pr, mm / IYY - DRAG * pr]),
            1e-12,
            "pitch (16j)",
        );
    }
}

/// (15): CNMPC-R's reduced model, state order x U y V z W phi P theta Q.
#[test]
fn reduced_model_matches_equation_15() {
    let mut rng = Rng::new(11);
    let p = r_params();
    for _ in 0..200 {
        let s: [f64; 10] = rng.array(0.5);
        let [x, uu, y, v, z, w, phi, pr, th, q] = s;
        let _ = (x, y, z);
        let u = [6.0 + 3.0 * rng.next(), 0.3 * rng.next(), 0.3 * rng.next()];
        let f = [
            uu,
            (th.sin() * u[0] - p.Ax * uu) / M,
            v,
            (-phi.sin() * u[0] - p.Ay * v) / M,
            w,
            -G + (u[0] - p.Az * w) / M,
            pr,
            u[1] / IXX - p.Ar * pr,
            q,
            u[2] / IYY - p.Ar * q,
        ];
        close(
            &cnmpc_r::discrete(&s, &u, &[0.0; 3], &p),
            &euler(s, f),
            1e-12,
            "CNMPC-R (15)",
        );
    }
}

/// (4) with the gyroscopic term, state order x y z U V W phi theta psi P Q R.
fn full_rhs(s: [f64; 12], u: [f64; 4], wt: f64, p: &cnmpc_f::Params) -> [f64; 12] {
    let [_, _, _, uu, v, w, phi, th, psi, pr, q, r] = s;
    let (sf, cf) = phi.sin_cos();
    let (st, ct) = th.sin_cos();
    let (sp, cp) = psi.sin_cos();
    let [t, mphi, mth, mpsi] = u;
    [
        uu,
        v,
        w,
        (sf * sp + cf * st * cp) * t / M - p.Ax * uu / M,
        (-sf * cp + cf * st * sp) * t / M - p.Ay * v / M,
        -G + cf * ct * t / M - p.Az * w / M,
        pr,
        q,
        r,
        ((IYY - IZZ) * q * r + p.gyro_p * JR * wt * q + mphi - p.Ar * pr) / IXX,
        ((IZZ - IXX) * pr * r + p.gyro_q * JR * wt * pr + mth - p.Ar * q) / IYY,
        ((IXX - IYY) * pr * q + mpsi - p.Ar * r) / IZZ,
    ]
}

#[test]
fn full_model_matches_equation_4() {
    let mut rng = Rng::new(13);
    for gyro_q in [1.0, -1.0] {
        let p = f_params(gyro_q);
        for _ in 0..200 {
            let s: [f64; 12] = rng.array(1.0);
            let u = [
                6.0 + 3.0 * rng.next(),
                0.3 * rng.next(),
                0.3 * rng.next(),
                0.04 * rng.next(),
            ];
            let wt = 20.0 * rng.next();
            let got = cnmpc_f::discrete(&s, &u, &[wt, 0.0, 0.0, 0.0], &p);
            close(
                &got,
                &euler(s, full_rhs(s, u, wt, &p)),
                1e-12,
                "CNMPC-F (4)",
            );
            close(
                &cnmpc_f::continuous(&s, &u, &[wt, 0.0, 0.0, 0.0], &p),
                &full_rhs(s, u, wt, &p),
                1e-12,
                "f (4)",
            );
        }
    }
}

#[test]
fn translational_model_matches_equation_15() {
    let mut rng = Rng::new(17);
    let p = pid_params();
    for _ in 0..200 {
        let s: [f64; 6] = rng.array(2.0);
        let [_, uu, _, v, _, w] = s;
        let u = [6.0 + 3.0 * rng.next(), 0.3 * rng.next(), 0.3 * rng.next()];
        let f = [
            uu,
            (u[2].sin() * u[0] - p.Ax * uu) / M,
            v,
            (-u[1].sin() * u[0] - p.Ay * v) / M,
            w,
            -G + (u[0] - p.Az * w) / M,
        ];
        close(
            &mpc_pid::discrete(&s, &u, &[0.0; 3], &p),
            &euler(s, f),
            1e-12,
            "MPC-PID (15)",
        );
    }
}

#[test]
fn jacobians_match_central_differences() {
    let mut rng = Rng::new(19);
    check_jacobians(
        PhantomData::<z_agent::Problem>,
        z_params(),
        &mut rng,
        3.0,
        8.0,
        1.0,
    );
    check_jacobians(
        PhantomData::<x_agent::Problem>,
        x_params(),
        &mut rng,
        3.0,
        0.3,
        8.0,
    );
    check_jacobians(
        PhantomData::<y_agent::Problem>,
        y_params(),
        &mut rng,
        3.0,
        0.3,
        8.0,
    );
    check_jacobians(
        PhantomData::<roll_agent::Problem>,
        roll_params(),
        &mut rng,
        0.5,
        0.3,
        1.0,
    );
    check_jacobians(
        PhantomData::<pitch_agent::Problem>,
        pitch_params(),
        &mut rng,
        0.5,
        0.3,
        1.0,
    );
    check_jacobians(
        PhantomData::<cnmpc_r::Problem>,
        r_params(),
        &mut rng,
        0.5,
        0.3,
        1.0,
    );
    check_jacobians(
        PhantomData::<cnmpc_f::Problem>,
        f_params(1.0),
        &mut rng,
        1.0,
        0.3,
        20.0,
    );
    check_jacobians(
        PhantomData::<mpc_pid::Problem>,
        pid_params(),
        &mut rng,
        2.0,
        0.3,
        1.0,
    );
}

#[test]
fn second_order_terms_match_central_differences() {
    let mut rng = Rng::new(23);
    check_hessian(
        PhantomData::<z_agent::Problem>,
        z_params(),
        &mut rng,
        3.0,
        8.0,
        1.0,
    );
    check_hessian(
        PhantomData::<x_agent::Problem>,
        x_params(),
        &mut rng,
        3.0,
        0.3,
        8.0,
    );
    check_hessian(
        PhantomData::<y_agent::Problem>,
        y_params(),
        &mut rng,
        3.0,
        0.3,
        8.0,
    );
    check_hessian(
        PhantomData::<roll_agent::Problem>,
        roll_params(),
        &mut rng,
        0.5,
        0.3,
        1.0,
    );
    check_hessian(
        PhantomData::<cnmpc_r::Problem>,
        r_params(),
        &mut rng,
        0.5,
        0.3,
        1.0,
    );
    check_hessian(
        PhantomData::<cnmpc_f::Problem>,
        f_params(1.0),
        &mut rng,
        1.0,
        0.3,
        20.0,
    );
    check_hessian(
        PhantomData::<mpc_pid::Problem>,
        pid_params(),
        &mut rng,
        2.0,
        0.3,
        1.0,
    );
}

#[test]
fn linear_agents_have_constant_jacobians() {
    const {
        assert!(z_agent::A_CONSTANT && z_agent::B_CONSTANT);
        assert!(roll_agent::A_CONSTANT && roll_agent::B_CONSTANT);
        assert!(pitch_agent::A_CONSTANT && pitch_agent::B_CONSTANT);
        assert!(x_agent::A_CONSTANT && !x_agent::B_CONSTANT);
        assert!(!cnmpc_f::A_CONSTANT && !cnmpc_f::B_CONSTANT);
    };
}

#[test]
fn tilt_bounds_start_where_an_input_reaches_them() {
    // Under forward Euler the stage-1 angle does not depend on any input (SPEC.md).
    assert_eq!(roll_agent::FIRST_BOUNDED_STAGE, 2);
    assert_eq!(pitch_agent::FIRST_BOUNDED_STAGE, 2);
    assert_eq!(cnmpc_r::FIRST_BOUNDED_STAGE, 2);
    assert_eq!(cnmpc_f::FIRST_BOUNDED_STAGE, 2);
}
