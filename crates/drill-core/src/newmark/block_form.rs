//! the real block-diagonal form of a real square matrix with simple eigenvalues: `T Q = Q B`,
//! `B` with one `2 x 2` block `[[a, b], [-b, a]]` per complex pair `λ = a ± i b` (columns
//! `Re v`, `Im v`) and `diag(λ_1, λ_2)` per two real eigenvalues (faer `eigen`), checked.

use faer::linalg::solvers::{DenseSolveCore, PartialPivLu, Solve};
use faer::Mat;

use crate::error::{DrillError, Result};

/// `T Q = Q B`: `Q` row-major `m × m` and `Q⁻¹`, the blocks of `B` as `[b11, b12, b21,
/// b22]`.
#[derive(Debug, Clone)]
pub struct BlockForm {
    pub q: Vec<f64>,
    pub qinv: QInverse,
    pub blocks: Vec<[f64; 4]>,
    /// the blocks of `qinv` in the order of `q` and `blocks` ([`BlockForm::reordered`];
    /// empty: the same).
    pub order: Vec<usize>,
    /// `S_k⁻¹` (row-major) of a change of basis within each block, `Q ← Q S`
    /// ([`BlockForm::rescaled`]; empty: none): `Q⁻¹` is `S⁻¹` after `qinv` and `order`.
    pub scale: Vec<[f64; 4]>,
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

/// how a [`BlockForm`] applies `Q⁻¹`.
#[derive(Debug, Clone)]
pub enum QInverse {
    /// `Q⁻¹` itself, row-major (a form computed once per model, whose `Q⁻¹` the near form
    /// also needs as a matrix).
    Matrix(Vec<f64>),
    /// the LU factors of `Q` (a realization's form: a few vectors only, so no inverse).
    Lu(PartialPivLu<f64>),
}

impl BlockForm {
    /// the same form with its blocks in `order` (block `s` of the new form is block
    /// `order[s]` of this one).
    pub fn reordered(self, order: &[usize]) -> Self {
        assert!(
            self.scale.is_empty(),
            "a form is reordered before its blocks are rescaled"
        );
        let m = 2 * self.blocks.len();
        let old = |s: usize| {
            if self.order.is_empty() {
                s
            } else {
                self.order[s]
            }
        };
        let col = |j: usize| 2 * order[j / 2] + j % 2;
        Self {
            q: (0..m * m)
                .map(|k| self.q[(k / m) * m + col(k % m)])
                .collect(),
            blocks: order.iter().map(|&b| self.blocks[b]).collect(),
            order: order.iter().map(|&b| old(b)).collect(),
            qinv: self.qinv,
            scale: Vec::new(),
        }
    }

    /// the same form in the basis `Q S` (`S` block diagonal, `S_k` and `S_k⁻¹` row-major per
    /// block; `None`: the identity), with the blocks `blocks` (those of `S⁻¹ B S`, which the
    /// caller knows).
    pub fn rescaled(self, s: &[Option<([f64; 4], [f64; 4])>], blocks: Vec<[f64; 4]>) -> Self {
        let m = 2 * self.blocks.len();
        assert!(s.len() == self.blocks.len() && blocks.len() == self.blocks.len());
        assert!(self.scale.is_empty(), "a form is rescaled once");
        let mut q = self.q;
        for row in q.chunks_exact_mut(m) {
            for (k, sk) in s.iter().enumerate() {
                if let Some((sk, _)) = sk {
                    let (x, y) = (row[2 * k], row[2 * k + 1]);
                    row[2 * k] = x * sk[0] + y * sk[2];
                    row[2 * k + 1] = x * sk[1] + y * sk[3];
                }
            }
        }
        let scale = s
            .iter()
            .map(|sk| sk.map_or([1.0, 0.0, 0.0, 1.0], |(_, inv)| inv))
            .collect();
        Self {
            q,
            blocks,
            scale,
            ..self
        }
    }

    /// `S⁻¹ x` of [`BlockForm::rescaled`], block by block.
    fn unscale(&self, mut x: Vec<f64>) -> Vec<f64> {
        for (k, si) in self.scale.iter().enumerate() {
            let (a, b) = (x[2 * k], x[2 * k + 1]);
            x[2 * k] = si[0] * a + si[1] * b;
            x[2 * k + 1] = si[2] * a + si[3] * b;
        }
        x
    }

    /// `Q⁻¹ x` (for a matrix, each entry the sum over the row in order).
    pub fn solve(&self, x: &[f64]) -> Vec<f64> {
        let z = self.solve_unordered(x);
        if self.order.is_empty() {
            return self.unscale(z);
        }
        self.unscale(
            (0..z.len())
                .map(|r| z[2 * self.order[r / 2] + r % 2])
                .collect(),
        )
    }

    /// `Q⁻¹ x` in the order of `qinv`.
    fn solve_unordered(&self, x: &[f64]) -> Vec<f64> {
        match &self.qinv {
            QInverse::Matrix(qinv) => {
                let m = x.len();
                (0..m)
                    .map(|r| (0..m).map(|c| qinv[r * m + c] * x[c]).sum::<f64>())
                    .collect()
            }
            QInverse::Lu(lu) => lu_solve(lu, x, false),
        }
    }

    /// `Q⁻¹`, row-major.
    pub fn inverse(&self) -> Vec<f64> {
        let inv = self.inverse_unordered();
        let m = 2 * self.blocks.len();
        let mut inv = if self.order.is_empty() {
            inv
        } else {
            (0..m * m)
                .map(|k| inv[(2 * self.order[k / m / 2] + (k / m) % 2) * m + k % m])
                .collect()
        };
        // S⁻¹ from the left: rows 2k and 2k + 1 of each block.
        for (k, si) in self.scale.iter().enumerate() {
            for c in 0..m {
                let (a, b) = (inv[2 * k * m + c], inv[(2 * k + 1) * m + c]);
                inv[2 * k * m + c] = si[0] * a + si[1] * b;
                inv[(2 * k + 1) * m + c] = si[2] * a + si[3] * b;
            }
        }
        inv
    }

    /// `Q⁻¹` in the order of `qinv`.
    fn inverse_unordered(&self) -> Vec<f64> {
        match &self.qinv {
            QInverse::Matrix(qinv) => qinv.clone(),
            QInverse::Lu(lu) => {
                let inv = lu.inverse();
                let m = inv.nrows();
                (0..m * m).map(|k| inv[(k / m, k % m)]).collect()
            }
        }
    }
}

/// `Q⁻¹ x` (or `Q⁻ᵀ x`) from the LU factors of `Q`.
fn lu_solve(lu: &PartialPivLu<f64>, x: &[f64], transpose: bool) -> Vec<f64> {
    let mut col = faer::Mat::<f64>::from_fn(x.len(), 1, |i, _| x[i]);
    if transpose {
        lu.solve_transpose_in_place(col.as_mut());
    } else {
        lu.solve_in_place(col.as_mut());
    }
    col.col_as_slice(0).to_vec()
}

/// `‖a‖_∞`, the largest row sum of `|a|`.
fn norm_inf(a: &Mat<f64>) -> f64 {
    let mut rows = vec![0.0f64; a.nrows()];
    for j in 0..a.ncols() {
        for (r, x) in rows.iter_mut().zip(a.col_as_slice(j)) {
            *r += x.abs();
        }
    }
    rows.into_iter().fold(0.0, f64::max)
}

/// an estimate of `‖Q⁻¹‖_∞ = ‖Q⁻ᵀ‖_1` from the LU factors of `Q`: Hager's power method
/// for the 1-norm with Higham's extra vector (LAPACK `xLACN2`, Higham 1988, Algorithm 4.1),
/// a few solves. it is a lower bound, in practice within a factor of about 3 and most often
/// exact.
fn inverse_norm_inf_estimate(lu: &PartialPivLu<f64>, m: usize) -> f64 {
    let l1 = |v: &[f64]| v.iter().map(|x| x.abs()).sum::<f64>();
    // A = Q⁻ᵀ: A x by a transposed solve, Aᵀ x by a solve.
    let mut x = vec![1.0 / m as f64; m];
    let mut y = lu_solve(lu, &x, true);
    let mut estimate = l1(&y);
    let mut last = usize::MAX;
    for _ in 0..5 {
        let sign: Vec<f64> = y
            .iter()
            .map(|v| if *v >= 0.0 { 1.0 } else { -1.0 })
            .collect();
        let z = lu_solve(lu, &sign, false);
        let (j, zj) = z
            .iter()
            .enumerate()
            .fold((0, f64::NEG_INFINITY), |b, (i, v)| {
                if v.abs() > b.1 {
                    (i, v.abs())
                } else {
                    b
                }
            });
        let zx: f64 = z.iter().zip(&x).map(|(a, b)| a * b).sum();
        if zj.is_nan() || zj <= zx || j == last {
            break;
        }
        last = j;
        x = vec![0.0; m];
        x[j] = 1.0;
        y = lu_solve(lu, &x, true);
        let next = l1(&y);
        if next.is_nan() || next <= estimate {
            estimate = estimate.max(next);
            break;
        }
        estimate = next;
    }
    let alt: Vec<f64> = (0..m)
        .map(|i| {
            let s = if i % 2 == 0 { 1.0 } else { -1.0 };
            s * (1.0 + i as f64 / (m.max(2) - 1) as f64)
        })
        .collect();
    let extra = 2.0 * l1(&lu_solve(lu, &alt, true)) / (3.0 * m as f64);
    if estimate.is_nan() || extra.is_nan() {
        f64::NAN
    } else {
        estimate.max(extra)
    }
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
    // check: Q⁻¹ Q = I.
    let qq = &qinv * &q;
    let mut err_id: f64 = 0.0;
    for j in 0..m {
        for (i, x) in qq.col_as_slice(j).iter().enumerate() {
            let id = if i == j { 1.0 } else { 0.0 };
            err_id = err_id.max((x - id).abs());
        }
    }
    let finite = (0..m).all(|j| qinv.col_as_slice(j).iter().all(|x| x.is_finite()));
    let inv_norm = if finite { norm_inf(&qinv) } else { f64::NAN };
    accept(tm, &q, &blocks, inv_norm, err_id, "|Q⁻¹Q - I|")?;
    Ok(BlockForm {
        q: row_major(&q),
        qinv: QInverse::Matrix(row_major(&qinv)),
        blocks,
        order: Vec::new(),
        scale: Vec::new(),
    })
}

/// [`checked`] without `Q⁻¹` (a realization's form, of which only a few vectors are
/// solved): `‖Q⁻¹‖_∞` estimated from the LU factors of `Q` ([`inverse_norm_inf_estimate`]),
/// and `Q⁻¹ Q = I` checked on a probe vector (`|Q⁻¹ (Q x) - x|_∞ ≤ 1e-10 |x|_∞`), the
/// operation the step uses. an LU factorisation instead of an inverse and a product: about
/// 0.25 instead of 0.85 ms at `m = 182`.
#[inline(always)]
pub(crate) fn checked_lu(
    tm: faer::MatRef<'_, f64>,
    q: Mat<f64>,
    blocks: Vec<[f64; 4]>,
) -> Result<BlockForm> {
    let m = tm.nrows();
    let lu = q.partial_piv_lu();
    let probe: Vec<f64> = (0..m)
        .map(|i| ((i as f64 * 0.618_033_988_749_895).fract() - 0.5) * 2.0)
        .collect();
    let qx: Vec<f64> = (0..m)
        .map(|i| (0..m).map(|j| q[(i, j)] * probe[j]).sum())
        .collect();
    let back = lu_solve(&lu, &qx, false);
    let scale = probe.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    let err_id = back
        .iter()
        .zip(&probe)
        .fold(0.0f64, |a, (x, p)| a.max((x - p).abs()))
        / scale;
    let inv_norm = inverse_norm_inf_estimate(&lu, m);
    accept(tm, &q, &blocks, inv_norm, err_id, "|Q⁻¹Qx - x|")?;
    Ok(BlockForm {
        q: row_major(&q),
        qinv: QInverse::Lu(lu),
        blocks,
        order: Vec::new(),
        scale: Vec::new(),
    })
}

/// the acceptance of a form `T Q = Q B` with `‖Q⁻¹‖_∞ = inv_norm` and the error `err_id` of
/// its inverse (named `what`): `Q⁻¹ T Q = B` to 1e-10 relative to the scale of `T` (bounded
/// by `‖Q⁻¹‖_∞ max |T Q - Q B|`), `err_id ≤ 1e-10`, `1 ≤ cond(Q) ≤ 1e7`, finite.
#[inline(always)]
fn accept(
    tm: faer::MatRef<'_, f64>,
    q: &Mat<f64>,
    blocks: &[[f64; 4]],
    inv_norm: f64,
    err_id: f64,
    what: &str,
) -> Result<()> {
    let m = tm.nrows();
    // |Q⁻¹ T Q - B| = |Q⁻¹ (T Q - Q B)| <= ‖Q⁻¹‖_∞ max |T Q - Q B| (one product instead of
    // two; `Q B` by blocks).
    let mut res = tm * q;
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
    let residual = (0..m)
        .flat_map(|j| res.col_as_slice(j).iter().copied())
        .fold(0.0f64, |a, x| a.max(x.abs()));
    // round-off in `z` reaches `x` amplified by cond(Q): the drill-string models have
    // cond(Q) ≈ 5e2-1e4 (errors 1e-15-1e-11); a nearly defective map has a huge one.
    let cond = norm_inf(q) * inv_norm;
    let err_b = inv_norm * residual;
    // (a zero or non-finite basis gives cond = 0 or NaN: refused too; any inverse has
    // cond >= 1.)
    let finite = (0..m).all(|j| q.col_as_slice(j).iter().all(|x| x.is_finite()));
    if !(finite
        && err_id <= 1e-10
        && err_b <= 1e-10 * tscale.max(1.0)
        && (1.0..=1e7).contains(&cond))
    {
        return Err(DrillError::Numerical(format!(
            "the step map is not safely diagonalisable (cond(Q) = {cond:e}, \
             {what} = {err_id:e}, |Q⁻¹TQ - B| = {err_b:e})"
        )));
    }
    Ok(())
}

/// a column-major matrix as a row-major vector.
fn row_major(a: &Mat<f64>) -> Vec<f64> {
    let m = a.nrows();
    let mut v = vec![0.0; m * a.ncols()];
    for j in 0..a.ncols() {
        for (i, x) in a.col_as_slice(j).iter().enumerate() {
            v[i * a.ncols() + j] = *x;
        }
    }
    v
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
        let form = block_diagonalise(&t, 4).unwrap();
        let qinv = form.inverse();
        let BlockForm { q, blocks, .. } = form;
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

    /// `T = Q B Q⁻¹` for the block diagonal `B` of `blocks`.
    fn similar(q: &Mat<f64>, blocks: &[[f64; 4]]) -> Mat<f64> {
        let m = q.nrows();
        let b = Mat::<f64>::from_fn(m, m, |i, j| {
            if i / 2 == j / 2 {
                blocks[i / 2][2 * (i % 2) + j % 2]
            } else {
                0.0
            }
        });
        q * &b * q.partial_piv_lu().inverse()
    }

    /// a seeded well-conditioned `m × m` matrix, `I + 0.3 N` with `N` in `[-1/2, 1/2] / m`.
    fn fill(m: usize, seed: u64) -> Mat<f64> {
        let mut x = seed as f64 * 0.137 + 0.1;
        Mat::<f64>::from_fn(m, m, |i, j| {
            x = (x * 997.0 + 0.123).fract();
            (if i == j { 1.0 } else { 0.0 }) + 0.3 * (x - 0.5) / m as f64 * (1 + (i + j) % 5) as f64
        })
    }

    #[test]
    fn a_reordered_form_solves_and_inverts_in_its_new_order() {
        // T = Q B Q⁻¹ with three blocks; reordered twice (the orders compose).
        let m = 6;
        let q = fill(m, 7);
        let blocks: Vec<[f64; 4]> = vec![
            [0.9, 0.2, -0.2, 0.9],
            [1.0, 0.0, 0.0, 0.5],
            [0.7, -0.4, 0.4, 0.7],
        ];
        let t = similar(&q, &blocks);
        for lu in [false, true] {
            let form = if lu {
                checked_lu(t.as_ref(), q.clone(), blocks.clone()).unwrap()
            } else {
                checked(t.as_ref(), q.clone(), blocks.clone()).unwrap()
            };
            let once = form.clone().reordered(&[2, 0, 1]);
            assert_eq!(once.blocks, vec![blocks[2], blocks[0], blocks[1]]);
            // back to blocks 0, 1, 2 of the original.
            let form = once.reordered(&[1, 2, 0]);
            assert_eq!(form.blocks, blocks);
            let x: Vec<f64> = (0..m).map(|i| (0.3 * i as f64).cos()).collect();
            for f in [&form, &form.clone().reordered(&[2, 0, 1])] {
                let z = f.solve(&x);
                let inv = f.inverse();
                for (i, xi) in x.iter().enumerate() {
                    let back: f64 = (0..m).map(|j| f.q[i * m + j] * z[j]).sum();
                    assert!((back - xi).abs() < 1e-13, "Q Q⁻¹ x: {back} vs {xi}");
                    for j in 0..m {
                        let id: f64 = (0..m).map(|k| f.q[i * m + k] * inv[k * m + j]).sum();
                        let e = if i == j { 1.0 } else { 0.0 };
                        assert!((id - e).abs() < 1e-13, "Q Q⁻¹ ({i}, {j}) = {id}");
                    }
                }
            }
            for i in 0..m {
                for j in 0..m {
                    assert_eq!(form.q[i * m + j], q[(i, j)]);
                }
            }
        }
    }

    #[test]
    fn the_inverse_norm_estimate_is_a_close_lower_bound() {
        // against ‖Q⁻¹‖_∞ of the explicit inverse: never above it, within Higham's factor.
        for (m, seed) in [(4, 1), (12, 2), (40, 3), (182, 4)] {
            let mut q = fill(m, seed);
            // rows of very different sizes: the norm is decided by a few entries.
            for j in 0..m {
                q[(m / 2, j)] *= 1e-3;
            }
            let exact = norm_inf(&q.partial_piv_lu().inverse());
            let estimate = inverse_norm_inf_estimate(&q.partial_piv_lu(), m);
            assert!(
                estimate <= exact * (1.0 + 1e-12),
                "{m}: {estimate} > {exact}"
            );
            assert!(estimate >= exact / 3.0, "{m}: {estimate} << {exact}");
        }
    }

    #[test]
    fn the_lu_check_accepts_a_form_and_refuses_an_ill_conditioned_basis() {
        // T = Q B Q⁻¹ for a block diagonal B: accepted, and its solves are those of Q.
        let m = 12;
        let q = fill(m, 5);
        let blocks: Vec<[f64; 4]> = (0..m / 2)
            .map(|k| {
                let th = 0.1 + 0.2 * k as f64;
                [
                    0.95 * th.cos(),
                    0.95 * th.sin(),
                    -0.95 * th.sin(),
                    0.95 * th.cos(),
                ]
            })
            .collect();
        let t = similar(&q, &blocks);
        let form = checked_lu(t.as_ref(), q.clone(), blocks.clone()).unwrap();
        let x: Vec<f64> = (0..m).map(|i| (i as f64).sin()).collect();
        let z = form.solve(&x);
        for (i, xi) in x.iter().enumerate() {
            let back: f64 = (0..m).map(|j| q[(i, j)] * z[j]).sum();
            assert!((back - xi).abs() < 1e-13, "{back} vs {xi}");
        }
        // two columns of Q nearly equal: cond(Q) about 1e9, refused.
        let mut bad = q.clone();
        for i in 0..m {
            bad[(i, 1)] = bad[(i, 0)] * (1.0 + 1e-9 * i as f64);
        }
        let cond = norm_inf(&bad) * inverse_norm_inf_estimate(&bad.partial_piv_lu(), m);
        assert!(cond > 1e8, "{cond:e}");
        let tb = similar(&bad, &blocks);
        let e = checked_lu(tb.as_ref(), bad, blocks).unwrap_err();
        assert!(e.to_string().contains("cond(Q)"), "{e}");
    }
}
