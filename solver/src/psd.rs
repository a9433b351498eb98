//! The positive part of a stage's second-order term (projection).

use crate::linalg::*;
use crate::tol::{JACOBI_OFFDIAG_TOL, PSD_PIVOT_MIN};

/// The positive part of the symmetric matrix `w`,
///   w+ = V max(L, 0) V'  (L, V its eigenvalues and eigenvectors),
/// into `out`. `w` is split into the blocks its sparsity couples (the
/// second derivatives of a model couple few of its variables, e.g. the
/// attitude-thrust block and the body-rate block of a rigid body) and each
/// block is taken on its own: as it is when it is positive definite (an
/// LDL' factor with positive pivots exists), otherwise by its
/// eigen-decomposition (cyclic Jacobi rotations:
/// theta = (a_qq - a_pp) / (2 a_pq), t = sgn(theta) / (|theta| + sqrt(theta^2 + 1)),
/// c = 1 / sqrt(t^2 + 1), s = t c, A <- J' A J, V <- V J; the roots by
/// `crate::math::rsqrt_fast`, orthogonal to a few ulp).
///
/// The rotations start from `basis`, the eigenvectors of the last call
/// with the same blocks (`basis_label`; the same stage one SQP iteration
/// earlier, where W_k moved little): re-orthonormalised (Gram-Schmidt),
/// A <- V0' A V0 is nearly diagonal and one or two sweeps finish it.
/// Both are updated.
#[allow(clippy::needless_range_loop)]
pub(crate) fn psd_part<const NZ: usize>(
    w: &[[f64; NZ]; NZ],
    out: &mut [[f64; NZ]; NZ],
    basis: &mut [[f64; NZ]; NZ],
    basis_label: &mut [usize; NZ],
) {
    *out = [[0.0; NZ]; NZ];
    // Block labels: rows with a nonzero entry, joined when they couple.
    let mut label = [usize::MAX; NZ];
    let mut nblocks = 0;
    for i in 0..NZ {
        if label[i] != usize::MAX || !w[i].iter().any(|&x| x != 0.0) {
            continue;
        }
        // Flood fill from i over the nonzero pattern.
        let mut stack = [0usize; NZ];
        let mut top = 1;
        stack[0] = i;
        label[i] = nblocks;
        while top > 0 {
            top -= 1;
            let r = stack[top];
            for c in 0..NZ {
                if w[r][c] != 0.0 && label[c] == usize::MAX {
                    label[c] = nblocks;
                    stack[top] = c;
                    top += 1;
                }
            }
        }
        nblocks += 1;
    }
    let warm = *basis_label == label;
    *basis_label = label;
    for blk in 0..nblocks {
        let mut idx = [0usize; NZ];
        let mut n = 0;
        for i in 0..NZ {
            if label[i] == blk {
                idx[n] = i;
                n += 1;
            }
        }
        let mut a = [[0.0; NZ]; NZ];
        for p in 0..n {
            for q in 0..n {
                a[p][q] = w[idx[p]][idx[q]];
            }
        }
        // Positive definite (LDL' with positive pivots): block = L D L'.
        let mut f = a;
        let mut pd = true;
        for j in 0..n {
            let d = f[j][j];
            if d.is_nan() || d <= PSD_PIVOT_MIN * fabs(a[j][j]) || d <= 0.0 {
                pd = false;
                break;
            }
            for i in (j + 1)..n {
                let l = f[i][j] / d;
                for k in (j + 1)..=i {
                    f[i][k] -= l * f[k][j];
                }
            }
        }
        if pd {
            for p in 0..n {
                for q in 0..n {
                    out[idx[p]][idx[q]] = a[p][q];
                }
            }
            continue;
        }
        let mut v = [[0.0; NZ]; NZ];
        let mut from_basis = warm;
        if warm {
            for p in 0..n {
                for q in 0..n {
                    v[p][q] = basis[idx[p]][idx[q]];
                }
            }
            // Modified Gram-Schmidt on the columns; 1/sqrt(s) near s = 1 by
            // Newton steps from 1 (error e -> 1.5 e^2).
            for e in 0..n {
                for f in 0..e {
                    let mut d = 0.0;
                    for i in 0..n {
                        d += v[i][e] * v[i][f];
                    }
                    for i in 0..n {
                        v[i][e] -= d * v[i][f];
                    }
                }
                let mut s2 = 0.0;
                for i in 0..n {
                    s2 += v[i][e] * v[i][e];
                }
                if !(s2 > 0.5 && s2 < 1.5) {
                    from_basis = false;
                    break;
                }
                let mut y = 1.0;
                for _ in 0..4 {
                    y *= 1.5 - 0.5 * s2 * y * y;
                }
                for i in 0..n {
                    v[i][e] *= y;
                }
            }
        }
        if from_basis {
            // A <- V0' A V0.
            let mut t = [[0.0; NZ]; NZ];
            for p in 0..n {
                for q in 0..n {
                    let mut s = 0.0;
                    for i in 0..n {
                        s += a[p][i] * v[i][q];
                    }
                    t[p][q] = s;
                }
            }
            for p in 0..n {
                for q in 0..n {
                    let mut s = 0.0;
                    for i in 0..n {
                        s += v[i][p] * t[i][q];
                    }
                    a[p][q] = s;
                }
            }
        } else {
            v = [[0.0; NZ]; NZ];
            for i in 0..n {
                v[i][i] = 1.0;
            }
        }
        for _sweep in 0..50 {
            let mut off = 0.0;
            let mut diag = 0.0;
            for p in 0..n {
                diag += a[p][p] * a[p][p];
                for q in (p + 1)..n {
                    off += a[p][q] * a[p][q];
                }
            }
            // Off-diagonal part below sqrt(JACOBI_OFFDIAG_TOL) of the diagonal (in norm).
            if off <= JACOBI_OFFDIAG_TOL * diag || off == 0.0 {
                break;
            }
            for p in 0..n {
                for q in (p + 1)..n {
                    let apq = a[p][q];
                    if apq == 0.0 {
                        continue;
                    }
                    let theta = (a[q][q] - a[p][p]) / (2.0 * apq);
                    // sqrt(r) = r / sqrt(r) with the fast reciprocal root.
                    let at = fabs(theta);
                    let t = if at > 1e150 {
                        0.5 / theta
                    } else {
                        let r = at * at + 1.0;
                        let tt = 1.0 / (at + r * crate::math::rsqrt_fast(r));
                        if theta >= 0.0 {
                            tt
                        } else {
                            -tt
                        }
                    };
                    let c = crate::math::rsqrt_fast(t * t + 1.0);
                    let sn = t * c;
                    for k in 0..n {
                        let (akp, akq) = (a[k][p], a[k][q]);
                        a[k][p] = c * akp - sn * akq;
                        a[k][q] = sn * akp + c * akq;
                    }
                    for k in 0..n {
                        let (apk, aqk) = (a[p][k], a[q][k]);
                        a[p][k] = c * apk - sn * aqk;
                        a[q][k] = sn * apk + c * aqk;
                    }
                    for k in 0..n {
                        let (vkp, vkq) = (v[k][p], v[k][q]);
                        v[k][p] = c * vkp - sn * vkq;
                        v[k][q] = sn * vkp + c * vkq;
                    }
                }
            }
        }
        for p in 0..n {
            for q in 0..n {
                basis[idx[p]][idx[q]] = v[p][q];
            }
        }
        for e in 0..n {
            let l = a[e][e];
            if l > 0.0 {
                for p in 0..n {
                    let lv = l * v[p][e];
                    for q in 0..n {
                        out[idx[p]][idx[q]] += lv * v[q][e];
                    }
                }
            }
        }
    }
}
