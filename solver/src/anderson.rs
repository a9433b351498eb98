//! Anderson acceleration of the SQP iterates.

use crate::linalg::*;
use crate::state::Validity;
use crate::tol::ANDERSON_RIDGE;
use crate::AA_MAX;

/// The Anderson acceleration's history: the last steps' differences.
#[derive(Clone, Copy)]
#[repr(C)]
pub(crate) struct Anderson<const NU: usize, const N: usize, const NV: usize> {
    /// The iterate the last step started from.
    pub(crate) from: [[f64; NU]; N],
    /// Differences of the iterates.
    pub(crate) du: [[f64; NV]; AA_MAX],
    /// Differences of the residuals f = G(u) - u.
    pub(crate) df: [[f64; NV]; AA_MAX],
    /// Differences held.
    pub(crate) len: usize,
    /// The last iterate.
    pub(crate) last_u: [f64; NV],
    /// The last residual.
    pub(crate) last_f: [f64; NV],
    /// Whether `last_u`, `last_f` hold a step of this solve.
    last: Validity,
}

impl<const NU: usize, const N: usize, const NV: usize> Anderson<NU, N, NV> {
    /// A new solve: no history.
    pub(crate) fn clear(&mut self) {
        self.len = 0;
        self.last.invalidate();
    }
}

impl_solver! {
    /// Anderson acceleration (see `Options::anderson_depth`) of the step just
    /// taken from `aa_from` to `u`; replaces `u` when the extrapolation's merit
    /// is lower.
    pub(crate) fn anderson(
        &mut self,
        x0: &[f64; NX],
        reference: &[[f64; NY]; N1],
        stage: &[[f64; NSP]; N],
        mu: f64,
    ) {
        let depth = if self.opts.anderson_depth < AA_MAX {
            self.opts.anderson_depth
        } else {
            AA_MAX
        };
        let mut uf = [0.0; NV];
        let mut f = [0.0; NV];
        uf.copy_from_slice(self.aa.from.as_flattened());
        for v in 0..NV {
            f[v] = self.u[v / NU][v % NU] - uf[v];
        }
        if self.aa.last.is_current() {
            // Newest differences first: shift the history by one.
            let keep = if self.aa.len < depth { self.aa.len } else { depth - 1 };
            for j in (0..keep).rev() {
                self.aa.du[j + 1] = self.aa.du[j];
                self.aa.df[j + 1] = self.aa.df[j];
            }
            for v in 0..NV {
                self.aa.du[0][v] = uf[v] - self.aa.last_u[v];
                self.aa.df[0][v] = f[v] - self.aa.last_f[v];
            }
            self.aa.len = keep + 1;
        }
        self.aa.last_u = uf;
        self.aa.last_f = f;
        self.aa.last.mark_current();
        let m = self.aa.len;
        if m == 0 {
            return;
        }
        // Normal equations (dF' dF + eps I) gamma = dF' f, Cholesky.
        let mut a = [[0.0; AA_MAX]; AA_MAX];
        let mut b = [0.0; AA_MAX];
        let mut tr = 0.0;
        for i in 0..m {
            for j in 0..=i {
                a[i][j] = dot(&self.aa.df[i], &self.aa.df[j]);
            }
            b[i] = dot(&self.aa.df[i], &f);
            tr += a[i][i];
        }
        if tr.is_nan() || tr <= 0.0 || !tr.is_finite() {
            self.aa.len = 0;
            return;
        }
        for i in 0..m {
            a[i][i] += ANDERSON_RIDGE * tr;
        }
        for j in 0..m {
            let mut d = a[j][j];
            for k in 0..j {
                d -= a[j][k] * a[j][k];
            }
            if d.is_nan() || d <= 0.0 {
                self.aa.len = 0;
                return;
            }
            let d = crate::math::sqrt(d);
            a[j][j] = d;
            for i in (j + 1)..m {
                let mut s = a[i][j];
                for k in 0..j {
                    s -= a[i][k] * a[j][k];
                }
                a[i][j] = s / d;
            }
        }
        let mut gam = b;
        for i in 0..m {
            let mut s = gam[i];
            for k in 0..i {
                s -= a[i][k] * gam[k];
            }
            gam[i] = s / a[i][i];
        }
        for i in (0..m).rev() {
            let mut s = gam[i];
            for k in (i + 1)..m {
                s -= a[k][i] * gam[k];
            }
            gam[i] = s / a[i][i];
        }
        // Candidate u+ = G(u) - (dU + dF) gamma, clipped to the box, in `ut`.
        let d = self.data;
        for v in 0..NV {
            let mut c = self.u[v / NU][v % NU];
            for j in 0..m {
                c -= gam[j] * (self.aa.du[j][v] + self.aa.df[j][v]);
            }
            let i = v % NU;
            self.ut[v / NU][i] = fmin(fmax(c, d.u_lb[i]), d.u_ub[i]);
        }
        self.lin.set_trial(false);
        if !Self::rollout(&self.params, x0, &self.ut, stage, &mut self.xt) {
            self.aa.len = 0;
            return;
        }
        let ic_rows = self.ic;
        let ic = self.ic_on.then_some(&ic_rows);
        let (j1, s1, h1, _) = Self::trajectory_cost(&d, &self.xt, &self.ut, reference, ic, (&self.params, stage, &self.sw));
        let phi_aa = j1 + s1 + mu * h1;
        // The merit of G(u): the line search's, when it evaluated the step it took.
        let phi_g = if self.ls_merit.is_finite() {
            self.ls_merit
        } else {
            if !Self::rollout(&self.params, x0, &self.u, stage, &mut self.xt) {
                self.aa.len = 0;
                return;
            }
            let (j0, s0, h0, _) = Self::trajectory_cost(&d, &self.xt, &self.u, reference, ic, (&self.params, stage, &self.sw));
            j0 + s0 + mu * h0
        };
        // The history stays either way (restarting it on a rejection costs
        // iterations).
        if phi_aa.is_finite() && phi_aa <= phi_g {
            self.u = self.ut;
        }
    }
}
