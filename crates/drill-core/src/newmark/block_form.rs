//! the real block-diagonal form of a real square matrix with simple eigenvalues: `T Q = Q B`,
//! `B` with one `2 x 2` block `[[a, b], [-b, a]]` per complex pair `λ = a ± i b` (columns
//! `Re v`, `Im v`) and `diag(λ_1, λ_2)` per two real eigenvalues (faer `eigen`), checked.

use faer::linalg::solvers::DenseSolveCore;
use faer::Mat;

use crate::error::{DrillError, Result};

/// `T Q = Q B`: `Q` and `Q⁻¹` row-major `m × m`, the blocks of `B` as `[b11, b12, b21, b22]`.
#[derive(Debug, Clone)]
pub struct BlockForm {
    pub q: Vec<f64>,
    pub qinv: Vec<f64>,
    pub blocks: Vec<[f64; 4]>,
}

/// `A U = U S` of a real square matrix: the eigenvalues' real and imaginary parts, and `U`
/// real (a complex pair's eigenvector as two columns, its real then its imaginary part):
/// faer's real eigendecomposition, sequential, with its default parameters (`Mat::eigen`
/// computes the same and then copies `U` into complex columns). fewer shifts (8-12 instead of
/// 32 at 182) measured 6 % less setup at 30 + 60 modes, but other rounding: not taken.
fn real_eigen(a: faer::MatRef<'_, f64>) -> Result<(Vec<f64>, Vec<f64>, Mat<f64>)> {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::evd::{self, ComputeEigenvectors, EvdParams};
    use faer::{Auto, Par, Spec};
    let n = a.nrows();
    let params: Spec<EvdParams, f64> = <EvdParams as Auto<f64>>::auto().into();
    let mut u = Mat::<f64>::zeros(n, n);
    let mut s_re = faer::diag::Diag::<f64>::zeros(n);
    let mut s_im = faer::diag::Diag::<f64>::zeros(n);
    let mut mem = MemBuffer::new(evd::evd_scratch::<f64>(
        n,
        ComputeEigenvectors::No,
        ComputeEigenvectors::Yes,
        Par::Seq,
        params,
    ));
    evd::evd_real(
        a,
        s_re.as_mut(),
        s_im.as_mut(),
        None,
        Some(u.as_mut()),
        Par::Seq,
        MemStack::new(&mut mem),
        params,
    )
    .map_err(|e| DrillError::Numerical(format!("eigen decomposition of the step map: {e:?}")))?;
    let re = s_re.column_vector().iter().copied().collect();
    let im = s_im.column_vector().iter().copied().collect();
    Ok((re, im, u))
}

/// the block-diagonal form of `t` (row-major `m × m`); an error when `t` is not safely
/// diagonalisable (`Q⁻¹ Q = I` and `Q⁻¹ T Q = B` to 1e-10, `cond(Q) ≤ 1e7`).
#[inline(always)]
pub fn block_diagonalise(t: &[f64], m: usize) -> Result<BlockForm> {
    let tm = Mat::<f64>::from_fn(m, m, |i, j| t[i * m + j]);
    let (s_re, s_im, u) = real_eigen(tm.as_ref())?;
    let mut cols: Vec<Vec<f64>> = Vec::with_capacity(m);
    let mut blocks = Vec::with_capacity(m / 2);
    let mut reals: Vec<(f64, Vec<f64>)> = Vec::new();
    let col = |j: usize| -> Vec<f64> { (0..m).map(|i| u[(i, j)]).collect() };
    let mut j = 0;
    while j < m {
        let (re, im) = (s_re[j], s_im[j]);
        if im == 0.0 {
            reals.push((re, col(j)));
            j += 1;
        } else {
            if j + 1 >= m {
                return Err(DrillError::Numerical("unpaired complex eigenvalue".into()));
            }
            // the pair `re ± i im`: its eigenvector's real and imaginary parts.
            cols.push(col(j));
            cols.push(col(j + 1));
            blocks.push([re, im, -im, re]);
            j += 2;
        }
    }
    for pair in reals.chunks(2) {
        let (l1, v1) = &pair[0];
        cols.push(v1.clone());
        match pair.get(1) {
            Some((l2, v2)) => {
                cols.push(v2.clone());
                blocks.push([*l1, 0.0, 0.0, *l2]);
            }
            None => {
                return Err(DrillError::Numerical(
                    "odd number of real eigenvalues".into(),
                ))
            }
        }
    }
    let q = Mat::<f64>::from_fn(m, m, |i, j| cols[j][i]);
    checked(tm.as_ref(), q, blocks)
}

/// `T Q = Q B` checked: `Q⁻¹ Q = I` and `Q⁻¹ T Q = B` to 1e-10 (the latter relative to the
/// scale of `T`, bounded by `‖Q⁻¹‖_∞ max |T Q - Q B|`) and `cond(Q) ≤ 1e7`; the form with
/// `Q⁻¹`, or an error.
pub(crate) fn checked(
    tm: faer::MatRef<'_, f64>,
    q: Mat<f64>,
    blocks: Vec<[f64; 4]>,
) -> Result<BlockForm> {
    let m = tm.nrows();
    let qinv = q.partial_piv_lu().inverse();
    // check: Q⁻¹ Q = I and Q⁻¹ T Q = B, relative to the scales of T and of the basis.
    let qq = &qinv * &q;
    // |Q⁻¹ T Q - B| = |Q⁻¹ (T Q - Q B)| <= ‖Q⁻¹‖_∞ max |T Q - Q B| (one product instead of
    // two; `Q B` by blocks).
    let mut res = tm * &q;
    for j in 0..m {
        let (bj, c) = (j / 2, j % 2);
        let (b0, b1) = (blocks[bj][c], blocks[bj][2 + c]);
        let (q0, q1) = (q.col_as_slice(2 * bj), q.col_as_slice(2 * bj + 1));
        for ((r, x0), x1) in res.col_as_slice_mut(j).iter_mut().zip(q0).zip(q1) {
            *r -= x0 * b0 + x1 * b1;
        }
    }
    // (column by column: the matrices are column-major.)
    let tscale = (0..m)
        .flat_map(|j| tm.col(j).iter().copied())
        .fold(0.0f64, |a, x| a.max(x.abs()));
    let mut err_id: f64 = 0.0;
    let mut residual: f64 = 0.0;
    for j in 0..m {
        let (qqj, rj) = (qq.col_as_slice(j), res.col_as_slice(j));
        for i in 0..m {
            let id = if i == j { 1.0 } else { 0.0 };
            err_id = err_id.max((qqj[i] - id).abs());
            residual = residual.max(rj[i].abs());
        }
    }
    let norm_inf = |a: &Mat<f64>| {
        let mut rows = vec![0.0f64; m];
        for j in 0..m {
            for (r, x) in rows.iter_mut().zip(a.col_as_slice(j)) {
                *r += x.abs();
            }
        }
        rows.into_iter().fold(0.0, f64::max)
    };
    // round-off in `z` reaches `x` amplified by cond(Q): the drill-string models have
    // cond(Q) ≈ 5e2-1e4 (errors 1e-15-1e-11); a nearly defective map has a huge one.
    let inv_norm = norm_inf(&qinv);
    let cond = norm_inf(&q) * inv_norm;
    let err_b = inv_norm * residual;
    // (a zero or non-finite basis gives cond = 0 or NaN: refused too; any inverse has
    // cond >= 1.)
    let finite = (0..m).all(|j| {
        q.col_as_slice(j).iter().all(|x| x.is_finite())
            && qinv.col_as_slice(j).iter().all(|x| x.is_finite())
    });
    if !(finite
        && err_id <= 1e-10
        && err_b <= 1e-10 * tscale.max(1.0)
        && (1.0..=1e7).contains(&cond))
    {
        return Err(DrillError::Numerical(format!(
            "the step map is not safely diagonalisable (cond(Q) = {cond:e}, \
             |Q⁻¹Q - I| = {err_id:e}, |Q⁻¹TQ - B| = {err_b:e})"
        )));
    }
    let to_vec = |a: &Mat<f64>| {
        let mut v = vec![0.0; m * m];
        for j in 0..m {
            for (i, x) in a.col_as_slice(j).iter().enumerate() {
                v[i * m + j] = *x;
            }
        }
        v
    };
    Ok(BlockForm {
        q: to_vec(&q),
        qinv: to_vec(&qinv),
        blocks,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn block_form_of_a_rotation_and_a_real_pair() {
        // T = diag(R(0.3) * 0.9, 0.5, -0.2) in a skewed basis P: eigenvalues 0.9 e^{±0.3i},
        // 0.5, -0.2.
        let (c, s) = (0.9 * 0.3f64.cos(), 0.9 * 0.3f64.sin());
        let d = [
            [c, s, 0.0, 0.0],
            [-s, c, 0.0, 0.0],
            [0.0, 0.0, 0.5, 0.0],
            [0.0, 0.0, 0.0, -0.2],
        ];
        let p = [
            [1.0, 0.2, 0.0, 0.1],
            [0.0, 1.0, 0.3, 0.0],
            [0.1, 0.0, 1.0, 0.2],
            [0.0, 0.4, 0.0, 1.0],
        ];
        let pm = Mat::<f64>::from_fn(4, 4, |i, j| p[i][j]);
        let dm = Mat::<f64>::from_fn(4, 4, |i, j| d[i][j]);
        let tm = &pm * &dm * pm.partial_piv_lu().inverse();
        let t: Vec<f64> = (0..16).map(|k| tm[(k / 4, k % 4)]).collect();
        let BlockForm { q, qinv, blocks } = block_diagonalise(&t, 4).unwrap();
        // Q⁻¹ T Q is the block matrix (checked inside); here: the eigenvalues it found.
        let pair = blocks.iter().find(|b| b[1] != 0.0).unwrap();
        assert!((pair[0] - c).abs() < 1e-12 && (pair[1].abs() - s).abs() < 1e-12);
        assert_eq!(pair[2], -pair[1]);
        let mut reals: Vec<f64> = blocks
            .iter()
            .filter(|b| b[1] == 0.0)
            .flat_map(|b| [b[0], b[3]])
            .collect();
        reals.sort_by(f64::total_cmp);
        assert!((reals[0] + 0.2).abs() < 1e-12 && (reals[1] - 0.5).abs() < 1e-12);
        // Q Q⁻¹ = I
        for i in 0..4 {
            for j in 0..4 {
                let x: f64 = (0..4).map(|k| q[i * 4 + k] * qinv[k * 4 + j]).sum();
                assert!((x - if i == j { 1.0 } else { 0.0 }).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn a_defective_step_map_is_refused() {
        // a Jordan block (the velocity oscillation of a displacement constraint): the caller
        // then keeps the dense step.
        let t = [-3.0, 1e-3, -4e3, 1.0];
        let r = block_diagonalise(&t, 2);
        assert!(r.is_err(), "{:?}", r.map(|f| f.blocks));
    }
}
