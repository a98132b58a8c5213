//! the block form of a step map near one whose form is known: a realization of the random
//! reduced model (dispersions of the order of `1e-3`) near the mean model, without a dense
//! eigendecomposition.
//!
//! with `T₀ Q₀ = Q₀ B₀` ([`MapForm`]), `W = Q₀⁻¹ T Q₀` is block diagonal up to a small
//! coupling (for a Newmark step map, `W = W₀ + (Q₀⁻¹ E)(X Q₀)` from the change `X` of the
//! map's lower half: [`MapForm::newmark`]). in three steps, each a change of basis that is
//! checked at the end:
//! 1. each diagonal `2 × 2` block of `W` is brought to its canonical form `C_i` (`[[a, b],
//!    [-b, a]]` for the pair `a ± i b`, `diag(λ_1, λ_2)` for two real eigenvalues);
//! 2. blocks coupled by more than [`CLUSTER_COUPLING`] times the distance of their
//!    eigenvalues (nearly equal frequencies of an axial and a torsional mode) form a cluster,
//!    put in block form together ([`block_diagonalise`] of its small matrix);
//! 3. with `W = C + F` (`C` block diagonal), `W (I + P) = (I + P) D` for `P` without diagonal
//!    blocks and `D` block diagonal is the fixed point
//!    `C_i P_ij - P_ij C_j = -F_ij - (F P)_ij + P_ij Δ_j` (`i ≠ j`),
//!    `D_j = C_j + Δ_j`, `Δ_j = F_jj + (F P)_jj`: one product `F P` per iteration and a
//!    `2 × 2` Sylvester equation per pair of blocks. it converges linearly (at 30 + 60 modes
//!    and the presets' dispersions, `|P| ≈ 5e-3` and about 9 iterations to a change of
//!    [`STOP`]: a factor of about 1000 every two). column block `j` of `F P`, and so of the
//!    next `P` and `Δ_j`, depends on column block `j` of `P` alone: each column block is its
//!    own fixed point and stops at its own change of [`STOP`], and the product is taken over
//!    the column blocks still moving (at 30 + 60 modes, two thirds of them stop after 5
//!    iterations: about 5.4 products instead of 8).
//!
//! then `Q = Q₀ S V (I + P)` and `B = diag(D_j)`, checked as a dense form is (`Q⁻¹ Q = I` on
//! a probe, `Q⁻¹ T Q = B`; [`checked_lu`]: the LU factors of `Q`, no inverse). a map too far from the reference (large clusters, no convergence) is an
//! error: the caller then takes [`block_diagonalise`] of the map itself.

// the blocks are indexed by position in several arrays at once: explicit indices read best.
#![allow(clippy::needless_range_loop)]

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, Par};

use super::block_form::{block_diagonalise, checked_lu, BlockForm};
use crate::error::{DrillError, Result};

/// blocks coupled more than this (`max |W_ij| / gap_ij`) are put in block form together.
pub const CLUSTER_COUPLING: f64 = 0.01;
/// the largest cluster, in blocks.
pub const CLUSTER_MAX: usize = 16;
/// the iterations of the fixed point and its stop: the largest change of a column block of
/// `P`. the next change is 10 to 100 times smaller, so `P` is then within about 1e-14 of the
/// fixed point and `Q⁻¹ T Q` within about that of `B` (relative): below the round-off that
/// the spectral step already has in `x` (`cond(Q) ε`, 1e-13 to 1e-12 here). at 30 + 60
/// modes 9 iterations instead of the 11 to a change of 1e-15.
pub const ITERATIONS: usize = 40;
pub const STOP: f64 = 1e-13;
/// the largest `|P_ij|` accepted (`I + P` well conditioned).
const P_MAX: f64 = 0.5;

/// a step map and its block form: the reference of the maps near it.
#[derive(Debug, Clone)]
pub struct MapForm {
    /// `T₀`, row-major `m × m`.
    pub t: Vec<f64>,
    pub form: BlockForm,
    /// `Q₀⁻¹`, row-major.
    pub qinv: Vec<f64>,
    /// `W₀ = Q₀⁻¹ T₀ Q₀`, column-major.
    pub w: Vec<f64>,
    /// for a Newmark step map, `(Δt, Q₀⁻¹ E)` with `E = [Δt I; I]` (row-major `m × m/2`):
    /// see [`MapForm::newmark`].
    pub lift: Option<(f64, Vec<f64>)>,
}

impl MapForm {
    /// `t` (row-major `m × m`) with its block form ([`block_diagonalise`]).
    pub fn new(t: Vec<f64>, m: usize) -> Result<Self> {
        use faer::MatRef;
        let form = block_diagonalise(&t, m)?;
        let qinv = form.inverse();
        let (q0, q0inv) = (
            MatRef::from_row_major_slice(&form.q, m, m),
            MatRef::from_row_major_slice(&qinv, m, m),
        );
        let w0 = q0inv * MatRef::from_row_major_slice(&t, m, m) * q0;
        let w = (0..m * m).map(|k| w0[(k % m, k / m)]).collect();
        Ok(Self {
            t,
            form,
            qinv,
            w,
            lift: None,
        })
    }

    /// a Newmark step map `T₀ = (Φ - E₁ A₀) Π` ([`super::spectral::SpectralStepper::step_map`],
    /// `E₁ = [Δt² I; Δt I]`, `Π` the constraint's projection) with its block form: a map `T`
    /// of the same step and constraint differs from it by `E X` (`E = [Δt I; I]`, `X` the
    /// change of its lower half), so `Q₀⁻¹ T Q₀ = W₀ + (Q₀⁻¹ E)(X Q₀)`: one product of
    /// `m × m/2` by `m/2 × m` matrices twice instead of two `m × m` products.
    pub fn newmark(t: Vec<f64>, m: usize, dt: f64) -> Result<Self> {
        let mut form = Self::new(t, m)?;
        let n = m / 2;
        let y = (0..m * n)
            .map(|k| {
                let (i, j) = (k / n, k % n);
                dt * form.qinv[i * m + j] + form.qinv[i * m + n + j]
            })
            .collect();
        form.lift = (m.is_multiple_of(2) && dt.is_finite()).then_some((dt, y));
        Ok(form)
    }
}

/// the canonical form of a `2 × 2` block: `[[a, b], [-b, a]]` (eigenvalues `a ± i b`,
/// `b ≠ 0`) or `diag(l1, l2)`.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Canon {
    Pair { a: f64, b: f64 },
    Reals { l1: f64, l2: f64 },
}

impl Canon {
    /// of a block `[b11, b12, b21, b22]` of a [`BlockForm`].
    fn of_block(b: [f64; 4]) -> Self {
        if b[1] != 0.0 {
            Canon::Pair { a: b[0], b: b[1] }
        } else {
            Canon::Reals { l1: b[0], l2: b[3] }
        }
    }

    fn block(self) -> [f64; 4] {
        match self {
            Canon::Pair { a, b } => [a, b, -b, a],
            Canon::Reals { l1, l2 } => [l1, 0.0, 0.0, l2],
        }
    }

    /// the eigenvalues `(re, im)`.
    fn eigenvalues(self) -> [(f64, f64); 2] {
        match self {
            Canon::Pair { a, b } => [(a, b), (a, -b)],
            Canon::Reals { l1, l2 } => [(l1, 0.0), (l2, 0.0)],
        }
    }
}

/// `S` (row-major) with `S⁻¹ D S` canonical, the canonical form, and `S⁻¹`; `None` when `S`
/// would be ill-conditioned (a nearly defective block).
#[inline(always)]
pub(crate) fn canonical(d: [f64; 4]) -> Option<([f64; 4], Canon, [f64; 4])> {
    let [w00, w01, w10, w11] = d;
    let mean = 0.5 * (w00 + w11);
    let hd = 0.5 * (w00 - w11);
    let disc = hd * hd + w01 * w10;
    let (s, c) = if disc < 0.0 {
        // λ = mean + i b with b = sign(w01) sqrt(-disc): the eigenvector (1, (λ - w00) / w01)
        // gives the columns (Re v, Im v) and S⁻¹ D S = [[mean, b], [-b, mean]].
        if w01 == 0.0 {
            return None;
        }
        let b = w01.signum() * (-disc).sqrt();
        ([1.0, 0.0, -hd / w01, b / w01], Canon::Pair { a: mean, b })
    } else if w01 == 0.0 && w10 == 0.0 {
        ([1.0, 0.0, 0.0, 1.0], Canon::Reals { l1: w00, l2: w11 })
    } else {
        // l1 the eigenvalue nearer w00, eigenvectors (1, w10 / (l1 - w11)) and
        // (w01 / (l2 - w00), 1), with l1 - w11 = -(l2 - w00) = hd + sign(hd) r.
        let r = disc.sqrt();
        let sg = if hd >= 0.0 { 1.0 } else { -1.0 };
        let den = hd + sg * r;
        if den == 0.0 {
            return None;
        }
        (
            [1.0, -w01 / den, w10 / den, 1.0],
            Canon::Reals {
                l1: mean + sg * r,
                l2: mean - sg * r,
            },
        )
    };
    let det = s[0] * s[3] - s[1] * s[2];
    let sinv = [s[3] / det, -s[1] / det, -s[2] / det, s[0] / det];
    let size = |a: [f64; 4]| (a[0].abs() + a[1].abs()).max(a[2].abs() + a[3].abs());
    let cond = size(s) * size(sinv);
    (cond.is_finite() && cond <= 1e4).then_some((s, c, sinv))
}

/// the `2 × 2` product `x y` (row-major).
#[inline(always)]
pub(crate) fn mul2(x: [f64; 4], y: [f64; 4]) -> [f64; 4] {
    [
        x[0] * y[0] + x[1] * y[2],
        x[0] * y[1] + x[1] * y[3],
        x[2] * y[0] + x[3] * y[2],
        x[2] * y[1] + x[3] * y[3],
    ]
}

/// columns `idx` of `a` (column-major, `m` rows) times `s` (`k × k` row-major, `k =
/// idx.len()`).
#[inline(always)]
fn right(a: &mut [f64], m: usize, idx: &[usize], s: &[f64]) {
    let k = idx.len();
    let old: Vec<f64> = idx.iter().flat_map(|&c| col(a, m, c).to_vec()).collect();
    for (c, &j) in idx.iter().enumerate() {
        let out = &mut a[j * m..(j + 1) * m];
        out.iter_mut().for_each(|x| *x = 0.0);
        for l in 0..k {
            let w = s[l * k + c];
            for (o, x) in out.iter_mut().zip(&old[l * m..(l + 1) * m]) {
                *o += x * w;
            }
        }
    }
}

/// rows `idx` of `a` (column-major, `m` rows) replaced by `s` times them.
#[inline(always)]
fn left(a: &mut [f64], m: usize, idx: &[usize], s: &[f64]) {
    let k = idx.len();
    let mut old = vec![0.0; k];
    for column in a.chunks_exact_mut(m) {
        for (o, &r) in old.iter_mut().zip(idx) {
            *o = column[r];
        }
        for (r, &row) in idx.iter().enumerate() {
            column[row] = (0..k).map(|l| s[r * k + l] * old[l]).sum();
        }
    }
}

/// the solution `P` of `C_i P - P C_j = R` (`2 × 2`, row-major).
#[derive(Debug, Clone, Copy)]
enum Sylvester {
    /// both blocks pairs: `P = x I + y J + u K_1 + v K_2` (`J = [[0, 1], [-1, 0]]`, `K_1 =
    /// diag(1, -1)`, `K_2 = [[0, 1], [1, 0]]`) with `x + i y = (x_R + i y_R) / (Δa + i Δb)`
    /// and `u + i v = (u_R + i v_R) / (Δa - i Σb)`: the reciprocals `[re₊, im₊, re₋, im₋]`.
    Pairs([f64; 4]),
    /// the Kronecker system `(C_i ⊗ I - I ⊗ C_jᵀ) vec P = vec R`.
    General([f64; 16]),
}

impl Sylvester {
    /// of the blocks `ci`, `cj` (their distance is [`gap`]).
    #[inline(always)]
    fn new(ci: Canon, cj: Canon) -> Self {
        if let (Canon::Pair { a: ai, b: bi }, Canon::Pair { a: aj, b: bj }) = (ci, cj) {
            let (da, db, sb) = (ai - aj, bi - bj, bi + bj);
            let (np, nm) = (da * da + db * db, da * da + sb * sb);
            return Sylvester::Pairs([da / np, -db / np, da / nm, sb / nm]);
        }
        let (x, y) = (ci.block(), cj.block());
        let mut k = [0.0; 16];
        // vec P = [p00, p01, p10, p11]: (C_i P)_rc = Σ_l x_rl p_lc, (P C_j)_rc = Σ_l p_rl y_lc.
        for r in 0..2 {
            for c in 0..2 {
                for l in 0..2 {
                    k[(2 * r + c) * 4 + 2 * l + c] += x[2 * r + l];
                    k[(2 * r + c) * 4 + 2 * r + l] -= y[2 * l + c];
                }
            }
        }
        Sylvester::General(k)
    }

    #[inline(always)]
    fn solve(&self, r: [f64; 4]) -> [f64; 4] {
        match self {
            Sylvester::Pairs([pr, pi, mr, mi]) => {
                let (xr, yr) = (0.5 * (r[0] + r[3]), 0.5 * (r[1] - r[2]));
                let (ur, vr) = (0.5 * (r[0] - r[3]), 0.5 * (r[1] + r[2]));
                let (x, y) = (xr * pr - yr * pi, xr * pi + yr * pr);
                let (u, v) = (ur * mr - vr * mi, ur * mi + vr * mr);
                [x + u, y + v, v - y, x - u]
            }
            Sylvester::General(k) => solve4(*k, r),
        }
    }
}

/// `K x = r` (`4 × 4`, Gaussian elimination with partial pivoting; NaN when singular).
#[inline(always)]
fn solve4(mut k: [f64; 16], mut r: [f64; 4]) -> [f64; 4] {
    for c in 0..4 {
        let p = (c..4)
            .max_by(|&a, &b| k[a * 4 + c].abs().total_cmp(&k[b * 4 + c].abs()))
            .expect("rows left");
        if p != c {
            for j in 0..4 {
                k.swap(c * 4 + j, p * 4 + j);
            }
            r.swap(c, p);
        }
        let d = k[c * 4 + c];
        for i in c + 1..4 {
            let f = k[i * 4 + c] / d;
            for j in c..4 {
                k[i * 4 + j] -= f * k[c * 4 + j];
            }
            r[i] -= f * r[c];
        }
    }
    let mut x = [0.0; 4];
    for c in (0..4).rev() {
        let s: f64 = (c + 1..4).map(|j| k[c * 4 + j] * x[j]).sum();
        x[c] = (r[c] - s) / k[c * 4 + c];
    }
    x
}

/// `max |y - x|` and `max |y|` (NaN when `y` is not finite), eight lanes at a time.
#[inline(always)]
fn changes(x: &[f64], y: &[f64]) -> (f64, f64) {
    let (mut change, mut largest, mut sum) = ([0.0f64; 8], [0.0f64; 8], [0.0f64; 8]);
    // `if x > m { x } else { m }`, not `f64::max`: one vector max (a NaN is the sum's to
    // find), where `max` adds the handling of a NaN to every element.
    let larger = |m: f64, x: f64| if x > m { x } else { m };
    let ((xs, x_rest), (ys, y_rest)) = (x.as_chunks::<8>(), y.as_chunks::<8>());
    for (a, b) in xs.iter().zip(ys) {
        for k in 0..8 {
            change[k] = larger(change[k], (b[k] - a[k]).abs());
            largest[k] = larger(largest[k], b[k].abs());
            sum[k] += b[k];
        }
    }
    for (a, b) in x_rest.iter().zip(y_rest) {
        change[0] = larger(change[0], (b - a).abs());
        largest[0] = larger(largest[0], b.abs());
        sum[0] += b;
    }
    let finite = sum.iter().sum::<f64>().is_finite();
    let max = |v: [f64; 8]| v.into_iter().fold(0.0, f64::max);
    if finite {
        (max(change), max(largest))
    } else {
        (f64::NAN, f64::NAN)
    }
}

/// the change `X` of the lower half of a Newmark step map (row-major `m/2 × m`), when its
/// upper half changed by `Δt X` to round-off (`max |ΔT_upper - Δt X| ≤ LIFT_TOLERANCE max |T|`);
/// `None` otherwise (another step or constraint), then `W` is taken in full.
#[inline(always)]
fn lower_change(t: &[f64], t0: &[f64], m: usize, dt: f64) -> Option<Vec<f64>> {
    let n = m / 2;
    let (upper, lower) = t.split_at(n * m);
    let (upper0, lower0) = t0.split_at(n * m);
    let x: Vec<f64> = lower.iter().zip(lower0).map(|(a, b)| a - b).collect();
    let (mut off, mut size) = (0.0f64, 0.0f64);
    for ((a, b), d) in upper.iter().zip(upper0).zip(&x) {
        off = off.max((a - b - dt * d).abs());
        size = size.max(a.abs());
    }
    (off <= LIFT_TOLERANCE * size).then_some(x)
}

/// see [`lower_change`]: a few units of round-off.
const LIFT_TOLERANCE: f64 = 64.0 * f64::EPSILON;

fn far(why: String) -> DrillError {
    DrillError::Numerical(format!("the step map is too far from its reference: {why}"))
}

/// the distance of the eigenvalues of two canonical blocks (for two pairs, that of the
/// denominators of [`Sylvester::Pairs`]).
#[inline(always)]
fn gap(ci: Canon, cj: Canon) -> f64 {
    if let (Canon::Pair { a: ai, b: bi }, Canon::Pair { a: aj, b: bj }) = (ci, cj) {
        let da = ai - aj;
        return (da * da + (bi - bj).powi(2).min((bi + bj).powi(2))).sqrt();
    }
    ci.eigenvalues()
        .iter()
        .flat_map(|p| cj.eigenvalues().map(|q| (p.0 - q.0).hypot(p.1 - q.1)))
        .fold(f64::INFINITY, f64::min)
}

/// the rows of a column `v` (even length) in pairs: row block `i` is `[v[2i], v[2i + 1]]`.
#[inline(always)]
fn row_pairs(v: &[f64]) -> &[[f64; 2]] {
    v.as_chunks::<2>().0
}

/// column `c` of a column-major matrix of `m` rows.
#[inline(always)]
fn col(a: &[f64], m: usize, c: usize) -> &[f64] {
    &a[c * m..(c + 1) * m]
}

/// block `(i, j)` (row-major `2 × 2`) of a column-major matrix of `m` rows.
#[inline(always)]
fn block(a: &[f64], m: usize, i: usize, j: usize) -> [f64; 4] {
    let (c0, c1) = (col(a, m, 2 * j), col(a, m, 2 * j + 1));
    [c0[2 * i], c1[2 * i], c0[2 * i + 1], c1[2 * i + 1]]
}

/// `W = Q₀⁻¹ T Q₀` (column-major) for the reference `near` (`T₀ Q₀ = Q₀ B₀`): from the change
/// of the lower half of a Newmark map when `near` is one ([`MapForm::newmark`],
/// [`lower_change`]), two `m × m` products otherwise.
#[inline(always)]
fn in_reference_basis(t: &[f64], m: usize, near: &MapForm) -> Vec<f64> {
    use faer::{MatMut, MatRef};
    let q0 = MatRef::from_row_major_slice(&near.form.q, m, m);
    let lifted = near
        .lift
        .as_ref()
        .and_then(|(dt, y)| lower_change(t, &near.t, m, *dt).map(|x| (x, y)));
    if let Some((x, y)) = lifted {
        // W₀ + (Q₀⁻¹ E)(X Q₀).
        let n = m / 2;
        let mut xq = vec![0.0; n * m];
        let mut w = near.w.clone();
        matmul(
            MatMut::from_column_major_slice_mut(&mut xq, n, m),
            Accum::Replace,
            MatRef::from_row_major_slice(&x, n, m),
            q0,
            1.0,
            Par::Seq,
        );
        matmul(
            MatMut::from_column_major_slice_mut(&mut w, m, m),
            Accum::Add,
            MatRef::from_row_major_slice(y, m, n),
            MatRef::from_column_major_slice(&xq, n, m),
            1.0,
            Par::Seq,
        );
        return w;
    }
    let mut tq = vec![0.0; m * m];
    let mut w = vec![0.0; m * m];
    matmul(
        MatMut::from_column_major_slice_mut(&mut tq, m, m),
        Accum::Replace,
        MatRef::from_row_major_slice(t, m, m),
        q0,
        1.0,
        Par::Seq,
    );
    matmul(
        MatMut::from_column_major_slice_mut(&mut w, m, m),
        Accum::Replace,
        MatRef::from_row_major_slice(&near.qinv, m, m),
        MatRef::from_column_major_slice(&tq, m, m),
        1.0,
        Par::Seq,
    );
    w
}

/// the block form of `t` (row-major `m × m`) from that of the nearby map `near`; an error
/// when it cannot be reached this way (then [`block_diagonalise`] of `t`).
#[inline(always)]
pub fn block_diagonalise_near(t: &[f64], m: usize, near: &MapForm) -> Result<BlockForm> {
    use faer::{MatMut, MatRef};
    if t == near.t.as_slice() {
        return Ok(near.form.clone());
    }
    if !m.is_multiple_of(2) || near.t.len() != m * m || near.form.blocks.len() != m / 2 {
        return Err(far("not of the reference's size".into()));
    }
    let nb = m / 2;
    let tm = MatRef::from_row_major_slice(t, m, m);
    // W = Q₀⁻¹ T Q₀ and the basis Q₀, column-major from here on.
    let mut w = in_reference_basis(t, m, near);
    let mut basis = vec![0.0; m * m];
    for c in 0..m {
        for (r, x) in basis[c * m..(c + 1) * m].iter_mut().enumerate() {
            *x = near.form.q[r * m + c];
        }
    }

    // 1. canonical diagonal blocks: W ← S⁻¹ W S, basis ← basis S (S block diagonal).
    let mut canon = Vec::with_capacity(nb);
    let mut s = Vec::with_capacity(nb);
    let mut sinv = Vec::with_capacity(nb);
    for i in 0..nb {
        let (si, c, si_inv) =
            canonical(block(&w, m, i, i)).ok_or_else(|| far(format!("block {i} is defective")))?;
        canon.push(c);
        s.push(si);
        sinv.push(si_inv);
    }
    for j in 0..nb {
        let (c0, rest) = w[2 * j * m..(2 * j + 2) * m].split_at_mut(m);
        for i in 0..nb {
            let (r0, r1) = (2 * i, 2 * i + 1);
            let x = mul2(mul2(sinv[i], [c0[r0], rest[r0], c0[r1], rest[r1]]), s[j]);
            (c0[r0], rest[r0], c0[r1], rest[r1]) = (x[0], x[1], x[2], x[3]);
        }
        let (b0, b1) = basis[2 * j * m..(2 * j + 2) * m].split_at_mut(m);
        let sj = s[j];
        for (x, y) in b0.iter_mut().zip(b1.iter_mut()) {
            (*x, *y) = (*x * sj[0] + *y * sj[2], *x * sj[1] + *y * sj[3]);
        }
    }

    // 2. clusters of strongly coupled blocks (union-find), each put in block form.
    let mut root: Vec<usize> = (0..nb).collect();
    fn find(root: &mut [usize], mut x: usize) -> usize {
        while root[x] != x {
            root[x] = root[root[x]];
            x = root[x];
        }
        x
    }
    for j in 0..nb {
        for i in (0..nb).filter(|&i| i != j) {
            let coupling = block(&w, m, i, j)
                .iter()
                .fold(0.0f64, |a, x| a.max(x.abs()));
            // (a NaN coupling or gap joins them too.)
            let weak = coupling <= CLUSTER_COUPLING * gap(canon[i], canon[j]);
            if !weak {
                let (ri, rj) = (find(&mut root, i), find(&mut root, j));
                root[ri] = rj;
            }
        }
    }
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); nb];
    for i in 0..nb {
        let r = find(&mut root, i);
        members[r].push(i);
    }
    for cluster in members.iter().filter(|c| c.len() > 1) {
        if cluster.len() > CLUSTER_MAX {
            return Err(far(format!(
                "{} blocks coupled together (at most {CLUSTER_MAX})",
                cluster.len()
            )));
        }
        let idx: Vec<usize> = cluster.iter().flat_map(|&b| [2 * b, 2 * b + 1]).collect();
        let k = idx.len();
        let sub: Vec<f64> = (0..k * k).map(|p| w[idx[p % k] * m + idx[p / k]]).collect();
        let f = block_diagonalise(&sub, k)?;
        left(&mut w, m, &idx, &f.inverse());
        right(&mut w, m, &idx, &f.q);
        right(&mut basis, m, &idx, &f.q);
        for (slot, b) in cluster.iter().zip(&f.blocks) {
            canon[*slot] = Canon::of_block(*b);
        }
    }

    // 3. the fixed point for P, with F = W - C.
    let mut f = w;
    for (i, c) in canon.iter().enumerate() {
        let cb = c.block();
        let (r0, r1) = (2 * i, 2 * i + 1);
        f[r0 * m + r0] -= cb[0];
        f[r1 * m + r0] -= cb[1];
        f[r0 * m + r1] -= cb[2];
        f[r1 * m + r1] -= cb[3];
    }
    let pair: Vec<bool> = canon
        .iter()
        .map(|c| matches!(c, Canon::Pair { .. }))
        .collect();
    // the reciprocals of the pairs of pairs (column block j, row block i at j nb + i).
    let recip: Vec<[f64; 4]> = (0..nb * nb)
        .map(|q| match Sylvester::new(canon[q % nb], canon[q / nb]) {
            Sylvester::Pairs(r) => r,
            Sylvester::General(_) => [f64::NAN; 4],
        })
        .collect();
    // P, column-major. its column blocks are independent fixed points (column block j of
    // F P and Δ_j depend on column block j of P only), so each stops at its own change of
    // STOP: the product F P is taken over the column blocks still moving (`active`,
    // gathered into `pa`), fewer and fewer in the last iterations.
    let mut p = vec![0.0; m * m];
    let mut active: Vec<usize> = (0..nb).collect();
    let mut pa = vec![0.0; m * m];
    let mut fpa = vec![0.0; m * m];
    let mut column = vec![0.0; 2 * m];
    for iteration in 0..ITERATIONS {
        let k = active.len();
        if iteration > 0 {
            for (a, &j) in active.iter().enumerate() {
                pa[2 * a * m..(2 * a + 2) * m].copy_from_slice(&p[2 * j * m..(2 * j + 2) * m]);
            }
            matmul(
                MatMut::from_column_major_slice_mut(&mut fpa[..2 * k * m], m, 2 * k),
                Accum::Replace,
                MatRef::from_column_major_slice(&f, m, m),
                MatRef::from_column_major_slice(&pa[..2 * k * m], m, 2 * k),
                1.0,
                Par::Seq,
            );
        }
        let mut still = 0;
        for a in 0..k {
            let j = active[a];
            let (c0, c1) = (2 * j, 2 * j + 1);
            let (f0, f1) = (col(&f, m, c0), col(&f, m, c1));
            let (g0, g1) = (col(&fpa, m, 2 * a), col(&fpa, m, 2 * a + 1));
            let (p0, p1) = (col(&p, m, c0), col(&p, m, c1));
            let (n0, n1) = column.split_at_mut(m);
            // Δ_j = F_jj + (F P)_jj (row-major).
            let delta = [
                f0[c0] + g0[c0],
                f1[c0] + g1[c0],
                f0[c1] + g0[c1],
                f1[c1] + g1[c1],
            ];
            // row block i of the two columns of each, as pairs of rows (no bounds checks); the
            // zip is as long as its shortest part, so every part has the nb blocks.
            debug_assert!(canon.len() == nb && pair.len() == nb && recip.len() == nb * nb);
            let (n0, n1) = (n0.as_chunks_mut::<2>().0, n1.as_chunks_mut::<2>().0);
            let rows = (row_pairs(p0).iter().zip(row_pairs(p1)))
                .zip(row_pairs(f0).iter().zip(row_pairs(f1)))
                .zip(row_pairs(g0).iter().zip(row_pairs(g1)))
                .zip(n0.iter_mut().zip(n1.iter_mut()))
                .zip(canon.iter().zip(&pair))
                .zip(&recip[j * nb..(j + 1) * nb]);
            for (i, row) in rows.enumerate() {
                let ((((((p0i, p1i), (f0i, f1i)), (g0i, g1i)), (n0i, n1i)), (ci, pi)), rec) = row;
                if i == j {
                    (*n0i, *n1i) = ([0.0; 2], [0.0; 2]);
                    continue;
                }
                let pd = mul2([p0i[0], p1i[0], p0i[1], p1i[1]], delta);
                let r = [
                    -f0i[0] - g0i[0] + pd[0],
                    -f1i[0] - g1i[0] + pd[1],
                    -f0i[1] - g0i[1] + pd[2],
                    -f1i[1] - g1i[1] + pd[3],
                ];
                let x = if *pi && pair[j] {
                    Sylvester::Pairs(*rec).solve(r)
                } else {
                    Sylvester::new(*ci, canon[j]).solve(r)
                };
                (*n0i, *n1i) = ([x[0], x[2]], [x[1], x[3]]);
            }
            let pj = &mut p[2 * j * m..(2 * j + 2) * m];
            let (change, largest) = changes(pj, &column);
            pj.copy_from_slice(&column);
            if !(change.is_finite() && largest <= P_MAX) {
                return Err(far(format!(
                    "|P| = {largest:e}, change {change:e} (column block {j})"
                )));
            }
            if change > STOP {
                active[still] = j;
                still += 1;
            }
        }
        active.truncate(still);
        if active.is_empty() {
            break;
        }
    }
    if !active.is_empty() {
        return Err(far(format!(
            "no convergence in {ITERATIONS} iterations ({} column blocks moving)",
            active.len()
        )));
    }
    // D_j = C_j + F_jj + (F P)_jj with the final P (the diagonal blocks of F P only).
    let blocks: Vec<[f64; 4]> = (0..nb)
        .map(|j| {
            let cb = canon[j].block();
            let fjj = block(&f, m, j, j);
            let mut d: [f64; 4] = std::array::from_fn(|k| cb[k] + fjj[k]);
            for r in 0..2 {
                for c in 0..2 {
                    let pc = col(&p, m, 2 * j + c);
                    d[2 * r + c] += (0..m).map(|l| f[l * m + 2 * j + r] * pc[l]).sum::<f64>();
                }
            }
            d
        })
        .collect();
    // Q = basis (I + P).
    let mut q = Mat::<f64>::from_fn(m, m, |i, j| basis[j * m + i]);
    matmul(
        q.as_mut(),
        Accum::Add,
        MatRef::from_column_major_slice(&basis, m, m),
        MatRef::from_column_major_slice(&p, m, m),
        1.0,
        Par::Seq,
    );
    checked_lu(tm, q, blocks)
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::linalg::solvers::DenseSolveCore;

    /// `p d p⁻¹` for a block diagonal `d` of the given blocks and a basis `p` (row-major).
    fn similar(blocks: &[[f64; 4]], p: &Mat<f64>) -> Vec<f64> {
        let m = 2 * blocks.len();
        let d = Mat::<f64>::from_fn(m, m, |i, j| {
            if i / 2 == j / 2 {
                blocks[i / 2][2 * (i % 2) + j % 2]
            } else {
                0.0
            }
        });
        let t = p * &d * p.partial_piv_lu().inverse();
        (0..m * m).map(|k| t[(k / m, k % m)]).collect()
    }

    #[test]
    fn canonical_blocks_of_pairs_and_reals() {
        for d in [
            [0.9, 0.3, -0.31, 0.88],
            [0.9, -0.3, 0.28, 0.91],
            [0.5, 0.01, 0.02, -0.2],
            [0.5, 0.0, 0.0, -0.2],
        ] {
            let (s, c, sinv) = canonical(d).unwrap();
            let back = mul2(mul2(sinv, d), s);
            for (x, y) in back.iter().zip(c.block()) {
                assert!((x - y).abs() < 1e-14, "{d:?}: {back:?} vs {:?}", c.block());
            }
        }
        // a Jordan block has no well-conditioned canonical basis.
        assert!(canonical([1.0, 1.0, 0.0, 1.0]).is_none());
    }

    #[test]
    fn sylvester_solutions_solve_the_block_equation() {
        let blocks = [
            Canon::Pair { a: 0.9, b: 0.2 },
            Canon::Pair { a: 0.8, b: -0.25 },
            Canon::Reals { l1: 0.5, l2: -0.1 },
        ];
        let r = [0.3, -0.7, 1.1, 0.2];
        for (i, ci) in blocks.iter().copied().enumerate() {
            // (a block with itself: a singular equation, never solved.)
            for (_, cj) in blocks.iter().copied().enumerate().filter(|(j, _)| *j != i) {
                let s = Sylvester::new(ci, cj);
                let x = s.solve(r);
                let (a, b) = (mul2(ci.block(), x), mul2(x, cj.block()));
                for k in 0..4 {
                    assert!((a[k] - b[k] - r[k]).abs() < 1e-12, "{ci:?} {cj:?}");
                }
            }
        }
    }

    /// the eigenvalues of the blocks of `form` are those of the map `t` (faer's, on `t`
    /// itself), to 1e-12.
    fn assert_same_spectrum(form: &BlockForm, t: &[f64], m: usize) {
        let dense = block_diagonalise(t, m).unwrap();
        let spectrum = |blocks: &[[f64; 4]]| {
            let mut e: Vec<(f64, f64)> = blocks
                .iter()
                .flat_map(|b| {
                    let (_, c, _) = canonical(*b).unwrap();
                    c.eigenvalues()
                })
                .collect();
            e.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.total_cmp(&y.1)));
            e
        };
        let (a, b) = (spectrum(&form.blocks), spectrum(&dense.blocks));
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(b) {
            assert!(
                (x.0 - y.0).abs() < 1e-12 && (x.1 - y.1).abs() < 1e-12,
                "{x:?} {y:?}"
            );
        }
    }

    /// `nb` damped rotations `r_k e^{±iθ_k}`, `θ_k = angle(k, 0.05 + 0.04 k)`.
    fn damped_rotations(nb: usize, angle: impl Fn(usize, f64) -> f64) -> Vec<[f64; 4]> {
        (0..nb)
            .map(|k| {
                let (r, th) = (0.99 - 0.01 * k as f64, angle(k, 0.05 + 0.04 * k as f64));
                [r * th.cos(), r * th.sin(), -r * th.sin(), r * th.cos()]
            })
            .collect()
    }

    /// a well-conditioned, skewed `m × m` basis.
    fn skew_basis(m: usize) -> Mat<f64> {
        Mat::<f64>::from_fn(m, m, |i, j| {
            if i == j {
                1.0
            } else {
                0.1 * ((3 * i + 5 * j) % 7) as f64 / 7.0
            }
        })
    }

    /// damped rotations in a skewed basis: a map with a known block form.
    fn skewed_map(nb: usize) -> Vec<f64> {
        similar(&damped_rotations(nb, |_, th| th), &skew_basis(2 * nb))
    }

    /// a reference `T₀` and maps `T = T₀ + E X` (`E = [Δt I; I]`, the change of a Newmark
    /// step map): `W` from the lower half's change is `Q₀⁻¹ T Q₀` to round-off; a change of
    /// another shape is taken in full; both give the map's block form.
    #[test]
    fn a_newmark_change_is_lifted_and_any_other_taken_in_full() {
        let (nb, dt) = (6, 0.05);
        let (m, n) = (2 * nb, nb);
        let t0 = skewed_map(nb);
        let lifted = MapForm::newmark(t0.clone(), m, dt).unwrap();
        let plain = MapForm::new(t0.clone(), m).unwrap();
        assert!(lifted.lift.is_some() && plain.lift.is_none());
        let x: Vec<f64> = (0..n * m)
            .map(|k| 1e-3 * (((k * 7919) % 13) as f64 / 13.0 - 0.5))
            .collect();
        let t: Vec<f64> = t0
            .iter()
            .enumerate()
            .map(|(k, v)| {
                let (i, j) = (k / m, k % m);
                v + if i < n {
                    dt * x[i * m + j]
                } else {
                    x[(i - n) * m + j]
                }
            })
            .collect();
        assert!(lower_change(&t, &t0, m, dt).is_some());
        let (w_lift, w_full) = (
            in_reference_basis(&t, m, &lifted),
            in_reference_basis(&t, m, &plain),
        );
        let scale = w_full.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        let diff = w_lift
            .iter()
            .zip(&w_full)
            .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
        assert!(diff <= 16.0 * m as f64 * f64::EPSILON * scale, "{diff:e}");
        assert_same_spectrum(&block_diagonalise_near(&t, m, &lifted).unwrap(), &t, m);
        // the upper half changed apart from the lower one: no lift, the same form.
        let mut other = t.clone();
        other[1] += 1e-4;
        assert!(lower_change(&other, &t0, m, dt).is_none());
        assert_same_spectrum(
            &block_diagonalise_near(&other, m, &lifted).unwrap(),
            &other,
            m,
        );
    }

    /// a reference map and a perturbed one with two nearly equal pairs (a cluster): the
    /// near form is a checked block form of the perturbed map, with its eigenvalues.
    #[test]
    fn the_near_form_of_a_perturbed_map_is_its_block_form() {
        let nb = 6;
        let m = 2 * nb;
        // blocks 2 and 3 nearly equal: a cluster.
        let pairs = damped_rotations(
            nb,
            |k, th| {
                if k == 3 {
                    0.05 + 0.04 * 2.0 + 1e-5
                } else {
                    th
                }
            },
        );
        let p0 = skew_basis(m);
        let t0 = similar(&pairs, &p0);
        let near = MapForm::new(t0.clone(), m).unwrap();
        // a perturbation of relative size 1e-3.
        let perturbed = |t: &[f64]| -> Vec<f64> {
            t.iter()
                .enumerate()
                .map(|(k, x)| x + 1e-3 * (((k * 7919) % 13) as f64 / 13.0 - 0.5))
                .collect()
        };
        let t = perturbed(&t0);
        let form = block_diagonalise_near(&t, m, &near).unwrap();
        assert_same_spectrum(&form, &t, m);
        // the reference itself gives its own form back, bit for bit.
        let same = block_diagonalise_near(&t0, m, &near).unwrap();
        assert_eq!(same.q, near.form.q);
        // a map whose coupled blocks exceed CLUSTER_MAX is refused (then the dense form).
        let wide = 2 * (CLUSTER_MAX + 2);
        let rot: Vec<[f64; 4]> = (0..wide / 2)
            .map(|k| {
                let th = 0.1 + 1e-4 * k as f64;
                [th.cos(), th.sin(), -th.sin(), th.cos()]
            })
            .collect();
        let t1 = similar(&rot, &Mat::<f64>::identity(wide, wide));
        let near = MapForm::new(t1.clone(), wide).unwrap();
        let e = block_diagonalise_near(&perturbed(&t1), wide, &near).unwrap_err();
        assert!(e.to_string().contains("coupled together"), "{e}");
    }
}
