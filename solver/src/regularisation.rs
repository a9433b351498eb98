//! Regularisation of the exact Hessian: its second-order terms, their
//! projection onto the positive part, the working-set augmentation.

use crate::linalg::*;
use crate::options::Projection;
use crate::psd::psd_part;
use crate::qp::Kind;
use crate::state::Validity;

/// The working-set augmentation the factored Hessian carries (`Options::working_set_augmentation`).
#[derive(Clone, Copy)]
#[repr(C)]
pub(crate) struct Augmentation<const NACT: usize> {
    /// The factored Hessian carries it.
    pub(crate) on: bool,
    /// Members augmented.
    pub(crate) len: usize,
    /// Their constraint ids.
    pub(crate) id: [usize; NACT],
    /// Their weights rho_i.
    pub(crate) rho: [f64; NACT],
}

/// The exact Hessian's second-order terms W_k per stage, their positive parts and what decides which is used.
#[derive(Clone, Copy)]
#[repr(C)]
pub(crate) struct ExactHessian<const NZ: usize, const N: usize> {
    /// The second-order terms W_k.
    pub(crate) w: [[[f64; NZ]; NZ]; N],
    /// Their positive parts W_k+ (if `projected`).
    pub(crate) w_pos: [[[f64; NZ]; NZ]; N],
    /// Whether `w_pos` holds the projection of `w`.
    projection: Validity,
    /// The last SQP step was small enough to try the unprojected Hessian.
    try_unprojected: bool,
    /// The unprojected exact Hessian was indefinite at an iterate of this solve.
    indefinite: bool,
    /// The current linearisation uses the exact Hessian.
    now: bool,
    /// The last factorisation projected W_k after the exact Hessian (and its
    /// working-set augmentation) failed to factor: negative curvature.
    negative: bool,
}

/// The Levenberg-Marquardt damping (`Options::damping`).
#[derive(Clone, Copy)]
#[repr(C)]
pub(crate) struct Damping {
    /// Relative damping lambda.
    pub(crate) lambda: f64,
    /// The absolute value added to the diagonal of the factored Hessian.
    pub(crate) now: f64,
}

impl<const NACT: usize> Augmentation<NACT> {
    /// The factored Hessian carries the augmentation.
    pub(crate) fn is_on(&self) -> bool {
        self.on
    }

    /// The factored Hessian does not carry it (a new factorisation or solve).
    pub(crate) fn clear(&mut self) {
        self.on = false;
    }
}

impl<const NZ: usize, const N: usize> ExactHessian<NZ, N> {
    /// `w_pos` holds the projection of `w` (W_k+ is used).
    pub(crate) fn is_projected(&self) -> bool {
        self.projection.is_current()
    }

    /// The current linearisation uses the exact Hessian.
    #[inline]
    pub(crate) fn in_use(&self) -> bool {
        self.now
    }

    /// A solve starts, with the exact Hessian from its first QP or not:
    /// nothing of an earlier solve's is known.
    pub(crate) fn start_solve(&mut self, in_use: bool) {
        self.now = in_use;
        self.indefinite = false;
        self.try_unprojected = false;
        self.negative = false;
    }

    /// The QP's Hessian is the projected one because the exact one had
    /// negative curvature on the working set's face (not because of a long step).
    pub(crate) fn negative_curvature(&self) -> bool {
        self.negative
    }

    /// Whether the next linearisation uses the exact Hessian.
    pub(crate) fn set_in_use(&mut self, in_use: bool) {
        self.now = in_use;
    }

    /// An SQP step was taken; `small`: small enough to try the unprojected
    /// Hessian (`Options::unprojected_step`).
    pub(crate) fn step_taken(&mut self, small: bool) {
        self.try_unprojected = small;
    }
}

impl_solver! {
    /// Second-order terms of the Lagrangian (see `Options::exact_hessian`):
    /// adjoint mu_N = 2 C' P (y_N - r_N) + nu_N,
    ///         mu_k = 2 C' Q (y_k - r_k) + nu_k + A_k' mu_{k+1},
    /// (nu the signed state-bound multipliers of the last QP; by linearity
    /// the cost's adjoint of `gradient_adjoint` plus `bound_adjoint`), and
    ///   W_k = sum_i mu_{k+1,i} d2F_{k,i}/dz2 (generated `discrete_hessian`),
    /// and (`Projection::Always`) its positive part W_k+ (see `project_stages`).
    pub(crate) fn second_order_terms(&mut self, stage: &[[f64; NSP]; N]) {
        // mu_{k+1} = the cost adjoint (`gradient_adjoint`) + the multipliers'.
        let nu = self.bound_adjoint();
        for k in (0..N).rev() {
            let mut mu = self.lin.adj[k + 1];
            for (m, n) in mu.iter_mut().zip(&nu[k + 1]) {
                *m += n;
            }
            // W_k = sum_i mu_{k+1,i} d2F_{k,i}/dz2, exact, from the generated
            // `discrete_hessian` (symmetric).
            let mut w = [[0.0; NZ]; NZ];
            M::discrete_hessian(&self.x[k], &self.u[k], &stage[k], &self.params, &mu, &mut w);
            if !M::STATE_OUTPUTS {
                // + sum_i 2 Q_i (y_ki - r_ki) d2y_ki/dz2 (the outputs' own curvature).
                M::output_hessian(&self.x[k], &self.u[k], &stage[k], &self.params, &self.lin.oe[k], &mut w);
            }
            if !M::PLAIN_BOUNDS && (k > 0 || Self::MIXED) {
                // + sum_i l_ki d2c_i/dz2 (the path constraints' curvature).
                let l = self.bound_multipliers(k);
                M::path_constraint_hessian(&self.x[k], &self.u[k], &stage[k], &self.params, &l, &mut w);
            }
            if !w.iter().all(|r| r.iter().all(|v| v.is_finite())) {
                w = [[0.0; NZ]; NZ];
            }
            self.exact.w[k] = w;
        }
        self.exact.projection.invalidate();
        let project = match self.opts.projection {
            Projection::Always => true,
            Projection::IfIndefinite => !self.exact.try_unprojected,
            Projection::Never => false,
        };
        if project {
            self.project_stages();
        }
    }

    /// Convexify per stage: W_k+ the positive part of W_k, so that
    /// H_GN + sum S~_k' W_k+ S~_k is positive definite (acados' `PROJECT`).
    pub(crate) fn project_stages(&mut self) {
        for k in 0..N {
            psd_part(&self.exact.w[k], &mut self.exact.w_pos[k]);
        }
        self.exact.projection.mark_current();
    }

    /// `factor`'s exact-Hessian part: the constant-A path's `hess` holds
    /// its Gauss-Newton Hessian; the general path's QP is `condense`'s.
    pub(crate) fn factor_exact(&mut self) {
        // The exact Hessian where it is positive definite, else with
        // projected W_k (`Projection`), else (far from a solution)
        // Gauss-Newton; on the constant-A path its Gauss-Newton Hessian plus
        // W_uu,k (`acf_exact`).
        if Self::ACF && self.acf.is_active() {
            self.acf_exact(true);
        }
        if self.lm.lambda > 0.0 {
            self.lm.now = self.lm.lambda * self.hess_diag_max();
        }
        let exact = self.exact.in_use() && !Self::LINEAR;
        self.exact.negative = false;
        // The augmented Hessian dominates the exact one (H + rho A'A >= H):
        // once the exact one was indefinite in this solve, the augmented one
        // is tried first, which saves the factorisation that would fail.
        let augment_first = exact
            && self.exact.indefinite
            && !self.exact.is_projected()
            && self.opts.working_set_augmentation > 0.0;
        if !augment_first {
            if self.factor_hessian() || !exact {
                return;
            }
            if !self.exact.is_projected() {
                self.exact.indefinite = true;
            }
        }
        if !self.exact.is_projected() && self.augment_on_working_set() {
            return;
        }
        if !self.exact.is_projected() && self.opts.projection != Projection::Never {
            self.exact.negative = true;
            self.project_stages();
            self.rebuild_hessian(true);
            if self.factor_hessian() {
                return;
            }
        }
        self.rebuild_hessian(false);
        let _ = self.factor_hessian();
    }

    /// The factor of the QP's condensed Hessian (plus the damping): by the
    /// Riccati recursion over the stages (`riccati_factor`, no H formed), or
    /// densely on the constant-A path, whose Hessian comes from its tables.
    pub(crate) fn factor_hessian(&mut self) -> bool {
        if Self::ACF && self.acf.is_active() {
            self.ldl_factor()
        } else {
            self.riccati_factor()
        }
    }

    /// `Options::working_set_augmentation`: factors the (indefinite,
    /// unprojected) Hessian plus sum_W rho_i a_i a_i', by the Riccati
    /// recursion with the terms in its stage blocks (`riccati_augmented_factor`)
    /// or, on the constant-A path, densely; true if positive definite.
    /// On failure the constant-A path's `hess` is left augmented: the caller
    /// rebuilds it.
    pub(crate) fn augment_on_working_set(&mut self) -> bool {
        let sigma = self.opts.working_set_augmentation;
        if sigma.is_nan() || sigma <= 0.0 {
            return false;
        }
        self.select_augmentation(sigma);
        if self.aug.len == 0 {
            // Nothing to augment: the exact Hessian itself.
            return self.factor_hessian();
        }
        self.aug.on = if Self::ACF && self.acf.is_active() {
            self.dense_augmented_factor()
        } else {
            self.riccati_augmented_factor()
        };
        self.aug.is_on()
    }

    /// The augmentation's members (`aug`): the last QP's active boxes and
    /// hard-mode state-bound rows, rho_i = sigma max_v |H_vv| / |a_i|^2.
    pub(crate) fn select_augmentation(&mut self, sigma: f64) {
        let member = |s: &Self, p: usize| {
            let id = s.ws.id[p];
            // Soft-mode rows have a free slack: not a face of the QP.
            id < NCON && !s.ws.soft[p] && s.con_enabled(id)
        };
        // A row's |a_i|^2 needs the state-bound rows of this linearisation.
        let state_row = |s: &Self, p: usize| {
            let (kind, idx, _) = Self::con_info(s.ws.id[p]);
            member(s, p) && kind == Kind::Row && idx < NRB
        };
        if (0..self.ws.len).any(|p| state_row(self, p)) {
            self.ensure_rows();
        }
        let hmax = self.hess_diag_max();
        self.aug.len = 0;
        for p in 0..self.ws.len {
            if !member(self, p) {
                continue;
            }
            let (kind, idx, _) = Self::con_info(self.ws.id[p]);
            // Input-constraint rows too: a face pinned by them (the rotor
            // set's corners) is otherwise left to the projection, whose
            // SQP converges only linearly there (docs/benchmarks.md).
            let nn = match kind {
                Kind::Box => 1.0,
                Kind::Row => {
                    let (a, b) = Self::row_cols(idx);
                    dot(&self.qp.rows[idx][a..b], &self.qp.rows[idx][a..b])
                }
            };
            if nn.is_nan() || nn <= 0.0 {
                continue;
            }
            self.aug.id[self.aug.len] = self.ws.id[p];
            self.aug.rho[self.aug.len] = sigma * hmax / nn;
            self.aug.len += 1;
        }
    }

    /// max_v |H_vv| of the QP's Hessian: the scale of the augmentation and
    /// the damping; from `hess` where it is formed, else from the open-loop
    /// recursion's diagonal blocks (`open_loop_diag_max`).
    pub(crate) fn hess_diag_max(&mut self) -> f64 {
        if !self.lin.h_formed {
            return self.open_loop_diag_max();
        }
        let mut hmax: f64 = 0.0;
        for v in 0..NV {
            hmax = fmax(hmax, fabs(self.lin.h[v][v]));
        }
        hmax
    }
}
