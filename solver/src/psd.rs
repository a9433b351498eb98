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
/// eigen-decomposition (cyclic Jacobi rotations from V = I:
/// theta = (a_qq - a_pp) / (2 a_pq), t = sgn(theta) / (|theta| + sqrt(theta^2 + 1)),
/// c = 1 / sqrt(t^2 + 1), s = t c, A <- J' A J on the rows and columns p, q
/// only (a_pp -= t a_pq, a_qq += t a_pq, a_pq = 0), V <- V J; the roots by
/// `crate::math::sqrt_fast`, orthogonal to a few ulp). A rotation whose
/// a_pq^2 is below its share of the stopping test is skipped.
///
/// Starting from V = I costs about as many sweeps as starting from the last
/// SQP iteration's eigenvectors on CNMPC-F's 3 x 3 and 4 x 4 blocks, and
/// saves their re-orthonormalisation and V0' A V0 (docs/benchmarks.md).
#[allow(clippy::needless_range_loop)]
pub(crate) fn psd_part<const NZ: usize>(w: &[[f64; NZ]; NZ], out: &mut [[f64; NZ]; NZ]) {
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
    let mut a = [[0.0; NZ]; NZ];
    let mut v = [[0.0; NZ]; NZ];
    for blk in 0..nblocks {
        let mut idx = [0usize; NZ];
        let mut n = 0;
        for i in 0..NZ {
            if label[i] == blk {
                idx[n] = i;
                n += 1;
            }
        }
        // Positive definite (LDL' with positive pivots): block = L D L'.
        for p in 0..n {
            for q in 0..=p {
                a[p][q] = w[idx[p]][idx[q]];
            }
        }
        let mut pd = true;
        for j in 0..n {
            let d = a[j][j];
            if d.is_nan() || d <= PSD_PIVOT_MIN * fabs(w[idx[j]][idx[j]]) || d <= 0.0 {
                pd = false;
                break;
            }
            for i in (j + 1)..n {
                let l = a[i][j] / d;
                for k in (j + 1)..=i {
                    a[i][k] -= l * a[k][j];
                }
            }
        }
        if pd {
            for p in 0..n {
                for q in 0..n {
                    out[idx[p]][idx[q]] = w[idx[p]][idx[q]];
                }
            }
            continue;
        }
        // The LDL' overwrote a's lower triangle: the block again, V = I.
        for p in 0..n {
            for q in 0..n {
                a[p][q] = w[idx[p]][idx[q]];
                v[p][q] = if p == q { 1.0 } else { 0.0 };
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
            let skip = JACOBI_OFFDIAG_TOL * diag / (n * n) as f64;
            for p in 0..n {
                for q in (p + 1)..n {
                    let apq = a[p][q];
                    // Below its share of the stopping test: left as it is.
                    if apq * apq <= skip {
                        continue;
                    }
                    let theta = (a[q][q] - a[p][p]) / (2.0 * apq);
                    let at = fabs(theta);
                    let t = if at > 1e150 {
                        0.5 / theta
                    } else {
                        let r = at * at + 1.0;
                        let tt = 1.0 / (at + crate::math::sqrt_fast(r));
                        if theta >= 0.0 {
                            tt
                        } else {
                            -tt
                        }
                    };
                    let c = 1.0 / crate::math::sqrt_fast(t * t + 1.0);
                    let sn = t * c;
                    a[p][p] -= t * apq;
                    a[q][q] += t * apq;
                    a[p][q] = 0.0;
                    a[q][p] = 0.0;
                    for k in 0..n {
                        if k != p && k != q {
                            let (akp, akq) = (a[k][p], a[k][q]);
                            let (np, nq) = (c * akp - sn * akq, sn * akp + c * akq);
                            a[k][p] = np;
                            a[p][k] = np;
                            a[k][q] = nq;
                            a[q][k] = nq;
                        }
                    }
                    for k in 0..n {
                        let (vkp, vkq) = (v[k][p], v[k][q]);
                        v[k][p] = c * vkp - sn * vkq;
                        v[k][q] = sn * vkp + c * vkq;
                    }
                }
            }
        }
        // The lower triangle, mirrored (exactly symmetric).
        for e in 0..n {
            let l = a[e][e];
            if l > 0.0 {
                for p in 0..n {
                    let lv = l * v[p][e];
                    for q in 0..=p {
                        out[idx[p]][idx[q]] += lv * v[q][e];
                    }
                }
            }
        }
        for p in 0..n {
            for q in 0..p {
                out[idx[q]][idx[p]] = out[idx[p]][idx[q]];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_xorshift::XorShiftRng;

    const M: usize = 16;

    /// A random orthogonal n x n matrix (modified Gram-Schmidt, twice, of
    /// a random one).
    fn orthogonal(rng: &mut XorShiftRng, n: usize) -> [[f64; M]; M] {
        let mut q = [[0.0; M]; M];
        for row in q.iter_mut().take(n) {
            for x in row.iter_mut().take(n) {
                *x = rng.random_range(-1.0..1.0);
            }
        }
        for e in 0..n {
            for _ in 0..2 {
                for f in 0..e {
                    let d: f64 = (0..n).map(|i| q[i][e] * q[i][f]).sum();
                    for i in 0..n {
                        q[i][e] -= d * q[i][f];
                    }
                }
            }
            let s = crate::math::sqrt((0..n).map(|i| q[i][e] * q[i][e]).sum());
            for i in 0..n {
                q[i][e] /= s;
            }
        }
        q
    }

    /// Eigenvalues of one of the cases: distinct, repeated, with zeros,
    /// definite, negative definite, widely scaled.
    fn eigenvalues(rng: &mut XorShiftRng, n: usize, case: usize) -> [f64; M] {
        let mut l = [0.0; M];
        let distinct = [-3.0, -0.5, 0.0, 0.25, 2.0];
        for (i, x) in l.iter_mut().take(n).enumerate() {
            *x = match case {
                0 => rng.random_range(-1.0..1.0),
                1 => distinct[rng.random_range(0..distinct.len())],
                2 if i % 3 == 0 => 0.0,
                2 => rng.random_range(-1.0..1.0),
                3 => rng.random_range(0.1..1.0),
                4 => -rng.random_range(0.0..1.0),
                _ => rng.random_range(-1.0..1.0) * [1e4, 1.0, 1e-3][i % 3],
            };
        }
        l
    }

    #[test]
    fn positive_part_of_every_block_size_matches_its_decomposition() {
        let mut rng = XorShiftRng::seed_from_u64(14);
        for n in 1..=M {
            for case in 0..6 {
                for _ in 0..4 {
                    // W = Q L Q' on n of the 16 rows (in random order), the
                    // rest a second block (a diagonal one) or zero.
                    let q = orthogonal(&mut rng, n);
                    let l = eigenvalues(&mut rng, n, case);
                    let mut rows = [0usize; M];
                    for (i, r) in rows.iter_mut().enumerate() {
                        *r = i;
                    }
                    for i in (1..M).rev() {
                        rows.swap(i, rng.random_range(0..=i));
                    }
                    let mut w = [[0.0; M]; M];
                    let mut expect = [[0.0; M]; M];
                    for p in 0..n {
                        for r in 0..=p {
                            for e in 0..n {
                                w[rows[p]][rows[r]] += q[p][e] * l[e] * q[r][e];
                                expect[rows[p]][rows[r]] += q[p][e] * l[e].max(0.0) * q[r][e];
                            }
                            w[rows[r]][rows[p]] = w[rows[p]][rows[r]];
                            expect[rows[r]][rows[p]] = expect[rows[p]][rows[r]];
                        }
                    }
                    for &r in rows.iter().skip(n).step_by(2) {
                        w[r][r] = rng.random_range(-1.0..1.0);
                        expect[r][r] = w[r][r].max(0.0);
                    }
                    let scale = l.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1.0);
                    let mut out = [[f64::NAN; M]; M];
                    psd_part(&w, &mut out);
                    for i in 0..M {
                        for j in 0..M {
                            let err = (out[i][j] - expect[i][j]).abs();
                            assert!(
                                err <= 1e-10 * scale,
                                "n {n}, case {case}: ({i},{j}) off by {err:e}"
                            );
                            assert_eq!(out[i][j], out[j][i], "n {n}, case {case}: not symmetric");
                        }
                    }
                    if case == 3 {
                        // A definite block is kept as it is.
                        for p in 0..n {
                            for r in 0..n {
                                assert_eq!(out[rows[p]][rows[r]], w[rows[p]][rows[r]], "n {n}");
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn zero_and_diagonal_matrices_are_their_positive_parts() {
        let mut out = [[1.0; M]; M];
        psd_part(&[[0.0; M]; M], &mut out);
        assert!(out.iter().flatten().all(|&x| x == 0.0));
        let mut w = [[0.0; M]; M];
        for (i, row) in w.iter_mut().enumerate() {
            row[i] = i as f64 - 7.5;
        }
        psd_part(&w, &mut out);
        for i in 0..M {
            for j in 0..M {
                let expect = if i == j { w[i][i].max(0.0) } else { 0.0 };
                assert_eq!(out[i][j], expect, "({i},{j})");
            }
        }
    }
}
