//! the linear part of the step of a reduced model (dense `n × n` matrices, Eq. 25 or its
//! random version Eq. 36): `a_lin = a_f + a_t Ω t - A [q̃ | ṽ]`, a `2 n²` product per step.
//! the spectral step ([`super::spectral`]) computes the same recurrence in `O(n)`.

use super::{add_bit_load, LinearSystem, BLOCK, NEWMARK_BETA};
use crate::error::{DrillError, Result};
use crate::linalg::{dot, spd_inverse};
use crate::modal::{Observations, Row};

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
#[inline(always)]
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
    #[inline(always)]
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
        // row i of H K and H C: for each (i, j) the sum over l in order, the columns j side by
        // side (a loop the compiler runs in vector registers).
        let (mut hk, mut hc) = (vec![0.0; n], vec![0.0; n]);
        for i in 0..n {
            hk.iter_mut().for_each(|x| *x = 0.0);
            hc.iter_mut().for_each(|x| *x = 0.0);
            for l in 0..n {
                let hil = h_s[i * n + l];
                let (kl, cl) = (&k[l * n..(l + 1) * n], &c[l * n..(l + 1) * n]);
                for (((hk, hc), kl), cl) in hk.iter_mut().zip(hc.iter_mut()).zip(kl).zip(cl) {
                    *hk += hil * kl;
                    *hc += hil * cl;
                }
            }
            for j in 0..n {
                let mut x = hk[j];
                if let Some(b) = &b {
                    x += h[i] * b[j] / bq;
                }
                aqv[j * stride + i] = x;
                aqv[(n + j) * stride + i] = hc[j];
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::newmark::LinearSystem;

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
