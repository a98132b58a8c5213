//! the full-order step of `N` realizations that share one [`TriSystem`] (the same string and
//! weight on bit: a Monte Carlo with the random bit-rock law only, or several top speeds),
//! every DOF a [`Pack`] of `N` lanes: the two tridiagonal solves run once for the `N` lanes.
//! each lane (each DOF) runs the arithmetic of [`super::NewmarkStepper`] over [`TriSystem`]
//! in the same order, so a realization gives the same bits alone and in a batch.
//!
//! - one lane (`R = f64`): the passes of the step one after the other, those without a
//!   recurrence over the DOFs in vector registers, the two recurrences of each solve (one per
//!   field) side by side;
//! - several lanes: one vector operation per DOF and lane set, in two passes per step (the
//!   backward sweep; then the end of the step fused with the next one's predictor, residual
//!   and forward sweep), the state kept as the predictor `(q̃, ṽ)` and `al`.

use super::{
    Batch, Drive, NormBuffers, OutputRows, Schedule, Staged, State, TriSystem, NEWMARK_BETA,
};
use crate::kernels::lanes::{finite_where, nonfinite_part, Mask, Pack, Real};
use crate::linalg::TriLdl;
use crate::modal::Row;

/// the full-order step of `N` lanes (see the module doc).
pub struct TriBatch<'a, R, const N: usize> {
    sys: &'a TriSystem,
    rows: &'a OutputRows,
    /// the constant load of each lane (it holds `Ω` in the clamped-top basis).
    load: Vec<R>,
    omega_top: R,
    speed_offset: R,
    dt: f64,
    /// `q_{n+1}`, `v_{n+1}`, `a_{n+1}`; with several lanes `v` and `a` are the start only (the
    /// state is `q̃`, `ṽ` and `al`) and `q_{n+1}` is current at the output rows' DOFs, and at
    /// every DOF after a check (see [`TriBatch::fused`]).
    q: Vec<R>,
    v: Vec<R>,
    a: Vec<R>,
    /// the predictor `q̃`, `ṽ` of the current step and the linear acceleration `a_lin`.
    qp: Vec<R>,
    vp: Vec<R>,
    al: Vec<R>,
    /// with several lanes, the projection onto the top constraint `s` of the current step
    /// (applied to `al` where it is read).
    proj: R,
    y_lin: [R; 2],
    out: [R; 3],
    /// with several lanes, the checkpoints (`step % every == 0`) where the state is checked,
    /// and the lanes found finite at the last one.
    every: usize,
    phase: usize,
    finite: Mask,
    /// `q_{n+1}` of the checkpoints kept for the tracker.
    staged: Staged<N>,
    /// with several lanes, the DOFs whose `q_{n+1}` is stored at every step (those of the
    /// output rows).
    keep: Vec<bool>,
}

/// `x ← L⁻¹ x`, the forward sweeps of the two fields side by side (one recurrence each, its
/// last value kept in a register).
#[inline(always)]
fn forward<R: Pack<N>, const N: usize>(f: [&TriLdl; 2], x: [&mut [R]; 2]) {
    let [x0, x1] = x;
    let (n0, n1) = (x0.len(), x1.len());
    let (l0, l1) = (&f[0].l[..n0 - 1], &f[1].l[..n1 - 1]);
    let (mut p0, mut p1) = (x0[0], x1[0]);
    let common = n0.min(n1);
    for i in 1..common {
        R::pack_loop();
        p0 = x0[i] - R::splat(l0[i - 1]) * p0;
        x0[i] = p0;
        p1 = x1[i] - R::splat(l1[i - 1]) * p1;
        x1[i] = p1;
    }
    for (x, l, mut p) in [(x0, l0, p0), (x1, l1, p1)] {
        for i in common..x.len() {
            R::pack_loop();
            p = x[i] - R::splat(l[i - 1]) * p;
            x[i] = p;
        }
    }
}

/// `x ← L⁻ᵀ D⁻¹ x`, the scaling and backward sweeps of the two fields side by side (each DOF
/// scaled, then swept: the values of scaling them all first).
#[inline(always)]
fn backward<R: Pack<N>, const N: usize>(f: [&TriLdl; 2], x: [&mut [R]; 2]) {
    let [x0, x1] = x;
    let (n0, n1) = (x0.len(), x1.len());
    let (l0, l1) = (&f[0].l[..n0 - 1], &f[1].l[..n1 - 1]);
    let (d0, d1) = (&f[0].dinv[..n0], &f[1].dinv[..n1]);
    // the longer field's extra DOFs alone first, so that both end together at DOF 0.
    let (mut p0, mut p1) = (
        x0[n0 - 1] * R::splat(d0[n0 - 1]),
        x1[n1 - 1] * R::splat(d1[n1 - 1]),
    );
    x0[n0 - 1] = p0;
    x1[n1 - 1] = p1;
    let common = n0.min(n1);
    for (x, l, d, p) in [(&mut *x0, l0, d0, &mut p0), (&mut *x1, l1, d1, &mut p1)] {
        for i in (common - 1..x.len() - 1).rev() {
            R::pack_loop();
            *p = x[i] * R::splat(d[i]) - R::splat(l[i]) * *p;
            x[i] = *p;
        }
    }
    for k in (0..common - 1).rev() {
        R::pack_loop();
        p0 = x0[k] * R::splat(d0[k]) - R::splat(l0[k]) * p0;
        x0[k] = p0;
        p1 = x1[k] * R::splat(d1[k]) - R::splat(l1[k]) * p1;
        x1[k] = p1;
    }
}

/// `r · x` with `x_i` given by `x(i)` (the sum of [`Row::dot`] for a sparse row).
#[inline(always)]
fn sparse_dot<R: Real>(row: &Row, x: impl Fn(usize) -> R) -> R {
    let mut d = R::splat(-0.0);
    for (&i, &w) in row.idx.iter().zip(&row.val) {
        d = d + R::splat(w) * x(i);
    }
    d
}

impl<'a, R: Pack<N>, const N: usize> TriBatch<'a, R, N> {
    /// the step of `sys` in `N` lanes, lane `l` with its drive and start (the lanes share the
    /// observed rows, the constraint and the schedule, and each has its own load).
    pub fn new(
        sys: &'a TriSystem,
        drives: [&Drive<'a>; N],
        loads: [&[f64]; N],
        starts: [&State; N],
    ) -> Self {
        let n = sys.n;
        let dof = |f: &dyn Fn(usize, usize) -> f64| -> Vec<R> {
            (0..n)
                .map(|i| R::pack(std::array::from_fn(|l| f(l, i))))
                .collect()
        };
        let lanes = |f: &dyn Fn(usize) -> f64| R::pack(std::array::from_fn(f));
        let schedule: Schedule = drives[0].schedule;
        let mut batch = Self {
            sys,
            rows: drives[0].rows,
            load: dof(&|l, i| loads[l][i]),
            omega_top: lanes(&|l| drives[l].omega_top),
            speed_offset: lanes(&|l| drives[l].speed_offset),
            dt: drives[0].dt,
            q: dof(&|l, i| starts[l].q[i]),
            v: dof(&|l, i| starts[l].v[i]),
            a: dof(&|l, i| starts[l].a[i]),
            qp: vec![R::splat(0.0); n],
            vp: vec![R::splat(0.0); n],
            al: vec![R::splat(0.0); n],
            proj: R::splat(0.0),
            y_lin: [R::splat(f64::NAN); 2],
            out: [R::splat(0.0); 3],
            every: schedule.every,
            phase: 0,
            finite: R::ALL,
            staged: Staged::new(n),
            keep: {
                let r = drives[0].rows;
                let mut keep = vec![false; n];
                for &i in [&r.bit_u, &r.strain, &r.twist].iter().flat_map(|r| &r.idx) {
                    keep[i] = true;
                }
                keep
            },
        };
        if N > 1 {
            // the first step's predictor, residual and forward sweep.
            batch.fused(None, false);
        }
        batch
    }

    /// the two fields of `x`.
    #[inline(always)]
    fn fields<'x>(x: &'x mut [R], sys: &TriSystem) -> [&'x mut [R]; 2] {
        let b = &sys.blocks;
        let (x0, x1) = x.split_at_mut(b[1].offset);
        [&mut x0[..b[0].m.len()], &mut x1[..b[1].m.len()]]
    }

    /// one lane: `al = F - C ṽ - K q̃`, field by field.
    #[inline(always)]
    fn residual(&mut self) {
        for b in &self.sys.blocks {
            let r = b.offset..b.offset + b.m.len();
            let (qs, vs) = (&self.qp[r.clone()], &self.vp[r.clone()]);
            let (o, f) = (&mut self.al[r.clone()], &self.load[r]);
            let (cd, co, kd, ko) = (&b.c.diag, &b.c.off, &b.k.diag, &b.k.off);
            let n = o.len();
            let c = R::splat;
            let own = |i: usize| c(cd[i]) * vs[i] + c(kd[i]) * qs[i];
            if n == 1 {
                o[0] = f[0] - own(0);
                continue;
            }
            o[0] = f[0] - (own(0) + (c(co[0]) * vs[1] + c(ko[0]) * qs[1]));
            let k = n - 1;
            o[k] = f[k] - (own(k) + (c(co[k - 1]) * vs[k - 1] + c(ko[k - 1]) * qs[k - 1]));
            // the interior DOFs 1 .. n - 1, on slices of one length (no bounds checks: the
            // loop runs in vector registers).
            let m = n - 2;
            let (vb, vm, va) = (&vs[..m], &vs[1..m + 1], &vs[2..m + 2]);
            let (qb, qm, qa) = (&qs[..m], &qs[1..m + 1], &qs[2..m + 2]);
            let (cb, ca, cm) = (&co[..m], &co[1..m + 1], &cd[1..m + 1]);
            let (kb, ka, km) = (&ko[..m], &ko[1..m + 1], &kd[1..m + 1]);
            let (fm, om) = (&f[1..m + 1], &mut o[1..m + 1]);
            for i in 0..m {
                let own = c(cm[i]) * vm[i] + c(km[i]) * qm[i];
                let below = c(cb[i]) * vb[i] + c(kb[i]) * qb[i];
                let above = c(ca[i]) * va[i] + c(ka[i]) * qa[i];
                om[i] = fm[i] - ((own + below) + above);
            }
        }
    }

    /// one lane: the whole linear part of the step to `t`.
    #[inline(always)]
    fn advance_single(&mut self, t: f64) {
        let c = R::splat;
        let (dt, hdt, qdt) = (self.dt, 0.5 * self.dt, NEWMARK_BETA * self.dt * self.dt);
        for ((((qp, vp), q), v), a) in self
            .qp
            .iter_mut()
            .zip(self.vp.iter_mut())
            .zip(&self.q)
            .zip(&self.v)
            .zip(&self.a)
        {
            *qp = *q + c(dt) * *v + c(qdt) * *a;
            *vp = *v + c(hdt) * *a;
        }
        self.residual();
        let sys = self.sys;
        let factors = [&sys.blocks[0].s, &sys.blocks[1].s];
        forward(factors, Self::fields(&mut self.al, sys));
        backward(factors, Self::fields(&mut self.al, sys));
        if let Some(top) = sys.top {
            // x ← x - z (x_top - c) / (b z) on the torsional field, c = (Ω t - q̃_top) / bq.
            let target = self.omega_top * c(t);
            let cc = (target - self.qp[top]) / c(sys.bq);
            let s = (self.al[top] - cc) / c(sys.bz);
            let b = &sys.blocks[1];
            for (x, z) in self.al[b.offset..]
                .iter_mut()
                .zip(&sys.z[b.offset..])
                .take(b.m.len())
            {
                *x = *x - c(*z) * s;
            }
        }
        let r = self.rows;
        self.y_lin = [
            r.bit_u.dot_of(&self.vp) + c(hdt) * r.bit_u.dot_of(&self.al),
            r.bit_theta.dot_of(&self.vp)
                + c(hdt) * r.bit_theta.dot_of(&self.al)
                + self.speed_offset,
        ];
    }

    /// one lane: the end of the step, over the DOFs in vector registers.
    #[inline(always)]
    fn correct_single(&mut self, [force, torque]: [R; 2]) {
        let c = R::splat;
        let (hdt, qdt) = (0.5 * self.dt, NEWMARK_BETA * self.dt * self.dt);
        let g = &self.sys.g;
        for (((((a, q), v), al), (g0, g1)), (qp, vp)) in self
            .a
            .iter_mut()
            .zip(self.q.iter_mut())
            .zip(self.v.iter_mut())
            .zip(&self.al)
            .zip(g[0].iter().zip(&g[1]))
            .zip(self.qp.iter().zip(&self.vp))
        {
            *a = *al + c(*g0) * force + c(*g1) * torque;
            *q = *qp + c(qdt) * *a;
            *v = *vp + c(hdt) * *a;
        }
    }

    /// several lanes, in one ascending pass over each field: the end of the current step with
    /// its bit `forces` (none before the first step: from the start state `q`, `v`, `a`),
    /// then the predictor of the next step, its residual and its forward sweep (into `al`);
    /// with `check`, the lanes whose `q_{n+1}`, `v_{n+1}` are finite. the operations of each
    /// DOF are those of the one-lane passes.
    ///
    /// with several lanes the state is `q̃`, `ṽ` and `al`: `a_{n+1}` is not stored, and
    /// `q_{n+1}` only where it is read (the DOFs of the output rows; every DOF at a check,
    /// whose steps include those the tracker stages): each lane's arrays are larger than the
    /// L1 cache, so every store is traffic to L2.
    #[inline(always)]
    fn fused(&mut self, forces: Option<[R; 2]>, check: bool) {
        let zero = R::splat(0.0);
        let finite = match (forces, check) {
            (None, _) => self.fused_with::<false, false>([zero; 2]),
            (Some(f), false) => self.fused_with::<true, false>(f),
            (Some(f), true) => self.fused_with::<true, true>(f),
        };
        if check {
            self.finite = finite;
        }
    }

    /// [`Self::fused`] with `FORCES` (the end of a step first) and `CHECK` fixed at compile
    /// time: the loops over the DOFs have no branch on them.
    #[inline(always)]
    fn fused_with<const FORCES: bool, const CHECK: bool>(&mut self, forces: [R; 2]) -> Mask {
        let sys = self.sys;
        let mut finite = R::ALL;
        for (field, b) in sys.blocks.iter().enumerate() {
            let range = b.offset..b.offset + b.m.len();
            let len = range.len();
            let pass = Pass {
                q: &mut self.q[range.clone()][..len],
                v: &self.v[range.clone()][..len],
                a: &self.a[range.clone()][..len],
                al: &mut self.al[range.clone()][..len],
                qp: &mut self.qp[range.clone()][..len],
                vp: &mut self.vp[range.clone()][..len],
                load: &self.load[range.clone()][..len],
                keep: &self.keep[range.clone()][..len],
                g0: &sys.g[0][range.clone()][..len],
                g1: &sys.g[1][range.clone()][..len],
                z: &sys.z[range][..len],
                cd: &b.c.diag[..len],
                kd: &b.k.diag[..len],
                co: &b.c.off[..len - 1],
                ko: &b.k.off[..len - 1],
                l: &b.s.l[..len - 1],
            };
            let step = (self.dt, forces, self.proj);
            finite &= if field == 1 && sys.top.is_some() {
                pass.run::<N, FORCES, CHECK, true>(step)
            } else {
                pass.run::<N, FORCES, CHECK, false>(step)
            };
        }
        finite
    }

    /// several lanes: the backward sweeps, the projection onto the top constraint (kept in
    /// `proj`) and `y_lin`.
    #[inline(always)]
    fn advance_fused(&mut self, t: f64) {
        let c = R::splat;
        let hdt = 0.5 * self.dt;
        let sys = self.sys;
        let factors = [&sys.blocks[0].s, &sys.blocks[1].s];
        backward(factors, Self::fields(&mut self.al, sys));
        let torsional = sys.blocks[1].offset;
        if let Some(top) = sys.top {
            let target = self.omega_top * c(t);
            let cc = (target - self.qp[top]) / c(sys.bq);
            self.proj = (self.al[top] - cc) / c(sys.bz);
        }
        let (al, vp, z, s, top) = (&self.al, &self.vp, &sys.z, self.proj, sys.top.is_some());
        let projected = |i: usize| {
            if top && i >= torsional {
                al[i] - c(z[i]) * s
            } else {
                al[i]
            }
        };
        let r = self.rows;
        self.y_lin = [
            sparse_dot(&r.bit_u, |i| vp[i]) + c(hdt) * sparse_dot(&r.bit_u, projected),
            sparse_dot(&r.bit_theta, |i| vp[i])
                + c(hdt) * sparse_dot(&r.bit_theta, projected)
                + self.speed_offset,
        ];
    }
}

impl<R: Pack<N>, const N: usize> Batch<R, N> for TriBatch<'_, R, N> {
    #[inline(always)]
    fn advance(&mut self, t: f64, _live: Mask) {
        if N > 1 {
            self.advance_fused(t)
        } else {
            self.advance_single(t)
        }
    }

    #[inline(always)]
    fn y_lin(&self) -> [R; 2] {
        self.y_lin
    }

    #[inline(always)]
    fn correct(&mut self, forces: [R; 2], live: Mask, stage: bool) {
        if N > 1 {
            self.phase += 1;
            if self.phase == self.every {
                self.phase = 0;
            }
            self.fused(Some(forces), self.phase == 0);
        } else {
            self.correct_single(forces);
        }
        let (r, q) = (self.rows, &self.q);
        self.out = [
            sparse_dot(&r.bit_u, |i| q[i]),
            sparse_dot(&r.strain, |i| q[i]),
            sparse_dot(&r.twist, |i| q[i]),
        ];
        if stage {
            // (a staged step is a check, where every `q_{n+1}` is stored.)
            debug_assert!(
                N == 1 || self.phase == 0,
                "a staged step that is not a check"
            );
            for l in (0..N).filter(|l| (live >> l) & 1 != 0) {
                for (oi, qi) in self.staged.next(l).iter_mut().zip(&self.q) {
                    *oi = qi.lane(l);
                }
            }
        }
    }

    #[inline(always)]
    fn staged_norms(&mut self, l: usize, b: NormBuffers<'_>) -> usize {
        self.staged.norms(l, b)
    }

    #[inline(always)]
    fn outputs(&self) -> [R; 3] {
        self.out
    }

    /// (several lanes: as found at the last checkpoint, the only steps where it is asked.)
    fn is_finite(&self, l: usize) -> bool {
        if N > 1 {
            (self.finite >> l) & 1 != 0
        } else {
            self.q.iter().chain(&self.v).all(|x| x.lane(l).is_finite())
        }
    }
}

/// one field's arrays in the fused pass of [`TriBatch`] (several lanes), one slice each of
/// the field's length.
struct Pass<'p, R> {
    q: &'p mut [R],
    v: &'p [R],
    a: &'p [R],
    al: &'p mut [R],
    qp: &'p mut [R],
    vp: &'p mut [R],
    load: &'p [R],
    keep: &'p [bool],
    g0: &'p [f64],
    g1: &'p [f64],
    z: &'p [f64],
    cd: &'p [f64],
    kd: &'p [f64],
    co: &'p [f64],
    ko: &'p [f64],
    l: &'p [f64],
}

impl<R: Real> Pass<'_, R> {
    /// the fused pass over the field (see [`TriBatch::fused`]) with `(dt, [force, torque],
    /// s)`, `s` the projection onto the top constraint (with `PROJ`); the lanes found finite
    /// (with `CHECK`).
    #[inline(always)]
    fn run<const N: usize, const FORCES: bool, const CHECK: bool, const PROJ: bool>(
        self,
        (dt, [force, torque], s): (f64, [R; 2], R),
    ) -> Mask
    where
        R: Pack<N>,
    {
        let c = R::splat;
        let (dt, hdt, qdt) = (c(dt), c(0.5 * dt), c(NEWMARK_BETA * dt * dt));
        let Self {
            q,
            v,
            a,
            al,
            qp,
            vp,
            load,
            keep,
            g0,
            g1,
            z,
            cd,
            kd,
            co,
            ko,
            l,
        } = self;
        let len = q.len();
        // with `CHECK`, the sum of the `nonfinite_part`s of the DOFs' `q_{n+1}`, `v_{n+1}`: 0
        // exactly in the lanes where every one is finite (two subtractions and two additions
        // per DOF, not a mask per value).
        let mut nonfinite = R::splat(0.0);
        // the end of the step at DOF i and the next step's predictor there (stored in `qp`,
        // `vp`), as `(q̃, ṽ)`.
        macro_rules! dof {
            ($i:expr) => {{
                let i = $i;
                let (qi, vi, ai) = if FORCES {
                    let ali = if PROJ { al[i] - c(z[i]) * s } else { al[i] };
                    let ai = ali + c(g0[i]) * force + c(g1[i]) * torque;
                    let qi = qp[i] + qdt * ai;
                    let vi = vp[i] + hdt * ai;
                    if CHECK {
                        nonfinite = nonfinite + (nonfinite_part(qi) + nonfinite_part(vi));
                    }
                    if CHECK || keep[i] {
                        q[i] = qi;
                    }
                    (qi, vi, ai)
                } else {
                    (q[i], v[i], a[i])
                };
                let (q1, v1) = (qi + dt * vi + qdt * ai, vi + hdt * ai);
                qp[i] = q1;
                vp[i] = v1;
                (q1, v1)
            }};
        }
        // the residual of DOF j is computed once the predictor of j + 1 is known (in
        // registers); those of j - 1 and j are read back from `qp`, `vp`, where this pass has
        // just stored them (fewer values carried from one DOF to the next, in registers
        // that AVX2 has too few of for eight lanes: twelve register moves per DOF and their
        // spills gone, the full-order Monte Carlo 1.12 times faster on an AVX2 EPYC). then
        // the forward sweep at j.
        macro_rules! own {
            ($j:expr) => {{
                let j = $j;
                c(cd[j]) * vp[j] + c(kd[j]) * qp[j]
            }};
        }
        macro_rules! below {
            ($j:expr) => {{
                let b = $j - 1;
                c(co[b]) * vp[b] + c(ko[b]) * qp[b]
            }};
        }
        let _ = dof!(0);
        if len == 1 {
            al[0] = load[0] - own!(0);
            return finite_where(nonfinite);
        }
        let (q1, v1) = dof!(1);
        let mut x = load[0] - (own!(0) + (c(co[0]) * v1 + c(ko[0]) * q1));
        al[0] = x;
        for i in 2..len {
            R::pack_loop();
            let (q1, v1) = dof!(i);
            let j = i - 1;
            let above = c(co[j]) * v1 + c(ko[j]) * q1;
            let r = load[j] - ((own!(j) + below!(j)) + above);
            x = r - c(l[j - 1]) * x;
            al[j] = x;
        }
        // the last DOF.
        let j = len - 1;
        let r = load[j] - (own!(j) + below!(j));
        al[j] = r - c(l[j - 1]) * x;
        finite_where(nonfinite)
    }
}
