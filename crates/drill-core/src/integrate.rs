//! implicit Newmark, average acceleration (`γ = 1/2`, `β = 1/4`), with the nonlinear bit law
//! solved by Newton on the two bit velocities (SPEC 3).
//!
//! per step, with `q̃ = q + Δt v + Δt²/4 a` and `ṽ = v + Δt/2 a`, the linear part gives
//! `a_lin = H (F - C ṽ - K q̃) + h c(t)` (`H` the inverse of `S = M + Δt/2 C + Δt²/4 K`
//! restricted to the constraint `b q = Ω t` when there is one), and the bit velocities
//! `y = P v_{n+1}` solve the 2 x 2 nonlinear system `y = y_lin + Δt/2 W f(y)`, `W = P H Pᵀ`.
//! then `a = a_lin + H Pᵀ f(y)`: exact for the linear part, no fixed point.

use crate::bitrock::{BitForces, BitRock};
use crate::error::{DrillError, Result};
use crate::lanes::Real;
use crate::linalg::{dot, spd_inverse, TriLdl, TriSym};
use crate::model::{Observations, Row};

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

/// the rows observed at every step: the bit DOFs and the strain `u'` and twist `θ'` of the
/// stress element (finite differences over the element, 1/m).
#[derive(Debug, Clone)]
pub struct OutputRows {
    pub bit_u: Row,
    pub bit_theta: Row,
    pub strain: Row,
    pub twist: Row,
}

/// the linear part of a run as the time loop sees it: one Newmark step, split around the
/// `2 x 2` bit solve.
pub trait Stepper {
    /// starts the step to time `t` (s): its linear part, from the state and bit forces of the
    /// last step. `observe_next` says whether [`Stepper::outputs`] is needed after the step
    /// that follows this one (a stepper may skip that work otherwise, and then gives NaN
    /// there).
    fn advance(&mut self, t: f64, observe_next: bool);
    /// the bit velocities `y_lin = P v_{n+1}` of the linear part of the step to `t` (after
    /// [`Stepper::advance`]), i.e. without this step's bit forces (`u̇` in m/s, total `ω` in
    /// rad/s).
    fn y_lin(&self, t: f64) -> [f64; 2];
    /// ends the step to `t` with its converged bit force (N) and torque (N m); `q` receives
    /// the generalized displacements `q_{n+1}` when given.
    fn correct(&mut self, t: f64, force: f64, torque: f64, q: Option<&mut [f64]>);
    /// `[bit_u · q, strain · q, twist · q]` of the last corrected state.
    fn outputs(&self) -> [f64; 3];
    /// whether the state is finite.
    fn is_finite(&self) -> bool;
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
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        sys: &'a L,
        rows: &'a OutputRows,
        speed_offset: f64,
        omega_top: f64,
        dt: f64,
        q: Vec<f64>,
        v: Vec<f64>,
        a: Vec<f64>,
    ) -> Self {
        let n = sys.dim();
        Self {
            sys,
            rows,
            speed_offset,
            omega_top,
            dt,
            q,
            v,
            a,
            x: vec![0.0; 2 * n],
            al: vec![0.0; n],
            y_lin: [f64::NAN; 2],
            out: [0.0; 3],
        }
    }
}

impl<L: LinearSystem> Stepper for NewmarkStepper<'_, L> {
    #[inline(always)]
    fn advance(&mut self, t: f64, _observe_next: bool) {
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
    fn y_lin(&self, _t: f64) -> [f64; 2] {
        self.y_lin
    }

    #[inline(always)]
    fn correct(&mut self, _t: f64, force: f64, torque: f64, q_out: Option<&mut [f64]>) {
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

/// dense system of a reduced model; matrices row-major `n × n`.
#[derive(Debug, Clone)]
pub struct DenseSystem {
    n: usize,
    /// column stride of `aqv`: `n` rounded up to a multiple of `BLOCK` (zero padded).
    stride: usize,
    /// `[A_q | A_v]` stored by columns (`2n` columns of stride `stride`):
    /// `a_lin = a_f + a_t target - A_q q̃ - A_v ṽ`, evaluated as a sum of columns (axpy form,
    /// which vectorises without a reduction).
    aqv: Vec<f64>,
    af: Vec<f64>,
    at: Vec<f64>,
    g: [Vec<f64>; 2],
    mass_h: Vec<f64>,
    c: Vec<f64>,
    k: Vec<f64>,
    load: Vec<f64>,
}

fn matvec(a: &[f64], x: &[f64], n: usize, out: &mut [f64]) {
    for i in 0..n {
        out[i] = dot(&a[i * n..(i + 1) * n], x);
    }
}

/// `H = A⁻¹ - z zᵀ / (b z)` with `z = A⁻¹ b` (constrained inverse), and `h = z / (b z)`.
fn constrained_inverse(a: &[f64], n: usize, b: Option<&[f64]>) -> Result<(Vec<f64>, Vec<f64>)> {
    let mut inv = spd_inverse(a, n)?;
    let mut h = vec![0.0; n];
    if let Some(b) = b {
        let mut z = vec![0.0; n];
        matvec(&inv, b, n, &mut z);
        let bz = dot(b, &z);
        if bz.is_nan() || bz <= 0.0 {
            return Err(DrillError::Numerical(
                "the top-rotation constraint is not represented by the basis".into(),
            ));
        }
        for i in 0..n {
            for j in 0..n {
                inv[i * n + j] -= z[i] * z[j] / bz;
            }
            h[i] = z[i] / bz;
        }
    }
    Ok((inv, h))
}

impl DenseSystem {
    /// builds the step operators of `M q̈ + C q̇ + K q = F + Pᵀ f (+ bᵀ λ)`.
    pub fn new(
        m: &[f64],
        c: &[f64],
        k: &[f64],
        load: &[f64],
        constraint: Option<&Row>,
        obs: &Observations,
        dt: f64,
    ) -> Result<Self> {
        let n = load.len();
        let bq = NEWMARK_BETA * dt * dt;
        let s: Vec<f64> = (0..n * n)
            .map(|i| m[i] + 0.5 * dt * c[i] + bq * k[i])
            .collect();
        let b = constraint.map(|r| r.to_dense(n));
        let (h_s, h) = constrained_inverse(&s, n, b.as_deref())?;
        let (mass_h, _) = constrained_inverse(m, n, b.as_deref())?;
        let stride = n.div_ceil(BLOCK) * BLOCK;
        let mut aqv = vec![0.0; 2 * n * stride];
        let mut af = vec![0.0; n];
        let mut at = vec![0.0; n];
        for i in 0..n {
            for j in 0..n {
                let mut hk = 0.0;
                let mut hc = 0.0;
                for l in 0..n {
                    hk += h_s[i * n + l] * k[l * n + j];
                    hc += h_s[i * n + l] * c[l * n + j];
                }
                if let Some(b) = &b {
                    hk += h[i] * b[j] / bq;
                }
                aqv[j * stride + i] = hk;
                aqv[(n + j) * stride + i] = hc;
            }
            af[i] = dot(&h_s[i * n..(i + 1) * n], load);
            at[i] = h[i] / bq;
        }
        let col = |r: &Row| {
            let p = r.to_dense(n);
            let mut out = vec![0.0; n];
            matvec(&h_s, &p, n, &mut out);
            out
        };
        let g = [col(&obs.bit_u), col(&obs.bit_theta)];
        Ok(Self {
            n,
            stride,
            aqv,
            af,
            at,
            g,
            mass_h,
            c: c.to_vec(),
            k: k.to_vec(),
            load: load.to_vec(),
        })
    }
}

impl DenseSystem {
    /// `(A, a_f, a_t)` of `a_lin = a_f + a_t Ω t - A [q̃ | ṽ]`, `A` row-major `n × 2n`.
    pub fn step_operator(&self) -> (Vec<f64>, &[f64], &[f64]) {
        let (n, np) = (self.n, self.stride);
        let mut a = vec![0.0; 2 * n * n];
        for i in 0..n {
            for j in 0..2 * n {
                a[i * 2 * n + j] = self.aqv[j * np + i];
            }
        }
        (a, &self.af, &self.at)
    }
}

impl LinearSystem for DenseSystem {
    fn dim(&self) -> usize {
        self.n
    }

    #[inline(always)]
    fn linear_acceleration(&self, x: &[f64], target: f64, out: &mut [f64]) {
        // register-blocked column sum: BLOCK rows at a time, the q̃ and ṽ halves in two sets
        // of accumulators (short dependency chains, no stores in the inner loop).
        let (n, np) = (self.n, self.stride);
        let (xq, xv) = x[..2 * n].split_at(n);
        let mut i0 = 0;
        while i0 < n {
            let mut acc_q = [0.0f64; BLOCK];
            let mut acc_v = [0.0f64; BLOCK];
            for (j, (&q, &v)) in xq.iter().zip(xv).enumerate() {
                let cq = &self.aqv[j * np + i0..j * np + i0 + BLOCK];
                let cv = &self.aqv[(n + j) * np + i0..(n + j) * np + i0 + BLOCK];
                for k in 0..BLOCK {
                    acc_q[k] += q * cq[k];
                    acc_v[k] += v * cv[k];
                }
            }
            for k in 0..BLOCK.min(n - i0) {
                let i = i0 + k;
                out[i] = self.af[i] + self.at[i] * target - (acc_q[k] + acc_v[k]);
            }
            i0 += BLOCK;
        }
    }

    fn bit_columns(&self) -> &[Vec<f64>; 2] {
        &self.g
    }

    fn initial_acceleration(
        &self,
        q: &[f64],
        v: &[f64],
        bit: [f64; 2],
        obs: &Observations,
    ) -> Vec<f64> {
        let n = self.n;
        let (mut cv, mut kq) = (vec![0.0; n], vec![0.0; n]);
        matvec(&self.c, v, n, &mut cv);
        matvec(&self.k, q, n, &mut kq);
        let mut r: Vec<f64> = (0..n).map(|i| self.load[i] - cv[i] - kq[i]).collect();
        add_bit_load(&mut r, bit, obs);
        let mut a = vec![0.0; n];
        matvec(&self.mass_h, &r, n, &mut a);
        a
    }
}

fn add_bit_load(r: &mut [f64], bit: [f64; 2], obs: &Observations) {
    for (row, f) in [(&obs.bit_u, bit[0]), (&obs.bit_theta, bit[1])] {
        for (&i, v) in row.idx.iter().zip(&row.val) {
            r[i] += v * f;
        }
    }
}

/// one field of the full-order model with its factorised step and mass matrices.
#[derive(Debug, Clone)]
struct TriBlock {
    offset: usize,
    m: TriSym,
    c: TriSym,
    k: TriSym,
    s: TriLdl,
    mf: TriLdl,
}

/// full-order system: two tridiagonal fields (axial, torsional), `O(n)` per step.
#[derive(Debug, Clone)]
pub struct TriSystem {
    n: usize,
    blocks: [TriBlock; 2],
    load: Vec<f64>,
    top: Option<usize>,
    /// `z = S⁻¹ e_top` and `e_top · z`; `z_m`, `b z_m` for the mass matrix.
    z: Vec<f64>,
    bz: f64,
    zm: Vec<f64>,
    bzm: f64,
    bq: f64,
    g: [Vec<f64>; 2],
}

impl TriSystem {
    pub fn new(
        fields: [(&TriSym, &TriSym, &TriSym); 2],
        load: &[f64],
        top: Option<usize>,
        obs: &Observations,
        dt: f64,
    ) -> Result<Self> {
        let n = load.len();
        let bq = NEWMARK_BETA * dt * dt;
        let mut offset = 0;
        let mut blocks = Vec::with_capacity(2);
        for (m, c, k) in fields {
            let s = TriSym::combine(1.0, &TriSym::combine(1.0, m, 0.5 * dt, c), bq, k);
            blocks.push(TriBlock {
                offset,
                m: m.clone(),
                c: c.clone(),
                k: k.clone(),
                s: s.factor()?,
                mf: m.factor()?,
            });
            offset += m.len();
        }
        let blocks: [TriBlock; 2] = [blocks[0].clone(), blocks[1].clone()];
        let mut sys = Self {
            n,
            blocks,
            load: load.to_vec(),
            top,
            z: vec![0.0; n],
            bz: 1.0,
            zm: vec![0.0; n],
            bzm: 1.0,
            bq,
            g: [vec![], vec![]],
        };
        if let Some(t) = top {
            let mut z = vec![0.0; n];
            z[t] = 1.0;
            let mut zm = z.clone();
            sys.solve(&mut z, false);
            sys.solve(&mut zm, true);
            sys.bz = z[t];
            sys.bzm = zm[t];
            sys.z = z;
            sys.zm = zm;
        }
        let col = |r: &Row, sys: &Self| {
            let mut x = r.to_dense(n);
            sys.solve(&mut x, false);
            sys.project(&mut x, 0.0, false);
            x
        };
        sys.g = [col(&obs.bit_u, &sys), col(&obs.bit_theta, &sys)];
        Ok(sys)
    }

    /// `x ← S⁻¹ x` (or `M⁻¹ x`), field by field.
    fn solve(&self, x: &mut [f64], mass: bool) {
        for b in &self.blocks {
            let part = &mut x[b.offset..b.offset + b.m.len()];
            if mass {
                b.mf.solve_in_place(part);
            } else {
                b.s.solve_in_place(part);
            }
        }
    }

    /// enforces `x[top] = c` on an unconstrained solution: `x ← x - z (x_top - c) / (b z)`.
    #[inline]
    fn project(&self, x: &mut [f64], c: f64, mass: bool) {
        if let Some(t) = self.top {
            let (z, bz) = if mass {
                (&self.zm, self.bzm)
            } else {
                (&self.z, self.bz)
            };
            let s = (x[t] - c) / bz;
            let b = &self.blocks[1];
            for i in b.offset..b.offset + b.m.len() {
                x[i] -= z[i] * s;
            }
        }
    }

    /// `out = F - C v - K q`.
    fn residual(&self, q: &[f64], v: &[f64], out: &mut [f64]) {
        for b in &self.blocks {
            let r = b.offset..b.offset + b.m.len();
            let (qs, vs) = (&q[r.clone()], &v[r.clone()]);
            let o = &mut out[r.clone()];
            let f = &self.load[r];
            let n = o.len();
            let (cd, co, kd, ko) = (&b.c.diag, &b.c.off, &b.k.diag, &b.k.off);
            for i in 0..n {
                let mut s = cd[i] * vs[i] + kd[i] * qs[i];
                if i > 0 {
                    s += co[i - 1] * vs[i - 1] + ko[i - 1] * qs[i - 1];
                }
                if i + 1 < n {
                    s += co[i] * vs[i + 1] + ko[i] * qs[i + 1];
                }
                o[i] = f[i] - s;
            }
        }
    }
}

impl LinearSystem for TriSystem {
    fn dim(&self) -> usize {
        self.n
    }

    #[inline(always)]
    fn linear_acceleration(&self, x: &[f64], target: f64, out: &mut [f64]) {
        let (qp, vp) = x.split_at(self.n);
        self.residual(qp, vp, out);
        self.solve(out, false);
        if let Some(t) = self.top {
            self.project(out, (target - qp[t]) / self.bq, false);
        }
    }

    fn bit_columns(&self) -> &[Vec<f64>; 2] {
        &self.g
    }

    fn initial_acceleration(
        &self,
        q: &[f64],
        v: &[f64],
        bit: [f64; 2],
        obs: &Observations,
    ) -> Vec<f64> {
        let mut r = vec![0.0; self.n];
        self.residual(q, v, &mut r);
        add_bit_load(&mut r, bit, obs);
        self.solve(&mut r, true);
        self.project(&mut r, 0.0, true);
        r
    }
}

/// the first Newton step of a bit solve from a guess `y_g`, computed from the guess alone:
/// with `N = I - Δt/2 W ∂f/∂y (y_g)` and `c = y_g - Δt/2 W f(y_g)`, the residual at the guess
/// is `c - y_lin` and the Newton iterate `y_g - N⁻¹ (c - y_lin) = p + N⁻¹ y_lin`; for one
/// realization, or for a batch lane by lane ([`Real`]).
#[derive(Debug, Clone, Copy)]
pub struct FirstStep<R = f64> {
    pub guess: [R; 2],
    /// `f(y_g)` with its jacobian.
    pub forces: BitForces<R>,
    c: [R; 2],
    inverse: [[R; 2]; 2],
    p: [R; 2],
}

/// the Newton iterate of a [`FirstStep`] once `y_lin` is known: the residual `r` at the
/// guess, the iterate `y_t`, the forces `f(y_t)` and the residual `r_t` there.
#[derive(Debug, Clone, Copy)]
pub struct Trial<R = f64> {
    r: [R; 2],
    yt: [R; 2],
    ft: [R; 2],
    rt: [R; 2],
}

/// [`BitSolver::prepare`] for the law `law` with `germ`, and `hw = Δt/2 W`, lane by lane.
#[inline(always)]
pub fn prepare_of<R: Real>(
    law: &BitRock,
    germ: Option<[[R; 2]; 2]>,
    hw: &[[R; 2]; 2],
    guess: [R; 2],
) -> FirstStep<R> {
    let one = R::splat(1.0);
    let f = law.eval_of(guess[0], guess[1], germ);
    let h = hw;
    let j = &f.jacobian;
    // N = I - Δt/2 W ∂f/∂y and its inverse.
    let a00 = one - (h[0][0] * j[0][0] + h[0][1] * j[1][0]);
    let a01 = -(h[0][0] * j[0][1] + h[0][1] * j[1][1]);
    let a10 = -(h[1][0] * j[0][0] + h[1][1] * j[1][0]);
    let a11 = one - (h[1][0] * j[0][1] + h[1][1] * j[1][1]);
    let inv_det = one / (a00 * a11 - a01 * a10);
    let inverse = [
        [a11 * inv_det, -a01 * inv_det],
        [-a10 * inv_det, a00 * inv_det],
    ];
    let c = [
        guess[0] - (h[0][0] * f.force + h[0][1] * f.torque),
        guess[1] - (h[1][0] * f.force + h[1][1] * f.torque),
    ];
    let p = [
        guess[0] - (inverse[0][0] * c[0] + inverse[0][1] * c[1]),
        guess[1] - (inverse[1][0] * c[0] + inverse[1][1] * c[1]),
    ];
    FirstStep {
        guess,
        forces: f,
        c,
        inverse,
        p,
    }
}

/// the [`Trial`] of `first` at `y_lin`, lane by lane: two multiply-adds and one evaluation
/// of the law (forces only).
#[inline(always)]
pub fn trial_of<R: Real>(
    law: &BitRock,
    germ: Option<[[R; 2]; 2]>,
    hw: &[[R; 2]; 2],
    y_lin: [R; 2],
    first: &FirstStep<R>,
) -> Trial<R> {
    let r = [first.c[0] - y_lin[0], first.c[1] - y_lin[1]];
    let m = &first.inverse;
    let yt = [
        first.p[0] + (m[0][0] * y_lin[0] + m[0][1] * y_lin[1]),
        first.p[1] + (m[1][0] * y_lin[0] + m[1][1] * y_lin[1]),
    ];
    let f = law.eval_of(yt[0], yt[1], germ);
    let ft = [f.force, f.torque];
    let rt = residual_of(hw, yt, y_lin, ft);
    Trial { r, yt, ft, rt }
}

/// the residual `y - y_lin - Δt/2 W f` of the bit solve, lane by lane.
#[inline(always)]
fn residual_of<R: Real>(hw: &[[R; 2]; 2], y: [R; 2], y_lin: [R; 2], f: [R; 2]) -> [R; 2] {
    let h = hw;
    [
        y[0] - y_lin[0] - h[0][0] * f[0] - h[0][1] * f[1],
        y[1] - y_lin[1] - h[1][0] * f[0] - h[1][1] * f[1],
    ]
}

/// the 2 x 2 bit problem of one step.
#[derive(Debug, Clone)]
pub struct BitSolver {
    pub law: BitRock,
    /// `Δt/2 W`.
    pub hw: [[f64; 2]; 2],
    pub tolerance: f64,
    pub max_iterations: usize,
}

/// newton iterations tried before the bracketed fallback.
const NEWTON_BEFORE_FALLBACK: usize = 25;

/// velocity scales of the convergence test: 1 mm/s and 1 rad/s.
const SCALE: [f64; 2] = [1e-3, 1.0];

impl BitSolver {
    pub fn new<L: LinearSystem>(
        sys: &L,
        obs: &Observations,
        law: BitRock,
        dt: f64,
        tolerance: f64,
        max_iterations: usize,
    ) -> Self {
        let g = sys.bit_columns();
        let p = [&obs.bit_u, &obs.bit_theta];
        let mut hw = [[0.0; 2]; 2];
        for k in 0..2 {
            for l in 0..2 {
                hw[k][l] = 0.5 * dt * p[k].dot(&g[l]);
            }
        }
        Self {
            law,
            hw,
            tolerance,
            max_iterations,
        }
    }

    #[inline(always)]
    fn residual(&self, y: [f64; 2], y_lin: [f64; 2], f: [f64; 2]) -> [f64; 2] {
        residual_of(&self.hw, y, y_lin, f)
    }

    /// whether `|r_k| ≤ tol s_k` for both components (`s_k = scale_k + |y_lin,k|`).
    #[inline(always)]
    fn small(&self, r: [f64; 2], s: [f64; 2]) -> bool {
        r[0].abs() <= self.tolerance * s[0] && r[1].abs() <= self.tolerance * s[1]
    }

    /// whether `a` is smaller than `b` in the scaled max-norm `max_k |r_k| / s_k`
    /// (cross-multiplied by `s_0 s_1`: no division).
    #[inline(always)]
    fn smaller(a: [f64; 2], b: [f64; 2], s: [f64; 2]) -> bool {
        (a[0].abs() * s[1]).max(a[1].abs() * s[0]) < (b[0].abs() * s[1]).max(b[1].abs() * s[0])
    }

    /// the first Newton step from `guess`, prepared before `y_lin` is known (see
    /// [`FirstStep`]).
    #[inline(always)]
    pub fn prepare(&self, guess: [f64; 2]) -> FirstStep {
        prepare_of(&self.law, self.law.germ, &self.hw, guess)
    }

    /// [`BitSolver::solve`] from a prepared first step: the residual at the guess is
    /// `c - y_lin` and the Newton iterate `p + N⁻¹ y_lin`, so once `y_lin` is known a step
    /// costs two multiply-adds and one evaluation of the law. when that iterate is not
    /// accepted (no decrease, or not converged), the full solve runs from the guess.
    #[inline(always)]
    pub fn solve_from(
        &self,
        y_lin: [f64; 2],
        first: &FirstStep,
    ) -> std::result::Result<([f64; 2], BitForces, usize), String> {
        let trial = trial_of(&self.law, self.law.germ, &self.hw, y_lin, first);
        self.accept(y_lin, first, &trial, 0)
    }

    /// the end of [`BitSolver::solve_from`] once its trial is computed: the guess when it
    /// already solves the step, the trial iterate when it decreases the residual below the
    /// tolerance, the full solve from the guess otherwise. for a batch, lane `l` of `first`
    /// and `trial` is this solver's realization.
    #[inline(always)]
    pub fn accept<R: Real>(
        &self,
        y_lin: [f64; 2],
        first: &FirstStep<R>,
        trial: &Trial<R>,
        l: usize,
    ) -> std::result::Result<([f64; 2], BitForces, usize), String> {
        let v = |x: [R; 2]| [x[0].lane(l), x[1].lane(l)];
        let forces = || BitForces {
            force: first.forces.force.lane(l),
            torque: first.forces.torque.lane(l),
            jacobian: [v(first.forces.jacobian[0]), v(first.forces.jacobian[1])],
        };
        let finite = |x: [R; 2]| x[0].lane(l).is_finite() && x[1].lane(l).is_finite();
        let usable = first.forces.force.lane(l).is_finite()
            && first.forces.torque.lane(l).is_finite()
            && finite(first.inverse[0])
            && finite(first.inverse[1])
            && finite(first.p);
        if usable {
            let s = [SCALE[0] + y_lin[0].abs(), SCALE[1] + y_lin[1].abs()];
            let r = v(trial.r);
            if self.small(r, s) {
                return Ok((v(first.guess), forces(), 0));
            }
            let (rt, ft) = (v(trial.rt), v(trial.ft));
            if ft[0].is_finite()
                && ft[1].is_finite()
                && Self::smaller(rt, r, s)
                && self.small(rt, s)
            {
                let f = BitForces {
                    force: ft[0],
                    torque: ft[1],
                    jacobian: [[f64::NAN; 2]; 2],
                };
                return Ok((v(trial.yt), f, 1));
            }
        }
        self.solve(y_lin, v(first.guess), forces())
    }

    /// solves `y = y_lin + Δt/2 W f(y)` from the guess `y`, with `f = law(y)` (which the caller
    /// may evaluate early, off the critical path); returns `(y, f(y), iterations)`, where the
    /// jacobian of `f(y)` is not evaluated (NaN) when Newton converged.
    /// a backtracking line search keeps the iteration away from the singularity of the
    /// law at `ω = 0`; failure to converge is an error.
    #[inline(always)]
    pub fn solve(
        &self,
        y_lin: [f64; 2],
        y: [f64; 2],
        f: BitForces,
    ) -> std::result::Result<([f64; 2], BitForces, usize), String> {
        match self.newton(y_lin, y, f, self.max_iterations.min(NEWTON_BEFORE_FALLBACK)) {
            Ok(r) => Ok(r),
            Err(first) => self
                .nested(y_lin, y)
                .map_err(|second| format!("{first}; bracketed fallback: {second}")),
        }
    }

    /// the fallback near stick (`ω → 0`, where `f ∝ u̇ / ω²` makes the 2-D Newton stall):
    /// the axial equation `g(u̇) = u̇ - y_lin,1 - (Δt/2)(W f)_1 = 0` is strictly increasing in
    /// `u̇` for every `ω` (`∂f/∂u̇ < 0`), so it has one root `u̇*(ω)`, found by a bracketed
    /// Newton; the torsional residual `r(ω)` at `u̇*(ω)` is continuous (also through
    /// `ω = 0`) and changes sign between `ω → ±∞`, so a bracketed secant/bisection finds a
    /// root next to the guess.
    fn nested(
        &self,
        y_lin: [f64; 2],
        y: [f64; 2],
    ) -> std::result::Result<([f64; 2], BitForces, usize), String> {
        let tol = self.tolerance;
        let mut evals = 0usize;
        let mut ud_guess = y[0];
        let torsional = |w: f64,
                         evals: &mut usize,
                         ud_guess: &mut f64|
         -> std::result::Result<(f64, f64, BitForces), String> {
            let w = if w == 0.0 { 1e-12 } else { w };
            let (ud, f, n) = self.axial_root(y_lin[0], w, *ud_guess)?;
            *evals += n;
            *ud_guess = ud;
            let r = w - y_lin[1] - self.hw[1][0] * f.force - self.hw[1][1] * f.torque;
            Ok((r, ud, f))
        };
        // bracket the root in ω, expanding outward from the guess.
        let w0 = y[1];
        let (r0, ud0, f0) = torsional(w0, &mut evals, &mut ud_guess)?;
        if r0.abs() <= tol * (SCALE[1] + w0.abs()) {
            return Ok(([ud0, w0], f0, evals));
        }
        let mut step = 1e-3 * (1.0 + w0.abs());
        let (mut a, mut ra) = (w0, r0);
        let mut b;
        let mut rb;
        let mut k = 0;
        loop {
            // r increases with ω far from the root: step against the sign of the residual.
            b = a - step * ra.signum();
            rb = torsional(b, &mut evals, &mut ud_guess)?.0;
            if ra * rb <= 0.0 {
                break;
            }
            a = b;
            ra = rb;
            step *= 2.0;
            k += 1;
            if k > 200 {
                return Err(format!(
                    "no sign change of the torsional residual near ω = {w0}"
                ));
            }
        }
        // illinois (regula falsi with halving of the retained end) on [a, b]: ra rb <= 0.
        for _ in 0..200 {
            let c = (a * rb - b * ra) / (rb - ra);
            let c = if c.is_finite() && (c - a) * (c - b) < 0.0 {
                c
            } else {
                0.5 * (a + b)
            };
            let (rc, ud, f) = torsional(c, &mut evals, &mut ud_guess)?;
            if rc.abs() <= tol * (SCALE[1] + c.abs()) || (b - a).abs() <= 1e-15 * (1.0 + c.abs()) {
                return Ok(([ud, c], f, evals));
            }
            if rc * rb < 0.0 {
                a = b;
                ra = rb;
            } else {
                ra *= 0.5;
            }
            b = c;
            rb = rc;
        }
        Err("the bracketed solve on the bit speed did not converge".into())
    }

    /// the root `u̇*` of the axial equation at fixed `ω` (strictly increasing in `u̇`).
    fn axial_root(
        &self,
        y0: f64,
        w: f64,
        guess: f64,
    ) -> std::result::Result<(f64, BitForces, usize), String> {
        let h = &self.hw;
        let g = |ud: f64| {
            let f = self.law.eval(ud, w);
            (ud - y0 - h[0][0] * f.force - h[0][1] * f.torque, f)
        };
        let dg = |f: &BitForces| 1.0 - h[0][0] * f.jacobian[0][0] - h[0][1] * f.jacobian[1][0];
        let tol = self.tolerance * SCALE[0];
        let (mut x, mut evals) = (guess, 1usize);
        let (mut gx, mut fx) = g(x);
        if !gx.is_finite() {
            return Err(format!("bit law not finite at u̇ = {x}, ω = {w}"));
        }
        // bracket [lo, hi] with g(lo) < 0 < g(hi).
        let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
        for _ in 0..200 {
            if gx.abs() <= tol {
                return Ok((x, fx, evals));
            }
            if gx < 0.0 {
                lo = lo.max(x);
            } else {
                hi = hi.min(x);
            }
            let d = dg(&fx);
            let mut next = if d > 0.0 && d.is_finite() {
                x - gx / d
            } else {
                f64::NAN
            };
            if !(next > lo && next < hi) {
                next = match (lo.is_finite(), hi.is_finite()) {
                    (true, true) => 0.5 * (lo + hi),
                    (true, false) => lo + 2.0 * (lo - x).abs().max(SCALE[0]),
                    (false, true) => hi - 2.0 * (hi - x).abs().max(SCALE[0]),
                    (false, false) => x,
                };
            }
            if (next - x).abs() <= 1e-15 * (SCALE[0] + x.abs()) {
                return Ok((next, self.law.eval(next, w), evals + 1));
            }
            x = next;
            (gx, fx) = g(x);
            evals += 1;
            if !gx.is_finite() {
                return Err(format!("bit law not finite at u̇ = {x}, ω = {w}"));
            }
        }
        Err(format!("no root of the axial equation at ω = {w}"))
    }

    /// damped 2-D Newton on the two bit velocities, from `y` with `f = law(y)`.
    #[inline(always)]
    fn newton(
        &self,
        y_lin: [f64; 2],
        mut y: [f64; 2],
        mut f: BitForces,
        max_iterations: usize,
    ) -> std::result::Result<([f64; 2], BitForces, usize), String> {
        if !(f.force.is_finite() && f.torque.is_finite()) {
            y = y_lin;
            f = self.law.eval(y[0], y[1]);
        }
        let s = [SCALE[0] + y_lin[0].abs(), SCALE[1] + y_lin[1].abs()];
        let mut fv = [f.force, f.torque];
        let mut r = self.residual(y, y_lin, fv);
        if self.small(r, s) {
            return Ok((y, f, 0));
        }
        for it in 0..max_iterations {
            if it > 0 {
                // the jacobian at the new iterate (the last step evaluated the forces only).
                f = self.law.eval(y[0], y[1]);
            }
            let h = &self.hw;
            let j = &f.jacobian;
            // J = I - Δt/2 W ∂f/∂y
            let a00 = 1.0 - (h[0][0] * j[0][0] + h[0][1] * j[1][0]);
            let a01 = -(h[0][0] * j[0][1] + h[0][1] * j[1][1]);
            let a10 = -(h[1][0] * j[0][0] + h[1][1] * j[1][0]);
            let a11 = 1.0 - (h[1][0] * j[0][1] + h[1][1] * j[1][1]);
            let det = a00 * a11 - a01 * a10;
            if !(det.is_finite() && det != 0.0) {
                return Err(format!(
                    "singular Newton matrix at u̇ = {}, ω = {}",
                    y[0], y[1]
                ));
            }
            let inv_det = 1.0 / det;
            let d = [
                (-r[0] * a11 + r[1] * a01) * inv_det,
                (r[0] * a10 - r[1] * a00) * inv_det,
            ];
            // the full step first; halve it while the residual does not decrease.
            let mut lam = 1.0;
            let mut yt = [y[0] + d[0], y[1] + d[1]];
            let (ft, rt) = loop {
                let ft = self.law.forces(yt[0], yt[1]);
                if ft[0].is_finite() && ft[1].is_finite() {
                    let rt = self.residual(yt, y_lin, ft);
                    if Self::smaller(rt, r, s) || lam < 1.0 / 1024.0 {
                        break (ft, rt);
                    }
                }
                lam *= 0.5;
                if lam < 1e-6 {
                    return Err(format!("line search failed at u̇ = {}, ω = {}", y[0], y[1]));
                }
                yt = [y[0] + lam * d[0], y[1] + lam * d[1]];
            };
            // converged when the scaled residual is below the tolerance (quadratic convergence
            // makes one step from the predictor enough in smooth phases) or the step is.
            let converged = self.small(rt, s)
                || ((lam * d[0]).abs() <= self.tolerance * (SCALE[0] + yt[0].abs())
                    && (lam * d[1]).abs() <= self.tolerance * (SCALE[1] + yt[1].abs()));
            y = yt;
            fv = ft;
            r = rt;
            if converged {
                let f = BitForces {
                    force: fv[0],
                    torque: fv[1],
                    jacobian: [[f64::NAN; 2]; 2],
                };
                return Ok((y, f, it + 1));
            }
        }
        let rn = (r[0] / s[0]).abs().max((r[1] / s[1]).abs());
        Err(format!(
            "no convergence in {max_iterations} iterations (u̇ = {}, ω = {}, scaled residual {rn:e})",
            y[0], y[1]
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// damped oscillator m ẍ + c ẋ + k x = 0, x(0) = 1, ẋ(0) = 0, through the dense system
    /// (no constraint, no bit force): Newmark average acceleration is second order.
    fn oscillator_error(dt: f64) -> f64 {
        let (m, c, k) = (2.0, 0.4, 50.0);
        let obs = Observations {
            bit_u: Row::unit(0),
            bit_theta: Row::unit(0),
            stress_u: [Row::unit(0), Row::unit(0)],
            stress_theta: [Row::unit(0), Row::unit(0)],
            top_theta: None,
        };
        let sys = DenseSystem::new(&[m], &[c], &[k], &[0.0], None, &obs, dt).unwrap();
        let (mut q, mut v) = (vec![1.0], vec![0.0]);
        let mut a = sys.initial_acceleration(&q, &v, [0.0, 0.0], &obs);
        let wn = (k / m).sqrt();
        let zeta = c / (2.0 * (k * m).sqrt());
        let wd = wn * (1.0 - zeta * zeta).sqrt();
        let steps = (5.0 / dt).round() as usize;
        let mut err: f64 = 0.0;
        let mut out = vec![0.0];
        for s in 1..=steps {
            let qp = [q[0] + dt * v[0] + 0.25 * dt * dt * a[0]];
            let vp = [v[0] + 0.5 * dt * a[0]];
            sys.linear_acceleration(&[qp[0], vp[0]], 0.0, &mut out);
            a[0] = out[0];
            q[0] = qp[0] + 0.25 * dt * dt * a[0];
            v[0] = vp[0] + 0.5 * dt * a[0];
            let t = s as f64 * dt;
            let exact = (-zeta * wn * t).exp() * ((wd * t).cos() + zeta * wn / wd * (wd * t).sin());
            err = err.max((q[0] - exact).abs());
        }
        err
    }

    #[test]
    fn newmark_matches_the_damped_oscillator() {
        let e1 = oscillator_error(1e-3);
        let e2 = oscillator_error(5e-4);
        assert!(e1 < 1e-4, "error {e1}");
        let order = (e1 / e2).log2();
        assert!((order - 2.0).abs() < 0.1, "observed order {order}");
    }
}
