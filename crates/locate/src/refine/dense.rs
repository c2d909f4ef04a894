//! Dense Cholesky factorization and inverse of the reduced system, blocked
//! so that nearly all the work is matrix products (`matrixmultiply`
//! through nalgebra's `gemm` on dynamic views).
//!
//! nalgebra's own `cholesky()` is left-looking with one `axpy` per pair of
//! columns, which streams the whole factor through memory for every column:
//! on the 780 unknowns of a retail-rack walk it took about 80 ms, most of
//! each Levenberg-Marquardt trial step. Blocked right-looking (factor a
//! block column, solve the panel below it, update the trailing lower part
//! by products of the panel) does the same arithmetic in cache-sized
//! pieces. The factor is handed to nalgebra ([`Cholesky::pack_dirty`]) for
//! its solves, whose cost is quadratic.

use nalgebra::{Cholesky, DMatrix, Dyn};

/// Width of a block column.
const NB: usize = 48;

/// The Cholesky factor of the symmetric matrix `a` (only its lower
/// triangle is read), or `None` when `a` is not positive definite (a pivot
/// not positive and finite). The strictly upper triangle of the result is
/// garbage, as nalgebra's `pack_dirty` allows.
pub(crate) fn cholesky(mut a: DMatrix<f64>) -> Option<Cholesky<f64, Dyn>> {
    let n = a.nrows();
    if a.ncols() != n {
        return None;
    }
    let mut k0 = 0;
    while k0 < n {
        let b = NB.min(n - k0);
        let k1 = k0 + b;
        // The diagonal block (already updated by every earlier panel),
        // unblocked, with the rows below it solved column by column.
        for j in k0..k1 {
            for k in k0..j {
                let f = a[(j, k)];
                if f != 0.0 {
                    let (mut cj, ck) = a.columns_range_pair_mut(j, k);
                    let mut cj = cj.rows_range_mut(j..);
                    cj.axpy(-f, &ck.rows_range(j..), 1.0);
                }
            }
            let d = a[(j, j)];
            if !(d > 0.0 && d.is_finite()) {
                return None;
            }
            let s = d.sqrt();
            a[(j, j)] = s;
            let mut col = a.view_range_mut(j + 1.., j);
            col /= s;
        }
        if k1 < n {
            // Trailing update of the lower part, block column by block
            // column: A[i.., i..i+w] −= L[i.., k0..k1] · L[i..i+w, k0..k1]ᵀ.
            let panel = a.view_range(k1.., k0..k1).into_owned();
            let m = n - k1;
            let mut i = 0;
            while i < m {
                let w = NB.min(m - i);
                let right = panel.rows_range(i..i + w).transpose();
                let left = panel.rows_range(i..);
                let mut target = a.view_range_mut(k1 + i.., k1 + i..k1 + i + w);
                target.gemm(-1.0, &left, &right, 1.0);
                i += w;
            }
        }
        k0 = k1;
    }
    Some(Cholesky::pack_dirty(a))
}

/// `a⁻¹` from its Cholesky factor `L` (`a = L Lᵀ`): `L⁻¹` column by
/// column (forward substitution from the column's own row, each an `axpy`
/// down a column of `L`), then `a⁻¹ = L⁻ᵀ L⁻¹` as one product.
pub(crate) fn inverse(chol: &Cholesky<f64, Dyn>) -> DMatrix<f64> {
    let l = chol.l_dirty();
    let n = l.nrows();
    let mut x = DMatrix::<f64>::zeros(n, n);
    for j in 0..n {
        let mut col = x.column_mut(j);
        col[j] = 1.0;
        for k in j..n {
            let v = col[k] / l[(k, k)];
            col[k] = v;
            if v != 0.0 && k + 1 < n {
                col.rows_range_mut(k + 1..)
                    .axpy(-v, &l.view_range(k + 1.., k), 1.0);
            }
        }
    }
    let mut out = DMatrix::<f64>::zeros(n, n);
    out.gemm(1.0, &x.transpose(), &x, 0.0);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    fn spd(n: usize, seed: u64) -> DMatrix<f64> {
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(seed);
        let g = DMatrix::<f64>::from_fn(n, n + 3, |_, _| rng.random_range(-1.0..1.0));
        &g * g.transpose() + DMatrix::<f64>::identity(n, n) * 1e-3
    }

    #[test]
    fn blocked_factor_and_inverse_match_nalgebra() {
        // Sizes around and across the block width, and the rack's 780.
        for (n, seed) in [
            (1, 1),
            (5, 2),
            (47, 3),
            (48, 4),
            (49, 5),
            (131, 6),
            (780, 7),
        ] {
            let a = spd(n, seed);
            let ours = cholesky(a.clone()).expect("positive definite");
            let theirs = a.clone().cholesky().expect("positive definite");
            let (l1, l2) = (ours.l(), theirs.l());
            let scale = l2.amax();
            assert!(
                (&l1 - &l2).amax() <= 1e-10 * scale,
                "n = {n}: factor differs by {}",
                (&l1 - &l2).amax()
            );
            let inv = inverse(&ours);
            let id = &a * &inv;
            let err = (id - DMatrix::<f64>::identity(n, n)).amax();
            assert!(err < 1e-6, "n = {n}: A A⁻¹ − I = {err}");
            let inv2 = theirs.inverse();
            let rel = (&inv - &inv2).amax() / inv2.amax();
            assert!(rel < 1e-8, "n = {n}: inverse differs by {rel}");
        }
    }

    #[test]
    fn not_positive_definite_is_none() {
        let mut a = spd(60, 9);
        a[(55, 55)] = -1.0;
        assert!(cholesky(a).is_none());
        let mut b = spd(3, 10);
        b[(0, 0)] = f64::NAN;
        assert!(cholesky(b).is_none());
        assert!(cholesky(DMatrix::zeros(2, 3)).is_none());
    }
}
