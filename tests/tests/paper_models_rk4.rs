//! The paper's prediction models discretised with one RK4 step (input
//! held), declared with the `ocp!` macro from the same declarations as
//! `generated/models/*.ocp` with `discretization: rk4(ts)`, against a
//! hand-written RK4 step of (4), (15) and (16) (1e-12), and their exact
//! Jacobians against central differences.

dnmpc_codegen_macro::ocp! {
    /// CNMPC-F's prediction model: the full dynamics (4) with drag and the
    /// gyroscopic term, angle kinematics as in (15). The gyroscopic rotor speed
    /// sum `wT = -w1 + w2 - w3 + w4` is a stage parameter (held at its measured
    /// value over the horizon); `gyro_p`, `gyro_q` are the signs of the
    /// gyroscopic terms (standard: -1 and +1; as printed: -1 and -1).
    /// The yaw angle is an output with weight `q_psi` (0 in the paper).
    name: CnmpcFRk4,
    states: [x, y, z, U, V, W, phi, theta, psi, P, Q, R],
    inputs: [T, Mphi, Mtheta, Mpsi],
    params: [
        g, m, Ax, Ay, Az, Ar, Jr, Ixx, Iyy, Izz, gyro_p, gyro_q, ts,
        q_x, q_y, q_z, q_psi, p_x, p_y, p_z, p_psi, r_T, r_Mphi, r_Mtheta, r_Mpsi, T_ref,
        T_min, T_max, M_max, Mpsi_max, tilt_max, c1, c2,
    ],
    stage_params: [wT],
    dynamics: {
        /// (15)
        d(x)/dt = U;
        /// (15)
        d(y)/dt = V;
        /// (15)
        d(z)/dt = W;
        /// (4)
        d(U)/dt = (sin(phi) * sin(psi) + cos(phi) * sin(theta) * cos(psi)) * T / m - Ax * U / m;
        /// (4)
        d(V)/dt = (-sin(phi) * cos(psi) + cos(phi) * sin(theta) * sin(psi)) * T / m - Ay * V / m;
        /// (4)
        d(W)/dt = -g + cos(phi) * cos(theta) * T / m - Az * W / m;
        /// (15)
        d(phi)/dt = P;
        /// (15)
        d(theta)/dt = Q;
        /// (15)
        d(psi)/dt = R;
        /// (4)
        d(P)/dt = ((Iyy - Izz) * Q * R + gyro_p * Jr * wT * Q + Mphi - Ar * P) / Ixx;
        /// (4)
        d(Q)/dt = ((Izz - Ixx) * P * R + gyro_q * Jr * wT * P + Mtheta - Ar * Q) / Iyy;
        /// (4)
        d(R)/dt = ((Ixx - Iyy) * P * Q + Mpsi - Ar * R) / Izz;
    },
    discretization: rk4(ts),
    horizon: 40,
    outputs: [x, y, z, psi],
    cost: {
        q: [q_x, q_y, q_z, q_psi],
        r: [r_T, r_Mphi, r_Mtheta, r_Mpsi],
        p: [p_x, p_y, p_z, p_psi],
        u_ref: [T_ref, 0.0, 0.0, 0.0],
    },
    bounds: {
        T: [T_min, T_max],
        Mphi: [-M_max, M_max],
        Mtheta: [-M_max, M_max],
        Mpsi: [-Mpsi_max, Mpsi_max],
        phi: soft [-tilt_max, tilt_max] penalty(c1, c2),
        theta: soft [-tilt_max, tilt_max] penalty(c1, c2),
    },
}

dnmpc_codegen_macro::ocp! {
    /// CNMPC-R's prediction model: the reduced, decoupled dynamics (15), one
    /// centralised problem in the thrust and the rolling and pitching moments.
    /// The tilt bounds are soft (SPEC.md).
    name: CnmpcRRk4,
    states: [x, U, y, V, z, W, phi, P, theta, Q],
    inputs: [T, Mphi, Mtheta],
    params: [
        g, m, Ax, Ay, Az, Ar, Ixx, Iyy, ts,
        q_x, q_y, q_z, p_x, p_y, p_z, r_T, r_Mphi, r_Mtheta, T_ref,
        T_min, T_max, M_max, tilt_max, c1, c2,
    ],
    dynamics: {
        /// (15)
        d(x)/dt = U;
        /// (15)
        d(U)/dt = (sin(theta) * T - Ax * U) / m;
        /// (15)
        d(y)/dt = V;
        /// (15)
        d(V)/dt = (-sin(phi) * T - Ay * V) / m;
        /// (15)
        d(z)/dt = W;
        /// (15)
        d(W)/dt = -g + (T - Az * W) / m;
        /// (15)
        d(phi)/dt = P;
        /// (15)
        d(P)/dt = Mphi / Ixx - Ar * P;
        /// (15)
        d(theta)/dt = Q;
        /// (15)
        d(Q)/dt = Mtheta / Iyy - Ar * Q;
    },
    discretization: rk4(ts),
    horizon: 40,
    outputs: [x, y, z],
    cost: {
        q: [q_x, q_y, q_z],
        r: [r_T, r_Mphi, r_Mtheta],
        p: [p_x, p_y, p_z],
        u_ref: [T_ref, 0.0, 0.0],
    },
    bounds: {
        T: [T_min, T_max],
        Mphi: [-M_max, M_max],
        Mtheta: [-M_max, M_max],
        phi: soft [-tilt_max, tilt_max] penalty(c1, c2),
        theta: soft [-tilt_max, tilt_max] penalty(c1, c2),
    },
}

dnmpc_codegen_macro::ocp! {
    /// The X agent of DNMPC: position and speed along x driven by the pitch
    /// angle, with the Z agent's thrust plan as a known sequence, (16c)-(16d).
    /// Its planned pitch angles are the pitch agent's reference.
    name: XAgentRk4,
    states: [x, U],
    inputs: [theta],
    params: [m, Ax, ts, q_x, p_x, r_theta, theta_max],
    stage_params: [T],
    dynamics: {
        /// (16d)
        d(x)/dt = U;
        /// (16d)
        d(U)/dt = (sin(theta) * T - Ax * U) / m;
    },
    discretization: rk4(ts),
    horizon: 40,
    outputs: [x],
    cost: { q: [q_x], r: [r_theta], p: [p_x] },
    bounds: { theta: [-theta_max, theta_max] },
}

dnmpc_codegen_macro::ocp! {
    /// The roll agent of DNMPC: roll angle and rate driven by the rolling
    /// moment, (16g)-(16h) as printed; it tracks the Y agent's planned roll.
    /// The tilt bound is soft (SPEC.md): a slack with penalty c1 s + c2 s^2.
    name: RollAgentRk4,
    states: [phi, P],
    inputs: [Mphi],
    params: [Ixx, Ar, ts, q_phi, p_phi, r_M, M_max, tilt_max, c1, c2],
    dynamics: {
        /// (16h)
        d(phi)/dt = P;
        /// (16h)
        d(P)/dt = Mphi / Ixx - Ar * P;
    },
    discretization: rk4(ts),
    horizon: 40,
    outputs: [phi],
    cost: { q: [q_phi], r: [r_M], p: [p_phi] },
    bounds: {
        Mphi: [-M_max, M_max],
        phi: soft [-tilt_max, tilt_max] penalty(c1, c2),
    },
}

const G: f64 = 9.806;
const M: f64 = 0.65;
const IXX: f64 = 7.5e-3;
const IYY: f64 = 7.5e-3;
const IZZ: f64 = 1.3e-2;
const JR: f64 = 4e-4;
const TS: f64 = 0.05;
const DRAG: f64 = 0.3;

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    }
    fn array<const K: usize>(&mut self, scale: f64) -> [f64; K] {
        core::array::from_fn(|_| scale * self.next())
    }
}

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
    let mut v = [0.0; cnmpc_f_rk4::NP];
    for (x, name) in v.iter_mut().zip(cnmpc_f_rk4::PARAM_NAMES) {
        *x = match name {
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
        };
    }
    cnmpc_f_rk4::Params::from_slice(&v).expect("sizes")
}

fn r_params() -> cnmpc_r_rk4::Params {
    let mut v = [0.0; cnmpc_r_rk4::NP];
    for (x, name) in v.iter_mut().zip(cnmpc_r_rk4::PARAM_NAMES) {
        *x = match name {
            "g" => G,
            "m" => M,
            "Ax" => DRAG,
            "Ay" => 0.8 * DRAG,
            "Az" => 1.1 * DRAG,
            "Ar" => 0.5 * DRAG,
            "Ixx" => IXX,
            "Iyy" => IYY,
            "ts" => TS,
            _ => 1.0,
        };
    }
    cnmpc_r_rk4::Params::from_slice(&v).expect("sizes")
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
    let mut rng = Rng(31);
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
            &cnmpc_f_rk4::discrete(&s, &u, &[wt], &p),
            &want,
            "CNMPC-F RK4 (4)",
        );
    }
}

#[test]
fn reduced_model_rk4_matches_equation_15() {
    let mut rng = Rng(37);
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
            &cnmpc_r_rk4::discrete(&s, &u, &[], &p),
            &rk4(s, &f),
            "CNMPC-R RK4 (15)",
        );
    }
}

#[test]
fn agents_rk4_match_equations_16() {
    let mut rng = Rng(41);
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
            &x_agent_rk4::discrete(&s, &[th], &[t], &xp),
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
fn rk4_jacobians_match_central_differences() {
    let mut rng = Rng(43);
    let p = f_params();
    for _ in 0..30 {
        let s: [f64; 12] = rng.array(1.0);
        let u = [
            6.0 + 3.0 * rng.next(),
            0.3 * rng.next(),
            0.3 * rng.next(),
            0.04 * rng.next(),
        ];
        let sp = [20.0 * rng.next()];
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
