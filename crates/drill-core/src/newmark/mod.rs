//! implicit Newmark, average acceleration (`γ = 1/2`, `β = 1/4`), with the nonlinear bit law
//! solved by Newton on the two bit velocities (SPEC 3, [`crate::bitrock::newton`]).
//!
//! per step, with `q̃ = q + Δt v + Δt²/4 a` and `ṽ = v + Δt/2 a`, the linear part gives
//! `a_lin = H (F - C ṽ - K q̃) + h c(t)` (`H` the inverse of `S = M + Δt/2 C + Δt²/4 K`
//! restricted to the constraint `b q = Ω t` when there is one), and the bit velocities
//! `y = P v_{n+1}` solve the 2 x 2 nonlinear system `y = y_lin + Δt/2 W f(y)`, `W = P H Pᵀ`.
//! then `a = a_lin + H Pᵀ f(y)`: exact for the linear part, no fixed point.
//!
//! - [`dense`]: the linear part of a reduced model, dense;
//! - [`tridiag`]: the linear part of the full-order model, two tridiagonal fields;
//! - [`spectral`]: the reduced model's step in the eigenbasis of its step map `T = Φ - E A`;
//! - [`block_form`]: the real block-diagonal form `T Q = Q B` of that map.

pub mod block_form;
pub mod dense;
pub mod near_form;
pub mod spectral;
pub mod tri_lanes;
pub mod tridiag;

pub use dense::DenseSystem;
pub use spectral::{SpectralBatch, SpectralStepper};
pub use tri_lanes::TriBatch;
pub use tridiag::TriSystem;

use crate::kernels::lanes::{Mask, Pack};
use crate::modal::{DynamicModel, NormFrame, Observations, Row};

/// `β` of the average acceleration scheme.
pub const NEWMARK_BETA: f64 = 0.25;

/// rows per register block of the dense column sum.
const BLOCK: usize = 8;

/// the linear structural part of a time step.
pub trait LinearSystem: Sync {
    fn dim(&self) -> usize;
    /// `out = a_lin(q̃, ṽ)` with the constraint target `Ω t_{n+1}`; `x = [q̃ | ṽ]`.
    fn linear_acceleration(&self, x: &[f64], target: f64, out: &mut [f64]);
    /// the columns `H Pᵀ` of the two bit DOFs.
    fn bit_columns(&self) -> &[Vec<f64>; 2];
    /// consistent initial acceleration: `M a + bᵀ λ = F - C v - K q + Pᵀ f`, `b a = 0`.
    fn initial_acceleration(
        &self,
        q: &[f64],
        v: &[f64],
        bit: [f64; 2],
        obs: &Observations,
    ) -> Vec<f64>;
}

/// `Δt/2 W = Δt/2 P H Pᵀ`: how the bit forces move the bit velocities within a step.
pub fn coupling<L: LinearSystem>(sys: &L, obs: &Observations, dt: f64) -> [[f64; 2]; 2] {
    let g = sys.bit_columns();
    let p = [&obs.bit_u, &obs.bit_theta];
    let mut hw = [[0.0; 2]; 2];
    for k in 0..2 {
        for l in 0..2 {
            hw[k][l] = 0.5 * dt * p[k].dot(&g[l]);
        }
    }
    hw
}

/// the rows observed at every step: the bit DOFs and the strain `u'` and twist `θ'` of the
/// stress element (finite differences over the element, 1/m).
#[derive(Debug, Clone, PartialEq)]
pub struct OutputRows {
    pub bit_u: Row,
    pub bit_theta: Row,
    pub strain: Row,
    pub twist: Row,
}

/// the steps whose displacement forms (`bit_u · q`, strain, twist) are read: those of the
/// metrics window `first ..= last` and, when the whole history is recorded, every
/// `every`-th step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Schedule {
    pub first: usize,
    pub last: usize,
    pub every: usize,
    pub history: bool,
    /// whether the window's checkpoints take the displacement norm (the integral of
    /// `‖ū‖²` of the paper's `conv(n_s)`); without it that metric is NaN and a reduced model's
    /// spectral step builds no norm map.
    pub norm: bool,
}

impl Schedule {
    /// whether `step` is observed; `phase` is `step % every`.
    #[inline(always)]
    pub fn observed(&self, step: usize, phase: usize) -> bool {
        (step >= self.first && step <= self.last) || (self.history && phase == 0)
    }
}

/// what a stepper needs of the model besides its linear system.
#[derive(Debug, Clone, Copy)]
pub struct Drive<'a> {
    pub rows: &'a OutputRows,
    /// the row `b` of the imposed top rotation `b q = Ω t` (free-free basis).
    pub constraint: Option<&'a Row>,
    /// `Ω` (rad/s).
    pub omega_top: f64,
    /// added to the observed bit speed (the imposed rotation of the clamped-top basis).
    pub speed_offset: f64,
    /// `Δt` (s).
    pub dt: f64,
    pub schedule: Schedule,
    /// the frame of the displacement norm of a reduced model (the spectral step maps its
    /// staged states to it directly).
    pub norm: Option<&'a NormFrame>,
}

/// the state `(q, v, a)` at `t = 0`.
#[derive(Debug, Clone)]
pub struct State {
    pub q: Vec<f64>,
    pub v: Vec<f64>,
    pub a: Vec<f64>,
}

/// the linear part of a run as the time loop sees it: one Newmark step, split around the
/// `2 x 2` bit solve.
pub trait Stepper {
    /// starts the step to time `t` (s): its linear part, from the state and bit forces of the
    /// last step.
    fn advance(&mut self, t: f64);
    /// the bit velocities `y_lin = P v_{n+1}` of the linear part of the step (after
    /// [`Stepper::advance`]), i.e. without this step's bit forces (`u̇` in m/s, total `ω` in
    /// rad/s).
    fn y_lin(&self) -> [f64; 2];
    /// ends the step with its converged bit force (N) and torque (N m); `q` receives the
    /// generalized displacements `q_{n+1}` when given.
    fn correct(&mut self, force: f64, torque: f64, q: Option<&mut [f64]>);
    /// `[bit_u · q, strain · q, twist · q]` of the last corrected state (NaN on the steps
    /// that the [`Schedule`] does not observe, where a stepper may skip them).
    fn outputs(&self) -> [f64; 3];
    /// whether the state is finite.
    fn is_finite(&self) -> bool;
}

/// the linear parts of the `N` lanes of a batch as the time loop sees them, their bit
/// velocities and forces in the lanes of `R` (one [`Stepper`] per lane, [`Steppers`], or one
/// system stepped in every lane at once).
pub trait Batch<R: Pack<N>, const N: usize> {
    /// starts the step to time `t` (s) in the lanes of `live` (see [`Stepper::advance`]).
    fn advance(&mut self, t: f64, live: Mask);
    /// `y_lin` of every lane (see [`Stepper::y_lin`]).
    fn y_lin(&self) -> [R; 2];
    /// `y_lin` of the step to time `t` (s) before its [`Batch::advance`], where the batch
    /// knows it then (the same values as [`Batch::y_lin`] after it); `None` elsewhere. with
    /// it the time loop solves the step's bit problem first and advances after it, so that
    /// the two, which do not depend on each other, overlap.
    #[inline(always)]
    fn y_lin_ahead(&self, t: f64) -> Option<[R; 2]> {
        let _ = t;
        None
    }
    /// ends the step of the lanes of `live` with their bit forces `[force, torque]`; with
    /// `stage`, each of them keeps what gives its `q_{n+1}` (a checkpoint; at most [`STAGED`]
    /// before [`Batch::staged_norms`]).
    fn correct(&mut self, forces: [R; 2], live: Mask, stage: bool);
    /// the displacement norms ([`DynamicModel::displacement_norm`]) of the checkpoints that
    /// lane `l` kept since the last call, in order, at the times `b.ts`, into `b.out`, and how
    /// many; forgets them.
    fn staged_norms(&mut self, l: usize, b: NormBuffers<'_>) -> usize;
    /// `[bit_u · q, strain · q, twist · q]` of every lane (see [`Stepper::outputs`]).
    fn outputs(&self) -> [R; 3];
    /// whether the state of lane `l` is finite.
    fn is_finite(&self, l: usize) -> bool;
}

/// what [`Batch::staged_norms`] reads and writes: the lane's model, the times of its kept
/// checkpoints, working memory (`q`, `scratch`) and the norms.
pub struct NormBuffers<'a> {
    pub model: &'a DynamicModel,
    pub ts: &'a [f64],
    pub q: &'a mut Vec<f64>,
    pub scratch: &'a mut Vec<f64>,
    pub out: &'a mut [f64],
}

/// the checkpoints a lane keeps before their displacement norms are taken together
/// ([`Batch::staged_norms`]): the matrix that maps a kept state to its norm is read once per
/// tile of them instead of once per checkpoint.
pub const STAGED: usize = 8;

/// the `q_{n+1}` of the checkpoints kept by each of `N` lanes, [`STAGED`] columns of `n`.
#[derive(Debug, Clone)]
pub struct Staged<const N: usize> {
    n: usize,
    columns: [Vec<f64>; N],
    count: [usize; N],
}

impl<const N: usize> Staged<N> {
    pub fn new(n: usize) -> Self {
        Self {
            n,
            columns: std::array::from_fn(|_| vec![0.0; STAGED * n]),
            count: [0; N],
        }
    }

    /// the column of lane `l`'s next checkpoint.
    #[inline(always)]
    pub fn next(&mut self, l: usize) -> &mut [f64] {
        let (c, n) = (self.count[l], self.n);
        self.count[l] += 1;
        &mut self.columns[l][c * n..(c + 1) * n]
    }

    /// the displacement norms of lane `l`'s columns at the times `b.ts` into `b.out` (the
    /// columns swapped into `b.q`, no copy), and how many; forgets them.
    #[inline(always)]
    pub fn norms(&mut self, l: usize, b: NormBuffers<'_>) -> usize {
        let NormBuffers {
            model,
            ts,
            q,
            scratch,
            out,
        } = b;
        q.resize(STAGED * self.n, 0.0);
        std::mem::swap(q, &mut self.columns[l]);
        let count = std::mem::take(&mut self.count[l]);
        model.displacement_norms(&q[..count * self.n], &ts[..count], scratch, out);
        count
    }
}

/// one [`Stepper`] per lane.
pub struct Steppers<S, const N: usize> {
    pub steppers: [S; N],
    staged: Staged<N>,
}

impl<S, const N: usize> Steppers<S, N> {
    /// the lanes `steppers` of a model with `n` generalized displacements.
    pub fn new(steppers: [S; N], n: usize) -> Self {
        Self {
            steppers,
            staged: Staged::new(n),
        }
    }
}

impl<S: Stepper, R: Pack<N>, const N: usize> Batch<R, N> for Steppers<S, N> {
    #[inline(always)]
    fn advance(&mut self, t: f64, live: Mask) {
        for (l, s) in self.steppers.iter_mut().enumerate() {
            if (live >> l) & 1 != 0 {
                s.advance(t);
            }
        }
    }

    #[inline(always)]
    fn y_lin(&self) -> [R; 2] {
        let y: [[f64; 2]; N] = std::array::from_fn(|l| self.steppers[l].y_lin());
        [
            R::pack(std::array::from_fn(|l| y[l][0])),
            R::pack(std::array::from_fn(|l| y[l][1])),
        ]
    }

    #[inline(always)]
    fn correct(&mut self, forces: [R; 2], live: Mask, stage: bool) {
        for (l, s) in self.steppers.iter_mut().enumerate() {
            if (live >> l) & 1 != 0 {
                let ql = if stage {
                    Some(self.staged.next(l))
                } else {
                    None
                };
                s.correct(forces[0].lane(l), forces[1].lane(l), ql);
            }
        }
    }

    #[inline(always)]
    fn staged_norms(&mut self, l: usize, b: NormBuffers<'_>) -> usize {
        self.staged.norms(l, b)
    }

    #[inline(always)]
    fn outputs(&self) -> [R; 3] {
        let o: [[f64; 3]; N] = std::array::from_fn(|l| self.steppers[l].outputs());
        std::array::from_fn(|k| R::pack(std::array::from_fn(|l| o[l][k])))
    }

    fn is_finite(&self, l: usize) -> bool {
        self.steppers[l].is_finite()
    }
}

/// the Newmark step in the original coordinates, for any [`LinearSystem`].
pub struct NewmarkStepper<'a, L: LinearSystem> {
    sys: &'a L,
    rows: &'a OutputRows,
    speed_offset: f64,
    omega_top: f64,
    dt: f64,
    q: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    /// `[q̃ | ṽ]`
    x: Vec<f64>,
    al: Vec<f64>,
    y_lin: [f64; 2],
    out: [f64; 3],
}

impl<'a, L: LinearSystem> NewmarkStepper<'a, L> {
    /// the step of `sys` from the state `start` at `t = 0`.
    pub fn new(sys: &'a L, drive: &Drive<'a>, start: State) -> Self {
        let n = sys.dim();
        Self {
            sys,
            rows: drive.rows,
            speed_offset: drive.speed_offset,
            omega_top: drive.omega_top,
            dt: drive.dt,
            q: start.q,
            v: start.v,
            a: start.a,
            x: vec![0.0; 2 * n],
            al: vec![0.0; n],
            y_lin: [f64::NAN; 2],
            out: [0.0; 3],
        }
    }
}

impl<L: LinearSystem> Stepper for NewmarkStepper<'_, L> {
    #[inline(always)]
    fn advance(&mut self, t: f64) {
        let (dt, hdt, qdt) = (self.dt, 0.5 * self.dt, NEWMARK_BETA * self.dt * self.dt);
        let n = self.q.len();
        {
            let (qp, vp) = self.x.split_at_mut(n);
            for ((((qp, vp), q), v), a) in qp
                .iter_mut()
                .zip(vp.iter_mut())
                .zip(&self.q)
                .zip(&self.v)
                .zip(&self.a)
            {
                *qp = q + dt * v + qdt * a;
                *vp = v + hdt * a;
            }
        }
        self.sys
            .linear_acceleration(&self.x, self.omega_top * t, &mut self.al);
        let vp = &self.x[n..];
        let r = self.rows;
        self.y_lin = [
            r.bit_u.dot(vp) + hdt * r.bit_u.dot(&self.al),
            r.bit_theta.dot(vp) + hdt * r.bit_theta.dot(&self.al) + self.speed_offset,
        ];
    }

    #[inline(always)]
    fn y_lin(&self) -> [f64; 2] {
        self.y_lin
    }

    #[inline(always)]
    fn correct(&mut self, force: f64, torque: f64, q_out: Option<&mut [f64]>) {
        let (hdt, qdt) = (0.5 * self.dt, NEWMARK_BETA * self.dt * self.dt);
        let n = self.q.len();
        let g = self.sys.bit_columns();
        let (qp, vp) = self.x.split_at(n);
        for (((((a, q), v), al), (g0, g1)), (qp, vp)) in self
            .a
            .iter_mut()
            .zip(self.q.iter_mut())
            .zip(self.v.iter_mut())
            .zip(&self.al)
            .zip(g[0].iter().zip(&g[1]))
            .zip(qp.iter().zip(vp))
        {
            *a = al + g0 * force + g1 * torque;
            *q = qp + qdt * *a;
            *v = vp + hdt * *a;
        }
        let r = self.rows;
        self.out = [
            r.bit_u.dot(&self.q),
            r.strain.dot(&self.q),
            r.twist.dot(&self.q),
        ];
        if let Some(out) = q_out {
            out.copy_from_slice(&self.q);
        }
    }

    #[inline(always)]
    fn outputs(&self) -> [f64; 3] {
        self.out
    }

    fn is_finite(&self) -> bool {
        self.q.iter().chain(&self.v).all(|x| x.is_finite())
    }
}

/// `r += Pᵀ f`: the bit force and torque on their DOFs.
pub(crate) fn add_bit_load(r: &mut [f64], bit: [f64; 2], obs: &Observations) {
    for (row, f) in [(&obs.bit_u, bit[0]), (&obs.bit_theta, bit[1])] {
        for (&i, v) in row.idx.iter().zip(&row.val) {
            r[i] += v * f;
        }
    }
}
