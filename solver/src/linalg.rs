//! Dense kernels on fixed-size arrays and slices.

/// Position of (r, c), c <= r, in a packed row-major lower triangle.
#[inline]
pub(crate) fn lidx(r: usize, c: usize) -> usize {
    r * (r + 1) / 2 + c
}

#[inline]
pub(crate) fn fabs(x: f64) -> f64 {
    if x < 0.0 {
        -x
    } else {
        x
    }
}

#[inline]
pub(crate) fn fmax(a: f64, b: f64) -> f64 {
    if a > b {
        a
    } else {
        b
    }
}

#[inline]
pub(crate) fn fmin(a: f64, b: f64) -> f64 {
    if a < b {
        a
    } else {
        b
    }
}

/// Dot product a' b with four partial sums (independent lanes the compiler
/// can vectorise; the order of summation differs from a plain loop).
#[inline]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let ca = a.chunks_exact(4);
    let cb = b.chunks_exact(4);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    let mut s = [0.0; 4];
    for (x, y) in ca.zip(cb) {
        s[0] += x[0] * y[0];
        s[1] += x[1] * y[1];
        s[2] += x[2] * y[2];
        s[3] += x[3] * y[3];
    }
    let mut t = (s[0] + s[2]) + (s[1] + s[3]);
    for (x, y) in ra.iter().zip(rb) {
        t += x * y;
    }
    t
}

/// y <- y + alpha x (over the common length).
#[inline]
pub(crate) fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}

/// A' v (the adjoint step), over the nonzero entries of v.
#[inline]
pub(crate) fn mul_transposed<const NX: usize>(a: &[[f64; NX]; NX], v: &[f64; NX]) -> [f64; NX] {
    let mut out = [0.0; NX];
    for (row, &m) in a.iter().zip(v) {
        if m != 0.0 {
            axpy(m, row, &mut out);
        }
    }
    out
}

/// y += sum_r f_r x_r[..y.len()] over the nonzero f_r: a row combination
/// (a vector-matrix product), four rows per pass over y.
#[inline]
pub(crate) fn comb_rows<const R: usize, const NV: usize>(
    f: &[f64; R],
    x: &[[f64; NV]; R],
    y: &mut [f64],
) {
    comb_rows_impl::<false, R, NV>(f, x, y);
}

/// y = sum_r f_r x_r[..y.len()]: `comb_rows` into a zeroed y, bit for bit,
/// without the pass that zeroes it (the first pass starts from 0).
#[inline]
pub(crate) fn comb_rows_set<const R: usize, const NV: usize>(
    f: &[f64; R],
    x: &[[f64; NV]; R],
    y: &mut [f64],
) {
    comb_rows_impl::<true, R, NV>(f, x, y);
}

/// `comb_rows` (SET false) or `comb_rows_set` (SET true).
#[inline(always)]
fn comb_rows_impl<const SET: bool, const R: usize, const NV: usize>(
    f: &[f64; R],
    x: &[[f64; NV]; R],
    y: &mut [f64],
) {
    let n = y.len();
    let mut idx = [0usize; R];
    let mut m = 0;
    for (r, &fr) in f.iter().enumerate() {
        if fr != 0.0 {
            idx[m] = r;
            m += 1;
        }
    }
    if SET && m == 0 {
        y.fill(0.0);
        return;
    }
    // The first pass reads y unless it sets it.
    let start = |yi: &f64, j: usize| if SET && j == 0 { 0.0 } else { *yi };
    let mut j = 0;
    while j + 4 <= m {
        let (a0, a1, a2, a3) = (f[idx[j]], f[idx[j + 1]], f[idx[j + 2]], f[idx[j + 3]]);
        let x0 = &x[idx[j]][..n];
        let x1 = &x[idx[j + 1]][..n];
        let x2 = &x[idx[j + 2]][..n];
        let x3 = &x[idx[j + 3]][..n];
        for ((((yi, v0), v1), v2), v3) in y.iter_mut().zip(x0).zip(x1).zip(x2).zip(x3) {
            *yi = (((start(yi, j) + a0 * v0) + a1 * v1) + a2 * v2) + a3 * v3;
        }
        j += 4;
    }
    if m - j == 3 {
        let (a0, a1, a2) = (f[idx[j]], f[idx[j + 1]], f[idx[j + 2]]);
        let x0 = &x[idx[j]][..n];
        let x1 = &x[idx[j + 1]][..n];
        let x2 = &x[idx[j + 2]][..n];
        for (((yi, v0), v1), v2) in y.iter_mut().zip(x0).zip(x1).zip(x2) {
            *yi = ((start(yi, j) + a0 * v0) + a1 * v1) + a2 * v2;
        }
    } else if m - j == 2 {
        let (a0, a1) = (f[idx[j]], f[idx[j + 1]]);
        let x0 = &x[idx[j]][..n];
        let x1 = &x[idx[j + 1]][..n];
        for ((yi, v0), v1) in y.iter_mut().zip(x0).zip(x1) {
            *yi = (start(yi, j) + a0 * v0) + a1 * v1;
        }
    } else if m - j == 1 {
        let a0 = f[idx[j]];
        for (yi, v0) in y.iter_mut().zip(&x[idx[j]][..n]) {
            *yi = start(yi, j) + a0 * v0;
        }
    }
}

/// Weighted dot product sum_i a_i b_i w_i (four partial sums).
#[inline]
pub(crate) fn dotw(a: &[f64], b: &[f64], w: &[f64]) -> f64 {
    let ca = a.chunks_exact(4);
    let cb = b.chunks_exact(4);
    let cw = w.chunks_exact(4);
    let (ra, rb, rw) = (ca.remainder(), cb.remainder(), cw.remainder());
    let mut s = [0.0; 4];
    for ((x, y), z) in ca.zip(cb).zip(cw) {
        s[0] += x[0] * y[0] * z[0];
        s[1] += x[1] * y[1] * z[1];
        s[2] += x[2] * y[2] * z[2];
        s[3] += x[3] * y[3] * z[3];
    }
    let mut t = (s[0] + s[2]) + (s[1] + s[3]);
    for ((x, y), z) in ra.iter().zip(rb).zip(rw) {
        t += x * y * z;
    }
    t
}

/// y <- U^{-T} y for the unit upper triangular U of the leading n x n block
/// (row-major, strict upper part used): forward substitution by axpys with
/// the rows of U, from index `start` (y is zero before it).
#[inline]
pub(crate) fn ut_solve<const M: usize>(
    u: &[[f64; M]; M],
    y: &mut [f64; M],
    start: usize,
    n: usize,
) {
    for j in start..n {
        let yj = y[j];
        if yj != 0.0 {
            let (_, tail) = y[..n].split_at_mut(j + 1);
            axpy(-yj, &u[j][j + 1..n], tail);
        }
    }
}

/// z <- U^{-1} z (leading n x n block): back substitution by dot products
/// with the rows of U.
#[inline]
pub(crate) fn u_solve<const M: usize>(u: &[[f64; M]; M], z: &mut [f64; M], n: usize) {
    for j in (0..n).rev() {
        let s = dot(&u[j][j + 1..n], &z[j + 1..n]);
        z[j] -= s;
    }
}

/// Square-root-free factor A = U' D U of the leading n x n block of `a`
/// (upper triangle read; U unit upper, stored in the strict upper part;
/// 1/D in `dinv`), right-looking by rows so that every update is a
/// contiguous axpy:
///   d_j = A_jj,  A_ik -= A_ji A_jk / d_j (k >= i > j),  U_jk = A_jk / d_j.
/// Pivots are taken in blocks of four (j .. j + 3): the block's rows are
/// updated first, then every later row once with all four (the same
/// operations in the same order as one pivot at a time, a quarter of the
/// passes over the trailing rows). False if a pivot is not above `rel`
/// |dref_j| (dref: the unmodified diagonal).
pub(crate) fn udu_factor<const M: usize>(
    a: &mut [[f64; M]; M],
    n: usize,
    dinv: &mut [f64; M],
    dref: &[f64; M],
    rel: f64,
) -> bool {
    let mut j = 0;
    while j < n {
        let nb = if n - j >= 4 { 4 } else { n - j };
        for p in j..j + nb {
            let dp = a[p][p];
            if dp.is_nan() || dp <= rel * fabs(dref[p]) || !dp.is_finite() {
                return false;
            }
            let inv = 1.0 / dp;
            dinv[p] = inv;
            let (top, bottom) = a.split_at_mut(p + 1);
            let rowp = &top[p];
            for (off, rowq) in bottom[..j + nb - p - 1].iter_mut().enumerate() {
                let q = p + 1 + off;
                let f = rowp[q];
                if f != 0.0 {
                    axpy(-f * inv, &rowp[q..n], &mut rowq[q..n]);
                }
            }
        }
        let (top, bottom) = a.split_at_mut(j + nb);
        for (off, rowi) in bottom[..n - j - nb].iter_mut().enumerate() {
            let i = j + nb + off;
            if nb == 4 {
                let (r0, r1, r2, r3) = (&top[j], &top[j + 1], &top[j + 2], &top[j + 3]);
                let a0 = -r0[i] * dinv[j];
                let a1 = -r1[i] * dinv[j + 1];
                let a2 = -r2[i] * dinv[j + 2];
                let a3 = -r3[i] * dinv[j + 3];
                for ((((y, x0), x1), x2), x3) in rowi[i..n]
                    .iter_mut()
                    .zip(&r0[i..n])
                    .zip(&r1[i..n])
                    .zip(&r2[i..n])
                    .zip(&r3[i..n])
                {
                    *y = (((*y + a0 * x0) + a1 * x1) + a2 * x2) + a3 * x3;
                }
            } else {
                for p in j..j + nb {
                    let f = top[p][i];
                    if f != 0.0 {
                        axpy(-f * dinv[p], &top[p][i..n], &mut rowi[i..n]);
                    }
                }
            }
        }
        for p in j..j + nb {
            let inv = dinv[p];
            for v in a[p][p + 1..n].iter_mut() {
                *v *= inv;
            }
        }
        j += nb;
    }
    true
}

/// y <- L^{-T} y for the unit lower triangular L of the leading block
/// (row-major, strict lower part used): back substitution by axpys with the
/// rows of L, from index `end` down (y is zero from `end` on, and stays so).
#[inline]
pub(crate) fn lt_solve<const M: usize>(l: &[[f64; M]; M], y: &mut [f64; M], end: usize) {
    for j in (1..end).rev() {
        let yj = y[j];
        if yj != 0.0 {
            axpy(-yj, &l[j][..j], &mut y[..j]);
        }
    }
}

/// z <- L^{-1} z (leading n x n block): forward substitution by dot
/// products with the rows of L.
#[inline]
pub(crate) fn l_solve<const M: usize>(l: &[[f64; M]; M], z: &mut [f64; M], n: usize) {
    for j in 1..n {
        let s = dot(&l[j][..j], &z[..j]);
        z[j] -= s;
    }
}

/// Square-root-free factor A = L' D L of the leading n x n block of `a`
/// (lower triangle read; L unit lower, stored in the strict lower part;
/// 1/D in `dinv`), eliminating from the LAST variable, so that a stage
/// structure's factor is its Riccati recursion's (see `riccati_factor`):
///   d_j = A_jj,  A_ik -= A_ji A_jk / d_j (k <= i < j),  L_jk = A_jk / d_j.
/// Pivots in blocks of four (j, j - 1, .., j - 3), the block's rows first,
/// then every earlier row once with all four. False if a pivot is not above
/// `rel` |dref_j| (dref: the unmodified diagonal).
pub(crate) fn ldl_factor_rev<const M: usize>(
    a: &mut [[f64; M]; M],
    n: usize,
    dinv: &mut [f64; M],
    dref: &[f64; M],
    rel: f64,
) -> bool {
    let mut end = n;
    while end > 0 {
        let j0 = end.saturating_sub(4);
        for p in (j0..end).rev() {
            let dp = a[p][p];
            if dp.is_nan() || dp <= rel * fabs(dref[p]) || !dp.is_finite() {
                return false;
            }
            let inv = 1.0 / dp;
            dinv[p] = inv;
            let (top, bottom) = a.split_at_mut(p);
            let rowp = &bottom[0];
            for (q, rowq) in top.iter_mut().enumerate().skip(j0) {
                let f = rowp[q];
                if f != 0.0 {
                    axpy(-f * inv, &rowp[..=q], &mut rowq[..=q]);
                }
            }
        }
        let (top, block) = a.split_at_mut(j0);
        for (i, rowi) in top.iter_mut().enumerate() {
            if end - j0 == 4 {
                let (r0, r1, r2, r3) = (&block[3], &block[2], &block[1], &block[0]);
                let a0 = -r0[i] * dinv[j0 + 3];
                let a1 = -r1[i] * dinv[j0 + 2];
                let a2 = -r2[i] * dinv[j0 + 1];
                let a3 = -r3[i] * dinv[j0];
                for ((((y, x0), x1), x2), x3) in rowi[..=i]
                    .iter_mut()
                    .zip(&r0[..=i])
                    .zip(&r1[..=i])
                    .zip(&r2[..=i])
                    .zip(&r3[..=i])
                {
                    *y = (((*y + a0 * x0) + a1 * x1) + a2 * x2) + a3 * x3;
                }
            } else {
                for p in (j0..end).rev() {
                    let rowp = &block[p - j0];
                    let f = rowp[i];
                    if f != 0.0 {
                        axpy(-f * dinv[p], &rowp[..=i], &mut rowi[..=i]);
                    }
                }
            }
        }
        for p in j0..end {
            let inv = dinv[p];
            for v in a[p][..p].iter_mut() {
                *v *= inv;
            }
        }
        end = j0;
    }
    true
}

/// A x from the factor A = L' D L of `ldl_factor_rev` (leading n x n):
/// L' (D (L x)), two triangular products, without forming A.
pub(crate) fn ldl_rev_product<const M: usize>(
    l: &[[f64; M]; M],
    dinv: &[f64; M],
    x: &[f64; M],
    n: usize,
) -> [f64; M] {
    let mut t = [0.0; M];
    for w in 0..n {
        t[w] = (x[w] + dot(&l[w][..w], &x[..w])) / dinv[w];
    }
    let mut y = t;
    for w in (1..n).rev() {
        axpy(t[w], &l[w][..w], &mut y[..w]);
    }
    y
}

/// The factor U' D U of A_FF (`udu_factor`'s layout: U unit upper in the
/// strict upper part of `u`, 1/D in `dinv_f`) for the variables `free`
/// (descending), from the factor A = L' D L of `ldl_factor_rev` (leading
/// n x n) without forming A_FF: A = sum_w D_w l_w l_w' (l_w row w of L, 1
/// at w), the rows of the free variables give U[p][q] = L[v_p][v_q] and
/// D_F, and each other row w adds D_w z z', z = (l_w)_F, nonzero on the free
/// variables before w: a rank-one update each (Gill, Golub, Murray and
/// Saunders' method C1), O(m_w^2) for the m_w free variables before w.
/// False if a pivot is not positive.
pub(crate) fn ldl_rev_restrict<const M: usize>(
    l: &[[f64; M]; M],
    dinv: &[f64; M],
    n: usize,
    free: &[usize],
    u: &mut [[f64; M]; M],
    dinv_f: &mut [f64; M],
) -> bool {
    let nf = free.len();
    let mut is_free = [false; M];
    let mut d = [0.0; M];
    for (p, &vp) in free.iter().enumerate() {
        is_free[vp] = true;
        let row = &mut u[p];
        for q in p + 1..nf {
            row[q] = l[vp][free[q]];
        }
        d[p] = 1.0 / dinv[vp];
    }
    for w in 0..n {
        if is_free[w] {
            continue;
        }
        // The free variables before w: positions p0.. (free descending).
        let p0 = free.iter().position(|&v| v < w).unwrap_or(nf);
        let mut z = [0.0; M];
        for q in p0..nf {
            z[q] = l[w][free[q]];
        }
        let mut alpha = 1.0 / dinv[w];
        for j in p0..nf {
            let pj = z[j];
            if pj == 0.0 {
                continue;
            }
            let dn = d[j] + alpha * pj * pj;
            let beta = alpha * pj / dn;
            alpha *= d[j] / dn;
            d[j] = dn;
            let row = &mut u[j];
            for r in j + 1..nf {
                z[r] -= pj * row[r];
                row[r] += beta * z[r];
            }
        }
    }
    for p in 0..nf {
        if !(d[p] > 0.0 && d[p].is_finite()) {
            return false;
        }
        dinv_f[p] = 1.0 / d[p];
    }
    true
}

/// Violation v+ = max(0, x - ub, lb - x) of a bounded state.
#[inline]
pub(crate) fn violation(x: f64, lb: f64, ub: f64) -> f64 {
    fmax(0.0, fmax(x - ub, lb - x))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_xorshift::XorShiftRng;

    const M: usize = 11;

    /// A random symmetric positive definite matrix in the leading n x n block.
    fn spd(rng: &mut XorShiftRng, n: usize) -> [[f64; M]; M] {
        let mut g = [[0.0; M]; M];
        for row in g.iter_mut().take(n) {
            for v in row.iter_mut().take(n) {
                *v = rng.random_range(-1.0..1.0);
            }
        }
        let mut a = [[0.0; M]; M];
        for i in 0..n {
            for j in 0..n {
                a[i][j] =
                    (0..n).map(|k| g[i][k] * g[j][k]).sum::<f64>() + if i == j { 0.5 } else { 0.0 };
            }
        }
        a
    }

    #[test]
    fn comb_rows_set_is_comb_rows_into_zeros_bit_for_bit() {
        // Every count of nonzero coefficients (0 to 9 of 9 rows: the passes
        // of four, three, two and one), negative zeros among the products.
        let mut rng = XorShiftRng::seed_from_u64(5);
        for nonzero in 0..=9 {
            for _ in 0..20 {
                let mut f = [0.0; 9];
                for v in f.iter_mut().take(nonzero) {
                    *v = rng.random_range(-2.0..2.0);
                }
                f.swap(0, rng.random_range(0..9));
                let mut x = [[0.0; M]; 9];
                for row in x.iter_mut() {
                    for v in row.iter_mut() {
                        *v = if rng.random_range(0.0..1.0) < 0.2 {
                            -0.0
                        } else {
                            rng.random_range(-1.0..1.0)
                        };
                    }
                }
                let n = rng.random_range(0..=M);
                let mut want = [7.0; M];
                want[..n].fill(0.0);
                comb_rows(&f, &x, &mut want[..n]);
                let mut got = [7.0; M];
                comb_rows_set(&f, &x, &mut got[..n]);
                for (g, w) in got.iter().zip(&want) {
                    assert_eq!(g.to_bits(), w.to_bits(), "{nonzero} nonzero, n = {n}");
                }
            }
        }
    }

    #[test]
    fn reverse_factor_reproduces_the_matrix_and_solves_with_it() {
        let mut rng = XorShiftRng::seed_from_u64(7);
        for n in 1..=M {
            let a = spd(&mut rng, n);
            let mut l = a;
            let mut dinv = [0.0; M];
            let mut dref = [0.0; M];
            for v in 0..n {
                dref[v] = a[v][v];
            }
            assert!(ldl_factor_rev(&mut l, n, &mut dinv, &dref, 1e-13));
            // A = L' D L, L unit lower (strict lower part of `l`).
            let lij = |i: usize, j: usize| match i.cmp(&j) {
                core::cmp::Ordering::Equal => 1.0,
                core::cmp::Ordering::Greater => l[i][j],
                core::cmp::Ordering::Less => 0.0,
            };
            for i in 0..n {
                for j in 0..n {
                    let r: f64 = (0..n).map(|k| lij(k, i) * lij(k, j) / dinv[k]).sum();
                    assert!(
                        (r - a[i][j]).abs() < 1e-12 * (1.0 + a[i][j].abs()),
                        "n {n} ({i}, {j})"
                    );
                }
            }
            // H^{-1} b = L^{-1} D^{-1} L^{-T} b, a trailing part of b zero.
            let end = n / 2 + 1;
            let mut b = [0.0; M];
            for v in b.iter_mut().take(end) {
                *v = rng.random_range(-1.0..1.0);
            }
            let mut x = b;
            lt_solve(&l, &mut x, end);
            for v in end..n {
                assert_eq!(x[v], 0.0, "L^-T keeps the trailing zeros");
            }
            for v in 0..n {
                x[v] *= dinv[v];
            }
            l_solve(&l, &mut x, n);
            for i in 0..n {
                let r: f64 = (0..n).map(|j| a[i][j] * x[j]).sum();
                assert!((r - b[i]).abs() < 1e-10, "n {n} row {i}: {r} vs {}", b[i]);
            }
        }
        // Not positive definite: refused.
        let mut a = spd(&mut rng, 4);
        a[0][0] = -1.0;
        let dref = [1.0; M];
        assert!(!ldl_factor_rev(&mut a, 4, &mut [0.0; M], &dref, 1e-13));
    }

    #[test]
    fn products_and_restrictions_from_the_reverse_factor_match_the_matrix() {
        let mut rng = XorShiftRng::seed_from_u64(11);
        for n in 1..=M {
            let a = spd(&mut rng, n);
            let mut l = a;
            let mut dinv = [0.0; M];
            let dref: [f64; M] = core::array::from_fn(|i| if i < n { a[i][i] } else { 0.0 });
            assert!(ldl_factor_rev(&mut l, n, &mut dinv, &dref, 1e-13));
            let mut x = [0.0; M];
            for v in x.iter_mut().take(n) {
                *v = rng.random_range(-1.0..1.0);
            }
            let y = ldl_rev_product(&l, &dinv, &x, n);
            for i in 0..n {
                let r: f64 = (0..n).map(|j| a[i][j] * x[j]).sum();
                assert!((r - y[i]).abs() < 1e-12 * (1.0 + r.abs()), "n {n} row {i}");
            }
            // A random free set (at least one variable), descending.
            for _ in 0..4 {
                let mut free = [0usize; M];
                let mut nf = 0;
                for v in (0..n).rev() {
                    if rng.random_range(0.0..1.0) < 0.6 {
                        free[nf] = v;
                        nf += 1;
                    }
                }
                if nf == 0 {
                    continue;
                }
                let free = &free[..nf];
                let mut u = [[0.0; M]; M];
                let mut df = [0.0; M];
                assert!(ldl_rev_restrict(&l, &dinv, n, free, &mut u, &mut df));
                // The dense factor of A_FF in the same order.
                let mut aff = [[0.0; M]; M];
                for p in 0..nf {
                    for q in 0..nf {
                        aff[p][q] = a[free[p]][free[q]];
                    }
                }
                let fref: [f64; M] = core::array::from_fn(|p| if p < nf { aff[p][p] } else { 0.0 });
                let mut dense = aff;
                let mut ddense = [0.0; M];
                assert!(udu_factor(&mut dense, nf, &mut ddense, &fref, 1e-13));
                for p in 0..nf {
                    assert!(
                        (df[p] - ddense[p]).abs() < 1e-10 * ddense[p].abs(),
                        "n {n} pivot {p}"
                    );
                    for q in p + 1..nf {
                        assert!(
                            (u[p][q] - dense[p][q]).abs() < 1e-10 * (1.0 + dense[p][q].abs()),
                            "n {n} ({p}, {q})"
                        );
                    }
                }
            }
        }
    }
}
