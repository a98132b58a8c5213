//! the Newmark step of a reduced model in the eigenbasis of its linear step map.
//!
//! with the predictor `x = [q̃ | ṽ]` of a step (see [`crate::newmark`]), the average
//! acceleration scheme is the linear recurrence
//! `x_{n+2} = T x_{n+1} + E (a_f + a_t Ω t_{n+1}) + E G f_{n+1}`, with
//! `T = Φ - E A`, `Φ = [[I, Δt I], [0, I]]`, `E = [Δt² I; Δt I]`, `a_lin = a_f + a_t Ω t - A x`
//! and `G = H Pᵀ` the bit columns. `T` is real and (for a damped structure) diagonalisable:
//! `T Q = Q B` with `B` block diagonal ([`super::block_form`]). in `z = Q⁻¹ x` a step costs
//! about `22 n` multiply-adds instead of the `2 n²` of the dense product, whatever `M_r`,
//! `C_r`, `K_r` (dense random matrices included); the bit velocities and the observed
//! displacements are linear forms `r Q z` of `z`.
//!
//! this is the same recurrence as [`super::DenseSystem`] in another basis: results agree to
//! round-off (the decomposition is checked when it is built, and a model whose `T` is not
//! safely diagonalisable keeps the dense step). the block loop itself is
//! [`crate::kernels::blocks`].

use std::sync::Arc;

use super::block_form::{block_diagonalise, BlockForm};
use super::near_form::{block_diagonalise_near, canonical, mul2, Canon, MapForm};
use super::{
    Batch, DenseSystem, Drive, LinearSystem, NormBuffers, Schedule, State, NEWMARK_BETA, STAGED,
};
use crate::error::{DrillError, Result};
use crate::kernels::blocks::{self, BlockState, Blocks, LANES, ROWS};
use crate::kernels::forms::{RowGroups, FUSED_TILE};
use crate::kernels::lanes::{finite_where, nonfinite_part, Lanes, Mask, Pack, Real};
use crate::kernels::Kernel;
use faer::MatRef;

/// a vector in the `z` basis: for each block of `B`, its two components (`nb` blocks, the
/// last ones zero padding up to a multiple of [`LANES`]).
type ZVec = Vec<[f64; 2]>;

/// the displacement form (`[strain, twist, bit displacement]`, rows `2..ROWS`) of each
/// output `[bit_u · q, strain · q, twist · q]`.
const DISP: [usize; 3] = [2, 0, 1];
/// the forms of a step that needs the stress but not the bit displacement.
const STRESS_ROWS: usize = ROWS - 1;

/// `Σ_i x_i y_i`, in order.
fn dot(x: &[f64], y: &[f64]) -> f64 {
    x.iter().zip(y).map(|(p, q)| p * q).sum::<f64>()
}

/// `r · z` for a row and a vector of the `z` basis: first components, then second ones.
fn zdot(r: &ZVec, z: &ZVec) -> f64 {
    let comp = |c: usize| r.iter().zip(z).map(|(a, b)| a[c] * b[c]).sum::<f64>();
    comp(0) + comp(1)
}

/// the steady part `α + β t_n` of the predictors `u_n = B_k z_{n-1} + c_0 + c_1 t_n` of
/// each block: `(I - B_k) β = c_1`, `(I - B_k) α = c_0 - Δt B_k β`. then `ζ_n = u_n - α - β
/// t_n` follows `ζ_n = B_k (ζ_{n-1} + g_f f + g_t t_b)`, without the drive: the block loop
/// reads four vectors less per eight blocks (about 8 of 57 ns per step at 30 + 60 modes).
/// the forms and the norm on `u` get `r·α + r·β t` in their constants and slopes.
struct Steady {
    alpha: ZVec,
    beta: ZVec,
}

impl Steady {
    /// a block with an eigenvalue within this of 1 (a rigid motion) keeps its drive in the
    /// block loop (`α = β = 0`).
    const NEAR_ONE: f64 = 1e-6;

    /// `I - B_k` and its determinant, `|1 - λ|²` (a pair) or `(1 - λ_1)(1 - λ_2)`.
    fn shifted(b: &[f64; 4]) -> ([f64; 4], f64) {
        let a = [1.0 - b[0], -b[1], -b[2], 1.0 - b[3]];
        (a, a[0] * a[3] - a[1] * a[2])
    }

    fn near_one(b: &[f64; 4]) -> bool {
        let det = Self::shifted(b).1;
        det.is_nan() || det.abs() <= Self::NEAR_ONE * Self::NEAR_ONE
    }

    fn of(blocks: &[[f64; 4]], c0: &ZVec, c1: &ZVec, dt: f64, nb: usize) -> Self {
        let mut alpha = vec![[0.0; 2]; nb];
        let mut beta = vec![[0.0; 2]; nb];
        for (k, b) in blocks.iter().enumerate() {
            if Self::near_one(b) {
                continue;
            }
            let ([a00, a01, a10, a11], det) = Self::shifted(b);
            let solve = |r: [f64; 2]| {
                [
                    (a11 * r[0] - a01 * r[1]) / det,
                    (a00 * r[1] - a10 * r[0]) / det,
                ]
            };
            let bk = solve(c1[k]);
            let bb = [b[0] * bk[0] + b[1] * bk[1], b[2] * bk[0] + b[3] * bk[1]];
            alpha[k] = solve([c0[k][0] - dt * bb[0], c0[k][1] - dt * bb[1]]);
            beta[k] = bk;
        }
        Self { alpha, beta }
    }
}

/// a block in the compact form of the block loop ([`blocks`]): the change of basis `S` and
/// `S⁻¹` (row-major) within the block, and the block `S⁻¹ B_k S = [[a, c], [-c, a]]`.
#[derive(Debug, Clone, Copy)]
struct Compact {
    s: [f64; 4],
    sinv: [f64; 4],
    block: [f64; 4],
}

/// `S` for the block `b` of a form (`g`: the bit force's input `Q⁻¹ E g_0` there) that puts
/// it in the rotation-scaling form `[[a, c], [-c, a]]` of its pair `a ± i c` and scales the
/// input to `(1, 0)`: `S = S_c R`, `S_c` the block's canonical basis, `R = [[h_0, -h_1],
/// [h_1, h_0]]` with `h = S_c⁻¹ g` (`R` commutes with the canonical block, is conformal,
/// and maps `(1, 0)` to `h`). `None` for two real eigenvalues, a block near 1 (its drive
/// stays in the block loop), an input that is zero there, or `cond(S_c) > 100`.
fn compact_pair(b: &[f64; 4], g: [f64; 2]) -> Option<Compact> {
    if Steady::near_one(b) {
        return None;
    }
    let (sc, canon, sc_inv) = canonical(*b)?;
    let Canon::Pair { a, b: c } = canon else {
        return None;
    };
    let size = |x: [f64; 4]| (x[0].abs() + x[1].abs()).max(x[2].abs() + x[3].abs());
    if size(sc) * size(sc_inv) > 100.0 {
        return None;
    }
    let h = [
        sc_inv[0] * g[0] + sc_inv[1] * g[1],
        sc_inv[2] * g[0] + sc_inv[3] * g[1],
    ];
    let r2 = h[0] * h[0] + h[1] * h[1];
    if !r2.is_normal() {
        return None;
    }
    let r = [h[0], -h[1], h[1], h[0]];
    let r_inv = [h[0] / r2, h[1] / r2, -h[1] / r2, h[0] / r2];
    Some(Compact {
        s: mul2(sc, r),
        sinv: mul2(r_inv, sc_inv),
        block: [a, c, -c, a],
    })
}

/// a vector by blocks in the memory order of `BlockState::z` (per chunk of [`LANES`]
/// blocks, their first then their second components), as the norm's rows take it.
fn flat_z(z: &ZVec) -> Vec<f64> {
    let mut out = vec![0.0; 2 * z.len()];
    for (k, zk) in z.iter().enumerate() {
        let (ch, l) = (k / LANES, k % LANES);
        for comp in 0..2 {
            out[ch * 2 * LANES + comp * LANES + l] = zk[comp];
        }
    }
    out
}

/// `z` by blocks, `nb` of them (zero past `x`).
fn to_z(x: &[f64], nb: usize) -> ZVec {
    let mut z = vec![[0.0; 2]; nb];
    for (r, v) in x.iter().enumerate() {
        z[r / 2][r % 2] = *v;
    }
    z
}

/// the change of basis `x = Q z`.
struct Basis {
    form: BlockForm,
    /// dimension of `x` (`2 n`).
    m: usize,
    /// blocks, padded to a multiple of [`LANES`].
    nb: usize,
}

impl Basis {
    /// `Q⁻¹ x`.
    #[inline(always)]
    fn vector(&self, x: &[f64]) -> ZVec {
        to_z(&self.form.solve(x), self.nb)
    }

    /// `r Q`: the row `r` on `x` as a row on `z`.
    #[inline(always)]
    fn row(&self, r: &[f64]) -> ZVec {
        let (m, q) = (self.m, &self.form.q);
        // row by row of Q (contiguous), each column's sum in the order of k from -0.0 (the
        // bits of the iterator's sum).
        let mut acc = vec![-0.0; m];
        for (rk, qk) in r.iter().zip(q.chunks_exact(m)) {
            for (a, qkc) in acc.iter_mut().zip(qk) {
                *a += rk * qkc;
            }
        }
        to_z(&acc, self.nb)
    }
}

/// what the steps of a model share, whatever their start: the block coefficients, the map
/// of `z` to the displacement norm, and `Q⁻¹` with the forms on `z` (to start from another
/// state).
#[derive(Debug)]
struct Shared {
    coef: Vec<Blocks>,
    /// the displacement norm of `q_{n+1}` from `z` (in the reduced model's frame).
    norm: NormMap,
    n: usize,
    dt: f64,
    /// `Q` and `Q⁻¹` (to start from another state).
    form: BlockForm,
    /// the chunks before this one hold compact pairs only ([`compact_pair`]).
    compact: usize,
    /// the first chunk in which the block loop adds the drive `c_0 + c_1 t`. the blocks of
    /// the chunks before it have a [`Steady`] part instead: their state is `ζ = u - α - β t`,
    /// with `α` here (to start from another state).
    split: usize,
    alpha: ZVec,
    nb: usize,
    rows_z: [ZVec; ROWS],
}

/// `y = Y z + y_0 + y_1 t + Y_g f` with `‖ū - Ω t 1_θ‖² = ‖y‖² + (Ω t)² c`
/// ([`crate::modal::NormFrame`]), in a frame where `Y` is upper trapezoidal: the norm of a
/// checkpoint in one product with `z`, fused multiply-adds in the vector kernels (not the
/// bits of the norm from `q`: the same to round-off).
#[derive(Debug, Default)]
struct NormMap {
    rows: RowGroups,
    constant: Vec<f64>,
    slope: Vec<f64>,
    force: [Vec<f64>; 2],
    omega_top: f64,
    rest: f64,
}

/// the step map `T` of a system (row-major `2n × 2n`) and the lifted inputs `E a_f`, `E a_t Ω`
/// (with the constraint's terms).
struct StepMap {
    t: Vec<f64>,
    c0x: Vec<f64>,
    c1x: Vec<f64>,
}

/// `E w = [Δt² w; Δt w]`.
#[inline(always)]
fn lift(w: &[f64], dt: f64) -> Vec<f64> {
    let n = w.len();
    (0..2 * n)
        .map(|i| if i < n { dt * dt } else { dt } * w[i % n])
        .collect()
}

impl StepMap {
    /// of `sys` with its step operator `(a, af, at)` ([`DenseSystem::step_operator`]).
    #[inline(always)]
    fn new(sys: &DenseSystem, drive: &Drive, (a, af, at): (&[f64], &[f64], &[f64])) -> Self {
        let Drive {
            constraint,
            omega_top,
            dt,
            ..
        } = *drive;
        let n = sys.dim();
        let m = 2 * n;
        let a = |i: usize, j: usize| a[i * m + j];
        let e = |i: usize| if i < n { dt * dt } else { dt };
        let lift = |w: &[f64]| lift(w, dt);
        // T = Φ - E A, Φ = [[I, Δt I], [0, I]] (row-major m × m)
        let phi = |i: usize, j: usize| {
            if j == i {
                1.0
            } else if i < n && j == n + i {
                dt
            } else {
                0.0
            }
        };
        let mut t: Vec<f64> = (0..m * m)
            .map(|k| {
                let (i, j) = (k / m, k % m);
                phi(i, j) - e(i) * a(i % n, j)
            })
            .collect();
        let mut c0x = lift(af);
        let at_omega: Vec<f64> = at.iter().map(|x| x * omega_top).collect();
        let mut c1x = lift(&at_omega);
        if let Some(row) = constraint {
            // with the top rotation imposed on `b q`, the Newmark states keep `b q̃_{n+1} =
            // Ω t_{n+1}` and `b ṽ_{n+1} = Ω` exactly (`b a_n = 0`), but `T` acts on these two
            // components by a defective block (eigenvalue -1 twice, the neutral velocity
            // oscillation of a displacement constraint). put their known values in the
            // inputs instead: `T x = T (x - R β(x)) + T R β`, `β = (b q̃, b ṽ)`,
            // `R = [bᵀ, 0; 0, bᵀ] / |b|²`; the new map has the eigenvalue 0 on `R` instead.
            let bd = row.to_dense(n);
            let b2: f64 = bd.iter().map(|x| x * x).sum();
            let mut tr = [vec![0.0; m], vec![0.0; m]];
            for i in 0..m {
                for (j, bj) in bd.iter().enumerate() {
                    tr[0][i] += t[i * m + j] * bj / b2;
                    tr[1][i] += t[i * m + n + j] * bj / b2;
                }
            }
            for i in 0..m {
                for (j, bj) in bd.iter().enumerate() {
                    t[i * m + j] -= tr[0][i] * bj;
                    t[i * m + n + j] -= tr[1][i] * bj;
                }
                c1x[i] += tr[0][i] * omega_top;
                c0x[i] += tr[1][i] * omega_top;
            }
        }
        Self { t, c0x, c1x }
    }
}

/// the recurrence in block-diagonal form of one realization, with its state: a lane of a
/// [`SpectralBatch`]. cloning it shares its coefficients.
#[derive(Debug, Clone)]
pub struct SpectralStepper {
    shared: Arc<Shared>,
    state: Vec<BlockState>,
    /// `rows · Q⁻¹ E g_k`: how a bit force moves each form of the next step.
    row_input: [[f64; 2]; ROWS],
    /// constant and time coefficients of each form; bit-force coefficients of the
    /// displacement forms (`q_{n+1}` contains `Δt²/4 G f_{n+1}`).
    constant: [f64; ROWS],
    slope: [f64; ROWS],
    force: [[f64; 2]; 3],
    /// the forms at the first predictor.
    value: [f64; ROWS],
    schedule: Schedule,
    kernel: Kernel,
}

impl SpectralStepper {
    /// the recurrence of `sys` started from `start` at `t = 0`, its block loop run by
    /// `kernel`; an error when its step map is not safely diagonalisable.
    #[inline(always)]
    pub fn new(sys: &DenseSystem, drive: &Drive, start: &State, kernel: Kernel) -> Result<Self> {
        Self::near(sys, drive, start, kernel, None)
    }

    /// the step map of `sys` with its block form: the reference of [`SpectralStepper::near`]
    /// for the systems near `sys` (the realizations of the random model near the mean one).
    #[inline(always)]
    pub fn map_form(sys: &DenseSystem, drive: &Drive) -> Result<MapForm> {
        MapForm::newmark(Self::step_map(sys, drive), 2 * sys.dim(), drive.dt)
    }

    /// the step map `T` of `sys` (row-major `2n × 2n`, with the constraint's projection).
    pub fn step_map(sys: &DenseSystem, drive: &Drive) -> Vec<f64> {
        let (a, af, at) = sys.step_operator();
        StepMap::new(sys, drive, (&a, af, at)).t
    }

    /// [`SpectralStepper::new`], the block form of the step map found from that of the
    /// nearby map `near` when it can be ([`block_diagonalise_near`]; the map's own dense
    /// eigendecomposition otherwise): the same recurrence to round-off.
    #[inline(always)]
    pub fn near(
        sys: &DenseSystem,
        drive: &Drive,
        start: &State,
        kernel: Kernel,
        near: Option<&MapForm>,
    ) -> Result<Self> {
        let Drive {
            rows,
            omega_top,
            speed_offset,
            dt,
            schedule,
            norm,
            ..
        } = *drive;
        let n = sys.dim();
        let m = 2 * n;
        let (a, af, at) = sys.step_operator();
        let StepMap { t, c0x, c1x } = StepMap::new(sys, drive, (&a, af, at));
        let a = |i: usize, j: usize| a[i * m + j];
        let g = sys.bit_columns();
        let qdt = NEWMARK_BETA * dt * dt;
        let hdt = 0.5 * dt;
        let lift = |w: &[f64]| lift(w, dt);
        let at_omega: Vec<f64> = at.iter().map(|x| x * omega_top).collect();
        // (a match, not `Option::map` with a closure: a closure that is not inlined is
        // compiled for the baseline instruction set, not the kernel's.)
        let near_form = match near {
            Some(f) => block_diagonalise_near(&t, m, f).ok(),
            None => None,
        };
        let form = match near_form {
            Some(form) => form,
            None => block_diagonalise(&t, m)?,
        };
        let nb = form.blocks.len().div_ceil(LANES) * LANES;
        // the pairs that the block loop takes in its compact form ([`compact_pair`]) first,
        // in the chunks before `compact`; the blocks with an eigenvalue near 1, which keep
        // their drive in the block loop, last, in the chunks from `split` on.
        let gz = form.solve(&lift(&g[0]));
        let shapes: Vec<Option<Compact>> = (0..form.blocks.len())
            .map(|k| compact_pair(&form.blocks[k], [gz[2 * k], gz[2 * k + 1]]))
            .collect();
        let (pairs, rest): (Vec<usize>, Vec<usize>) =
            (0..form.blocks.len()).partition(|&k| shapes[k].is_some());
        let (keep, drive): (Vec<usize>, Vec<usize>) = rest
            .into_iter()
            .partition(|&k| !Steady::near_one(&form.blocks[k]));
        let compact = pairs.len() / LANES;
        let split = if drive.is_empty() {
            nb / LANES
        } else {
            (pairs.len() + keep.len()) / LANES
        };
        let order = [pairs.clone(), keep, drive].concat();
        let form = if order.iter().enumerate().all(|(s, &k)| s == k) {
            form
        } else {
            form.reordered(&order)
        };
        let form = if pairs.is_empty() {
            form
        } else {
            let s: Vec<_> = order
                .iter()
                .map(|&k| shapes[k].map(|c| (c.s, c.sinv)))
                .collect();
            let blocks = order
                .iter()
                .zip(&form.blocks)
                .map(|(&k, b)| shapes[k].map_or(*b, |c| c.block))
                .collect();
            form.rescaled(&s, blocks)
        };
        let basis = Basis { form, m, nb };

        // the forms, as rows on x: the bit velocities y_lin = P ṽ + Δt/2 P a_lin, then the
        // displacements ℓ q_{n+1} = ℓ q̃ + Δt²/4 ℓ (a_lin + G f); ℓ A as a row on x.
        let left = |l: &[f64]| -> Vec<f64> {
            (0..m)
                .map(|j| (0..n).map(|i| l[i] * a(i, j)).sum())
                .collect()
        };
        let speed_rows = [rows.bit_u.to_dense(n), rows.bit_theta.to_dense(n)];
        // the displacement forms in the order of [`DISP`]: the bit displacement last, so
        // that the steps that need the stress alone compute the first four forms.
        let disp_rows = [
            rows.strain.to_dense(n),
            rows.twist.to_dense(n),
            rows.bit_u.to_dense(n),
        ];
        let mut x_rows: Vec<Vec<f64>> = Vec::with_capacity(ROWS);
        let mut constant = [0.0; ROWS];
        let mut slope = [0.0; ROWS];
        let mut force = [[0.0; 2]; 3];
        for (k, p) in speed_rows.iter().enumerate() {
            let la = left(p);
            x_rows.push(
                (0..m)
                    .map(|j| (if j >= n { p[j - n] } else { 0.0 }) - hdt * la[j])
                    .collect(),
            );
            constant[k] = hdt * dot(p, af) + if k == 1 { speed_offset } else { 0.0 };
            slope[k] = hdt * omega_top * dot(p, at);
        }
        for (k, l) in disp_rows.iter().enumerate() {
            let la = left(l);
            x_rows.push(
                (0..m)
                    .map(|j| (if j < n { l[j] } else { 0.0 }) - qdt * la[j])
                    .collect(),
            );
            constant[2 + k] = qdt * dot(l, af);
            slope[2 + k] = qdt * omega_top * dot(l, at);
            force[k] = [qdt * dot(l, &g[0]), qdt * dot(l, &g[1])];
        }

        // everything in the z basis.
        let rows_z: [ZVec; ROWS] = std::array::from_fn(|k| basis.row(&x_rows[k]));
        // the bit force input from its solve above, in the new order: (1, 0) in the compact
        // pairs (to round-off in their basis: exactly, as the block loop takes it), the same
        // elsewhere (their basis did not change).
        let mut force_input = vec![[0.0; 2]; nb];
        for (z, &k) in force_input.iter_mut().zip(&order) {
            *z = match shapes[k] {
                Some(_) => [1.0, 0.0],
                None => [gz[2 * k], gz[2 * k + 1]],
            };
        }
        let input = [force_input, basis.vector(&lift(&g[1]))];
        let row_input: [[f64; 2]; ROWS] =
            std::array::from_fn(|k| [zdot(&rows_z[k], &input[0]), zdot(&rows_z[k], &input[1])]);
        let (c0, c1) = (basis.vector(&c0x), basis.vector(&c1x));
        let steady = Steady::of(&basis.form.blocks, &c0, &c1, dt, nb);
        // the forms on u_n = ζ_n + α + β t_n, read at t_{n+1}: + r·α - Δt r·β + r·β t.
        for k in 0..ROWS {
            let (ra, rb) = (
                zdot(&rows_z[k], &steady.alpha),
                zdot(&rows_z[k], &steady.beta),
            );
            constant[k] += ra - dt * rb;
            slope[k] += rb;
        }
        // the displacement norm's coordinates y = Lᵀ q - Ω t w of q_{n+1} as a map of z:
        // Lᵀ R Q z + Lᵀ (r_0 + r_1 t + Δt²/4 G f) - Ω t w. without the norm (no checkpoint
        // takes it), no map and none of its products.
        let norm = if !schedule.norm {
            NormMap::default()
        } else {
            let frame = norm.ok_or_else(|| {
                DrillError::Numerical(
                    "the spectral step needs the norm frame of a reduced model".into(),
                )
            })?;
            let recon0: Vec<f64> = af.iter().map(|x| qdt * x).collect();
            let recon1: Vec<f64> = at_omega.iter().map(|x| qdt * x).collect();
            let recon_g: [Vec<f64>; 2] =
                std::array::from_fn(|k| g[k].iter().map(|x| qdt * x).collect());
            let up = |i: usize, v: &dyn Fn(usize) -> f64| -> f64 {
                (i..n).map(|k| frame.upper[i * n + k] * v(k)).sum()
            };
            // q_{n+1} = R z + r_0 + r_1 t + Δt²/4 G f with R = ([I | 0] - Δt²/4 A) Q: the
            // rows Lᵀ R Q of the norm's coordinates, two products (faer, sequential).
            let r: Vec<f64> = (0..n * m)
                .map(|k| {
                    let (i, j) = (k / m, k % m);
                    (if j == i { 1.0 } else { 0.0 }) - qdt * a(i, j)
                })
                .collect();
            let lr = MatRef::from_row_major_slice(&frame.upper, n, n)
                * MatRef::from_row_major_slice(&r, n, m);
            let lrq = lr * MatRef::from_row_major_slice(&basis.form.q, m, m);
            let lrq = |i: usize, c: usize, comp: usize| -> f64 {
                if 2 * c < m {
                    lrq[(i, 2 * c + comp)]
                } else {
                    0.0
                }
            };
            // y in the frame of an orthogonal U (‖Uᵀ y‖ = ‖y‖): with the columns in the memory
            // order of `BlockState::z` (per chunk, LANES first then LANES second components)
            // and U from the QR factors of [Y | y_0 y_1 Y_g] (Householder, faer, sequential),
            // Uᵀ Y is upper trapezoidal: row i is zero before column i, so the dots of a group
            // of rows start at its first row ([`RowGroups::fused_dots`]: about a quarter of
            // the products of a checkpoint's norm at 30 + 60 modes).
            let cols = 2 * nb;
            let mut wide = faer::Mat::<f64>::from_fn(n, cols + 4, |i, p| {
                if p < cols {
                    let (ch, comp, l) = (p / (2 * LANES), (p / LANES) % 2, p % LANES);
                    lrq(i, ch * LANES + l, comp)
                } else {
                    match p - cols {
                        0 => up(i, &|k| recon0[k]),
                        1 => up(i, &|k| recon1[k]) - omega_top * frame.shift[i],
                        f => up(i, &|k| recon_g[f - 2][k]),
                    }
                }
            });
            wide = wide.qr().thin_R().to_owned();
            let vector = |c: usize| -> Vec<f64> { (0..n).map(|i| wide[(i, cols + c)]).collect() };
            let mut map = NormMap {
                rows: RowGroups::new(n, cols, |i, p| wide[(i, p)]),
                constant: vector(0),
                slope: vector(1),
                force: [vector(2), vector(3)],
                omega_top,
                rest: frame.rest,
            };
            {
                // the staged z_{n-1} = z' + α + β t_{n-1}, read at t_n: the same shift.
                let mut ga = vec![0.0; n];
                let mut gb = vec![0.0; n];
                map.rows.dots(&flat_z(&steady.alpha), &mut ga);
                map.rows.dots(&flat_z(&steady.beta), &mut gb);
                for i in 0..n {
                    map.constant[i] += ga[i] - dt * gb[i];
                    map.slope[i] += gb[i];
                }
            }
            map
        };

        // block k goes to lane k % LANES of chunk k / LANES.
        let chunks = nb / LANES;
        let mut coef = vec![Blocks::default(); chunks];
        let blocks = &basis.form.blocks;
        for k in 0..nb {
            let (ch, l) = (k / LANES, k % LANES);
            let c = &mut coef[ch];
            let bk = blocks.get(k).copied().unwrap_or_default();
            for (i, b) in bk.iter().enumerate() {
                c.b[i][l] = *b;
            }
            // the drive of the blocks without a steady part only.
            let driven = blocks.get(k).is_some_and(Steady::near_one);
            for comp in 0..2 {
                (c.c0[comp][l], c.c1[comp][l]) = if driven {
                    (c0[k][comp], c1[k][comp])
                } else {
                    (0.0, 0.0)
                };
                c.gf[comp][l] = input[0][k][comp];
                c.gt[comp][l] = input[1][k][comp];
                for (row, rz) in c.rows.iter_mut().zip(&rows_z) {
                    row[comp][l] = rz[k][comp];
                }
            }
        }
        let shared = Shared {
            split,
            compact,
            alpha: steady.alpha,
            coef,
            norm,
            n,
            dt,
            form: basis.form,
            nb,
            rows_z,
        };
        let template = Self {
            shared: Arc::new(shared),
            state: Vec::new(),
            row_input,
            constant,
            slope,
            force,
            value: [0.0; ROWS],
            schedule,
            kernel,
        };
        Ok(template.restart(start))
    }

    /// the chunks of its block loop that hold compact pairs only
    /// ([`crate::kernels::blocks`]), and all its chunks.
    pub fn compact_chunks(&self) -> (usize, usize) {
        (self.shared.compact, self.shared.coef.len())
    }

    /// the same recurrence from the start `start`, with the coefficients shared.
    #[inline(always)]
    pub fn restart(&self, start: &State) -> Self {
        let sh = &*self.shared;
        let (n, dt) = (sh.n, sh.dt);
        let m = 2 * n;
        let (qdt, hdt) = (NEWMARK_BETA * dt * dt, 0.5 * dt);
        // the first predictor x_1 from the initial state, in the z basis: `Q⁻¹ x_1`.
        let (q0, v0, a0) = (&start.q, &start.v, &start.a);
        let x1: Vec<f64> = (0..m)
            .map(|j| {
                if j < n {
                    q0[j] + dt * v0[j] + qdt * a0[j]
                } else {
                    v0[j - n] + hdt * a0[j - n]
                }
            })
            .collect();
        let mut z = to_z(&sh.form.solve(&x1), sh.nb);
        // ζ_0 = u_0 - α - β t_0, t_0 = 0.
        for (zk, ak) in z.iter_mut().zip(&sh.alpha) {
            zk[0] -= ak[0];
            zk[1] -= ak[1];
        }
        let value: [f64; ROWS] = std::array::from_fn(|k| zdot(&sh.rows_z[k], &z));
        // u holds the first predictor (no bit force is pending: `last` = 0).
        let mut state = vec![BlockState::default(); sh.nb / LANES];
        for (k, zk) in z.iter().enumerate() {
            for (comp, x) in zk.iter().enumerate() {
                state[k / LANES].u[comp][k % LANES] = *x;
            }
        }
        Self {
            shared: self.shared.clone(),
            state,
            value,
            ..*self
        }
    }

    /// this stepper for a run with `schedule` and `kernel` (the coefficients do not depend on
    /// them).
    pub fn for_run(&self, schedule: Schedule, kernel: Kernel) -> Self {
        debug_assert!(
            !schedule.norm || self.shared.norm.rows.rows() == self.shared.n,
            "a stepper built without the displacement norm runs without it"
        );
        Self {
            schedule,
            kernel,
            ..self.clone()
        }
    }

    /// whether the state is finite.
    #[inline(always)]
    fn is_finite(&self) -> bool {
        // a sum of `x - x` (see `nonfinite_part`): no branch per entry, and it vectorizes.
        let mut sum = Lanes::<LANES>::splat(0.0);
        for s in &self.state {
            for u in &s.u {
                sum = sum + nonfinite_part(Lanes(*u));
            }
        }
        finite_where(sum) == Lanes::<LANES>::ALL
    }
}

/// the spectral steps of `N` realizations (one [`SpectralStepper`] each, `N = 1` for one
/// realization alone): the block loop lane by lane, the forms and the bit inputs in the lanes
/// of `R`.
pub struct SpectralBatch<R, const N: usize> {
    lanes: [SpectralStepper; N],
    row_input: [[R; 2]; ROWS],
    constant: [R; ROWS],
    slope: [R; ROWS],
    force: [[R; 2]; 3],
    /// the forms of the current step, and the block loop's forms of the next one (lane by
    /// lane, then packed).
    value: [R; ROWS],
    acc: [R; ROWS],
    acc_lanes: [[f64; N]; ROWS],
    /// working memory of the staged norms.
    xt: Vec<[f64; FUSED_TILE]>,
    out: [R; 3],
    /// time of the current step.
    t: f64,
    /// how many forms `value` holds for the current step, and how many the next one needs:
    /// the block loop computes the first 2 (the bit velocities), [`STRESS_ROWS`] (and the
    /// strain and twist of the stress) or all [`ROWS`] (and the bit displacement).
    observed: usize,
    observe_next: usize,
    schedule: Schedule,
    /// the step after the current one and its phase `% schedule.every`.
    next: usize,
    next_phase: usize,
    /// the bit force and torque of the last step (not yet added to `u`).
    last: [R; 2],
    kernel: Kernel,
    /// the checkpoints kept by each lane: their states `z` and `[t, f, t_b]`.
    staged_z: [Vec<f64>; N],
    staged_inputs: [Vec<[f64; 3]>; N],
}

impl<R: Pack<N>, const N: usize> SpectralBatch<R, N> {
    /// the batch of `lanes` (built with the same schedule and kernel).
    pub fn new(lanes: [SpectralStepper; N]) -> Self {
        let pack =
            |f: &dyn Fn(&SpectralStepper) -> f64| R::pack(std::array::from_fn(|l| f(&lanes[l])));
        let rows = |f: &dyn Fn(&SpectralStepper, usize) -> f64| -> [R; ROWS] {
            std::array::from_fn(|r| pack(&|s| f(s, r)))
        };
        let (schedule, kernel) = (lanes[0].schedule, lanes[0].kernel);
        Self {
            row_input: std::array::from_fn(|r| {
                [pack(&|s| s.row_input[r][0]), pack(&|s| s.row_input[r][1])]
            }),
            constant: rows(&|s, r| s.constant[r]),
            slope: rows(&|s, r| s.slope[r]),
            force: std::array::from_fn(|k| [pack(&|s| s.force[k][0]), pack(&|s| s.force[k][1])]),
            value: rows(&|s, r| s.value[r]),
            acc: [R::splat(0.0); ROWS],
            acc_lanes: [[0.0; N]; ROWS],
            xt: Vec::new(),
            out: [R::splat(0.0); 3],
            t: 0.0,
            observed: ROWS,
            observe_next: ROWS,
            schedule,
            next: 1,
            next_phase: 1 % schedule.every,
            last: [R::splat(0.0); 2],
            kernel,
            staged_z: std::array::from_fn(|l| Vec::with_capacity(STAGED * 2 * lanes[l].shared.nb)),
            staged_inputs: std::array::from_fn(|_| Vec::with_capacity(STAGED)),
            lanes,
        }
    }

    /// the bit velocities of the linear part of the step to time `t`, from the forms that
    /// the last block loop and correction left in `value`.
    #[inline(always)]
    fn y_lin_at(&self, t: f64) -> [R; 2] {
        let t = R::splat(t);
        [
            self.value[0] + self.constant[0] + self.slope[0] * t,
            self.value[1] + self.constant[1] + self.slope[1] * t,
        ]
    }

    /// `z = u + g_f f + g_t t_b`, `u = B z + c_0 + c_1 t` and the first `F` forms on `u` in
    /// the lanes of `live`: one pass over the blocks per step and lane.
    #[inline(always)]
    fn advance_blocks<const F: usize>(&mut self, t: f64, live: Mask) {
        for (l, s) in self.lanes.iter_mut().enumerate() {
            if (live >> l) & 1 != 0 {
                let last = [self.last[0].lane(l), self.last[1].lane(l)];
                let (coef, split, compact) = (&s.shared.coef, s.shared.split, s.shared.compact);
                let acc = blocks::advance::<F>(
                    self.kernel,
                    coef,
                    &mut s.state,
                    last,
                    t,
                    (compact, split),
                );
                for (a, x) in self.acc_lanes.iter_mut().zip(acc) {
                    a[l] = x;
                }
            }
        }
        for r in 0..F {
            self.acc[r] = R::pack(self.acc_lanes[r]);
        }
    }
}

impl<R: Pack<N>, const N: usize> Batch<R, N> for SpectralBatch<R, N> {
    #[inline(always)]
    fn advance(&mut self, t: f64, live: Mask) {
        // u = B z + c_0 + c_1 t (the next predictor without this step's bit forces) and the
        // forms on it: only needed at the end of this step's bit solve, so the two overlap.
        // the displacement forms only when the next step is observed.
        self.t = t;
        self.next += 1;
        let sc = &self.schedule;
        let in_window = self.next >= sc.first && self.next <= sc.last;
        if sc.history {
            self.next_phase += 1;
            if self.next_phase == sc.every {
                self.next_phase = 0;
            }
        }
        // the bit displacement is read at the window's ends and in the histories only.
        let ends = self.next == sc.first || self.next == sc.last;
        let history = sc.history && self.next_phase == 0;
        self.observe_next = if ends || history {
            ROWS
        } else if in_window {
            STRESS_ROWS
        } else {
            2
        };
        match self.observe_next {
            ROWS => self.advance_blocks::<ROWS>(t, live),
            STRESS_ROWS => self.advance_blocks::<STRESS_ROWS>(t, live),
            _ => self.advance_blocks::<2>(t, live),
        }
    }

    #[inline(always)]
    fn y_lin(&self) -> [R; 2] {
        self.y_lin_at(self.t)
    }

    // the forms of a step are those that the block loop of the step before computed
    // (`value`): this step's block loop only prepares the next step's.
    #[inline(always)]
    fn y_lin_ahead(&self, t: f64) -> Option<[R; 2]> {
        Some(self.y_lin_at(t))
    }

    #[inline(always)]
    fn correct(&mut self, forces: [R; 2], live: Mask, stage: bool) {
        let t = R::splat(self.t);
        let [force, torque] = forces;
        // output `k` from displacement form `DISP[k]` (row `2 + DISP[k]`), where computed.
        for (o, &d) in self.out.iter_mut().zip(&DISP) {
            *o = if 2 + d < self.observed {
                self.value[2 + d]
                    + self.constant[2 + d]
                    + self.slope[2 + d] * t
                    + self.force[d][0] * force
                    + self.force[d][1] * torque
            } else {
                R::splat(f64::NAN)
            };
        }
        if stage {
            for l in (0..N).filter(|l| (live >> l) & 1 != 0) {
                let z = &mut self.staged_z[l];
                for st in &self.lanes[l].state {
                    z.extend_from_slice(st.z.as_flattened());
                }
                self.staged_inputs[l].push([self.t, force.lane(l), torque.lane(l)]);
            }
        }
        self.last = forces;
        for r in 0..ROWS {
            self.value[r] =
                self.acc[r] + (self.row_input[r][0] * force + self.row_input[r][1] * torque);
        }
        self.observed = self.observe_next;
    }

    #[inline(always)]
    fn staged_norms(&mut self, l: usize, b: NormBuffers<'_>) -> usize {
        let NormBuffers { ts, q, out, .. } = b;
        let shared = &*self.lanes[l].shared;
        let map = &shared.norm;
        let (z, inputs) = (&self.staged_z[l], &self.staged_inputs[l]);
        let (count, n) = (inputs.len(), shared.n);
        q.resize(STAGED.max(count) * n, 0.0);
        map.rows
            .fused_dots(self.lanes[l].kernel, z, count, &mut self.xt, q);
        let (c0, c1) = (&map.constant[..n], &map.slope[..n]);
        let (g0, g1) = (&map.force[0][..n], &map.force[1][..n]);
        for ((o, y), (&[t, force, torque], &tc)) in out
            .iter_mut()
            .zip(q.chunks_exact_mut(n))
            .zip(inputs.iter().zip(ts))
        {
            // y_i ← y_i + y_0i + y_1i t + Y_gi [f, t_b], element by element (no bounds
            // checks, no chain between elements: it vectorizes), then ‖y‖² in four partial
            // sums (element i into sum i % 4, then the rest in order): four chains of
            // additions side by side instead of one n long.
            for ((((yi, &a), &b), &f0), &f1) in y.iter_mut().zip(c0).zip(c1).zip(g0).zip(g1) {
                *yi = *yi + a + b * t + f0 * force + f1 * torque;
            }
            let (body, tail) = y.as_chunks::<4>();
            let mut part = [0.0f64; 4];
            for v in body {
                for k in 0..4 {
                    part[k] += v[k] * v[k];
                }
            }
            let s = tail
                .iter()
                .fold((part[0] + part[1]) + (part[2] + part[3]), |s, v| s + v * v);
            let rot = map.omega_top * tc;
            *o = s + rot * rot * map.rest;
        }
        self.staged_z[l].clear();
        self.staged_inputs[l].clear();
        count
    }

    #[inline(always)]
    fn outputs(&self) -> [R; 3] {
        self.out
    }

    #[inline(always)]
    fn is_finite(&self, l: usize) -> bool {
        self.lanes[l].is_finite()
    }
}
