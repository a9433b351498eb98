//! The paper's prediction models discretised with one RK4 step (input
//! held): the generated `<model>_rk4` modules of `generated/` (declared in
//! `generated/models/*_rk4.ocp`, the Euler declarations with
//! `discretization: rk4(ts)`), against a hand-written RK4 step of (4), (15)
//! and (16) (1e-12), and their exact Jacobians against central differences.

use dnmpc_generated::{
    cnmpc_f_rk4, cnmpc_r_rk4, mpc_pid_rk4, pitch_agent_rk4, roll_agent_rk4, x_agent_rk4,
    y_agent_rk4, z_agent_rk4,
};

const G: f64 = 9.806;
const M: f64 = 0.65;
const IXX: f64 = 7.5e-3;
const IYY: f64 = 7.5e-3;
const IZZ: f64 = 1.3e-2;
const JR: f64 = 4e-4;
const TS: f64 = 0.05;
const DRAG: f64 = 0.3;

#[path = "common/rng.rs"]
mod rng;
use rng::Rng;

/// One classical RK4 step of `f` with the input held.
fn rk4<const K: usize>(x: [f64; K], f: &dyn Fn([f64; K]) -> [f64; K]) -> [f64; K] {
    let add = |a: [f64; K], b: [f64; K], c: f64| -> [f64; K] {
        core::array::from_fn(|i| a[i] + c * b[i])
    };
    let k1 = f(x);
    let k2 = f(add(x, k1, TS / 2.0));
    let k3 = f(add(x, k2, TS / 2.0));
    let k4 = f(add(x, k3, TS));
    core::array::from_fn(|i| x[i] + TS / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
}

fn close(got: &[f64], want: &[f64], what: &str) {
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= 1e-12 * w.abs().max(1.0),
            "{what}[{i}]: generated {g}, hand-written {w}"
        );
    }
}

fn f_params() -> cnmpc_f_rk4::Params {
    cnmpc_f_rk4::Params::from_slice(&by_name(cnmpc_f_rk4::PARAM_NAMES)).expect("sizes")
}

fn r_params() -> cnmpc_r_rk4::Params {
    cnmpc_r_rk4::Params::from_slice(&by_name(cnmpc_r_rk4::PARAM_NAMES)).expect("sizes")
}

/// Parameter values by name: `ts` is `TS`, each drag a multiple of `DRAG`,
/// the mass and inertias the paper's, the standard gyroscopic signs, the
/// rest (weights, bounds) 1.
fn by_name<const K: usize>(names: [&str; K]) -> [f64; K] {
    names.map(|name| match name {
        "g" => G,
        "m" => M,
        "Ax" => DRAG,
        "Ay" => 0.8 * DRAG,
        "Az" => 1.1 * DRAG,
        "Ar" => 0.5 * DRAG,
        "Jr" => JR,
        "Ixx" => IXX,
        "Iyy" => IYY,
        "Izz" => IZZ,
        "gyro_p" => -1.0,
        "gyro_q" => 1.0,
        "ts" => TS,
        _ => 1.0,
    })
}

/// (4) with the standard gyroscopic signs, state order x y z U V W phi theta psi P Q R.
fn full_rhs(s: [f64; 12], u: [f64; 4], wt: f64) -> [f64; 12] {
    let [_, _, _, uu, v, w, phi, th, psi, pr, q, r] = s;
    let (sf, cf) = phi.sin_cos();
    let (st, ct) = th.sin_cos();
    let (sp, cp) = psi.sin_cos();
    let [t, mphi, mth, mpsi] = u;
    [
        uu,
        v,
        w,
        (sf * sp + cf * st * cp) * t / M - DRAG * uu / M,
        (-sf * cp + cf * st * sp) * t / M - 0.8 * DRAG * v / M,
        -G + cf * ct * t / M - 1.1 * DRAG * w / M,
        pr,
        q,
        r,
        ((IYY - IZZ) * q * r - JR * wt * q + mphi - 0.5 * DRAG * pr) / IXX,
        ((IZZ - IXX) * pr * r + JR * wt * pr + mth - 0.5 * DRAG * q) / IYY,
        ((IXX - IYY) * pr * q + mpsi - 0.5 * DRAG * r) / IZZ,
    ]
}

#[test]
fn full_model_rk4_matches_equation_4() {
    let mut rng = Rng::new(31);
    let p = f_params();
    for _ in 0..200 {
        let s: [f64; 12] = rng.array(1.0);
        let u = [
            6.0 + 3.0 * rng.next(),
            0.3 * rng.next(),
            0.3 * rng.next(),
            0.04 * rng.next(),
        ];
        let wt = 20.0 * rng.next();
        let want = rk4(s, &|x| full_rhs(x, u, wt));
        close(
            &cnmpc_f_rk4::discrete(&s, &u, &[wt, 0.0, 0.0, 0.0], &p),
            &want,
            "CNMPC-F RK4 (4)",
        );
    }
}

#[test]
fn reduced_model_rk4_matches_equation_15() {
    let mut rng = Rng::new(37);
    let p = r_params();
    for _ in 0..200 {
        let s: [f64; 10] = rng.array(0.5);
        let u = [6.0 + 3.0 * rng.next(), 0.3 * rng.next(), 0.3 * rng.next()];
        let f = |x: [f64; 10]| -> [f64; 10] {
            let [_, uu, _, v, _, w, phi, pr, th, q] = x;
            [
                uu,
                (th.sin() * u[0] - DRAG * uu) / M,
                v,
                (-phi.sin() * u[0] - 0.8 * DRAG * v) / M,
                w,
                -G + (u[0] - 1.1 * DRAG * w) / M,
                pr,
                u[1] / IXX - 0.5 * DRAG * pr,
                q,
                u[2] / IYY - 0.5 * DRAG * q,
            ]
        };
        close(
            &cnmpc_r_rk4::discrete(&s, &u, &[0.0; 3], &p),
            &rk4(s, &f),
            "CNMPC-R RK4 (15)",
        );
    }
}

#[test]
fn agents_rk4_match_equations_16() {
    let mut rng = Rng::new(41);
    let xp = x_agent_rk4::Params {
        m: M,
        Ax: DRAG,
        ts: TS,
        q_x: 1.0,
        p_x: 1.0,
        r_theta: 1.0,
        theta_max: 0.3,
    };
    let rp = roll_agent_rk4::Params {
        Ixx: IXX,
        Ar: DRAG,
        ts: TS,
        q_phi: 1.0,
        p_phi: 1.0,
        r_M: 1.0,
        M_max: 0.3,
        tilt_max: 0.26,
        c1: 1.0,
        c2: 1.0,
    };
    for _ in 0..200 {
        let s: [f64; 2] = rng.array(2.0);
        let th = 0.3 * rng.next();
        let t = 6.0 + 3.0 * rng.next();
        let want = rk4(s, &|x| [x[1], (th.sin() * t - DRAG * x[1]) / M]);
        close(
            &x_agent_rk4::discrete(&s, &[th], &[t, 0.0], &xp),
            &want,
            "X RK4 (16d)",
        );
        let mm = 0.3 * rng.next();
        let want = rk4(s, &|x| [x[1], mm / IXX - DRAG * x[1]]);
        close(
            &roll_agent_rk4::discrete(&s, &[mm], &[], &rp),
            &want,
            "roll RK4 (16h)",
        );
    }
    // Under RK4 the angle at stage 1 depends on the moment: bounded from stage 1 (SPEC.md).
    const { assert!(roll_agent_rk4::FIRST_BOUNDED_STAGE == 1) };
    const { assert!(cnmpc_f_rk4::FIRST_BOUNDED_STAGE == 1) };
}

#[test]
fn other_agents_and_mpc_pid_rk4_match_equations_15_16() {
    let mut rng = Rng::new(47);
    let zp = z_agent_rk4::Params::from_slice(&by_name(z_agent_rk4::PARAM_NAMES)).expect("sizes");
    let yp = y_agent_rk4::Params::from_slice(&by_name(y_agent_rk4::PARAM_NAMES)).expect("sizes");
    let pp =
        pitch_agent_rk4::Params::from_slice(&by_name(pitch_agent_rk4::PARAM_NAMES)).expect("sizes");
    let mp = mpc_pid_rk4::Params::from_slice(&by_name(mpc_pid_rk4::PARAM_NAMES)).expect("sizes");
    for _ in 0..200 {
        let s: [f64; 2] = rng.array(2.0);
        let t = 6.0 + 3.0 * rng.next();
        let want = rk4(s, &|x| [x[1], -G + (t - 1.1 * DRAG * x[1]) / M]);
        close(
            &z_agent_rk4::discrete(&s, &[t], &[0.0], &zp),
            &want,
            "Z RK4 (16b)",
        );
        let ph = 0.3 * rng.next();
        let want = rk4(s, &|x| [x[1], (-ph.sin() * t - 0.8 * DRAG * x[1]) / M]);
        close(
            &y_agent_rk4::discrete(&s, &[ph], &[t, 0.0], &yp),
            &want,
            "Y RK4 (16f)",
        );
        let mm = 0.3 * rng.next();
        let want = rk4(s, &|x| [x[1], mm / IYY - 0.5 * DRAG * x[1]]);
        close(
            &pitch_agent_rk4::discrete(&s, &[mm], &[], &pp),
            &want,
            "pitch RK4 (16j)",
        );
        let s6: [f64; 6] = rng.array(2.0);
        let th = 0.3 * rng.next();
        let f = |x: [f64; 6]| -> [f64; 6] {
            [
                x[1],
                (th.sin() * t - DRAG * x[1]) / M,
                x[3],
                (-ph.sin() * t - 0.8 * DRAG * x[3]) / M,
                x[5],
                -G + (t - 1.1 * DRAG * x[5]) / M,
            ]
        };
        close(
            &mpc_pid_rk4::discrete(&s6, &[t, ph, th], &[0.0; 3], &mp),
            &rk4(s6, &f),
            "MPC-PID RK4 (15)",
        );
    }
    const { assert!(pitch_agent_rk4::FIRST_BOUNDED_STAGE == 1) };
    const { assert!(cnmpc_r_rk4::FIRST_BOUNDED_STAGE == 1) };
}

#[test]
fn rk4_jacobians_match_central_differences() {
    let mut rng = Rng::new(43);
    let p = f_params();
    for _ in 0..30 {
        let s: [f64; 12] = rng.array(1.0);
        let u = [
            6.0 + 3.0 * rng.next(),
            0.3 * rng.next(),
            0.3 * rng.next(),
            0.04 * rng.next(),
        ];
        let sp = [20.0 * rng.next(), 0.0, 0.0, 0.0];
        let mut a = [[0.0; 12]; 12];
        let mut b = [[0.0; 4]; 12];
        cnmpc_f_rk4::discrete_jacobians(&s, &u, &sp, &p, &mut a, &mut b);
        for j in 0..16 {
            let h = 1e-6;
            let (mut xp, mut xm, mut up, mut um) = (s, s, u, u);
            if j < 12 {
                xp[j] += h;
                xm[j] -= h;
            } else {
                up[j - 12] += h;
                um[j - 12] -= h;
            }
            let fp = cnmpc_f_rk4::discrete(&xp, &up, &sp, &p);
            let fm = cnmpc_f_rk4::discrete(&xm, &um, &sp, &p);
            for i in 0..12 {
                let fd = (fp[i] - fm[i]) / (2.0 * h);
                let exact = if j < 12 { a[i][j] } else { b[i][j - 12] };
                assert!(
                    (fd - exact).abs() <= 1e-6 * exact.abs().max(1.0),
                    "dF{i}/dz{j}: {exact} vs {fd}"
                );
            }
        }
    }
}
