//! Hand-written model modules that satisfy the generated-module contract
//! (ARCHITECTURE.md), each bound to the solver library as a generated module
//! is, plus helpers shared by the solver tests.
#![allow(dead_code)]

pub use dnmpc_solver::Ocp;

/// The binding of a hand-written model module to the solver library: what
/// `dsl/templates/module.rs.tera` emits after a generated module's model
/// functions (its `Problem`, `Solver`, data types and sizes).
macro_rules! library_binding {
    (
        states: [$($state:literal),*],
        inputs: [$($input:literal),*],
        stage_params: [$($stage:literal),*],
        params: [$($param:ident),*] $(,)?
    ) => {
        /// State names.
        pub const STATE_NAMES: [&str; NX] = [$($state),*];
        /// Input names.
        pub const INPUT_NAMES: [&str; NU] = [$($input),*];
        /// Per-stage parameter names.
        pub const STAGE_PARAM_NAMES: [&str; NSP] = [$($stage),*];
        /// Set-up parameter names, the fields of `Params` in order.
        pub const PARAM_NAMES: &[&str] = &[$(stringify!($param)),*];
        #[allow(unused_imports)]
        pub use dnmpc_solver::{Mode, Options, Projection, SolveReport, Status};
        pub const NV: usize = N * NU;
        pub const NRB: usize = NSB * (N + 1);
        pub const NRI: usize = NIC * N;
        pub const NR: usize = NRB + NRI;
        pub type OcpData = dnmpc_solver::OcpData<NU, NY, NSB, NIC>;
        pub type InputConstraints = dnmpc_solver::InputConstraints<NU, NIC>;
        pub type CondensedQp<'a> = dnmpc_solver::CondensedQp<'a, NV, NR>;
        #[derive(Clone, Copy, Debug)]
        pub struct Problem;
        impl dnmpc_solver::Model<NX, NU, NY, NSP, NSB, NIC, { NX + NU }> for Problem {
            type Params = Params;
            const NAME: &'static str = module_path!();
            const STATE_NAMES: [&'static str; NX] = STATE_NAMES;
            const INPUT_NAMES: [&'static str; NU] = INPUT_NAMES;
            const PARAM_NAMES: &'static [&'static str] = PARAM_NAMES;
            const STAGE_PARAM_NAMES: [&'static str; NSP] = STAGE_PARAM_NAMES;
            const INPUT_CONSTRAINT_NAMES: [&'static str; NIC] = [""; NIC];
            const FIRST_BOUNDED_STAGE: usize = 1;
            const OUTPUT_INDEX: [usize; NY] = OUTPUT_INDEX;
            const BOUNDED_STATES: [usize; NSB] = BOUNDED_STATES;
            const A_CONSTANT: bool = A_CONSTANT;
            const B_CONSTANT: bool = B_CONSTANT;
            const HESSIAN_EXACT: bool = HESSIAN_EXACT;
            const EXACT_HESSIAN_AFTER: usize = EXACT_HESSIAN_AFTER;
            fn discrete(x: &[f64; NX], u: &[f64; NU], sp: &[f64; NSP], p: &Params) -> [f64; NX] {
                discrete(x, u, sp, p)
            }
            fn discrete_jacobians(
                x: &[f64; NX],
                u: &[f64; NU],
                sp: &[f64; NSP],
                p: &Params,
                a: &mut [[f64; NX]; NX],
                b: &mut [[f64; NU]; NX],
            ) -> [f64; NX] {
                discrete_jacobians(x, u, sp, p, a, b)
            }
            fn discrete_hessian(
                x: &[f64; NX],
                u: &[f64; NU],
                sp: &[f64; NSP],
                p: &Params,
                adjoint: &[f64; NX],
                lag_hess: &mut [[f64; NX + NU]; NX + NU],
            ) {
                discrete_hessian(x, u, sp, p, adjoint, lag_hess)
            }
            fn params_from_slice(values: &[f64]) -> Option<Params> {
                if values.len() != PARAM_NAMES.len() {
                    return None;
                }
                let mut v = values.iter().copied();
                Some(Params { $($param: v.next()?),* })
            }
            fn params_to_slice(p: &Params, out: &mut [f64]) -> bool {
                if out.len() != PARAM_NAMES.len() {
                    return false;
                }
                out.copy_from_slice(&[$(p.$param),*]);
                true
            }
            fn ocp_data(p: &Params) -> OcpData {
                ocp_data(p)
            }
            fn input_constraints(p: &Params) -> InputConstraints {
                input_constraints(p)
            }
        }
        pub type Solver = dnmpc_solver::solver_type!(
            Problem;
            nx = NX,
            nu = NU,
            ny = NY,
            nsp = NSP,
            nsb = NSB,
            nic = NIC,
            n = N,
            a_constant = A_CONSTANT,
            b_constant = B_CONSTANT,
        );
        pub const fn default_options() -> Options {
            Solver::default_options()
        }
    };
}

/// The dot product of two rows.
fn dot<const M: usize>(a: &[f64; M], b: &[f64; M]) -> f64 {
    a.iter().zip(b).map(|(a, b)| a * b).sum()
}

/// Independent KKT check of a converged solution (adjoint gradient through
/// the model's output and bounded-row Jacobians, the solver's signed
/// multipliers; outputs that are expressions, path constraints and the
/// affine input rows too): returns (stationarity, feasibility,
/// complementarity) of `s`'s solution from `x0` with `reference`, `stage`
/// and the parameters `params` (with `NYE != NY` terminal outputs, r_N is
/// the solver's `terminal_reference`, row N of `reference` unused).
pub fn kkt_check<
    S: Ocp<NX, NU, NY, NSP, NSB, NIC, N, N1, NYE>,
    const NX: usize,
    const NU: usize,
    const NY: usize,
    const NSP: usize,
    const NSB: usize,
    const NIC: usize,
    const N: usize,
    const N1: usize,
    const NYE: usize,
>(
    s: &S,
    x0: &[f64; NX],
    reference: &[[f64; NY]; N1],
    stage: &[[f64; NSP]; N],
    params: &S::Params,
) -> (f64, f64, f64) {
    let d = *s.data();
    let (u, x) = (s.inputs(), s.states());
    let (mu, nu, sl) = (
        s.input_multipliers(),
        s.state_bound_multipliers(),
        s.slacks(),
    );
    // The affine input rows D u_k + e, their signed multipliers.
    let (ic, lam_ic) = (
        S::input_constraints(params),
        s.input_constraint_multipliers(),
    );
    let first = d.first_bounded_stage;
    let (mut stat, mut feas, mut comp) = (0.0f64, 0.0f64, 0.0f64);
    // Trajectory consistency.
    let mut xs = *x;
    xs[0] = *x0;
    for k in 0..N {
        xs[k + 1] = S::discrete(&xs[k], &u[k], &stage[k], params);
    }
    for k in 0..=N {
        for i in 0..NX {
            feas = feas.max((xs[k][i] - x[k][i]).abs());
        }
    }
    // Adjoint: lam_N = dl_N/dx + nu_N dc/dx; lam_k = dl_k/dx + nu_k dc/dx + A_k' lam_{k+1};
    // dL/du_k = 2 R (u_k - u_ref) + B_k' lam_{k+1} + mu_k + nu_k dc/du.
    let mut lam = [0.0; NX];
    for k in (0..=N).rev() {
        let mut nl = [0.0; NX];
        // Outputs y_k = h(x_k, u_k, sp_k) (y_N = h_N(x_N)) with their
        // Jacobians (unit rows for state outputs) and weighted residuals.
        // The weights of stage k (the data's, or per stage; P and r_N of
        // terminal outputs apart are the data's and the solver's).
        let (wq, wr, wu) = s
            .stage_weights(k.min(N - 1))
            .expect("a stage of the horizon");
        let (jx, ju, e): (Vec<[f64; NX]>, Vec<[f64; NU]>, Vec<f64>) = if k < N {
            let (y, jx, ju) = S::output(&x[k], &u[k], &stage[k], params);
            let e = (0..NY).map(|i| 2.0 * wq[i] * (y[i] - reference[k][i]));
            (jx.to_vec(), ju.to_vec(), e.collect())
        } else {
            let (y, jx) = S::terminal_output(&x[k], params);
            let (p, r): (Vec<f64>, Vec<f64>) = if NYE == NY {
                let p = s.stage_weights(N).expect("the terminal stage").0;
                (p.to_vec(), reference[N].to_vec())
            } else {
                let r = s.terminal_reference().expect("terminal outputs apart");
                (d.p_term.to_vec(), r.to_vec())
            };
            let e = (0..NYE).map(|i| 2.0 * p[i] * (y[i] - r[i]));
            (jx.to_vec(), vec![[0.0; NU]; NYE], e.collect())
        };
        // Bounded rows c(x_k, u_k, sp_k): the state components, or path
        // constraints on their stages (mixed ones from stage 0, their
        // input part into dL/du_k as `gu`).
        let kj = k.min(N - 1);
        let (cv, cj, cju) = S::path_constraints(&x[k], &u[kj], &stage[kj], params);
        let mut gu = [0.0; NU];
        for i in 0..NSB {
            let v = nu[k][i];
            let (lo, hi) = S::BOUND_STAGES[i];
            let on = if S::PLAIN_BOUNDS {
                k >= first
            } else {
                (k >= first || S::MIXED_ROWS[i]) && k >= lo.min(N) && k <= hi.min(N)
            };
            if !on {
                assert_eq!(v, 0.0);
                continue;
            }
            for c in 0..NX {
                nl[c] += v * cj[i][c];
            }
            if k < N {
                for c in 0..NU {
                    gu[c] += v * cju[i][c];
                }
            } else {
                assert!(
                    cju[i].iter().all(|&g| g == 0.0),
                    "a terminal row of the inputs"
                );
            }
            let xv = cv[i];
            let s = sl[k][i];
            if d.soft[i] {
                // Slack stationarity: c1 + 2 c2 s - |nu| - lam_s = 0, lam_s >= 0, lam_s s = 0.
                let c = d.soft_l1[i] + 2.0 * d.soft_l2[i] * s;
                stat = stat.max((v.abs() - c).max(0.0));
                if s > 1e-9 {
                    stat = stat.max((v.abs() - c).abs());
                }
                feas = feas.max(-s);
            }
            feas = feas.max(xv - d.x_ub[i] - s).max(d.x_lb[i] - s - xv);
            if v > 0.0 {
                comp = comp.max((v * (d.x_ub[i] + s - xv)).abs());
            } else if v < 0.0 {
                comp = comp.max((v * (xv - d.x_lb[i] + s)).abs());
            }
        }
        if k < N {
            let mut a = [[0.0; NX]; NX];
            let mut b = [[0.0; NU]; NX];
            let _ = S::discrete_jacobians(&x[k], &u[k], &stage[k], params, &mut a, &mut b);
            for ((row, off), (&l, (&lo, &hi))) in ic
                .rows
                .iter()
                .zip(&ic.offset)
                .zip(lam_ic[k].iter().zip(d.ic_lb.iter().zip(&d.ic_ub)))
            {
                let v = dot(row, &u[k]) + off;
                for (g, c) in gu.iter_mut().zip(row) {
                    *g += l * c;
                }
                feas = feas.max(v - hi).max(lo - v);
                if l > 0.0 {
                    comp = comp.max((l * (hi - v)).abs());
                } else if l < 0.0 {
                    comp = comp.max((l * (v - lo)).abs());
                }
            }
            for j in 0..NU {
                let mut g = 2.0 * wr[j] * (u[k][j] - wu[j]) + mu[k][j] + gu[j];
                for i in 0..NX {
                    g += b[i][j] * lam[i];
                }
                for i in 0..e.len() {
                    g += ju[i][j] * e[i];
                }
                stat = stat.max(g.abs());
                feas = feas.max(u[k][j] - d.u_ub[j]).max(d.u_lb[j] - u[k][j]);
                if mu[k][j] > 0.0 {
                    comp = comp.max((mu[k][j] * (d.u_ub[j] - u[k][j])).abs());
                } else if mu[k][j] < 0.0 {
                    comp = comp.max((mu[k][j] * (u[k][j] - d.u_lb[j])).abs());
                }
            }
            for j in 0..NX {
                for i in 0..NX {
                    nl[j] += a[i][j] * lam[i];
                }
            }
        }
        for i in 0..e.len() {
            for c in 0..NX {
                nl[c] += jx[i][c] * e[i];
            }
        }
        lam = nl;
    }
    (stat, feas, comp)
}

/// The paper's values the hand-written models use, from the runtime's
/// default settings (Table 1, the MPC period, the derived rotor-feasible
/// input box, the tilt bound and its penalties): one source with the
/// configuration.
pub struct Paper {
    /// Gravity g (m/s^2).
    pub g: f64,
    /// Mass m (kg).
    pub mass: f64,
    /// Roll and pitch inertia Ixx = Iyy (kg m^2).
    pub ixx: f64,
    /// Drag coefficients Ax = Ay = Az = Ar.
    pub drag: f64,
    /// MPC period ts (s).
    pub ts: f64,
    /// Thrust bounds T_min, T_max (N).
    pub thrust: [f64; 2],
    /// Roll and pitch moment bound (N m).
    pub moment: f64,
    /// Tilt bound (rad).
    pub tilt: f64,
    /// Penalties c1, c2 of the soft tilt bound.
    pub slack: [f64; 2],
}

/// CNMPC-F's generated `Params` at the runtime's defaults (Table 1, Table 2's
/// weights, the default input box, the soft tilt bound) with the per-rotor
/// rows' constants b, l, d and w_max^2 (rows off unless their bounds are set).
pub fn cnmpc_f_params() -> dnmpc_generated::cnmpc_f::Params {
    let s = dnmpc_runtime::settings::Settings::default();
    let d = s.derived();
    let (q, p) = (&s.quadrotor, paper());
    dnmpc_generated::cnmpc_f::Params {
        g: p.g,
        m: p.mass,
        Ax: q.ax,
        Ay: q.ay,
        Az: q.az,
        Ar: q.ar,
        Jr: q.jr,
        Ixx: q.ixx,
        Iyy: q.iyy,
        Izz: q.izz,
        gyro_p: -1.0,
        gyro_q: 1.0,
        ts: p.ts,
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
        T_min: p.thrust[0],
        T_max: p.thrust[1],
        M_max: p.moment,
        Mpsi_max: d.input_max[3],
        tilt_max: p.tilt,
        c1: p.slack[0],
        c2: p.slack[1],
        b: d.b,
        l: q.l,
        d_m: d.d,
        w2_max: d.w_max * d.w_max,
    }
}

/// [`Paper`], computed once.
pub fn paper() -> &'static Paper {
    static PAPER: std::sync::LazyLock<Paper> = std::sync::LazyLock::new(|| {
        let s = dnmpc_runtime::settings::Settings::default();
        let d = s.derived();
        let (q, c) = (&s.quadrotor, &s.constraints);
        assert_eq!(
            (q.ax, q.ay, q.az, q.ar),
            (q.az, q.az, q.az, q.az),
            "one drag coefficient"
        );
        assert_eq!(q.ixx, q.iyy, "Ixx = Iyy");
        Paper {
            g: q.g,
            mass: q.m,
            ixx: q.ixx,
            drag: q.az,
            ts: s.mpc.ts,
            thrust: [d.input_min[0], d.input_max[0]],
            moment: d.input_max[1],
            tilt: c.max_tilt,
            slack: [c.slack_c1, c.slack_c2],
        }
    });
    &PAPER
}

/// Z agent (16a-b): x = (z, W), u = T, linear.
pub mod z_agent {
    #[allow(unused_imports)]
    use dnmpc_solver::math;
    pub const NX: usize = 2;
    pub const NU: usize = 1;
    pub const NY: usize = 1;
    pub const N: usize = 40;
    pub const NSP: usize = 0;
    pub const NSB: usize = 0;
    pub const NIC: usize = 0;
    pub const OUTPUT_INDEX: [usize; NY] = [0];
    pub const BOUNDED_STATES: [usize; NSB] = [];
    pub const A_CONSTANT: bool = true;
    pub const B_CONSTANT: bool = true;
    pub const HESSIAN_EXACT: bool = false;
    pub const EXACT_HESSIAN_AFTER: usize = 10;
    #[derive(Clone, Copy, Debug)]
    pub struct Params {
        pub g: f64,
        pub m: f64,
        pub az: f64,
        pub ts: f64,
    }
    impl Default for Params {
        fn default() -> Self {
            Params {
                g: super::paper().g,
                m: super::paper().mass,
                az: super::paper().drag,
                ts: super::paper().ts,
            }
        }
    }
    pub fn discrete(x: &[f64; NX], u: &[f64; NU], _sp: &[f64; NSP], p: &Params) -> [f64; NX] {
        [
            x[0] + p.ts * x[1],
            x[1] + p.ts * (-p.g + (u[0] - p.az * x[1]) / p.m),
        ]
    }
    pub fn discrete_jacobians(
        x: &[f64; NX],
        u: &[f64; NU],
        sp: &[f64; NSP],
        p: &Params,
        a: &mut [[f64; NX]; NX],
        b: &mut [[f64; NU]; NX],
    ) -> [f64; NX] {
        *a = [[1.0, p.ts], [0.0, 1.0 - p.ts * p.az / p.m]];
        *b = [[0.0], [p.ts / p.m]];
        discrete(x, u, sp, p)
    }
    /// `lag_hess = sum_i adjoint_i d2F_i/dz2`, z = (x, u) (exact, symmetric).
    pub fn discrete_hessian(
        x: &[f64; NX],
        u: &[f64; NU],
        sp: &[f64; NSP],
        p: &Params,
        adjoint: &[f64; NX],
        lag_hess: &mut [[f64; NX + NU]; NX + NU],
    ) {
        let _ = (x, u, sp, p, adjoint);
        *lag_hess = [[0.0; NX + NU]; NX + NU];
    }
    pub fn ocp_data(_p: &Params) -> OcpData {
        OcpData {
            q: [10.0],
            p_term: [10.0],
            r: [0.09],
            u_ref: [0.0],
            u_lb: [super::paper().thrust[0]],
            u_ub: [super::paper().thrust[1]],
            x_lb: [],
            x_ub: [],
            soft: [],
            soft_l1: [],
            soft_l2: [],
            first_bounded_stage: 2,
            ic_lb: [],
            ic_ub: [],
        }
    }
    pub fn input_constraints(_p: &Params) -> InputConstraints {
        InputConstraints {
            rows: [],
            offset: [],
            lower: [],
            upper: [],
        }
    }
    library_binding!(
        states: ["z", "W"],
        inputs: ["T"],
        stage_params: [],
        params: [g, m, az, ts],
    );
}

/// X agent (16c-d): x = (x, U), u = theta, stage parameter T_k; nonlinear in theta.
pub mod x_agent {
    #[allow(unused_imports)]
    use dnmpc_solver::math;
    pub const NX: usize = 2;
    pub const NU: usize = 1;
    pub const NY: usize = 1;
    pub const N: usize = 40;
    pub const NSP: usize = 1;
    pub const NSB: usize = 0;
    pub const NIC: usize = 0;
    pub const OUTPUT_INDEX: [usize; NY] = [0];
    pub const BOUNDED_STATES: [usize; NSB] = [];
    pub const A_CONSTANT: bool = true;
    pub const B_CONSTANT: bool = false;
    pub const HESSIAN_EXACT: bool = true;
    pub const EXACT_HESSIAN_AFTER: usize = 10;
    #[derive(Clone, Copy, Debug)]
    pub struct Params {
        pub m: f64,
        pub ax: f64,
        pub ts: f64,
    }
    impl Default for Params {
        fn default() -> Self {
            Params {
                m: super::paper().mass,
                ax: super::paper().drag,
                ts: super::paper().ts,
            }
        }
    }
    pub fn discrete(x: &[f64; NX], u: &[f64; NU], sp: &[f64; NSP], p: &Params) -> [f64; NX] {
        [
            x[0] + p.ts * x[1],
            x[1] + p.ts * (u[0].sin() * sp[0] - p.ax * x[1]) / p.m,
        ]
    }
    pub fn discrete_jacobians(
        x: &[f64; NX],
        u: &[f64; NU],
        sp: &[f64; NSP],
        p: &Params,
        a: &mut [[f64; NX]; NX],
        b: &mut [[f64; NU]; NX],
    ) -> [f64; NX] {
        *a = [[1.0, p.ts], [0.0, 1.0 - p.ts * p.ax / p.m]];
        *b = [[0.0], [p.ts * u[0].cos() * sp[0] / p.m]];
        discrete(x, u, sp, p)
    }
    /// `lag_hess = sum_i adjoint_i d2F_i/dz2`, z = (x, u) (exact, symmetric).
    pub fn discrete_hessian(
        x: &[f64; NX],
        u: &[f64; NU],
        sp: &[f64; NSP],
        p: &Params,
        adjoint: &[f64; NX],
        lag_hess: &mut [[f64; NX + NU]; NX + NU],
    ) {
        let _ = (x, u, sp, p, adjoint);
        *lag_hess = [[0.0; NX + NU]; NX + NU];
        // U+ = U + Ts (sin(theta) T - Ax U) / m: d2/dtheta2 = -Ts sin(theta) T / m.
        lag_hess[2][2] = adjoint[1] * (-p.ts * u[0].sin() * sp[0] / p.m);
    }
    pub fn ocp_data(_p: &Params) -> OcpData {
        OcpData {
            q: [35.0],
            p_term: [35.0],
            r: [50.0],
            u_ref: [0.0],
            u_lb: [-super::paper().tilt],
            u_ub: [super::paper().tilt],
            x_lb: [],
            x_ub: [],
            soft: [],
            soft_l1: [],
            soft_l2: [],
            first_bounded_stage: 2,
            ic_lb: [],
            ic_ub: [],
        }
    }
    pub fn input_constraints(_p: &Params) -> InputConstraints {
        InputConstraints {
            rows: [],
            offset: [],
            lower: [],
            upper: [],
        }
    }
    library_binding!(
        states: ["x", "U"],
        inputs: ["theta"],
        stage_params: ["T"],
        params: [m, ax, ts],
    );
}

/// Roll agent (16g-h): x = (phi, P), u = Mphi, soft bound |phi| <= 0.2618 from stage 2.
pub mod roll_agent {
    #[allow(unused_imports)]
    use dnmpc_solver::math;
    pub const NX: usize = 2;
    pub const NU: usize = 1;
    pub const NY: usize = 1;
    pub const N: usize = 40;
    pub const NSP: usize = 0;
    pub const NSB: usize = 1;
    pub const NIC: usize = 0;
    pub const OUTPUT_INDEX: [usize; NY] = [0];
    pub const BOUNDED_STATES: [usize; NSB] = [0];
    pub const A_CONSTANT: bool = true;
    pub const B_CONSTANT: bool = true;
    pub const HESSIAN_EXACT: bool = false;
    pub const EXACT_HESSIAN_AFTER: usize = 10;
    #[derive(Clone, Copy, Debug)]
    pub struct Params {
        pub ixx: f64,
        pub ar: f64,
        pub ts: f64,
    }
    impl Default for Params {
        fn default() -> Self {
            Params {
                ixx: super::paper().ixx,
                ar: super::paper().drag,
                ts: super::paper().ts,
            }
        }
    }
    pub fn discrete(x: &[f64; NX], u: &[f64; NU], _sp: &[f64; NSP], p: &Params) -> [f64; NX] {
        [
            x[0] + p.ts * x[1],
            x[1] + p.ts * (u[0] / p.ixx - p.ar * x[1]),
        ]
    }
    pub fn discrete_jacobians(
        x: &[f64; NX],
        u: &[f64; NU],
        sp: &[f64; NSP],
        p: &Params,
        a: &mut [[f64; NX]; NX],
        b: &mut [[f64; NU]; NX],
    ) -> [f64; NX] {
        *a = [[1.0, p.ts], [0.0, 1.0 - p.ts * p.ar]];
        *b = [[0.0], [p.ts / p.ixx]];
        discrete(x, u, sp, p)
    }
    /// `lag_hess = sum_i adjoint_i d2F_i/dz2`, z = (x, u) (exact, symmetric).
    pub fn discrete_hessian(
        x: &[f64; NX],
        u: &[f64; NU],
        sp: &[f64; NSP],
        p: &Params,
        adjoint: &[f64; NX],
        lag_hess: &mut [[f64; NX + NU]; NX + NU],
    ) {
        let _ = (x, u, sp, p, adjoint);
        *lag_hess = [[0.0; NX + NU]; NX + NU];
    }
    pub fn ocp_data(_p: &Params) -> OcpData {
        OcpData {
            q: [200.0],
            p_term: [200.0],
            r: [20.0],
            u_ref: [0.0],
            u_lb: [-super::paper().moment],
            u_ub: [super::paper().moment],
            x_lb: [-super::paper().tilt],
            x_ub: [super::paper().tilt],
            soft: [true],
            soft_l1: [super::paper().slack[0]],
            soft_l2: [super::paper().slack[1]],
            first_bounded_stage: 2,
            ic_lb: [],
            ic_ub: [],
        }
    }
    pub fn input_constraints(_p: &Params) -> InputConstraints {
        InputConstraints {
            rows: [],
            offset: [],
            lower: [],
            upper: [],
        }
    }
    library_binding!(
        states: ["phi", "P"],
        inputs: ["Mphi"],
        stage_params: [],
        params: [ixx, ar, ts],
    );
}

/// A small nonlinear model with two inputs and a soft state bound:
/// p+ = p + Ts v, v+ = v + Ts (f cos(d / 2) + d - 0.1 v^3), |v| <= 1 soft.
pub mod nl2 {
    #[allow(unused_imports)]
    use dnmpc_solver::math;
    pub const NX: usize = 2;
    pub const NU: usize = 2;
    pub const NY: usize = 1;
    pub const N: usize = 20;
    pub const NSP: usize = 0;
    pub const NSB: usize = 1;
    pub const NIC: usize = 0;
    pub const OUTPUT_INDEX: [usize; NY] = [0];
    pub const BOUNDED_STATES: [usize; NSB] = [1];
    pub const A_CONSTANT: bool = false;
    pub const B_CONSTANT: bool = false;
    pub const HESSIAN_EXACT: bool = false;
    pub const EXACT_HESSIAN_AFTER: usize = 10;
    #[derive(Clone, Copy, Debug)]
    pub struct Params {
        pub ts: f64,
    }
    impl Default for Params {
        fn default() -> Self {
            Params { ts: 0.1 }
        }
    }
    pub fn discrete(x: &[f64; NX], u: &[f64; NU], _sp: &[f64; NSP], p: &Params) -> [f64; NX] {
        [
            x[0] + p.ts * x[1],
            x[1] + p.ts * (u[0] * (0.5 * u[1]).cos() + u[1] - 0.1 * x[1] * x[1] * x[1]),
        ]
    }
    pub fn discrete_jacobians(
        x: &[f64; NX],
        u: &[f64; NU],
        sp: &[f64; NSP],
        p: &Params,
        a: &mut [[f64; NX]; NX],
        b: &mut [[f64; NU]; NX],
    ) -> [f64; NX] {
        *a = [[1.0, p.ts], [0.0, 1.0 - p.ts * 0.3 * x[1] * x[1]]];
        *b = [
            [0.0, 0.0],
            [
                p.ts * (0.5 * u[1]).cos(),
                p.ts * (-0.5 * u[0] * (0.5 * u[1]).sin() + 1.0),
            ],
        ];
        discrete(x, u, sp, p)
    }
    /// `lag_hess = sum_i adjoint_i d2F_i/dz2`, z = (x, u) (exact, symmetric).
    pub fn discrete_hessian(
        x: &[f64; NX],
        u: &[f64; NU],
        sp: &[f64; NSP],
        p: &Params,
        adjoint: &[f64; NX],
        lag_hess: &mut [[f64; NX + NU]; NX + NU],
    ) {
        let _ = (x, u, sp, p, adjoint);
        *lag_hess = [[0.0; NX + NU]; NX + NU];
        // v+ = v + Ts (f cos(d/2) + d - 0.1 v^3), z = (p, v, f, d).
        let a = adjoint[1] * p.ts;
        lag_hess[1][1] = a * (-0.6 * x[1]);
        lag_hess[2][3] = a * (-0.5 * (0.5 * u[1]).sin());
        lag_hess[3][2] = lag_hess[2][3];
        lag_hess[3][3] = a * (-0.25 * u[0] * (0.5 * u[1]).cos());
    }
    pub fn ocp_data(_p: &Params) -> OcpData {
        OcpData {
            q: [10.0],
            p_term: [20.0],
            r: [0.1, 0.5],
            u_ref: [0.0, 0.0],
            u_lb: [-2.0, -0.5],
            u_ub: [2.0, 0.5],
            x_lb: [-1.0],
            x_ub: [1.0],
            soft: [true],
            soft_l1: [100.0],
            soft_l2: [100.0],
            first_bounded_stage: 1,
            ic_lb: [],
            ic_ub: [],
        }
    }
    pub fn input_constraints(_p: &Params) -> InputConstraints {
        InputConstraints {
            rows: [],
            offset: [],
            lower: [],
            upper: [],
        }
    }
    library_binding!(
        states: ["p", "v"],
        inputs: ["f", "d"],
        stage_params: [],
        params: [ts],
    );
}

/// CNMPC-R prediction model (15): x = (x U y V z W phi P theta Q), u = (T Mphi Mtheta),
/// outputs (x, y, z), soft tilt bounds on phi and theta from stage 2 (SPEC defaults).
pub mod cnmpc_r {
    #[allow(unused_imports)]
    use dnmpc_solver::math;
    pub const NX: usize = 10;
    pub const NU: usize = 3;
    pub const NY: usize = 3;
    pub const N: usize = 40;
    pub const NSP: usize = 0;
    pub const NSB: usize = 2;
    pub const NIC: usize = 0;
    pub const OUTPUT_INDEX: [usize; NY] = [0, 2, 4];
    pub const BOUNDED_STATES: [usize; NSB] = [6, 8];
    pub const A_CONSTANT: bool = false;
    pub const B_CONSTANT: bool = false;
    pub const HESSIAN_EXACT: bool = false;
    pub const EXACT_HESSIAN_AFTER: usize = 10;
    #[derive(Clone, Copy, Debug)]
    pub struct Params {
        pub g: f64,
        pub m: f64,
        pub ax: f64,
        pub ay: f64,
        pub az: f64,
        pub ar: f64,
        pub ixx: f64,
        pub iyy: f64,
        pub ts: f64,
    }
    impl Default for Params {
        fn default() -> Self {
            Params {
                g: super::paper().g,
                m: super::paper().mass,
                ax: super::paper().drag,
                ay: super::paper().drag,
                az: super::paper().drag,
                ar: super::paper().drag,
                ixx: super::paper().ixx,
                iyy: super::paper().ixx,
                ts: super::paper().ts,
            }
        }
    }
    pub fn discrete(x: &[f64; NX], u: &[f64; NU], _sp: &[f64; NSP], p: &Params) -> [f64; NX] {
        let (t, mphi, mtheta) = (u[0], u[1], u[2]);
        let h = p.ts;
        [
            x[0] + h * x[1],
            x[1] + h * (x[8].sin() * t - p.ax * x[1]) / p.m,
            x[2] + h * x[3],
            x[3] + h * (-x[6].sin() * t - p.ay * x[3]) / p.m,
            x[4] + h * x[5],
            x[5] + h * (-p.g + (t - p.az * x[5]) / p.m),
            x[6] + h * x[7],
            x[7] + h * (mphi / p.ixx - p.ar * x[7]),
            x[8] + h * x[9],
            x[9] + h * (mtheta / p.iyy - p.ar * x[9]),
        ]
    }
    pub fn discrete_jacobians(
        x: &[f64; NX],
        u: &[f64; NU],
        sp: &[f64; NSP],
        p: &Params,
        a: &mut [[f64; NX]; NX],
        b: &mut [[f64; NU]; NX],
    ) -> [f64; NX] {
        let h = p.ts;
        let t = u[0];
        *a = [[0.0; NX]; NX];
        *b = [[0.0; NU]; NX];
        for (i, row) in a.iter_mut().enumerate() {
            row[i] = 1.0;
        }
        a[0][1] = h;
        a[1][1] = 1.0 - h * p.ax / p.m;
        a[1][8] = h * x[8].cos() * t / p.m;
        a[2][3] = h;
        a[3][3] = 1.0 - h * p.ay / p.m;
        a[3][6] = -h * x[6].cos() * t / p.m;
        a[4][5] = h;
        a[5][5] = 1.0 - h * p.az / p.m;
        a[6][7] = h;
        a[7][7] = 1.0 - h * p.ar;
        a[8][9] = h;
        a[9][9] = 1.0 - h * p.ar;
        b[1][0] = h * x[8].sin() / p.m;
        b[3][0] = -h * x[6].sin() / p.m;
        b[5][0] = h / p.m;
        b[7][1] = h / p.ixx;
        b[9][2] = h / p.iyy;
        discrete(x, u, sp, p)
    }
    /// `lag_hess = sum_i adjoint_i d2F_i/dz2`, z = (x, u) (exact, symmetric).
    pub fn discrete_hessian(
        x: &[f64; NX],
        u: &[f64; NU],
        sp: &[f64; NSP],
        p: &Params,
        adjoint: &[f64; NX],
        lag_hess: &mut [[f64; NX + NU]; NX + NU],
    ) {
        let _ = (x, u, sp, p, adjoint);
        *lag_hess = [[0.0; NX + NU]; NX + NU];
        // U+ = U + Ts (sin(theta) T - Ax U)/m, V+ = V + Ts (-sin(phi) T - Ay V)/m;
        // z = (x U y V z W phi P theta Q, T Mphi Mtheta): phi = 6, theta = 8, T = 10.
        let h = p.ts / p.m;
        let t = u[0];
        let (au, av) = (adjoint[1] * h, adjoint[3] * h);
        lag_hess[8][8] = au * (-x[8].sin() * t);
        lag_hess[8][10] = au * x[8].cos();
        lag_hess[10][8] = lag_hess[8][10];
        lag_hess[6][6] = av * (x[6].sin() * t);
        lag_hess[6][10] = av * (-x[6].cos());
        lag_hess[10][6] = lag_hess[6][10];
    }
    pub fn ocp_data(_p: &Params) -> OcpData {
        OcpData {
            q: [5.0, 5.0, 80.0],
            p_term: [5.0, 5.0, 80.0],
            r: [0.1, 7.0, 7.0],
            u_ref: [0.0; NU],
            u_lb: [
                super::paper().thrust[0],
                -super::paper().moment,
                -super::paper().moment,
            ],
            u_ub: [
                super::paper().thrust[1],
                super::paper().moment,
                super::paper().moment,
            ],
            x_lb: [-super::paper().tilt; NSB],
            x_ub: [super::paper().tilt; NSB],
            soft: [true; NSB],
            soft_l1: [super::paper().slack[0]; NSB],
            soft_l2: [super::paper().slack[1]; NSB],
            first_bounded_stage: 2,
            ic_lb: [],
            ic_ub: [],
        }
    }
    pub fn input_constraints(_p: &Params) -> InputConstraints {
        InputConstraints {
            rows: [],
            offset: [],
            lower: [],
            upper: [],
        }
    }
    library_binding!(
        states: ["x", "U", "y", "V", "z", "W", "phi", "P", "theta", "Q"],
        inputs: ["T", "Mphi", "Mtheta"],
        stage_params: [],
        params: [g, m, ax, ay, az, ar, ixx, iyy, ts],
    );
}

pub mod rng;
#[allow(unused_imports)]
pub use rng::Rng;
