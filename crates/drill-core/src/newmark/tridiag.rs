//! the linear part of the step of the full-order model: two tridiagonal fields (axial and
//! torsional), two `L D Lᵀ` solves per step, `O(n)`, and the projection onto the top
//! constraint `θ_0 = Ω t` in the free-free basis.

use super::{add_bit_load, LinearSystem, NEWMARK_BETA};
use crate::error::Result;
use crate::linalg::{TriLdl, TriSym};
use crate::modal::{Observations, Row};

/// one field of the full-order model with its factorised step and mass matrices.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct TriBlock {
    pub(super) offset: usize,
    pub(super) m: TriSym,
    pub(super) c: TriSym,
    pub(super) k: TriSym,
    pub(super) s: TriLdl,
    mf: TriLdl,
}

/// full-order system: two tridiagonal fields (axial, torsional), `O(n)` per step.
#[derive(Debug, Clone)]
pub struct TriSystem {
    pub(super) n: usize,
    pub(super) blocks: [TriBlock; 2],
    load: Vec<f64>,
    pub(super) top: Option<usize>,
    /// `z = S⁻¹ e_top` and `e_top · z`; `z_m`, `b z_m` for the mass matrix.
    pub(super) z: Vec<f64>,
    pub(super) bz: f64,
    zm: Vec<f64>,
    bzm: f64,
    pub(super) bq: f64,
    pub(super) g: [Vec<f64>; 2],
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

    /// whether `self` and `other` have the same step (everything but the constant load, which
    /// [`super::TriBatch`] takes for each lane): runs at several top speeds can then share it.
    pub fn same_step(&self, other: &Self) -> bool {
        let Self {
            n,
            blocks,
            load: _,
            top,
            z,
            bz,
            zm,
            bzm,
            bq,
            g,
        } = self;
        *n == other.n
            && *blocks == other.blocks
            && *top == other.top
            && *z == other.z
            && bz.to_bits() == other.bz.to_bits()
            && *zm == other.zm
            && bzm.to_bits() == other.bzm.to_bits()
            && bq.to_bits() == other.bq.to_bits()
            && *g == other.g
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
