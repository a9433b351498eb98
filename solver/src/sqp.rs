//! The SQP driver: a solve's iterations, the linearisation, the KKT test
//! and the objective along a trajectory.

use crate::linalg::*;
use crate::model::{InputConstraints, OcpData};
use crate::options::{Mode, SolveReport, Status};
use crate::qp::QpStatus;
use crate::state::WarmStart;
use crate::SLACK_C2_MIN;

impl_solver! {
    /// Solve the OCP from `x0` with the output reference `r_0 .. r_N` and the
    /// stage parameters `sp_0 .. sp_{N-1}` (with `NYE != NY` terminal
    /// outputs, r_N is [`Self::set_terminal_reference`]'s and row N unused).
    pub fn solve(
        &mut self,
        x0: &[f64; NX],
        reference: &[[f64; NY]; N1],
        stage: &[[f64; NSP]; N],
    ) -> SolveReport {
        // The declared soft penalties, whatever path the solve returns by
        // (`Options::soft_rows_after` sets them to zero for a while).
        let declared = (self.data.soft_l1, self.data.soft_l2);
        let report = self.sqp_solve(x0, reference, stage);
        self.data.soft_l1 = declared.0;
        self.data.soft_l2 = declared.1;
        report
    }

    /// `solve`'s iterations (the soft penalties put back by the caller).
    fn sqp_solve(
        &mut self,
        x0: &[f64; NX],
        reference: &[[f64; NY]; N1],
        stage: &[[f64; NSP]; N],
    ) -> SolveReport {
        // --- 0. validate the inputs and data: any NaN is a numerical failure ---
        let finite_in = x0.iter().all(|v| v.is_finite())
            && reference[..if NYE == NY { N1 } else { N }].iter().all(|r| r.iter().all(|v| v.is_finite()))
            && stage.iter().all(|r| r.iter().all(|v| v.is_finite()));
        if !finite_in || !self.data_is_valid() {
            self.start.forget_solution();
            self.clear_working_set();
            return SolveReport::failed(Status::NumericalFailure);
        }
        for i in 0..NU {
            if self.data.u_lb[i] > self.data.u_ub[i] {
                return SolveReport::failed(Status::Infeasible);
            }
        }
        for i in 0..NSB {
            if self.data.x_lb[i] > self.data.x_ub[i] {
                return SolveReport::failed(Status::Infeasible);
            }
        }
        self.refresh_input_rows();
        for j in 0..NIC {
            if self.data.ic_lb[j] > self.data.ic_ub[j] {
                return SolveReport::failed(Status::Infeasible);
            }
            let fin = self.ic.rows[j].iter().all(|v| v.is_finite()) && self.ic.offset[j].is_finite();
            if self.ic_row_on[j] && !fin {
                self.start.forget_solution();
                self.clear_working_set();
                return SolveReport::failed(Status::NumericalFailure);
            }
        }
        if Self::LINEAR && !self.lin.is_constant() {
            return SolveReport::failed(Status::NumericalFailure);
        }

        // --- 1. initial guess: shifted solution, user guess, or u_ref ---
        let start = core::mem::replace(&mut self.start, WarmStart::Cold);
        let shifted = start == WarmStart::Solution && self.opts.warm_start;
        let cold = start != WarmStart::Guess && !shifted;
        if start == WarmStart::Guess {
            self.u = self.guess;
            if !self.opts.warm_start {
                self.clear_working_set();
            }
        } else if shifted {
            self.shift();
        } else {
            self.clear_working_set();
            for k in 0..N {
                self.u[k] = self.data.u_ref;
            }
        }
        // Project into the input box (the SQP keeps every iterate inside it).
        for k in 0..N {
            for i in 0..NU {
                let v = self.u[k][i];
                let v = if v.is_finite() { v } else { self.data.u_ref[i] };
                self.u[k][i] = fmin(fmax(v, self.data.u_lb[i]), self.data.u_ub[i]);
            }
        }
        let realtime = self.opts.mode == Mode::RealTime;
        self.merits.clear();

        // --- 1b. a cold start's lifted (multiple-shooting) phase ---
        // (QPs solved, active-set iterations, whether its iterate is kept)
        let mut lifted = (0, 0, false);
        if cold && !realtime && !M::A_CONSTANT && self.opts.lifted_iterations > 0 {
            let initial = self.u;
            lifted = self.lifted_phase(x0, reference, stage);
            if !lifted.2 {
                self.u = initial;
                self.clear_working_set();
            }
        }

        // --- 2. linearise at the initial iterate ---
        // The exact Hessian from the first QP on a warm start (shifted
        // solution and multipliers); a cold start takes one Gauss-Newton QP
        // first (far from a solution, with no multipliers, the convexified
        // exact Hessian can point far off).
        // After a lifted phase the iterate and multipliers are near a
        // solution: the exact Hessian from the first QP, as on a warm start.
        let after_lifted = lifted.2;
        self.exact.start_solve(
            (self.opts.exact_hessian && shifted) || self.opts.exact_hessian_after == 0 || after_lifted,
        );
        // The next QP keeps the Hessian and factor in store.
        let mut reuse_factor = false;
        self.aug.clear();
        self.lm.lambda = 0.0;
        self.aa.clear();
        self.lin.set_trial(false);
        if !self.linearize(x0, reference, stage) {
            self.clear_working_set();
            return SolveReport::failed(Status::NumericalFailure);
        }

        let max_it = if realtime {
            1
        } else {
            self.opts.max_sqp_iterations.max(1)
        };
        let mut mu: f64 = 0.0;
        let mut small_step;
        let mut qp_total = lifted.1;
        let mut report = SolveReport::failed(Status::MaxIterations);
        // A cold single-shooting start's first QPs without the soft rows.
        let any_soft = self.data.soft.iter().any(|s| *s);
        let soft_after = if cold && !realtime && !after_lifted && any_soft { self.opts.soft_rows_after } else { 0 };
        let declared = (soft_after > 0).then(|| self.soft_rows_off());
        for it in 0..max_it {
            if it == soft_after {
                if let Some(d) = &declared {
                    self.soft_rows_back(d);
                }
            }
            // --- 3. condensed QP at the current iterate and its solution ---
            self.prepare_qp(stage);
            if self.hfac.state.is_stale() && !(it > 0 && reuse_factor) {
                if it == 0 && self.acf_factor_current() {
                    self.hfac.state.mark_current();
                } else {
                    // The constant-A path forms the exact Hessian's W_k only
                    // for a factorisation (see `Options::exact_hessian`).
                    if Self::ACF && self.acf.is_active() && self.exact.in_use() {
                        self.second_order_terms(stage);
                    }
                    self.factor();
                }
            }
            if !self.hfac.state.is_usable() {
                self.clear_working_set();
                let mut r = self.finish_report(Status::NumericalFailure, reference, stage);
                r.sqp_iterations = lifted.0 + it;
                r.qp_iterations = qp_total;
                return r;
            }
            self.build_qp_bounds();
            let (qs, qit) = self.qp_solve();
            qp_total += qit;
            match qs {
                QpStatus::Optimal => {}
                QpStatus::Infeasible | QpStatus::MaxIterations | QpStatus::Numerical => {
                    let st = match qs {
                        QpStatus::Infeasible => Status::Infeasible,
                        QpStatus::MaxIterations => Status::MaxIterations,
                        _ => Status::NumericalFailure,
                    };
                    self.clear_working_set();
                    let mut r = self.finish_report(st, reference, stage);
                    r.sqp_iterations = lifted.0 + it + 1;
                    r.qp_iterations = qp_total;
                    return r;
                }
            }

            // --- 4. step length ---
            let alpha = if realtime {
                1.0
            } else if Self::LINEAR {
                // A linear model's merit along the step is its QP model
                // exactly, so the Armijo test accepts the full step (or takes
                // it for a round-off decrease): no trial rollout or costs.
                mu = fmax(mu, self.hard_penalty_from_multipliers());
                self.ls_merit = f64::NAN;
                1.0
            } else {
                self.line_search(x0, reference, stage, &mut mu)
            };
            if !realtime && self.opts.damping > 0.0 && !Self::LINEAR {
                if alpha < 1.0 {
                    self.lm.lambda = fmax(4.0 * self.lm.lambda, self.opts.damping);
                } else {
                    self.lm.lambda *= 0.125;
                    if self.lm.lambda < self.opts.damping / 64.0 {
                        self.lm.lambda = 0.0;
                    }
                }
            }
            let mut step: f64 = 0.0;
            let mut umax: f64 = 1.0;
            self.aa.from = self.u;
            for k in 0..N {
                for i in 0..NU {
                    let v = self.u[k][i] + alpha * self.qp.du[k * NU + i];
                    let v = fmin(fmax(v, self.data.u_lb[i]), self.data.u_ub[i]);
                    step = fmax(step, fabs(v - self.u[k][i]));
                    umax = fmax(umax, fabs(v));
                    self.u[k][i] = v;
                }
            }
            small_step = step <= self.opts.hessian_reuse_step * umax;
            self.exact.step_taken(step <= self.opts.unprojected_step * umax);
            if !realtime && self.exact.in_use() && self.opts.anderson_depth > 0 {
                self.anderson(x0, reference, stage, mu);
            }

            // --- 5. new iterate: relinearise (Converged) or just simulate (RealTime) ---
            if realtime {
                if !Self::rollout(&self.params, x0, &self.u, stage, &mut self.x) {
                    self.clear_working_set();
                    return SolveReport::failed(Status::NumericalFailure);
                }
            } else {
                // The linearisation prepares QP it + 1; in Gauss-Newton mode,
                // after a small step, with this QP's Hessian and factor (not
                // the exact Hessian, which moves with the multipliers; the
                // constant-A path's lags by design, see
                // `Options::exact_hessian`).
                self.exact.set_in_use(
                    self.opts.exact_hessian || it + 1 >= self.opts.exact_hessian_after || after_lifted,
                );
                reuse_factor = small_step && (!self.exact.in_use() || Self::ACF);
                if !self.linearize(x0, reference, stage) {
                    self.clear_working_set();
                    return SolveReport::failed(Status::NumericalFailure);
                }
            }
            let (stat, prim, comp) = self.kkt_residuals(realtime);
            // Not while the soft rows are off (`Options::soft_rows_after`).
            let converged = it >= soft_after
                && stat <= self.opts.tol_stationarity
                && prim <= self.opts.tol_feasibility
                && comp <= self.opts.tol_complementarity;
            // The report (cost, slacks, signed multipliers) only where the
            // solve can end: it is replaced at every iteration otherwise.
            if !(converged || it + 1 == max_it || !stat.is_finite()) {
                continue;
            }
            report = self.finish_report(Status::MaxIterations, reference, stage);
            report.sqp_iterations = lifted.0 + it + 1;
            report.qp_iterations = qp_total;
            report.stationarity = stat;
            report.primal_feasibility = prim;
            report.dual_feasibility = 0.0;
            report.complementarity = comp;
            if !(stat.is_finite() && report.cost.is_finite()) {
                self.clear_working_set();
                report.status = Status::NumericalFailure;
                return report;
            }
            if converged {
                report.status = Status::Converged;
                break;
            }
        }
        if max_it <= soft_after {
            // Stopped with the soft rows off: the report's cost with them.
            if let Some(d) = &declared {
                self.soft_rows_back(d);
                let r = self.finish_report(report.status, reference, stage);
                report.cost = r.cost;
                report.slack_penalty = r.slack_penalty;
            }
        }
        self.start = WarmStart::Solution;
        report
    }

    /// Cost, slacks and signed multipliers of the current iterate.
    pub(crate) fn finish_report(
        &mut self,
        status: Status,
        reference: &[[f64; NY]; N1],
        stage: &[[f64; NSP]; N],
    ) -> SolveReport {
        let ic = self.ic_on.then_some(&self.ic);
        let (j, soft, _, hard_max) = Self::trajectory_cost(&self.data, &self.x, &self.u, reference, ic, (&self.params, stage, &self.sw));
        let first = self.data.first_bounded_stage;
        for k in 0..=N {
            for i in 0..NSB {
                let r = k * NSB + i;
                self.slack[k][i] = if Self::bound_on(k, i, first) && self.data.soft[i] {
                    violation(self.bound_value(k, i), self.data.x_lb[i], self.data.x_ub[i])
                } else {
                    0.0
                };
                self.lam_x[k][i] = self.qp.lam[2 * NV + r] - self.qp.lam[2 * NV + NRB + r];
            }
        }
        for k in 0..N {
            for i in 0..NU {
                let v = k * NU + i;
                self.lam_u[k][i] = self.qp.lam[v] - self.qp.lam[NV + v];
            }
        }
        if self.ic_on {
            for k in 0..N {
                for j in 0..NIC {
                    let q = k * NIC + j;
                    self.lam_ic[k][j] = self.qp.lam[Self::NCON_SB + q] - self.qp.lam[Self::NCON_SB + NRI + q];
                }
            }
        }
        SolveReport {
            status,
            sqp_iterations: 0,
            qp_iterations: 0,
            cost: j + soft,
            slack_penalty: soft,
            stationarity: f64::NAN,
            primal_feasibility: hard_max,
            dual_feasibility: 0.0,
            complementarity: f64::NAN,
        }
    }

    /// KKT residuals of the NLP at the current iterate with the QP multipliers:
    ///   stationarity  || grad J(u) + sum_v (lbu_v - lbl_v) e_v + sum_r (lru_r - lrl_r) c_r ||_inf
    ///                 (r over the state-bound and the input-constraint rows)
    ///                 and, per soft row, | c1 + 2 c2 s_r - lru_r - lrl_r - ls_r |,
    ///   feasibility   input box, hard state-bound and input-constraint violations,
    ///   complementarity  max lambda_i * slack_i(u)  (slack of each one-sided constraint).
    /// In RealTime mode the gradient and rows are those of the linearisation point.
    pub(crate) fn kkt_residuals(&self, _realtime: bool) -> (f64, f64, f64) {
        let d = &self.data;
        let first = d.first_bounded_stage;
        let mut st = [0.0; NV];
        for v in 0..NV {
            st[v] = self.lin.g[v] + self.qp.lam[v] - self.qp.lam[NV + v];
        }
        // + sum_r l_r dx_r/du (l the signed state-bound multipliers): the
        // u_j columns get B_j' nu_{j+1} (`bound_adjoint`).
        if NSB > 0 {
            let nu = self.bound_adjoint();
            for j in 0..N {
                let b = &self.lin.b[j];
                for c in 0..NU {
                    let mut t = 0.0;
                    for r in 0..NX {
                        t += b[r][c] * nu[j + 1][r];
                    }
                    st[j * NU + c] += t;
                }
                if Self::MIXED {
                    // + l_j dc/du_j, the mixed rows' direct part.
                    let l = self.bound_multipliers(j);
                    for i in 0..NSB {
                        if l[i] != 0.0 {
                            axpy(l[i], &self.lin.cj[j][i][NX..], &mut st[j * NU..(j + 1) * NU]);
                        }
                    }
                }
            }
        }
        if self.ic_on {
            // + sum_{k, j} lambda_kj D_j in the columns of u_k.
            for q in 0..NRI {
                let l = self.qp.lam[Self::NCON_SB + q] - self.qp.lam[Self::NCON_SB + NRI + q];
                if l != 0.0 {
                    let (a, b) = Self::row_cols(NRB + q);
                    axpy(l, &self.qp.rows[NRB + q][a..b], &mut st[a..b]);
                }
            }
        }
        let mut stat: f64 = 0.0;
        for v in 0..NV {
            stat = fmax(stat, fabs(st[v]));
        }
        let mut prim: f64 = 0.0;
        let mut comp: f64 = 0.0;
        for k in 0..N {
            for i in 0..NU {
                let v = k * NU + i;
                let uu = self.u[k][i];
                prim = fmax(prim, fmax(uu - d.u_ub[i], d.u_lb[i] - uu));
                let lu = self.qp.lam[v];
                if lu != 0.0 {
                    comp = fmax(comp, fabs(lu * (d.u_ub[i] - uu)));
                }
                let ll = self.qp.lam[NV + v];
                if ll != 0.0 {
                    comp = fmax(comp, fabs(ll * (uu - d.u_lb[i])));
                }
            }
        }
        for k in Self::first_row_stage(first)..=N {
            for i in 0..NSB {
                if !Self::bound_on(k, i, first) {
                    continue;
                }
                let r = k * NSB + i;
                let xv = self.bound_value(k, i);
                let lru = self.qp.lam[2 * NV + r];
                let lrl = self.qp.lam[2 * NV + NRB + r];
                let s = if d.soft[i] {
                    let s = violation(xv, d.x_lb[i], d.x_ub[i]);
                    let ls = self.qp.lam_slack[r];
                    let c2 = fmax(d.soft_l2[i], SLACK_C2_MIN);
                    stat = fmax(stat, fabs(d.soft_l1[i] + 2.0 * c2 * s - lru - lrl - ls));
                    if ls != 0.0 {
                        comp = fmax(comp, fabs(ls * s));
                    }
                    s
                } else {
                    prim = fmax(prim, violation(xv, d.x_lb[i], d.x_ub[i]));
                    0.0
                };
                if lru != 0.0 {
                    comp = fmax(comp, fabs(lru * (d.x_ub[i] + s - xv)));
                }
                if lrl != 0.0 {
                    comp = fmax(comp, fabs(lrl * (xv - d.x_lb[i] + s)));
                }
            }
        }
        if self.ic_on {
            // ic_lb <= c = D u_k + e <= ic_ub, hard.
            for k in 0..N {
                for j in 0..NIC {
                    if !self.ic_row_on[j] {
                        continue;
                    }
                    let q = k * NIC + j;
                    let c = dot(&self.ic.rows[j], &self.u[k]) + self.ic.offset[j];
                    prim = fmax(prim, violation(c, d.ic_lb[j], d.ic_ub[j]));
                    let lru = self.qp.lam[Self::NCON_SB + q];
                    if lru != 0.0 {
                        comp = fmax(comp, fabs(lru * (d.ic_ub[j] - c)));
                    }
                    let lrl = self.qp.lam[Self::NCON_SB + NRI + q];
                    if lrl != 0.0 {
                        comp = fmax(comp, fabs(lrl * (c - d.ic_lb[j])));
                    }
                }
            }
        }
        (stat, prim, comp)
    }

    /// Simulate, linearise and condense at the current inputs. Returns false on
    /// non-finite values or a failed factorisation.
    pub(crate) fn linearize(
        &mut self,
        x0: &[f64; NX],
        reference: &[[f64; NY]; N1],
        stage: &[[f64; NSP]; N],
    ) -> bool {
        let from_trial = self.lin.take_trial();
        if Self::LINEAR && self.lin.is_constant() {
            if !Self::rollout(&self.params, x0, &self.u, stage, &mut self.x) {
                return false;
            }
        } else if Self::ACF && from_trial && self.u == self.ut {
            // The line search's last trial is the new iterate: its trajectory
            // and Jacobians are already in `xt`, `ja`, `jb`.
            self.x = self.xt;
        } else {
            self.x[0] = *x0;
            for k in 0..N {
                self.x[k + 1] = M::discrete_jacobians(
                    &self.x[k],
                    &self.u[k],
                    &stage[k],
                    &self.params,
                    &mut self.lin.a[k],
                    &mut self.lin.b[k],
                );
            }
        }
        if !(Self::LINEAR && self.lin.is_constant()) {
            let fin = self.x.iter().all(|x| x.iter().all(|v| v.is_finite()))
                && self
                    .lin
                    .a
                    .iter()
                    .all(|a| a.iter().all(|r| r.iter().all(|v| v.is_finite())))
                && self
                    .lin
                    .b
                    .iter()
                    .all(|a| a.iter().all(|r| r.iter().all(|v| v.is_finite())));
            if !fin {
                return false;
            }
            // Constant A: the exact Hessian's second-order terms are in the
            // inputs only (W_xx = W_xu = 0), so the fast path serves it too.
            self.acf
                .set_active(Self::ACF && self.lin.a.iter().all(|a| *a == self.lin.a[0]));
            if self.acf.is_active() && (!self.acf.tables_current() || self.acf.a_ref != self.lin.a[0]) {
                self.build_acf();
            }
            // The sensitivities, the Hessian and its factor only if a QP is
            // solved at this point (`prepare_qp`): the last linearisation of
            // a converged solve serves only the KKT test.
            self.hfac.state.hessian_changed();
            self.normals.invalidate_rows();
            self.face.invalidate_rows();
            self.lin.set_condensed(self.acf.is_active() && !self.exact.in_use());
        }
        if !M::STATE_OUTPUTS {
            self.linearise_outputs(reference, stage);
        }
        if !M::PLAIN_BOUNDS {
            // Stage k's u_k and sp_k (at N those of N - 1: no row that holds
            // at N depends on them).
            for k in 0..=N {
                let j = k.min(N - 1);
                self.lin.cv[k] =
                    M::path_constraints(&self.x[k], &self.u[j], &stage[j], &self.params, &mut self.lin.cj[k]);
            }
            let fin = self.lin.cv.iter().all(|c| c.iter().all(|v| v.is_finite()))
                && self.lin.cj.iter().all(|j| j.iter().all(|r| r.iter().all(|v| v.is_finite())));
            if !fin {
                return false;
            }
        }
        self.gradient_adjoint(reference);
        self.lin.g.iter().all(|v| v.is_finite())
    }

    /// Outputs that are expressions: their Jacobians `oj`, `ojn` and
    /// weighted residuals `oe` = 2 Q_k (y_k - r_k), `oen` = 2 P (y_N - r_N)
    /// at the current iterate.
    pub(crate) fn linearise_outputs(&mut self, reference: &[[f64; NY]; N1], stage: &[[f64; NSP]; N]) {
        for k in 0..N {
            let y = M::output(&self.x[k], &self.u[k], &stage[k], &self.params, &mut self.lin.oj[k]);
            for i in 0..NY {
                self.lin.oe[k][i] = 2.0 * self.wq(k, i) * (y[i] - reference[k][i]);
            }
        }
        let y = M::terminal_output(&self.x[N], &self.params, &mut self.lin.ojn[0]);
        for i in 0..NYE {
            let e = y[i] - self.sw.terminal_reference(reference, i);
            self.lin.oen[0][i] = 2.0 * self.sw.terminal_weight(&self.data, i) * e;
        }
    }

    /// Before a QP at the current linearisation: the second-order terms (if
    /// exact), the sensitivities and the Hessian (`condense`), once.
    pub(crate) fn prepare_qp(&mut self, stage: &[[f64; NSP]; N]) {
        if Self::LINEAR || self.lin.is_condensed() {
            return;
        }
        // The constant-A path has its Hessian from tables and forms W_k only
        // when it factors (`solve`, `factor`).
        if !(Self::ACF && self.acf.is_active()) {
            if self.exact.in_use() {
                self.second_order_terms(stage);
            }
            self.condense(self.exact.in_use());
        }
        self.lin.set_condensed(true);
    }

    /// x_{k+1} = F(x_k, u_k, sp_k) from x0; false if a state is not finite.
    pub(crate) fn rollout(
        p: &M::Params,
        x0: &[f64; NX],
        u: &[[f64; NU]; N],
        stage: &[[f64; NSP]; N],
        xs: &mut [[f64; NX]; N1],
    ) -> bool {
        xs[0] = *x0;
        for k in 0..N {
            xs[k + 1] = M::discrete(&xs[k], &u[k], &stage[k], p);
        }
        xs.iter().all(|x| x.iter().all(|v| v.is_finite()))
    }

    /// Objective parts along a trajectory: (J, soft penalty sum c1 v+ + c2 v+^2,
    /// hard violation sum v+, largest hard violation); `ic`: the input constraints
    /// when one is on (their violations count as hard).
    pub(crate) fn trajectory_cost(
        d: &OcpData<NU, NY, NSB, NIC, NYE>,
        xs: &[[f64; NX]; N1],
        us: &[[f64; NU]; N],
        reference: &[[f64; NY]; N1],
        ic: Option<&InputConstraints<NU, NIC>>,
        sp: (
            &M::Params,
            &[[f64; NSP]; N],
            &crate::solver::StageWeights<NY, NU, NWS, NYE, NYT>,
        ),
    ) -> (f64, f64, f64, f64) {
        let mut j = 0.0;
        let mut jac = [[0.0; NZ]; NY];
        for k in 0..=N {
            if k == N && !M::STATE_OUTPUTS {
                // The terminal outputs (their Jacobian unused here).
                let mut jn = [[0.0; NZ]; NYE];
                let y = M::terminal_output(&xs[N], sp.0, &mut jn);
                for i in 0..NYE {
                    let e = y[i] - sp.2.terminal_reference(reference, i);
                    j += sp.2.terminal_weight(d, i) * e * e;
                }
                break;
            }
            // Outputs that are expressions: evaluated (with their Jacobian,
            // unused here) from the stage's x, u, sp.
            let y = if M::STATE_OUTPUTS {
                [0.0; NY]
            } else {
                M::output(&xs[k], &us[k], &sp.1[k], sp.0, &mut jac)
            };
            for i in 0..NY {
                let yi = if M::STATE_OUTPUTS { xs[k][M::OUTPUT_INDEX[i]] } else { y[i] };
                let e = yi - reference[k][i];
                let w = if M::STAGE_WEIGHTS {
                    sp.2.q[k][i]
                } else if k < N {
                    d.q[i]
                } else {
                    d.p_term[i]
                };
                j += w * e * e;
            }
            if k < N {
                for i in 0..NU {
                    let (r, ur) = if M::STAGE_WEIGHTS {
                        (sp.2.r[k][i], sp.2.u_ref[k][i])
                    } else {
                        (d.r[i], d.u_ref[i])
                    };
                    let e = us[k][i] - ur;
                    j += r * e * e;
                }
            }
        }
        let mut soft = 0.0;
        let mut hard = 0.0;
        let mut hard_max: f64 = 0.0;
        let mut cjac = [[0.0; NZ]; NSB];
        for k in Self::first_row_stage(d.first_bounded_stage)..=N {
            let c = if M::PLAIN_BOUNDS {
                [0.0; NSB]
            } else {
                let j = k.min(N - 1);
                M::path_constraints(&xs[k], &us[j], &sp.1[j], sp.0, &mut cjac)
            };
            for i in 0..NSB {
                if !Self::bound_on(k, i, d.first_bounded_stage) {
                    continue;
                }
                let cv = if M::PLAIN_BOUNDS { xs[k][M::BOUNDED_STATES[i]] } else { c[i] };
                let v = violation(cv, d.x_lb[i], d.x_ub[i]);
                if d.soft[i] {
                    soft += d.soft_l1[i] * v + d.soft_l2[i] * v * v;
                } else {
                    hard += v;
                    hard_max = fmax(hard_max, v);
                }
            }
        }
        if let Some(ic) = ic {
            // v+ of ic_lb <= D u_k + e <= ic_ub (infinite bounds give 0).
            for k in 0..N {
                for jc in 0..NIC {
                    let c = dot(&ic.rows[jc], &us[k]) + ic.offset[jc];
                    let v = violation(c, d.ic_lb[jc], d.ic_ub[jc]);
                    hard += v;
                    hard_max = fmax(hard_max, v);
                }
            }
        }
        (j, soft, hard, hard_max)
    }
}
