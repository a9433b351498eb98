//! The lifted (multiple-shooting) Gauss-Newton phase of a cold start: the
//! states are carried as iterates of their own, each QP condensed with the
//! dynamics' defects (acados' condensed SQP on the multiple-shooting OCP,
//! Albersmeyer and Diehl's lifted Newton method).

use crate::linalg::*;
use crate::qp::QpStatus;

impl_solver! {
    /// Up to `Options::lifted_iterations` Gauss-Newton QPs at the lifted
    /// iterate (u, xl), xl_0 = x0, from xl = x(u) (the rollout of the initial
    /// guess). At each, with F_k = F(xl_k, u_k, sp_k) and A_k, B_k there, the
    /// defects d_k = F_k - xl_{k+1} enter the condensed QP through the
    /// predicted trajectory
    ///   xbar_0 = x0,  xbar_{k+1} = F_k + A_k (xbar_k - xl_k),
    /// which takes the place of x(u) in the gradient and the rows' bounds;
    /// the full step is then u += du, xl_k = xbar_k + S_k du. Stops after a
    /// step max |du| <= `Options::lifted_step_tol` * max(1, max |u|).
    /// Returns (QPs solved, active-set iterations, whether the phase holds):
    /// it does not where a value is not finite or a QP fails, and the caller
    /// then starts single shooting from its initial guess. `xt` holds xl;
    /// `x` ends as xbar.
    pub(crate) fn lifted_phase(
        &mut self,
        x0: &[f64; NX],
        reference: &[[f64; NY]; N1],
        stage: &[[f64; NSP]; N],
    ) -> (usize, usize, bool) {
        let (mut qps, mut qp_its) = (0, 0);
        if !Self::rollout(&self.params, x0, &self.u, stage, &mut self.xt) {
            return (qps, qp_its, false);
        }
        self.exact.start_solve(false);
        self.lm.lambda = 0.0;
        for _ in 0..self.opts.lifted_iterations {
            // Linearise at the lifted iterate; the predicted trajectory xbar.
            self.x[0] = *x0;
            for k in 0..N {
                let f = M::discrete_jacobians(
                    &self.xt[k],
                    &self.u[k],
                    &stage[k],
                    &self.params,
                    &mut self.lin.a[k],
                    &mut self.lin.b[k],
                );
                let mut e = [0.0; NX];
                for r in 0..NX {
                    e[r] = self.x[k][r] - self.xt[k][r];
                }
                let ae: [f64; NX] = core::array::from_fn(|r| dot(&self.lin.a[k][r], &e));
                for r in 0..NX {
                    self.x[k + 1][r] = f[r] + ae[r];
                }
            }
            let fin = self.x.iter().all(|x| x.iter().all(|v| v.is_finite()))
                && self.lin.a.iter().all(|a| a.iter().all(|r| r.iter().all(|v| v.is_finite())))
                && self.lin.b.iter().all(|b| b.iter().all(|r| r.iter().all(|v| v.is_finite())));
            if !fin {
                return (qps, qp_its, false);
            }
            self.hfac.state.hessian_changed();
            self.normals.invalidate_rows();
            self.face.invalidate_rows();
            self.lin.set_condensed(false);
            self.gradient_adjoint(reference);
            if !self.lin.g.iter().all(|v| v.is_finite()) {
                return (qps, qp_its, false);
            }
            self.prepare_qp(stage);
            self.factor();
            if !self.hfac.state.is_usable() {
                return (qps, qp_its, false);
            }
            self.build_qp_bounds();
            let (qs, qit) = self.qp_solve();
            qps += 1;
            qp_its += qit;
            if qs != QpStatus::Optimal {
                return (qps, qp_its, false);
            }
            // The full step: u += du (in the box), xl = xbar + S du by the
            // linearised dynamics.
            let mut p = [0.0; NX];
            let mut step: f64 = 0.0;
            let mut umax: f64 = 1.0;
            for k in 0..N {
                self.xt[k] = self.x[k];
                for r in 0..NX {
                    self.xt[k][r] += p[r];
                }
                let mut du = [0.0; NU];
                for i in 0..NU {
                    let v = self.u[k][i] + self.qp.du[k * NU + i];
                    let v = fmin(fmax(v, self.data.u_lb[i]), self.data.u_ub[i]);
                    du[i] = v - self.u[k][i];
                    step = fmax(step, fabs(du[i]));
                    umax = fmax(umax, fabs(v));
                    self.u[k][i] = v;
                }
                let mut np: [f64; NX] = core::array::from_fn(|r| dot(&self.lin.a[k][r], &p));
                for r in 0..NX {
                    for c in 0..NU {
                        np[r] += self.lin.b[k][r][c] * du[c];
                    }
                }
                p = np;
            }
            self.xt[N] = self.x[N];
            for r in 0..NX {
                self.xt[N][r] += p[r];
            }
            if !self.u.iter().all(|u| u.iter().all(|v| v.is_finite())) {
                return (qps, qp_its, false);
            }
            if step <= self.opts.lifted_step_tol * umax {
                break;
            }
        }
        (qps, qp_its, true)
    }
}
