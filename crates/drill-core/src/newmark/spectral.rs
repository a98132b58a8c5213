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

use super::block_form::{block_diagonalise, BlockForm};
use super::{DenseSystem, Drive, LinearSystem, Schedule, State, Stepper, NEWMARK_BETA};
use crate::error::Result;
use crate::kernels::blocks::{self, BlockState, Blocks, LANES, ROWS};
use crate::kernels::Kernel;

/// a vector in the `z` basis: for each block of `B`, its two components (`nb` blocks, the
/// last ones zero padding up to a multiple of [`LANES`]).
type ZVec = Vec<[f64; 2]>;

/// `Σ_i x_i y_i`, in order.
fn dot(x: &[f64], y: &[f64]) -> f64 {
    x.iter().zip(y).map(|(p, q)| p * q).sum::<f64>()
}

/// `r · z` for a row and a vector of the `z` basis: first components, then second ones.
fn zdot(r: &ZVec, z: &ZVec) -> f64 {
    let comp = |c: usize| r.iter().zip(z).map(|(a, b)| a[c] * b[c]).sum::<f64>();
    comp(0) + comp(1)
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
    fn vector(&self, x: &[f64]) -> ZVec {
        let (m, qinv) = (self.m, &self.form.qinv);
        let mut z = vec![[0.0; 2]; self.nb];
        for r in 0..m {
            z[r / 2][r % 2] = (0..m).map(|c| qinv[r * m + c] * x[c]).sum::<f64>();
        }
        z
    }

    /// `r Q`: the row `r` on `x` as a row on `z`.
    fn row(&self, r: &[f64]) -> ZVec {
        let (m, q) = (self.m, &self.form.q);
        let mut out = vec![[0.0; 2]; self.nb];
        for c in 0..m {
            out[c / 2][c % 2] = (0..m).map(|k| r[k] * q[k * m + c]).sum::<f64>();
        }
        out
    }
}

/// the recurrence in block-diagonal form, with the state of one run.
#[derive(Debug, Clone)]
pub struct SpectralStepper {
    coef: Vec<Blocks>,
    state: Vec<BlockState>,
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
    /// time of the current step.
    t: f64,
    /// whether `value` holds the displacement forms of the current step, and whether the
    /// next one needs them (the block loop computes the first 2 or all [`ROWS`] forms).
    observed: bool,
    observe_next: bool,
    schedule: Schedule,
    /// the step after the current one and its phase `% schedule.every`.
    next: usize,
    next_phase: usize,
    /// the bit force and torque of the last step (not yet added to `u`).
    last: [f64; 2],
    kernel: Kernel,
}

impl SpectralStepper {
    /// the recurrence of `sys` started from `start` at `t = 0`, its block loop run by
    /// `kernel`; an error when its step map is not safely diagonalisable.
    pub fn new(sys: &DenseSystem, drive: &Drive, start: &State, kernel: Kernel) -> Result<Self> {
        let Drive {
            rows,
            constraint,
            omega_top,
            speed_offset,
            dt,
            schedule,
        } = *drive;
        let n = sys.dim();
        let m = 2 * n;
        let (a, af, at) = sys.step_operator();
        let a = |i: usize, j: usize| a[i * m + j];
        let g = sys.bit_columns();
        let qdt = NEWMARK_BETA * dt * dt;
        let hdt = 0.5 * dt;
        // E w = [Δt² w; Δt w]
        let e = |i: usize| if i < n { dt * dt } else { dt };
        let lift = |w: &[f64]| -> Vec<f64> { (0..m).map(|i| e(i) * w[i % n]).collect() };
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
        let form = block_diagonalise(&t, m)?;
        let nb = form.blocks.len().div_ceil(LANES) * LANES;
        let basis = Basis { form, m, nb };

        // the forms, as rows on x: the bit velocities y_lin = P ṽ + Δt/2 P a_lin, then the
        // displacements ℓ q_{n+1} = ℓ q̃ + Δt²/4 ℓ (a_lin + G f); ℓ A as a row on x.
        let left = |l: &[f64]| -> Vec<f64> {
            (0..m)
                .map(|j| (0..n).map(|i| l[i] * a(i, j)).sum())
                .collect()
        };
        let speed_rows = [rows.bit_u.to_dense(n), rows.bit_theta.to_dense(n)];
        let disp_rows = [
            rows.bit_u.to_dense(n),
            rows.strain.to_dense(n),
            rows.twist.to_dense(n),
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
        let input = [basis.vector(&lift(&g[0])), basis.vector(&lift(&g[1]))];
        let row_input: [[f64; 2]; ROWS] =
            std::array::from_fn(|k| [zdot(&rows_z[k], &input[0]), zdot(&rows_z[k], &input[1])]);
        let (c0, c1) = (basis.vector(&c0x), basis.vector(&c1x));
        // the first predictor x_1 from the initial state.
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
        let z = basis.vector(&x1);
        let value: [f64; ROWS] = std::array::from_fn(|k| zdot(&rows_z[k], &z));
        // reconstruction of q_{n+1}: ([I | 0] - Δt²/4 A) Q, each row in the memory order of
        // `BlockState::z` (per chunk, LANES first then LANES second components).
        let mut recon = vec![0.0; n * 2 * nb];
        for i in 0..n {
            let r: Vec<f64> = (0..m)
                .map(|j| (if j == i { 1.0 } else { 0.0 }) - qdt * a(i, j))
                .collect();
            for (k, rz) in basis.row(&r).iter().enumerate() {
                let (ch, l) = (k / LANES, k % LANES);
                recon[i * 2 * nb + ch * 2 * LANES + l] = rz[0];
                recon[i * 2 * nb + ch * 2 * LANES + LANES + l] = rz[1];
            }
        }

        // block k goes to lane k % LANES of chunk k / LANES.
        let chunks = nb / LANES;
        let mut coef = vec![Blocks::default(); chunks];
        let mut state = vec![BlockState::default(); chunks];
        let blocks = &basis.form.blocks;
        for k in 0..nb {
            let (ch, l) = (k / LANES, k % LANES);
            let c = &mut coef[ch];
            let bk = blocks.get(k).copied().unwrap_or_default();
            for (i, b) in bk.iter().enumerate() {
                c.b[i][l] = *b;
            }
            for comp in 0..2 {
                c.c0[comp][l] = c0[k][comp];
                c.c1[comp][l] = c1[k][comp];
                c.gf[comp][l] = input[0][k][comp];
                c.gt[comp][l] = input[1][k][comp];
                for (row, rz) in c.rows.iter_mut().zip(&rows_z) {
                    row[comp][l] = rz[k][comp];
                }
                // u holds the first predictor (no bit force is pending: `last` = 0)
                state[ch].u[comp][l] = z[k][comp];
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
            t: 0.0,
            observed: true,
            observe_next: true,
            schedule,
            next: 1,
            next_phase: 1 % schedule.every,
            last: [0.0; 2],
            kernel,
        })
    }

    /// `z = u + g_f f + g_t t_b`, `u = B z + c_0 + c_1 t` and the first `R` forms on `u`:
    /// one pass over the blocks per step.
    #[inline(always)]
    fn advance_blocks<const R: usize>(&mut self, t: f64) {
        let acc = blocks::advance::<R>(self.kernel, &self.coef, &mut self.state, self.last, t);
        self.acc[..R].copy_from_slice(&acc);
    }
}

impl Stepper for SpectralStepper {
    #[inline(always)]
    fn advance(&mut self, t: f64) {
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
        self.observe_next = in_window || (sc.history && self.next_phase == 0);
        if self.observe_next {
            self.advance_blocks::<ROWS>(t);
        } else {
            self.advance_blocks::<2>(t);
        }
    }

    #[inline(always)]
    fn y_lin(&self) -> [f64; 2] {
        let t = self.t;
        [
            self.value[0] + self.constant[0] + self.slope[0] * t,
            self.value[1] + self.constant[1] + self.slope[1] * t,
        ]
    }

    #[inline(always)]
    fn correct(&mut self, force: f64, torque: f64, q: Option<&mut [f64]>) {
        let t = self.t;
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
