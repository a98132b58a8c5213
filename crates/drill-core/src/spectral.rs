//! the Newmark step of a reduced model in the eigenbasis of its linear step map.
//!
//! with the predictor `x = [q̃ | ṽ]` of a step (see [`crate::integrate`]), the average
//! acceleration scheme is the linear recurrence
//! `x_{n+2} = T x_{n+1} + E (a_f + a_t Ω t_{n+1}) + E G f_{n+1}`, with
//! `T = [[I, Δt I], [0, I]] - E A`, `E = [Δt² I; Δt I]`, `a_lin = a_f + a_t Ω t - A x` and
//! `G = H Pᵀ` the bit columns. `T` is real and (for a damped structure) diagonalisable:
//! `T Q = Q B` with `B` block diagonal, one `2 x 2` block `[[a, b], [-b, a]]` per complex pair
//! `λ = a + i b` (columns `Re v`, `Im v`) and `diag(λ_1, λ_2)` per two real eigenvalues. in
//! `z = Q⁻¹ x` a step costs about `22 n` multiply-adds instead of the `2 n²` of the dense
//! product, whatever `M_r`, `C_r`, `K_r` (dense random matrices included); the bit velocities
//! and the observed displacements are linear forms of `z`.
//!
//! this is the same recurrence as [`crate::integrate::DenseSystem`] in another basis: results
//! agree to round-off (the decomposition is checked when it is built, and a model whose `T`
//! is not safely diagonalisable keeps the dense step).

// the kernels index several parallel lane arrays by the same lane: explicit indices read best.
#![allow(clippy::needless_range_loop)]

use faer::linalg::solvers::DenseSolveCore;
use faer::Mat;

use crate::error::{DrillError, Result};
use crate::integrate::{DenseSystem, LinearSystem, OutputRows, Stepper, NEWMARK_BETA};

/// lanes of the block loop: fixed, so the summation order (and so every bit of the result)
/// does not depend on the instruction set (SSE2 runs them as four pairs, AVX-512 as one).
const LANES: usize = 8;
const _: () = assert!(
    LANES == 8,
    "advance_avx2 handles LANES = 8 as two 4-wide halves"
);

/// observed linear forms: the two bit velocities, then `bit_u · q`, strain and twist.
const ROWS: usize = 5;

/// the coefficients of `LANES` blocks, stored lane by lane (a layout the compiler turns into
/// vector instructions without bounds checks).
#[derive(Debug, Clone, Copy, Default)]
#[repr(C, align(32))]
struct Lanes {
    /// `B`: `z1' = b[0] z1 + b[1] z2`, `z2' = b[2] z1 + b[3] z2`.
    b: [[f64; LANES]; 4],
    /// `Q⁻¹ E a_f` and `Q⁻¹ E a_t Ω` (with the constraint terms), first and second component.
    c0: [[f64; LANES]; 2],
    c1: [[f64; LANES]; 2],
    /// `Q⁻¹ E g_0`, `Q⁻¹ E g_1`: the bit force and torque inputs.
    gf: [[f64; LANES]; 2],
    gt: [[f64; LANES]; 2],
    /// the observed forms in the `z` basis.
    rows: [[[f64; LANES]; 2]; ROWS],
}

/// `z` (the predictor of the current step in the eigenbasis) and `u = B z + c` (the next one
/// without the current bit forces) of `LANES` blocks.
#[derive(Debug, Clone, Copy, Default)]
#[repr(C, align(32))]
struct LaneState {
    z: [[f64; LANES]; 2],
    u: [[f64; LANES]; 2],
}

/// the recurrence in block-diagonal form, with the state of one run.
#[derive(Debug, Clone)]
pub struct SpectralStepper {
    coef: Vec<Lanes>,
    state: Vec<LaneState>,
    /// `rows · Q⁻¹ E g_k`: how a bit force moves each form of the next step.
    row_input: [[f64; 2]; ROWS],
    /// constant and time coefficients of each form; bit-force coefficients of the
    /// displacement forms (`q_{n+1}` contains `Δt²/4 G f_{n+1}`).
    constant: [f64; ROWS],
    slope: [f64; ROWS],
    force: [[f64; 2]; 3],
    /// `q_{n+1} = R z + r_0 + r_1 t + Δt²/4 G f`: `R` row-major `n × 2 nb`, each row in the
    /// memory order of the `z` of `state`.
    recon: Vec<f64>,
    recon0: Vec<f64>,
    recon1: Vec<f64>,
    recon_g: [Vec<f64>; 2],
    n: usize,
    value: [f64; ROWS],
    acc: [f64; ROWS],
    out: [f64; 3],
    /// whether `value` holds the displacement forms (see [`Stepper::advance`]).
    observed: bool,
    observe_next: bool,
    /// the bit force and torque of the last step (not yet added to `u`).
    last: [f64; 2],
    /// the vector instructions of the block loop (same results with each).
    isa: Isa,
}

/// the instruction set of the block loop, detected at run time (AVX-512 measured slower than
/// AVX2 here: 8.9 vs 7.8 ms for the 13-mode realization).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Isa {
    Portable,
    Avx2,
}

impl Isa {
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                return Isa::Avx2;
            }
        }
        Isa::Portable
    }
}

/// the block-diagonal form `T Q = Q B` of a real square matrix (row-major `m × m`):
/// `(Q, Q⁻¹, blocks)` with `Q`, `Q⁻¹` row-major, blocks `[b11, b12, b21, b22]`.
#[allow(clippy::type_complexity)]
fn block_diagonalise(t: &[f64], m: usize) -> Result<(Vec<f64>, Vec<f64>, Vec<[f64; 4]>)> {
    let tm = Mat::<f64>::from_fn(m, m, |i, j| t[i * m + j]);
    let evd = tm.eigen().map_err(|e| {
        DrillError::Numerical(format!("eigen decomposition of the step map: {e:?}"))
    })?;
    let (s, u) = (evd.S().column_vector(), evd.U());
    let mut cols: Vec<Vec<f64>> = Vec::with_capacity(m);
    let mut blocks = Vec::with_capacity(m / 2);
    let mut reals: Vec<(f64, Vec<f64>)> = Vec::new();
    let mut j = 0;
    while j < m {
        let l = s[j];
        if l.im == 0.0 {
            reals.push((l.re, (0..m).map(|i| u[(i, j)].re).collect()));
            j += 1;
        } else {
            if j + 1 >= m {
                return Err(DrillError::Numerical("unpaired complex eigenvalue".into()));
            }
            cols.push((0..m).map(|i| u[(i, j)].re).collect());
            cols.push((0..m).map(|i| u[(i, j)].im).collect());
            blocks.push([l.re, l.im, -l.im, l.re]);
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
    let qinv = q.partial_piv_lu().inverse();
    // check: Q⁻¹ Q = I and Q⁻¹ T Q = B, relative to the scales of T and of the basis.
    let qq = &qinv * &q;
    let b = &qinv * (&tm * &q);
    let mut err_id: f64 = 0.0;
    let mut err_b: f64 = 0.0;
    let tscale = (0..m)
        .flat_map(|i| (0..m).map(move |j| (i, j)))
        .map(|(i, j)| tm[(i, j)].abs())
        .fold(0.0, f64::max);
    for i in 0..m {
        for j in 0..m {
            let id = if i == j { 1.0 } else { 0.0 };
            err_id = err_id.max((qq[(i, j)] - id).abs());
            let (bi, bj) = (i / 2, j / 2);
            let expect = if bi == bj {
                blocks[bi][2 * (i % 2) + (j % 2)]
            } else {
                0.0
            };
            err_b = err_b.max((b[(i, j)] - expect).abs());
        }
    }
    let norm_inf = |a: &Mat<f64>| {
        (0..m)
            .map(|i| (0..m).map(|j| a[(i, j)].abs()).sum::<f64>())
            .fold(0.0, f64::max)
    };
    // round-off in `z` reaches `x` amplified by cond(Q): the drill-string models have
    // cond(Q) ≈ 5e2-1e4 (errors 1e-15-1e-11); a nearly defective map has a huge one.
    let cond = norm_inf(&q) * norm_inf(&qinv);
    // (a zero or non-finite basis gives cond = 0 or NaN: refused too; any inverse has
    // cond >= 1.)
    let finite = (0..m).all(|i| (0..m).all(|j| q[(i, j)].is_finite() && qinv[(i, j)].is_finite()));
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
        for i in 0..m {
            for j in 0..m {
                v[i * m + j] = a[(i, j)];
            }
        }
        v
    };
    Ok((to_vec(&q), to_vec(&qinv), blocks))
}

impl SpectralStepper {
    /// the recurrence of `sys` started from the state `(q, v, a)` at `t = 0`; `constraint`
    /// is the row `b` of the imposed top rotation `b q = Ω t` (free-free basis).
    /// `speed_offset` is added to the bit speed (the imposed rotation of the clamped-top
    /// basis), `omega_top` is `Ω` (rad/s).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        sys: &DenseSystem,
        rows: &OutputRows,
        constraint: Option<&crate::model::Row>,
        speed_offset: f64,
        omega_top: f64,
        dt: f64,
        q0: &[f64],
        v0: &[f64],
        a0: &[f64],
    ) -> Result<Self> {
        let n = sys.dim();
        let m = 2 * n;
        let (a, af, at) = sys.step_operator();
        let g = sys.bit_columns();
        let qdt = NEWMARK_BETA * dt * dt;
        let hdt = 0.5 * dt;
        let lift = |w: &[f64]| -> Vec<f64> {
            // E w = [Δt² w; Δt w]
            let mut x = vec![0.0; m];
            for i in 0..n {
                x[i] = dt * dt * w[i];
                x[n + i] = dt * w[i];
            }
            x
        };
        // T = Φ - E A (row-major m × m)
        let mut t = vec![0.0; m * m];
        for i in 0..n {
            for j in 0..m {
                let phi_q = if j == i {
                    1.0
                } else if j == n + i {
                    dt
                } else {
                    0.0
                };
                let phi_v = if j == n + i { 1.0 } else { 0.0 };
                t[i * m + j] = phi_q - dt * dt * a[i * m + j];
                t[(n + i) * m + j] = phi_v - dt * a[i * m + j];
            }
        }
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
        let (qm, qinv, blocks) = block_diagonalise(&t, m)?;
        let nb = blocks.len().div_ceil(LANES) * LANES;
        // z-basis vector Q⁻¹ x, split into the first and second component of each block.
        let to_z = |x: &[f64]| -> [Vec<f64>; 2] {
            let mut out = [vec![0.0; nb], vec![0.0; nb]];
            for r in 0..m {
                let s: f64 = (0..m).map(|c| qinv[r * m + c] * x[c]).sum();
                out[r % 2][r / 2] = s;
            }
            out
        };
        // a row on x → the row on z: r Q.
        let row_z = |r: &[f64]| -> [Vec<f64>; 2] {
            let mut out = [vec![0.0; nb], vec![0.0; nb]];
            for c in 0..m {
                let s: f64 = (0..m).map(|k| r[k] * qm[k * m + c]).sum();
                out[c % 2][c / 2] = s;
            }
            out
        };
        let dense = |row: &crate::model::Row| row.to_dense(n);
        let dot = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(p, q)| p * q).sum::<f64>();
        // ℓ A as a row on x
        let left = |l: &[f64]| -> Vec<f64> {
            (0..m)
                .map(|j| (0..n).map(|i| l[i] * a[i * m + j]).sum())
                .collect()
        };
        let speed_rows = [dense(&rows.bit_u), dense(&rows.bit_theta)];
        let disp_rows = [dense(&rows.bit_u), dense(&rows.strain), dense(&rows.twist)];
        let mut x_rows: Vec<Vec<f64>> = Vec::with_capacity(ROWS);
        let mut constant = [0.0; ROWS];
        let mut slope = [0.0; ROWS];
        let mut force = [[0.0; 2]; 3];
        for (k, p) in speed_rows.iter().enumerate() {
            // y_lin = P ṽ + Δt/2 P a_lin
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
            // ℓ q_{n+1} = ℓ q̃ + Δt²/4 ℓ (a_lin + G f)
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
        let rows_z: Vec<[Vec<f64>; 2]> = x_rows.iter().map(|r| row_z(r)).collect();
        let rows_z: [[Vec<f64>; 2]; ROWS] = std::array::from_fn(|k| rows_z[k].clone());
        let input = [to_z(&lift(&g[0])), to_z(&lift(&g[1]))];
        let zdot = |r: &[Vec<f64>; 2], x: &[Vec<f64>; 2]| dot(&r[0], &x[0]) + dot(&r[1], &x[1]);
        let row_input: [[f64; 2]; ROWS] =
            std::array::from_fn(|k| [zdot(&rows_z[k], &input[0]), zdot(&rows_z[k], &input[1])]);
        let mut b = [vec![0.0; nb], vec![0.0; nb], vec![0.0; nb], vec![0.0; nb]];
        for (k, blk) in blocks.iter().enumerate() {
            for c in 0..4 {
                b[c][k] = blk[c];
            }
        }
        // reconstruction of q_{n+1}: ([I | 0] - Δt²/4 A) Q
        let mut recon = vec![0.0; n * 2 * nb];
        for i in 0..n {
            let r: Vec<f64> = (0..m)
                .map(|j| (if j == i { 1.0 } else { 0.0 }) - qdt * a[i * m + j])
                .collect();
            let rz = row_z(&r);
            for k in 0..nb {
                // the layout of `LaneState::z`: per chunk, LANES first then LANES second
                // components.
                let (ch, l) = (k / LANES, k % LANES);
                recon[i * 2 * nb + ch * 2 * LANES + l] = rz[0][k];
                recon[i * 2 * nb + ch * 2 * LANES + LANES + l] = rz[1][k];
            }
        }
        // x_1 from the initial state
        let x1: Vec<f64> = (0..m)
            .map(|j| {
                if j < n {
                    q0[j] + dt * v0[j] + qdt * a0[j]
                } else {
                    v0[j - n] + hdt * a0[j - n]
                }
            })
            .collect();
        let z = to_z(&x1);
        let value: [f64; ROWS] = std::array::from_fn(|k| zdot(&rows_z[k], &z));
        let chunks = nb / LANES;
        let mut coef = vec![Lanes::default(); chunks];
        let mut state = vec![LaneState::default(); chunks];
        let (c0, c1) = (to_z(&c0x), to_z(&c1x));
        for k in 0..nb {
            let (ch, l) = (k / LANES, k % LANES);
            let c = &mut coef[ch];
            for i in 0..4 {
                c.b[i][l] = b[i][k];
            }
            for comp in 0..2 {
                c.c0[comp][l] = c0[comp][k];
                c.c1[comp][l] = c1[comp][k];
                c.gf[comp][l] = input[0][comp][k];
                c.gt[comp][l] = input[1][comp][k];
                for r in 0..ROWS {
                    c.rows[r][comp][l] = rows_z[r][comp][k];
                }
                // u holds the first predictor (no bit force is pending: `last` = 0)
                state[ch].u[comp][l] = z[comp][k];
            }
        }
        Ok(Self {
            coef,
            state,
            row_input,
            constant,
            slope,
            force,
            recon,
            recon0: af.iter().map(|x| qdt * x).collect(),
            recon1: at_omega.iter().map(|x| qdt * x).collect(),
            recon_g: [
                g[0].iter().map(|x| qdt * x).collect(),
                g[1].iter().map(|x| qdt * x).collect(),
            ],
            n,
            value,
            acc: [0.0; ROWS],
            out: [0.0; 3],
            observed: true,
            observe_next: true,
            last: [0.0; 2],
            isa: Isa::detect(),
        })
    }
}

impl SpectralStepper {
    /// `z = u + g_f f + g_t t_b` (the predictor of this step, with the last bit forces),
    /// `u = B z + c_0 + c_1 t` (the next predictor without this step's bit forces) and the
    /// first `R` forms on `u`: one pass over the blocks per step.
    #[inline(always)]
    fn advance_blocks<const R: usize>(&mut self, t: f64) {
        #[cfg(target_arch = "x86_64")]
        match self.isa {
            Isa::Avx2 => {
                // SAFETY: `Isa::Avx2` is chosen only when the CPU has AVX2.
                let acc = unsafe { advance_avx2::<R>(&self.coef, &mut self.state, self.last, t) };
                self.acc[..R].copy_from_slice(&acc);
                return;
            }
            Isa::Portable => {}
        }
        let acc = advance_portable::<R>(&self.coef, &mut self.state, self.last, t);
        self.acc[..R].copy_from_slice(&acc);
    }
}

/// the block loop of [`SpectralStepper::advance`] in plain Rust. every operation, and its
/// order, is the one of [`advance_avx2`] lane by lane, so both give the same bits.
#[inline(always)]
fn advance_portable<const R: usize>(
    coef: &[Lanes],
    state: &mut [LaneState],
    last: [f64; 2],
    t: f64,
) -> [f64; R] {
    let [force, torque] = last;
    let mut acc = [[0.0f64; LANES]; R];
    for (c, s) in coef.iter().zip(state.iter_mut()) {
        let mut z = [[0.0f64; LANES]; 2];
        for comp in 0..2 {
            for l in 0..LANES {
                z[comp][l] = s.u[comp][l] + (c.gf[comp][l] * force + c.gt[comp][l] * torque);
            }
        }
        let mut u = [[0.0f64; LANES]; 2];
        for comp in 0..2 {
            for l in 0..LANES {
                u[comp][l] = (c.b[2 * comp][l] * z[0][l] + c.b[2 * comp + 1][l] * z[1][l])
                    + (c.c0[comp][l] + c.c1[comp][l] * t);
            }
        }
        for (r, acc) in acc.iter_mut().enumerate() {
            for l in 0..LANES {
                acc[l] += c.rows[r][0][l] * u[0][l] + c.rows[r][1][l] * u[1][l];
            }
        }
        s.z = z;
        s.u = u;
    }
    // lanes summed pairwise in a fixed order: (l, l+4), then (l, l+2), then (0, 1).
    std::array::from_fn(|r| {
        let a = &acc[r];
        let h: [f64; 4] = std::array::from_fn(|l| a[l] + a[l + 4]);
        let q = [h[0] + h[2], h[1] + h[3]];
        q[0] + q[1]
    })
}

/// [`advance_portable`] with AVX2 vectors: two `4 x f64` halves per `LANES` blocks.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn advance_avx2<const R: usize>(
    coef: &[Lanes],
    state: &mut [LaneState],
    last: [f64; 2],
    t: f64,
) -> [f64; R] {
    use std::arch::x86_64::*;
    let f = _mm256_set1_pd(last[0]);
    let tq = _mm256_set1_pd(last[1]);
    let tt = _mm256_set1_pd(t);
    let mut acc = [[_mm256_setzero_pd(); 2]; R];
    macro_rules! ld {
        ($a:expr, $o:expr) => {
            _mm256_loadu_pd($a.as_ptr().add($o))
        };
    }
    for (c, s) in coef.iter().zip(state.iter_mut()) {
        for (h, o) in [(0usize, 0usize), (1, 4)] {
            let mut z = [_mm256_setzero_pd(); 2];
            for comp in 0..2 {
                z[comp] = _mm256_fmadd_pd(
                    ld!(c.gt[comp], o),
                    tq,
                    _mm256_fmadd_pd(ld!(c.gf[comp], o), f, ld!(s.u[comp], o)),
                );
            }
            let mut u = [_mm256_setzero_pd(); 2];
            for comp in 0..2 {
                u[comp] = _mm256_fmadd_pd(
                    ld!(c.b[2 * comp], o),
                    z[0],
                    _mm256_fmadd_pd(
                        ld!(c.b[2 * comp + 1], o),
                        z[1],
                        _mm256_fmadd_pd(ld!(c.c1[comp], o), tt, ld!(c.c0[comp], o)),
                    ),
                );
            }
            for (r, acc) in acc.iter_mut().enumerate() {
                acc[h] = _mm256_fmadd_pd(
                    ld!(c.rows[r][0], o),
                    u[0],
                    _mm256_fmadd_pd(ld!(c.rows[r][1], o), u[1], acc[h]),
                );
            }
            for comp in 0..2 {
                _mm256_storeu_pd(s.z[comp].as_mut_ptr().add(o), z[comp]);
                _mm256_storeu_pd(s.u[comp].as_mut_ptr().add(o), u[comp]);
            }
        }
    }
    std::array::from_fn(|r| {
        let h = _mm256_add_pd(acc[r][0], acc[r][1]);
        let q = _mm_add_pd(_mm256_castpd256_pd128(h), _mm256_extractf128_pd::<1>(h));
        _mm_cvtsd_f64(_mm_add_sd(q, _mm_unpackhi_pd(q, q)))
    })
}

impl Stepper for SpectralStepper {
    #[inline(always)]
    fn advance(&mut self, t: f64, observe_next: bool) {
        // u = B z + c_0 + c_1 t (the next predictor without this step's bit forces) and the
        // forms on it: only needed at the end of this step's bit solve, so the two overlap.
        self.observe_next = observe_next;
        if observe_next {
            self.advance_blocks::<ROWS>(t);
        } else {
            self.advance_blocks::<2>(t);
        }
    }

    #[inline(always)]
    fn y_lin(&self, t: f64) -> [f64; 2] {
        [
            self.value[0] + self.constant[0] + self.slope[0] * t,
            self.value[1] + self.constant[1] + self.slope[1] * t,
        ]
    }

    #[inline(always)]
    fn correct(&mut self, t: f64, force: f64, torque: f64, q: Option<&mut [f64]>) {
        if !self.observed {
            self.out = [f64::NAN; 3];
        }
        for k in (0..3).filter(|_| self.observed) {
            self.out[k] = self.value[2 + k]
                + self.constant[2 + k]
                + self.slope[2 + k] * t
                + self.force[k][0] * force
                + self.force[k][1] * torque;
        }
        if let Some(q) = q {
            let nb = self.state.len() * LANES;
            for (i, qi) in q.iter_mut().enumerate().take(self.n) {
                let row = &self.recon[i * 2 * nb..(i + 1) * 2 * nb];
                let mut s = 0.0;
                for (w, st) in row.chunks_exact(2 * LANES).zip(&self.state) {
                    s += crate::linalg::dot(w, st.z.as_flattened());
                }
                *qi = s
                    + self.recon0[i]
                    + self.recon1[i] * t
                    + self.recon_g[0][i] * force
                    + self.recon_g[1][i] * torque;
            }
        }
        self.last = [force, torque];
        for r in 0..ROWS {
            self.value[r] =
                self.acc[r] + (self.row_input[r][0] * force + self.row_input[r][1] * torque);
        }
        self.observed = self.observe_next;
    }

    #[inline(always)]
    fn outputs(&self) -> [f64; 3] {
        self.out
    }

    fn is_finite(&self) -> bool {
        self.state
            .iter()
            .all(|s| s.u.iter().flatten().all(|x| x.is_finite()))
    }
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
        let (q, qinv, blocks) = block_diagonalise(&t, 4).unwrap();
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
        assert!(r.is_err(), "{:?}", r.map(|x| x.2));
    }

    #[test]
    fn vector_and_portable_block_loops_agree() {
        // a deterministic pseudo-random fill of two chunks.
        let mut x = 0.123456789f64;
        let mut next = || {
            x = (x * 997.0 + 0.1).fract();
            x - 0.5
        };
        let mut coef = vec![Lanes::default(); 2];
        let mut state = vec![LaneState::default(); 2];
        for c in coef.iter_mut() {
            for a in
                c.b.iter_mut()
                    .chain(&mut c.c0)
                    .chain(&mut c.c1)
                    .chain(&mut c.gf)
                    .chain(&mut c.gt)
            {
                a.iter_mut().for_each(|v| *v = next());
            }
            for r in c.rows.iter_mut() {
                r.iter_mut().flatten().for_each(|v| *v = next());
            }
        }
        for s in state.iter_mut() {
            s.u.iter_mut().flatten().for_each(|v| *v = next());
        }
        let mut s2 = state.clone();
        let a = advance_portable::<ROWS>(&coef, &mut state, [1.5e5, -2e3], 61.25);
        if Isa::detect() == Isa::Avx2 {
            // SAFETY: detected above.
            let b = unsafe { advance_avx2::<ROWS>(&coef, &mut s2, [1.5e5, -2e3], 61.25) };
            for (x, y) in a.iter().zip(&b) {
                assert!((x - y).abs() <= 1e-12 * x.abs().max(1.0), "{x} vs {y}");
            }
            for (p, q) in state.iter().zip(&s2) {
                for (x, y) in p.u.iter().flatten().zip(q.u.iter().flatten()) {
                    assert!((x - y).abs() <= 1e-12 * x.abs().max(1.0));
                }
            }
        }
    }
}
