//! small linear-algebra kernels: symmetric tridiagonal matrices (each field of the string is
//! one) and dense symmetric helpers built on faer.

use faer::linalg::solvers::DenseSolveCore;
use faer::{Mat, Side};

use crate::error::{DrillError, Result};
use crate::kernels::lanes::Real;

/// symmetric tridiagonal matrix: `diag[i] = A_ii`, `off[i] = A_{i,i+1} = A_{i+1,i}`.
#[derive(Debug, Clone, PartialEq)]
pub struct TriSym {
    pub diag: Vec<f64>,
    pub off: Vec<f64>,
}

impl TriSym {
    pub fn zeros(n: usize) -> Self {
        Self {
            diag: vec![0.0; n],
            off: vec![0.0; n.saturating_sub(1)],
        }
    }

    pub fn len(&self) -> usize {
        self.diag.len()
    }

    pub fn is_empty(&self) -> bool {
        self.diag.is_empty()
    }

    /// adds the 2 x 2 element block `[[k00, k01], [k01, k11]]` at rows `(i, i+1)`.
    pub fn add_element(&mut self, i: usize, k00: f64, k01: f64, k11: f64) {
        self.diag[i] += k00;
        self.diag[i + 1] += k11;
        self.off[i] += k01;
    }

    /// `a A + b B`.
    pub fn combine(a: f64, x: &TriSym, b: f64, y: &TriSym) -> TriSym {
        TriSym {
            diag: x
                .diag
                .iter()
                .zip(&y.diag)
                .map(|(p, q)| a * p + b * q)
                .collect(),
            off: x
                .off
                .iter()
                .zip(&y.off)
                .map(|(p, q)| a * p + b * q)
                .collect(),
        }
    }

    /// the matrix without its first row and column (a clamped first DOF).
    pub fn drop_first(&self) -> TriSym {
        TriSym {
            diag: self.diag[1..].to_vec(),
            off: self.off[1..].to_vec(),
        }
    }

    /// `y = A x`.
    #[inline]
    pub fn mul(&self, x: &[f64], y: &mut [f64]) {
        let n = self.diag.len();
        if n == 1 {
            y[0] = self.diag[0] * x[0];
            return;
        }
        y[0] = self.diag[0] * x[0] + self.off[0] * x[1];
        for i in 1..n - 1 {
            y[i] = self.off[i - 1] * x[i - 1] + self.diag[i] * x[i] + self.off[i] * x[i + 1];
        }
        y[n - 1] = self.off[n - 2] * x[n - 2] + self.diag[n - 1] * x[n - 1];
    }

    /// `A 1` (row sums).
    pub fn row_sums(&self) -> Vec<f64> {
        let ones = vec![1.0; self.len()];
        let mut y = vec![0.0; self.len()];
        self.mul(&ones, &mut y);
        y
    }

    pub fn to_dense(&self) -> Mat<f64> {
        let n = self.len();
        Mat::from_fn(n, n, |i, j| {
            if i == j {
                self.diag[i]
            } else if j == i + 1 {
                self.off[i]
            } else if i == j + 1 {
                self.off[j]
            } else {
                0.0
            }
        })
    }

    /// `L D Lᵀ` factorisation of a symmetric positive definite tridiagonal matrix.
    pub fn factor(&self) -> Result<TriLdl> {
        let n = self.len();
        let mut d = vec![0.0; n];
        let mut l = vec![0.0; n.saturating_sub(1)];
        d[0] = self.diag[0];
        for i in 1..n {
            if d[i - 1] <= 0.0 || !d[i - 1].is_finite() {
                return Err(DrillError::Numerical(
                    "tridiagonal matrix is not positive definite".into(),
                ));
            }
            l[i - 1] = self.off[i - 1] / d[i - 1];
            d[i] = self.diag[i] - l[i - 1] * self.off[i - 1];
        }
        if d[n - 1] <= 0.0 || !d[n - 1].is_finite() {
            return Err(DrillError::Numerical(
                "tridiagonal matrix is not positive definite".into(),
            ));
        }
        let dinv = d.iter().map(|x| 1.0 / x).collect();
        Ok(TriLdl { l, dinv })
    }
}

/// `L D Lᵀ` factor of a symmetric tridiagonal matrix (unit lower bidiagonal `L`).
#[derive(Debug, Clone, PartialEq)]
pub struct TriLdl {
    /// the subdiagonal of `L` and the inverse of `D`.
    pub l: Vec<f64>,
    pub dinv: Vec<f64>,
}

impl TriLdl {
    /// solves `A x = b` in place.
    #[inline]
    pub fn solve_in_place(&self, x: &mut [f64]) {
        let n = self.dinv.len();
        for i in 1..n {
            x[i] -= self.l[i - 1] * x[i - 1];
        }
        for (xi, d) in x.iter_mut().zip(&self.dinv) {
            *xi *= d;
        }
        for i in (0..n - 1).rev() {
            x[i] -= self.l[i] * x[i + 1];
        }
    }
}

/// mass-normalised solution of the symmetric-definite problem `K φ = λ M φ`, eigenvalues in
/// nondecreasing order: with `M = L Lᵀ` (faer cholesky), `L⁻¹ K L⁻ᵀ = U Λ Uᵀ` (faer
/// self-adjoint eigen) and `Φ = L⁻ᵀ U`, so that `Φᵀ M Φ = I`, `Φᵀ K Φ = Λ`.
pub fn generalized_eigen(k: &Mat<f64>, m: &Mat<f64>) -> Result<(Vec<f64>, Mat<f64>)> {
    let n = m.nrows();
    let llt = m
        .llt(Side::Lower)
        .map_err(|e| DrillError::Numerical(format!("cholesky of the mass matrix: {e:?}")))?;
    let l = llt.L().to_owned();
    // a = L⁻¹ K L⁻ᵀ by two triangular solves on dense columns.
    let mut x = k.clone();
    lower_solve(&l, &mut x); // L⁻¹ K
    let mut xt = x.transpose().to_owned();
    lower_solve(&l, &mut xt); // L⁻¹ (L⁻¹ K)ᵀ = L⁻¹ K L⁻ᵀ
    let a = Mat::from_fn(n, n, |i, j| 0.5 * (xt[(i, j)] + xt[(j, i)]));
    let evd = a
        .self_adjoint_eigen(Side::Lower)
        .map_err(|e| DrillError::Numerical(format!("symmetric eigen decomposition: {e:?}")))?;
    let s = evd.S();
    let values: Vec<f64> = (0..n).map(|i| s[i]).collect();
    let mut phi = evd.U().to_owned();
    upper_solve_lt(&l, &mut phi); // Lᵀ Φ = U
    Ok((values, phi))
}

/// `first[i]`: the first column with a nonzero in row `i` of the lower-triangular `L` (the
/// Cholesky factor of a banded matrix is banded: a tridiagonal mass matrix gives a bidiagonal
/// `L`, and the solves below cost `O(n²)` instead of `O(n³)`).
fn row_starts(l: &Mat<f64>) -> Vec<usize> {
    (0..l.nrows())
        .map(|i| (0..i).find(|&k| l[(i, k)] != 0.0).unwrap_or(i))
        .collect()
}

/// solves `L X = B` in place for lower-triangular `L` (columns of `B` independent).
fn lower_solve(l: &Mat<f64>, b: &mut Mat<f64>) {
    let n = l.nrows();
    let first = row_starts(l);
    for c in 0..b.ncols() {
        for i in 0..n {
            let mut s = b[(i, c)];
            for k in first[i]..i {
                s -= l[(i, k)] * b[(k, c)];
            }
            b[(i, c)] = s / l[(i, i)];
        }
    }
}

/// solves `Lᵀ X = B` in place for lower-triangular `L`.
fn upper_solve_lt(l: &Mat<f64>, b: &mut Mat<f64>) {
    let n = l.nrows();
    let first = row_starts(l);
    // column i of Lᵀ (row i of L) is nonzero on first[i]..=i: row k of Lᵀ is nonzero from k to
    // last[k] = max { i : first[i] <= k }.
    let mut last: Vec<usize> = (0..n).collect();
    for (i, &f) in first.iter().enumerate() {
        for lk in last.iter_mut().take(i).skip(f) {
            *lk = (*lk).max(i);
        }
    }
    for c in 0..b.ncols() {
        for i in (0..n).rev() {
            let mut s = b[(i, c)];
            for k in i + 1..=last[i] {
                s -= l[(k, i)] * b[(k, c)];
            }
            b[(i, c)] = s / l[(i, i)];
        }
    }
}

/// inverse of a dense symmetric positive definite matrix (faer cholesky), row-major.
pub fn spd_inverse(a: &[f64], n: usize) -> Result<Vec<f64>> {
    let m = Mat::from_fn(n, n, |i, j| 0.5 * (a[i * n + j] + a[j * n + i]));
    let llt = m
        .llt(Side::Lower)
        .map_err(|e| DrillError::Numerical(format!("cholesky of a reduced matrix: {e:?}")))?;
    let inv = llt.inverse();
    let mut out = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            out[i * n + j] = 0.5 * (inv[(i, j)] + inv[(j, i)]);
        }
    }
    Ok(out)
}

/// `Σ a_i b_i` with four independent partial sums (vectorisable, fixed summation order).
#[inline(always)]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; 4];
    let ca = a.chunks_exact(4);
    let cb = b.chunks_exact(4);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        acc[0] += x[0] * y[0];
        acc[1] += x[1] * y[1];
        acc[2] += x[2] * y[2];
        acc[3] += x[3] * y[3];
    }
    let mut tail = 0.0;
    for (x, y) in ra.iter().zip(rb) {
        tail += x * y;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// [`dot`] of a row of coefficients and a vector of lanes (the same sums, lane by lane).
#[inline(always)]
pub fn dot_of<R: Real>(a: &[f64], b: &[R]) -> R {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [R::splat(0.0); 4];
    let ca = a.chunks_exact(4);
    let cb = b.chunks_exact(4);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..4 {
            acc[k] = acc[k] + R::splat(x[k]) * y[k];
        }
    }
    let mut tail = R::splat(0.0);
    for (x, y) in ra.iter().zip(rb) {
        tail = tail + R::splat(*x) * *y;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tridiagonal_solve_inverts_mul() {
        let n = 7;
        let mut a = TriSym::zeros(n);
        for i in 0..n - 1 {
            a.add_element(i, 2.0 + i as f64, -1.0, 2.0);
        }
        let x: Vec<f64> = (0..n).map(|i| (i as f64).sin() + 0.3).collect();
        let mut b = vec![0.0; n];
        a.mul(&x, &mut b);
        a.factor().unwrap().solve_in_place(&mut b);
        for i in 0..n {
            assert!((b[i] - x[i]).abs() < 1e-12 * n as f64);
        }
    }

    #[test]
    fn generalized_eigen_is_mass_normalised() {
        let n = 6;
        let mut k = TriSym::zeros(n);
        let mut m = TriSym::zeros(n);
        for i in 0..n - 1 {
            k.add_element(i, 1.0, -1.0, 1.0);
            m.add_element(i, 2.0 / 6.0, 1.0 / 6.0, 2.0 / 6.0);
        }
        let (lam, phi) = generalized_eigen(&k.to_dense(), &m.to_dense()).unwrap();
        let md = m.to_dense();
        let kd = k.to_dense();
        let mm = phi.transpose() * &md * &phi;
        let kk = phi.transpose() * &kd * &phi;
        for i in 0..n {
            for j in 0..n {
                let id = if i == j { 1.0 } else { 0.0 };
                assert!((mm[(i, j)] - id).abs() < 1e-10);
                let kl = if i == j { lam[i] } else { 0.0 };
                assert!((kk[(i, j)] - kl).abs() < 1e-10);
            }
        }
        assert!(lam[0].abs() < 1e-10, "free-free bar has a rigid mode");
    }
}
