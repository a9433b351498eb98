//! Condensing: the states eliminated into a dense QP in the input
//! increments (general, constant-A and linear models), and its factor.

use crate::augmentation::StageTerms;
use crate::linalg::*;
use crate::state::{AcfFactor, FactorState, Validity};
use crate::tol::HESSIAN_PIVOT_MIN;

/// The constant-A path's tables M_ab (see [`crate::constant_a_path`]) and what its factor in store was built from.
#[derive(Clone, Copy)]
#[repr(C)]
pub(crate) struct ConstantA<const NX: usize, const NU: usize, const NAM: usize, const NAP: usize> {
    /// The tables M_ab, lower triangle of stage pairs, packed.
    pub(crate) m: [[[f64; NX]; NX]; NAM],
    /// The A the tables were built from.
    pub(crate) a_ref: [[f64; NX]; NX],
    /// The tables are those of `a_ref` and the current weights.
    tables: Validity,
    /// Which of this path's factors is in store, for `jb_factored` (a
    /// Gauss-Newton QP does not reuse one that carries W_uu,k).
    factor: AcfFactor,
    /// The B_k the factor was built from.
    pub(crate) jb_factored: [[[f64; NU]; NX]; NAP],
    /// Gauss-Newton diagonal blocks H_kk of the last Hessian, which the exact Hessian's W_uu,k are added to.
    pub(crate) gn_diag: [[[f64; NU]; NU]; NAP],
    /// The current linearisation takes this path (no sensitivities formed).
    active: bool,
}

/// The factor L' D L of the condensed Hessian the QP uses (eliminated from the
/// last input), and H^{-1} of a linear model.
#[derive(Clone, Copy)]
#[repr(C)]
pub(crate) struct HessianFactor<const NV: usize, const HINV_N: usize> {
    /// The unit lower factor L.
    pub(crate) l: [[f64; NV]; NV],
    /// 1 / D.
    pub(crate) dinv: [f64; NV],
    /// Whether a factor is in store and whether it is the current Hessian's.
    pub(crate) state: FactorState,
    /// H^{-1} of a linear model (`HINV_N` rows).
    pub(crate) hinv: [[f64; NV]; HINV_N],
    /// `hinv` is that of the factor.
    hinv_state: Validity,
}

/// The linearisation at the current iterate: the Jacobians, the sensitivities, the condensed Hessian and gradient, and what of them is formed.
#[derive(Clone, Copy)]
#[repr(C)]
pub(crate) struct Linearisation<
    const NX: usize,
    const NU: usize,
    const NY: usize,
    const NSB: usize,
    const N: usize,
    const N1: usize,
    const NZ: usize,
    const NV: usize,
    const NYS: usize,
    const NCS: usize,
    const NYE: usize,
    const NYT: usize,
> {
    /// Jacobians A_k = dF/dx.
    pub(crate) a: [[[f64; NX]; NX]; N],
    /// Jacobians B_k = dF/du.
    pub(crate) b: [[[f64; NU]; NX]; N],
    /// Two stages of sensitivities dx_k/du, propagated stage by stage.
    pub(crate) s: [[[f64; NV]; NX]; 2],
    /// The condensed Hessian H (factor 1/2 convention).
    pub(crate) h: [[f64; NV]; NV],
    /// The exact gradient of the objective in the increments.
    pub(crate) g: [f64; NV],
    /// The cost's adjoint dJ/dx_k (`gradient_adjoint`, k >= 1).
    pub(crate) adj: [[f64; NX]; N1],
    /// Output Jacobians dy_k/dz_k, z = (x, u), k = 0 .. N - 1 (outputs
    /// that are expressions only: `NYS = N`, else 0).
    pub(crate) oj: [[[f64; NZ]; NY]; NYS],
    /// Weighted output residuals 2 Q_k (y_k - r_k).
    pub(crate) oe: [[f64; NY]; NYS],
    /// The terminal outputs' Jacobian dy_N/dz_N (its `NYE` rows; `NYT = 1`
    /// with `NYS = N`, else 0).
    pub(crate) ojn: [[[f64; NZ]; NYE]; NYT],
    /// Their weighted residuals 2 P (y_N - r_N).
    pub(crate) oen: [[f64; NYE]; NYT],
    /// Path constraints (not `Model::PLAIN_BOUNDS`, `NCS = N + 1`): the
    /// bounded rows' values c(x_k), k = 0 .. N.
    pub(crate) cv: [[f64; NSB]; NCS],
    /// Their Jacobians dc/dz_k, z = (x, u) (the input columns zero but for
    /// `Model::MIXED_ROWS`).
    pub(crate) cj: [[[f64; NZ]; NSB]; NCS],
    /// Stage blocks K_k of the open-loop recursion (`stage_hessians`);
    /// after `riccati_factor`, its M_k' instead.
    pub(crate) hk: [[[f64; NU]; NX]; N],
    /// Stage blocks D_k of the open-loop recursion (`stage_hessians`);
    /// after `riccati_factor`, the factor of D~_k (L strict lower, 1/D
    /// diagonal).
    pub(crate) hd: [[[f64; NU]; NU]; N],
    /// A linear model's constant linearisation (at set-up).
    constant: Validity,
    /// The sensitivities and Hessian of the current linearisation.
    condensed: Validity,
    /// Whether `a`, `b` are the Jacobians along the line search's trial
    /// (constant-A path), for the next linearisation if it is at the trial.
    trial: Validity,
    /// The QP at this linearisation has the second-order terms (what
    /// `riccati_factor` factors, set by `condense`).
    pub(crate) h_exact: bool,
    /// `h` holds the Hessian of the factor in store (the constant-A path's);
    /// the general path forms `h` only from its factor (`condensed_qp`).
    pub(crate) h_formed: bool,
    /// The state-bound rows of the QP (`qp.rows`) are those of this
    /// linearisation (formed along the factor's sweep, or `ensure_rows`).
    rows: Validity,
}

impl<const NX: usize, const NU: usize, const NAM: usize, const NAP: usize>
    ConstantA<NX, NU, NAM, NAP>
{
    /// The tables are those of `a_ref` and the current weights.
    pub(crate) fn tables_current(&self) -> bool {
        self.tables.is_current()
    }

    /// The current linearisation takes this path.
    #[inline]
    pub(crate) fn is_active(&self) -> bool {
        self.active
    }

    /// Whether a new linearisation takes this path (A_k all equal).
    pub(crate) fn set_active(&mut self, active: bool) {
        self.active = active;
    }

    /// The tables and the factor are dropped (the weights changed), no
    /// linearisation is this path's yet.
    pub(crate) fn invalidate(&mut self) {
        self.tables.invalidate();
        self.factor = AcfFactor::None;
        self.active = false;
    }
}

impl<const NV: usize, const HINV_N: usize> HessianFactor<NV, HINV_N> {
    /// `hinv` is that of the factor.
    pub(crate) fn hinv_current(&self) -> bool {
        self.hinv_state.is_current()
    }
}

impl<
        const NX: usize,
        const NU: usize,
        const NY: usize,
        const NSB: usize,
        const N: usize,
        const N1: usize,
        const NZ: usize,
        const NV: usize,
        const NYS: usize,
        const NCS: usize,
        const NYE: usize,
        const NYT: usize,
    > Linearisation<NX, NU, NY, NSB, N, N1, NZ, NV, NYS, NCS, NYE, NYT>
{
    /// A linear model's constant linearisation is formed.
    pub(crate) fn is_constant(&self) -> bool {
        self.constant.is_current()
    }

    /// The sensitivities and Hessian of the current linearisation are formed.
    pub(crate) fn is_condensed(&self) -> bool {
        self.condensed.is_current()
    }

    /// Whether the sensitivities and Hessian of a new linearisation are
    /// formed (the constant-A path's Gauss-Newton Hessian needs none), or
    /// now they are.
    pub(crate) fn set_condensed(&mut self, formed: bool) {
        self.condensed = Validity::when(formed);
    }

    /// Whether `a`, `b` now hold the Jacobians along the line search's trial.
    pub(crate) fn set_trial(&mut self, formed: bool) {
        self.trial = Validity::when(formed);
    }

    /// Whether `a`, `b` hold the trial's Jacobians; they will not after this.
    pub(crate) fn take_trial(&mut self) -> bool {
        core::mem::replace(&mut self.trial, Validity::Stale).is_current()
    }
}

impl_solver! {
    /// The input-constraint rows of the condensed QP are constant: row
    /// `NRB + k * NIC + j` is D_j in the columns of u_k (zero elsewhere).
    pub(crate) fn write_input_rows(&mut self) {
        for k in 0..N {
            for j in 0..NIC {
                let row = &mut self.qp.rows[NRB + k * NIC + j];
                row[k * NU..(k + 1) * NU].copy_from_slice(&self.ic.rows[j]);
            }
        }
    }

    /// Which input-constraint rows are on (a finite bound) from the data; the
    /// rows of stages that are off leave the QP.
    pub(crate) fn refresh_input_rows(&mut self) {
        let was_on = self.ic_on;
        self.ic_on = false;
        for j in 0..NIC {
            let on = self.data.ic_lb[j] > f64::NEG_INFINITY || self.data.ic_ub[j] < f64::INFINITY;
            self.ic_row_on[j] = on;
            self.ic_on |= on;
        }
        if was_on && !self.ic_on {
            for r in NRB..NR {
                self.qp.row_on[r] = false;
            }
            for l in self.qp.lam[Self::NCON_SB..].iter_mut() {
                *l = 0.0;
            }
            self.lam_ic = [[0.0; NIC]; N];
        }
    }

    /// For a linear model (`Self::LINEAR`) the sensitivities, the
    /// condensed Hessian and its Cholesky factor do not depend on the iterate:
    /// compute them once here (Jacobians at x = 0, u = 0, sp = 0).
    pub(crate) fn prepare_constant(&mut self) {
        self.lin.constant.invalidate();
        self.hfac.state.discard();
        self.acf.invalidate();
        if Self::LINEAR {
            let x0 = [0.0; NX];
            let u0 = [0.0; NU];
            let sp0 = [0.0; NSP];
            for k in 0..N {
                let _ = M::discrete_jacobians(
                    &x0,
                    &u0,
                    &sp0,
                    &self.params,
                    &mut self.lin.a[k],
                    &mut self.lin.b[k],
                );
            }
            self.condense(false);
            self.factor();
            if self.hfac.state.is_usable() {
                self.lin.constant.mark_current();
            }
            // The box-box Gram entries e_a' H^{-1} e_b, once: a hot start
            // with most inputs at their bounds (a saturated climb) builds
            // the working set's Gram matrix from lookups.
            self.hfac.hinv_state.invalidate();
            if self.hfac.state.is_usable() {
                for v in 0..NV {
                    self.ensure_m(v);
                }
                for a in 0..HINV_N {
                    for b in 0..=a {
                        // y_b = L^{-T} e_b is zero after b (b <= a).
                        let g = dotw(&self.normals.box_y[a][..=b], &self.normals.box_y[b][..=b], &self.hfac.dinv[..=b]);
                        self.hfac.hinv[a][b] = g;
                        self.hfac.hinv[b][a] = g;
                    }
                }
                if HINV_N == NV {
                    self.hfac.hinv_state.mark_current();
                }
            }
        }
    }

    /// Tables of the constant-A fast path (`Self::ACF`) for A = `ja[0]` and the current
    /// weights: with P_i = C A^i (i < N), for each stage distance d = a - b,
    ///   M_ab = 2 sum_{i < m} Q P_i' P_{i+d} + 2 P P_m' P_{m+d},  m = N - 1 - a
    /// (the k = N term carries the terminal weight), accumulated over m.
    pub(crate) fn build_acf(&mut self) {
        let a = self.lin.a[0];
        let mut p = [[[0.0; NX]; NY]; NAP];
        for i in 0..NAP {
            for y in 0..NY {
                if i == 0 {
                    p[i][y][M::OUTPUT_INDEX[y]] = 1.0;
                } else {
                    for c in 0..NX {
                        let mut s = 0.0;
                        for m in 0..NX {
                            s += p[i - 1][y][m] * a[m][c];
                        }
                        p[i][y][c] = s;
                    }
                }
            }
        }
        for d in 0..NAP {
            let mut acc = [[0.0; NX]; NX];
            for m in 0..NAP - d {
                let ai = NAP - (m + 1);
                let bi = ai - d;
                let mut term = acc;
                for y in 0..NY {
                    let wp = 2.0 * self.data.p_term[y];
                    let wq = 2.0 * self.data.q[y];
                    for r in 0..NX {
                        let pr = p[m][y][r];
                        for c in 0..NX {
                            let pp = pr * p[m + d][y][c];
                            term[r][c] += wp * pp;
                            acc[r][c] += wq * pp;
                        }
                    }
                }
                self.acf.m[ai * (ai + 1) / 2 + bi] = term;
            }
        }
        self.acf.a_ref = a;
        self.acf.tables.mark_current();
    }

    /// The state-bound multipliers' adjoint: nu_N = l_N,
    /// nu_k = A_k' nu_{k+1} + l_k (l_k the signed multipliers of the last QP
    /// at the bounded states, k >= first_bounded_stage); sum_r l_r dx_r/du_j
    /// = B_j' nu_{j+1}.
    pub(crate) fn bound_adjoint(&self) -> [[f64; NX]; N1] {
        let first = self.data.first_bounded_stage;
        let mut nu = [[0.0; NX]; N1];
        for k in (1..=N).rev() {
            if k < N {
                nu[k] = mul_transposed(&self.lin.a[k], &nu[k + 1]);
            }
            if k >= Self::first_row_stage(first) {
                for i in 0..NSB {
                    let r = k * NSB + i;
                    let l = self.qp.lam[2 * NV + r] - self.qp.lam[2 * NV + NRB + r];
                    if M::PLAIN_BOUNDS {
                        nu[k][M::BOUNDED_STATES[i]] += l;
                    } else if l != 0.0 {
                        axpy(l, &self.lin.cj[k][i][..NX], &mut nu[k]);
                    }
                }
            }
        }
        nu
    }

    /// The input and stage parameters passed to the bounded rows at the
    /// terminal stage, where no row that holds depends on them: u_{N-1}, 0.
    pub(crate) fn terminal_row_args(&self) -> ([f64; NU], [f64; NSP]) {
        (self.u[N - 1], [0.0; NSP])
    }

    /// The signed multipliers of the last QP's bounded rows at stage k
    /// (0 where a row is off).
    pub(crate) fn bound_multipliers(&self, k: usize) -> [f64; NSB] {
        let first = self.data.first_bounded_stage;
        core::array::from_fn(|i| {
            let r = k * NSB + i;
            if Self::bound_on(k, i, first) {
                self.qp.lam[2 * NV + r] - self.qp.lam[2 * NV + NRB + r]
            } else {
                0.0
            }
        })
    }

    /// Exact gradient of J by the adjoint recursion:
    ///   mu_j = 2 C' W_{j+1} (y_{j+1} - r_{j+1}) + A' mu_{j+1},
    ///   g_j = B_j' mu_j + 2 R (u_j - u_ref);
    /// mu_j (= dJ/dx_{j+1}) is kept in `adj[j + 1]`.
    pub(crate) fn gradient_adjoint(&mut self, reference: &[[f64; NY]; N1]) {
        if !M::STATE_OUTPUTS {
            self.gradient_adjoint_outputs();
            return;
        }
        let mut mu = [0.0; NX];
        for j in (0..N).rev() {
            let mut nm = if j + 1 < N {
                mul_transposed(&self.lin.a[j + 1], &mu)
            } else {
                [0.0; NX]
            };
            let k = j + 1;
            for i in 0..NY {
                let w = self.wq(k, i);
                let o = M::OUTPUT_INDEX[i];
                nm[o] += 2.0 * w * (self.x[k][o] - reference[k][i]);
            }
            mu = nm;
            self.lin.adj[k] = mu;
            let b = &self.lin.b[j];
            for c in 0..NU {
                let mut s = 0.0;
                for r in 0..NX {
                    s += b[r][c] * mu[r];
                }
                self.lin.g[j * NU + c] =
                    s + 2.0 * self.wr(j, c) * (self.u[j][c] - self.wu(j, c));
            }
        }
    }

    /// `gradient_adjoint` for outputs that are expressions, from their
    /// Jacobians J_k = [Jx_k Ju_k] and weighted residuals e_k (`oj`, `oe`):
    ///   mu_N = Jx_N' e_N,  mu_k = A_k' mu_{k+1} + Jx_k' e_k,
    ///   g_j = B_j' mu_{j+1} + Ju_j' e_j + 2 R (u_j - u_ref).
    pub(crate) fn gradient_adjoint_outputs(&mut self) {
        let mut mu = [0.0; NX];
        for j in (0..N).rev() {
            let k = j + 1;
            let mut nm = if k < N {
                mul_transposed(&self.lin.a[k], &mu)
            } else {
                [0.0; NX]
            };
            if k < N {
                for i in 0..NY {
                    let e = self.lin.oe[k][i];
                    for c in 0..NX {
                        nm[c] += self.lin.oj[k][i][c] * e;
                    }
                }
            } else {
                for i in 0..NYE {
                    let e = self.lin.oen[0][i];
                    for c in 0..NX {
                        nm[c] += self.lin.ojn[0][i][c] * e;
                    }
                }
            }
            mu = nm;
            self.lin.adj[k] = mu;
            let b = &self.lin.b[j];
            for c in 0..NU {
                let mut s = 0.0;
                for r in 0..NX {
                    s += b[r][c] * mu[r];
                }
                for i in 0..NY {
                    s += self.lin.oj[j][i][NX + c] * self.lin.oe[j][i];
                }
                self.lin.g[j * NU + c] =
                    s + 2.0 * self.wr(j, c) * (self.u[j][c] - self.wu(j, c));
            }
        }
    }

    /// Adds 2 Jx' P Jx of the terminal outputs to `pxx`.
    pub(crate) fn terminal_gauss_newton(&self, pxx: &mut [[f64; NX]; NX]) {
        for i in 0..NYE {
            let w = 2.0 * self.sw.terminal_weight(&self.data, i);
            let ji = &self.lin.ojn[0][i];
            for r in 0..NX {
                let a = w * ji[r];
                if a != 0.0 {
                    for c in 0..NX {
                        pxx[r][c] += a * ji[c];
                    }
                }
            }
        }
    }

    /// Adds 2 J' Q J of the outputs of stage k < N to the blocks of the
    /// Hessian recursion: `pxx` (k >= 1), `kxu`, `duu`.
    pub(crate) fn output_gauss_newton(
        &self,
        k: usize,
        pxx: &mut [[f64; NX]; NX],
        kxu: &mut [[f64; NU]; NX],
        duu: &mut [[f64; NU]; NU],
    ) {
        let jac = &self.lin.oj[k];
        for i in 0..NY {
            let w = 2.0 * self.wq(k, i);
            let ji = &jac[i];
            for r in 0..NX {
                let a = w * ji[r];
                if a == 0.0 {
                    continue;
                }
                if k > 0 {
                    for c in 0..NX {
                        pxx[r][c] += a * ji[c];
                    }
                }
                if k < N {
                    for c in 0..NU {
                        kxu[r][c] += a * ji[NX + c];
                    }
                }
            }
            if k < N {
                for r in 0..NU {
                    let a = w * ji[NX + r];
                    if a != 0.0 {
                        for c in 0..NU {
                            duu[r][c] += a * ji[NX + c];
                        }
                    }
                }
            }
        }
    }

    /// Stage blocks of the condensed Hessian by a backward recursion over the
    /// stages (Riccati-like condensing, O(N NX^3 + N^2 NX NU^2) in all):
    ///   P_N = 2 C' P C,
    ///   P_k = 2 C' Q C + W_xx,k + A_k' P_{k+1} A_k   (k = N-1 .. 1),
    ///   K_k = A_k' P_{k+1} B_k + W_xu,k,
    ///   D_k = 2 R + W_uu,k + B_k' P_{k+1} B_k,
    /// (outputs that are expressions: 2 J_k' W J_k in place of 2 C' Q C, its
    /// blocks also in K_k and D_k, and at k = 0; `output_gauss_newton`),
    /// with W_k the second-order terms (`exact` only: W_k+ if `w_projected`,
    /// else W_k).
    /// The Hessian of the cost in the inputs is then
    ///   H_kk = D_k,  H_ki = K_k' X_k^(i)  (i < k),  X_k^(i) = dx_k/du_i
    /// (`form_hessian` forms it along the forward sweep of the sensitivities).
    pub(crate) fn stage_hessians(&mut self, exact: bool) {
        let _ = self.stage_recursion(exact, None, None);
    }

    /// The recursion of `stage_hessians`; with `riccati = Some(shift)` the
    /// Riccati recursion of H + shift I instead (the inputs eliminated from
    /// the last stage backwards, see `riccati_factor`):
    ///   D~_k = D_k + shift I = L_k' d_k L_k   (eliminated from its last input),
    ///   M_k = d_k^{-1} L_k'^{-1} K~_k',  P_k <- P_k - K~_k D~_k^{-1} K~_k',
    /// K~_k, D~_k those of this P; M_k' into `hk`, L_k and 1/d_k into `hd`.
    /// False if a pivot of D~_k is not positive: H + shift I is not
    /// positive definite. `aug`: the working-set augmentation's terms added
    /// to the stage blocks (`augment_stage`), H + sum_W rho_i a_i a_i' in place of H.
    pub(crate) fn stage_recursion(
        &mut self,
        exact: bool,
        riccati: Option<f64>,
        aug: Option<&StageTerms<NU, NSB, N, N1>>,
    ) -> bool {
        let mut p = [[0.0; NX]; NX];
        if M::STATE_OUTPUTS {
            for i in 0..NY {
                let o = M::OUTPUT_INDEX[i];
                p[o][o] += 2.0 * self.wq(N, i);
            }
        } else {
            self.terminal_gauss_newton(&mut p);
            if exact {
                // The terminal outputs' second-order term, in x_N (the path
                // constraints' below).
                let mut w = [[0.0; NZ]; NZ];
                M::terminal_output_hessian(&self.x[N], &self.params, &self.lin.oen[0], &mut w);
                if w.iter().all(|r| r.iter().all(|v| v.is_finite())) {
                    for r in 0..NX {
                        for c in 0..NX {
                            p[r][c] += w[r][c];
                        }
                    }
                }
            }
        }
        if !M::PLAIN_BOUNDS && exact {
            // The path constraints' curvature at x_N, weighted by their
            // signed multipliers.
            let l = self.bound_multipliers(N);
            let mut w = [[0.0; NZ]; NZ];
            let (u, sp) = self.terminal_row_args();
            M::path_constraint_hessian(&self.x[N], &u, &sp, &self.params, &l, &mut w);
            if w.iter().all(|r| r.iter().all(|v| v.is_finite())) {
                for r in 0..NX {
                    for c in 0..NX {
                        p[r][c] += w[r][c];
                    }
                }
            }
        }
        if let Some(t) = aug {
            self.augment_terminal(t, &mut p);
        }
        for k in (0..N).rev() {
            let a = &self.lin.a[k];
            let b = &self.lin.b[k];
            // PA = P_{k+1} A_k, PB = P_{k+1} B_k over the nonzeros of A_k
            // and B_k (P symmetric: column m of P is its row m).
            let mut pa = [[0.0; NX]; NX];
            let mut pb = [[0.0; NU]; NX];
            for m in 0..NX {
                for c in 0..NX {
                    let amc = a[m][c];
                    if amc != 0.0 {
                        for r in 0..NX {
                            pa[r][c] += p[m][r] * amc;
                        }
                    }
                }
                for c in 0..NU {
                    let bmc = b[m][c];
                    if bmc != 0.0 {
                        for r in 0..NX {
                            pb[r][c] += p[m][r] * bmc;
                        }
                    }
                }
            }
            let mut kk = [[0.0; NU]; NX];
            let mut dd = [[0.0; NU]; NU];
            let mut np = [[0.0; NX]; NX];
            for m in 0..NX {
                for r in 0..NX {
                    let amr = a[m][r];
                    if amr != 0.0 {
                        for c in 0..NU {
                            kk[r][c] += amr * pb[m][c];
                        }
                        if k > 0 {
                            for c in 0..NX {
                                np[r][c] += amr * pa[m][c];
                            }
                        }
                    }
                }
                for r in 0..NU {
                    let bmr = b[m][r];
                    if bmr != 0.0 {
                        for c in 0..NU {
                            dd[r][c] += bmr * pb[m][c];
                        }
                    }
                }
            }
            for c in 0..NU {
                dd[c][c] += 2.0 * self.wr(k, c);
            }
            if exact {
                let w = if self.exact.is_projected() {
                    &self.exact.w_pos[k]
                } else {
                    &self.exact.w[k]
                };
                for r in 0..NX {
                    for c in 0..NU {
                        kk[r][c] += w[r][NX + c];
                    }
                    if k > 0 {
                        for c in 0..NX {
                            np[r][c] += w[r][c];
                        }
                    }
                }
                for r in 0..NU {
                    for c in 0..NU {
                        dd[r][c] += w[NX + r][NX + c];
                    }
                }
            }
            if !M::STATE_OUTPUTS {
                self.output_gauss_newton(k, &mut np, &mut kk, &mut dd);
            } else if k > 0 {
                for i in 0..NY {
                    let o = M::OUTPUT_INDEX[i];
                    np[o][o] += 2.0 * self.wq(k, i);
                }
            }
            if let Some(t) = aug {
                self.augment_stage(t, k, &mut np, &mut kk, &mut dd);
            }
            if let Some(shift) = riccati {
                // A pivot that is not positive fails here; the relative test
                // against H's diagonal follows the sweep (`riccati_factor`).
                for c in 0..NU {
                    dd[c][c] += shift;
                }
                let mut dinv = [0.0; NU];
                if !ldl_factor_rev(&mut dd, NU, &mut dinv, &[0.0; NU], HESSIAN_PIVOT_MIN) {
                    return false;
                }
                // Y = L_k'^{-1} K~_k' by columns, M_k = d_k^{-1} Y, stored transposed.
                let mut y = [[0.0; NU]; NX];
                for r in 0..NX {
                    y[r] = kk[r];
                    lt_solve(&dd, &mut y[r], NU);
                    for c in 0..NU {
                        kk[r][c] = y[r][c] * dinv[c];
                    }
                }
                if k > 0 {
                    // K~ D~^{-1} K~' = Y' d^{-1} Y.
                    for r in 0..NX {
                        for c in 0..=r {
                            let t = dot(&y[r], &kk[c]);
                            np[r][c] -= t;
                            if c != r {
                                np[c][r] -= t;
                            }
                        }
                    }
                }
                for c in 0..NU {
                    dd[c][c] = dinv[c];
                }
            }
            self.lin.hk[k] = kk;
            self.lin.hd[k] = dd;
            p = np;
        }
        true
    }

    /// The QP at the current linearisation, with the second-order terms
    /// (`exact`) or without. On the general path nothing is formed here:
    /// the factor's sweep (`riccati_factor`) forms the sensitivities, the
    /// state-bound rows and the rows of L in one pass, `ensure_rows` the rows
    /// alone where the factor in store is kept; `condensed_qp` forms H from
    /// the factor.
    pub(crate) fn condense(&mut self, exact: bool) {
        self.lin.h_exact = exact;
        self.lin.h_formed = false;
        self.lin.rows.invalidate();
        self.hfac.state.hessian_changed();
        self.normals.invalidate_rows();
        self.face.invalidate_rows();
    }

    /// The condensed Hessian H of the current linearisation (lower triangle,
    /// mirrored) from the open-loop stage blocks (`stage_hessians`), with
    /// the state-bound rows along the same sweep (`augmented_factors`'
    /// dense comparison).
    pub(crate) fn form_hessian(&mut self) {
        self.stage_hessians(self.lin.h_exact);
        let _ = self.sweep(Sweep::Hessian, true);
        self.lin.rows.mark_current();
        self.mirror_hessian();
        self.lin.h_formed = true;
    }

    /// The state-bound rows of the current linearisation where the factor's
    /// sweep has not formed them (a factor kept from an earlier Hessian).
    pub(crate) fn ensure_rows(&mut self) {
        if NSB == 0 || self.lin.rows.is_current() || (Self::ACF && self.acf.is_active()) {
            return;
        }
        let _ = self.sweep(Sweep::Rows, true);
        self.lin.rows.mark_current();
    }

    /// max_v H_vv of the current linearisation's H from the open-loop
    /// recursion alone (its diagonal blocks D_k), without forming H.
    pub(crate) fn open_loop_diag_max(&mut self) -> f64 {
        self.stage_hessians(self.lin.h_exact);
        let mut hmax: f64 = 0.0;
        for d in &self.lin.hd {
            for (c, row) in d.iter().enumerate() {
                hmax = fmax(hmax, fabs(row[c]));
            }
        }
        hmax
    }

    /// The forward sweep of the sensitivities X_k = dx_k/du (NX x NV,
    /// nonzero in its first k NU columns), double-buffered: X_0 = 0,
    ///   X_{k+1}[:, <kNU] = A_k X_k[:, <kNU],  X_{k+1}[:, kNU..(k+1)NU] = B_k,
    /// and along it, from the stage blocks in `hk`, `hd`, the rows of u_k's
    /// inputs: of H (`Sweep::Hessian`: (K_k' X_k)[c, <kNU], then D_k[c, <=c])
    /// or of L (`Sweep::Factor`: (M_k X_k)[c, <kNU], L_k, 1/d_k; it returns
    /// diag(L' D L)); with `rows` also the state-bound rows C X_{k+1}.
    fn sweep(&mut self, out: Sweep, rows: bool) -> [f64; NV] {
        let mut diag = [0.0; NV];
        if rows {
            // A plain bound's row is a whole row of X_{k+1}: zero after its
            // first (k + 1) NU columns.
            self.lin.s = [[[0.0; NV]; NX]; 2];
            for i in 0..NSB {
                self.qp.rows[i] = [0.0; NV];
                if Self::MIXED {
                    // A mixed row of stage 0: dc/du_0 alone (x_0 is fixed).
                    self.qp.rows[i][..NU].copy_from_slice(&self.lin.cj[0][i][NX..]);
                }
            }
        }
        let mut cur = 0;
        for k in 0..N {
            let ncol = k * NU;
            let (src, dst) = sensitivity_buffers(&mut self.lin.s, cur);
            for c in 0..NU {
                let v = ncol + c;
                let kc: [f64; NX] = core::array::from_fn(|r| self.lin.hk[k][r][c]);
                match out {
                    Sweep::Rows => break,
                    Sweep::Hessian => {
                        let row = &mut self.lin.h[v];
                        comb_rows_set(&kc, src, &mut row[..ncol]);
                        row[ncol..=v].copy_from_slice(&self.lin.hd[k][c][..=c]);
                    }
                    Sweep::Factor => {
                        let row = &mut self.hfac.l[v];
                        comb_rows_set(&kc, src, &mut row[..ncol]);
                        row[ncol..v].copy_from_slice(&self.lin.hd[k][c][..c]);
                        let dinv = self.lin.hd[k][c][c];
                        self.hfac.dinv[v] = dinv;
                        // diag(L' D L) += D_v l_v^2 (l_v row v of L, 1 at v).
                        let dv = 1.0 / dinv;
                        for (d, x) in diag[..v].iter_mut().zip(&row[..v]) {
                            *d += dv * x * x;
                        }
                        diag[v] += dv;
                    }
                }
            }
            // (X_k is read in its first k NU columns only, which the sweep writes.)
            if k + 1 < N || rows {
                propagate_sensitivities(&self.lin.a[k], &self.lin.b[k], src, dst, ncol);
            }
            cur = 1 - cur;
            if !rows {
                continue;
            }
            for i in 0..NSB {
                if M::PLAIN_BOUNDS {
                    self.qp.rows[(k + 1) * NSB + i] = self.lin.s[cur][M::BOUNDED_STATES[i]];
                } else {
                    // Path constraint: dc/dx_{k+1} X_{k+1} (+ dc/du_{k+1} in
                    // u_{k+1}'s columns, mixed rows of k + 1 < N).
                    let row = &mut self.qp.rows[(k + 1) * NSB + i];
                    *row = [0.0; NV];
                    let cj = &self.lin.cj[k + 1][i];
                    let cx: [f64; NX] = core::array::from_fn(|c| cj[c]);
                    comb_rows(&cx, &self.lin.s[cur], &mut row[..(k + 1) * NU]);
                    if Self::MIXED && k + 1 < N {
                        row[(k + 1) * NU..(k + 2) * NU].copy_from_slice(&cj[NX..]);
                    }
                }
            }
        }
        diag
    }

    /// The factor H + shift I = L' D L of the current linearisation's QP
    /// (shift = the damping `lm.now`) from the stage structure, without
    /// forming H: eliminating the inputs from the last stage backwards is
    /// the Riccati recursion (`stage_recursion`), and the rows of L for the
    /// inputs of stage k are
    ///   L[u_k, u_i] = M_k X_k^(i)  (i < k),  L[u_k, u_k] = L_k,  D[u_k] = d_k,
    /// formed along the forward sweep of the sensitivities X_k, which forms
    /// the state-bound rows too where they are not yet (`sweep`):
    /// O(N NX^3 + N^2 NX NU^2) against the dense factor's O((N NU)^3). The
    /// same factor as `ldl_factor_rev` of H (an L' D L factor is unique),
    /// with the same pivot test, against H_vv = (L' D L)_vv - shift.
    pub(crate) fn riccati_factor(&mut self) -> bool {
        self.riccati_factor_with(None)
    }

    /// `riccati_factor` of H + sum_W rho_i a_i a_i' with `aug` the
    /// working-set augmentation's stage terms (`stage_terms`), of H without.
    pub(crate) fn riccati_factor_with(&mut self, aug: Option<&StageTerms<NU, NSB, N, N1>>) -> bool {
        self.hfac.state.discard();
        self.face.invalidate_factor();
        let shift = self.lm.now;
        if !self.stage_recursion(self.lin.h_exact, Some(shift), aug) {
            return false;
        }
        let rows = !self.lin.rows.is_current();
        let diag = self.sweep(Sweep::Factor, rows);
        if rows {
            self.lin.rows.mark_current();
        }
        for v in 0..NV {
            let d = 1.0 / self.hfac.dinv[v];
            let href = diag[v] - shift;
            if !href.is_finite() || d <= HESSIAN_PIVOT_MIN * fabs(href) {
                return false;
            }
        }
        self.hfac.state.factored();
        true
    }

    /// Hessian of the QP and its factor H = L' D L (the lazily transformed
    /// normals are invalidated): on the constant-A fast path from its tables,
    ///   H_ab = 2 B_a' M_ab B_b + 2 blockdiag(R)_ab (+ blockdiag(W_uu,k) if exact),
    /// otherwise the factor alone from the stage structure (`riccati_factor`).
    pub(crate) fn factor(&mut self) {
        self.hfac.state.mark_current();
        self.aug.clear();
        self.lm.now = 0.0;
        self.acf.factor = AcfFactor::None;
        if Self::ACF && self.acf.is_active() {
            self.acf.jb_factored.copy_from_slice(&self.lin.b[..NAP]);
            // H_ab = 2 B_a' M_ab B_b (a >= b), the factor 2 and the weights in M.
            // One input and B_k nonzero in one state row r only (all k): scalars.
            let mut r0 = NX;
            let mut single = NU == 1;
            for r in 0..NX {
                if self.lin.b.iter().any(|b| b[r].iter().any(|&v| v != 0.0)) {
                    single = single && r0 == NX;
                    r0 = r;
                }
            }
            if single && r0 < NX {
                let mut bv = [0.0; N];
                for a in 0..N {
                    bv[a] = self.lin.b[a][r0][0];
                }
                for a in 0..N {
                    let ba = bv[a];
                    let base = a * (a + 1) / 2;
                    let row = &self.acf.m[base..base + a + 1];
                    for (b, (m, bb)) in row.iter().zip(&bv[..=a]).enumerate() {
                        let h = ba * (m[r0][r0] * bb);
                        self.lin.h[a][b] = h;
                        self.lin.h[b][a] = h;
                    }
                }
            }
            for a in 0..N {
                if single && r0 < NX {
                    break;
                }
                let ba = &self.lin.b[a];
                for b in 0..=a {
                    let m = &self.acf.m[a * (a + 1) / 2 + b];
                    let bb = &self.lin.b[b];
                    for cb in 0..NU {
                        let mut t = [0.0; NX];
                        for r in 0..NX {
                            let mut s = 0.0;
                            for c in 0..NX {
                                s += m[r][c] * bb[c][cb];
                            }
                            t[r] = s;
                        }
                        for ca in 0..NU {
                            let mut h = 0.0;
                            for r in 0..NX {
                                h += ba[r][ca] * t[r];
                            }
                            self.lin.h[a * NU + ca][b * NU + cb] = h;
                            self.lin.h[b * NU + cb][a * NU + ca] = h;
                        }
                    }
                }
            }
            for v in 0..NV {
                self.lin.h[v][v] += 2.0 * self.data.r[v % NU];
            }
            for k in 0..NAP {
                for r in 0..NU {
                    for c in 0..NU {
                        self.acf.gn_diag[k][r][c] = self.lin.h[k * NU + r][k * NU + c];
                    }
                }
            }
            self.lin.h_formed = true;
        }
        self.normals.invalidate();
        self.face.invalidate_rows();
        if Self::ACF && self.acf.is_active() && !self.exact.in_use() {
            let _ = self.ldl_factor();
            if self.hfac.state.is_usable() {
                self.acf.factor = AcfFactor::GaussNewton;
            }
            return;
        }
        if Self::ACF && self.acf.is_active() {
            self.factor_exact();
            // The factor is reused as that of H_GN + the W in it; not with
            // the augmentation (its gradient term follows the working set)
            // or the damping.
            if self.hfac.state.is_usable() && !self.aug.is_on() && self.lm.now == 0.0 {
                self.acf.factor = AcfFactor::Exact;
            }
            return;
        }
        self.factor_exact();
    }

    /// The QP's Hessian anew at the current linearisation, with the
    /// second-order terms (W_k+ if `w_projected`, else W_k) or without
    /// (Gauss-Newton): the constant-A path's `hess`, else what
    /// `riccati_factor` factors.
    pub(crate) fn rebuild_hessian(&mut self, exact: bool) {
        if Self::ACF && self.acf.is_active() {
            self.acf_exact(exact);
        } else {
            self.lin.h_exact = exact;
            self.lin.h_formed = false;
        }
    }

    /// Constant-A path, exact Hessian: A constant makes d2F/dx2 and d2F/dxdu
    /// vanish, so W_k = [0 0; 0 W_uu,k] and
    ///   H = H_GN + blockdiag(W_uu,k)
    /// (W_k+ if `w_projected`): the diagonal blocks of `hess` are set from
    /// the Gauss-Newton ones (`acf_gn_diag`) plus W_uu,k (if `exact`).
    pub(crate) fn acf_exact(&mut self, exact: bool) {
        for k in 0..NAP {
            let w = if self.exact.is_projected() {
                &self.exact.w_pos[k]
            } else {
                &self.exact.w[k]
            };
            for r in 0..NU {
                for c in 0..NU {
                    let add = if exact { w[NX + r][NX + c] } else { 0.0 };
                    self.lin.h[k * NU + r][k * NU + c] = self.acf.gn_diag[k][r][c] + add;
                }
            }
        }
    }

    /// Constant-A fast path: whether the factor in store (of an earlier solve)
    /// is that of the Hessian at the current B_k up to
    /// `Options::factor_reuse_across_solves` (see there); one with the exact
    /// Hessian's W_k only for an exact-Hessian QP.
    pub(crate) fn acf_factor_current(&self) -> bool {
        let factor = self.acf.factor;
        if !(Self::ACF && self.acf.is_active() && factor != AcfFactor::None && self.hfac.state.is_usable()) {
            return false;
        }
        let t = self.opts.factor_reuse_across_solves;
        if t <= 0.0 {
            return false;
        }
        for k in 0..NAP {
            for r in 0..NX {
                for c in 0..NU {
                    let old = self.acf.jb_factored[k][r][c];
                    if fabs(self.lin.b[k][r][c] - old) > t * fabs(old) {
                        return false;
                    }
                }
            }
        }
        // A Gauss-Newton QP takes only a Gauss-Newton factor; the exact
        // Hessian keeps the factor's W_k, of an earlier iterate (see
        // `Options::exact_hessian`).
        self.exact.in_use() || factor == AcfFactor::GaussNewton
    }

    /// `hess` from the factor in store: H = L' D L - shift I = sum_w D_w
    /// l_w l_w' - shift I (l_w row w of L, 1 at w; shift the damping), for
    /// `condensed_qp` (the general path solves without forming H).
    pub(crate) fn hessian_from_factor(&mut self) {
        self.lin.h = [[0.0; NV]; NV];
        for w in 0..NV {
            let dw = 1.0 / self.hfac.dinv[w];
            let mut lw = self.hfac.l[w];
            lw[w] = 1.0;
            for a in 0..=w {
                let f = dw * lw[a];
                if f != 0.0 {
                    axpy(f, &lw[..=a], &mut self.lin.h[a][..=a]);
                }
            }
        }
        for v in 0..NV {
            self.lin.h[v][v] -= self.lm.now;
        }
        self.mirror_hessian();
        self.lin.h_formed = true;
    }

    /// Copies the lower triangle of `hess` into its upper one.
    pub(crate) fn mirror_hessian(&mut self) {
        for a in 0..NV {
            for b in 0..a {
                self.lin.h[b][a] = self.lin.h[a][b];
            }
        }
    }
}

/// What the sensitivity sweep forms besides the sensitivities (`sweep`).
#[derive(Clone, Copy)]
enum Sweep {
    /// The state-bound rows only.
    Rows,
    /// The rows of the condensed Hessian H.
    Hessian,
    /// The rows of its factor L and 1 / D.
    Factor,
}

/// One stage of the sensitivity sweep: X_{k+1}[:, <ncol] = A_k X_k[:, <ncol]
/// (row combinations over the nonzeros of A_k), X_{k+1}[:, ncol..ncol+NU] = B_k.
fn propagate_sensitivities<const NX: usize, const NU: usize, const NV: usize>(
    a: &[[f64; NX]; NX],
    b: &[[f64; NU]; NX],
    src: &[[f64; NV]; NX],
    dst: &mut [[f64; NV]; NX],
    ncol: usize,
) {
    for r in 0..NX {
        let drow = &mut dst[r];
        comb_rows_set(&a[r], src, &mut drow[..ncol]);
        drow[ncol..ncol + NU].copy_from_slice(&b[r]);
    }
}

/// The double buffer of the sensitivity sweep: X_k (`cur`) to read, X_{k+1}
/// to write.
fn sensitivity_buffers<const NX: usize, const NV: usize>(
    s: &mut [[[f64; NV]; NX]; 2],
    cur: usize,
) -> (&[[f64; NV]; NX], &mut [[f64; NV]; NX]) {
    let (s0, s1) = s.split_at_mut(1);
    if cur == 0 {
        (&s0[0], &mut s1[0])
    } else {
        (&s1[0], &mut s0[0])
    }
}
