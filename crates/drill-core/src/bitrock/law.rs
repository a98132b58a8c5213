//! the bit-rock interaction law: Eq. 17-18 with `Z(ω) = ω / sqrt(ω² + e²)` and its random
//! version, Eq. 31-35 (SPEC 4), written once over [`Real`] (one realization or a batch).

use crate::kernels::lanes::Real;
use crate::params::BitRockParams;

/// axial force `f` (N) and torque `t` (N m) on the bit with their jacobian
/// `∂(f, t) / ∂(u̇, ω)` (of one realization, or of a batch lane by lane: [`Real`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BitForces<R = f64> {
    pub force: R,
    pub torque: R,
    /// `[[∂f/∂u̇, ∂f/∂ω], [∂t/∂u̇, ∂t/∂ω]]`.
    pub jacobian: [[R; 2]; 2],
}

impl BitForces {
    /// the force and torque `f` without their jacobian (NaN: not evaluated).
    #[inline(always)]
    pub fn without_jacobian(f: [f64; 2]) -> Self {
        Self {
            force: f[0],
            torque: f[1],
            jacobian: [[f64::NAN; 2]; 2],
        }
    }
}

/// floors of the random law's `A_b` (SPEC 4): `u̇` (m/s) and `ω` (rad/s).
pub const MIN_PENETRATION_RATE: f64 = 1e-4;
pub const MIN_BIT_SPEED: f64 = 1e-2;

/// the bit-rock law with its random germ `G_b` (identity for the mean law).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BitRock {
    pub a1: f64,
    pub a2: f64,
    pub a3: f64,
    pub a4: f64,
    pub a5: f64,
    pub e2: f64,
    /// `G_b` (symmetric, `[[g11, g12], [g12, g22]]`); `None` is the mean law.
    pub germ: Option<[[f64; 2]; 2]>,
    /// `1/a_2`, `a_1/a_2`, `a_3/a_2`: the mean law in the form evaluated per step.
    k: [f64; 3],
}

impl BitRock {
    pub fn new(p: &BitRockParams, germ: Option<[[f64; 2]; 2]>) -> Self {
        Self {
            a1: p.a1,
            a2: p.a2,
            a3: p.a3,
            a4: p.a4,
            a5: p.a5,
            e2: p.regularization * p.regularization,
            germ,
            k: [1.0 / p.a2, p.a1 / p.a2, p.a3 / p.a2],
        }
    }

    /// the mean law, Eq. 18:
    /// `f = -u̇ / (a_2 Z²) + a_3 ω / (a_2 Z) - a_1 / a_2`,
    /// `t = -u̇ a_4 Z² / ω - a_5 Z`, with `1/Z² = 1 + e²/ω²`, `ω/Z = sqrt(ω² + e²)` and
    /// `Z²/ω = ω / (ω² + e²)`.
    /// lane by lane ([`Real`]).
    #[inline(always)]
    pub fn mean_of<R: Real>(&self, ud: R, w: R) -> BitForces<R> {
        let c = R::splat;
        // two divisions and one square root, independent of each other.
        let w2 = w * w;
        let r2 = w2 + c(self.e2);
        let inv_r2 = c(1.0) / r2;
        let inv_w = c(1.0) / w;
        let r = r2.sqrt();
        let inv_r = r * inv_r2;
        let inv_w2 = inv_w * inv_w;
        let [inv_a2, a1_a2, a3_a2] = [c(self.k[0]), c(self.k[1]), c(self.k[2])];
        let (e2, a4, a5) = (c(self.e2), c(self.a4), c(self.a5));
        let inv_z2 = c(1.0) + e2 * inv_w2;
        let force = a3_a2 * r - (ud * inv_a2) * inv_z2 - a1_a2;
        let df_dud = -inv_z2 * inv_a2;
        let df_dw = c(2.0) * (ud * inv_a2) * e2 * inv_w2 * inv_w + a3_a2 * w * inv_r;
        let h = w * inv_r2;
        let z = w * inv_r;
        let torque = -a4 * ud * h - a5 * z;
        let dt_dud = -a4 * h;
        let dt_dw = -a4 * ud * (e2 - w2) * inv_r2 * inv_r2 - a5 * e2 * inv_r2 * inv_r;
        BitForces {
            force,
            torque,
            jacobian: [[df_dud, df_dw], [dt_dud, dt_dw]],
        }
    }

    /// force (N) and torque (N m) of [`BitRock::eval`] without the jacobian (the same
    /// arithmetic: the jacobian's operations are dead code here and compiled out).
    #[inline(always)]
    pub fn forces(&self, ud: f64, w: f64) -> [f64; 2] {
        let b = self.eval(ud, w);
        [b.force, b.torque]
    }

    /// the law with `G_b` (Eq. 35, SPEC 4): `F_1 = G_11 f - G_12 s_1 s_2 ω`,
    /// `F_2 = G_22 t - G_21 s_1 s_2 u̇`, `s_1 = sqrt(max(-f,0) / max(u̇, 1e-4))`,
    /// `s_2 = sqrt(max(-t,0) / max(ω, 1e-2))`.
    #[inline(always)]
    pub fn eval(&self, ud: f64, w: f64) -> BitForces {
        self.eval_of(ud, w, self.germ)
    }

    /// [`BitRock::eval`] lane by lane, each lane with its germ (`None`: the mean law in
    /// every lane).
    #[inline(always)]
    pub fn eval_of<R: Real>(&self, ud: R, w: R, germ: Option<[[R; 2]; 2]>) -> BitForces<R> {
        let m = self.mean_of(ud, w);
        let Some(g) = germ else { return m };
        let c = R::splat;
        let (zero, one) = (c(0.0), c(1.0));
        let [[f_u, f_w], [t_u, t_w]] = m.jacobian;
        // A_1 = max(-f, 0) / max(u̇, ε_u) and its gradient (lane selects, no branches).
        let nf = -m.force;
        let n1 = nf.if_gt(zero, nf, zero);
        let dn1 = [nf.if_gt(zero, -f_u, zero), nf.if_gt(zero, -f_w, zero)];
        let eu = c(MIN_PENETRATION_RATE);
        let d1 = ud.if_gt(eu, ud, eu);
        let dd1 = [ud.if_gt(eu, one, zero), zero];
        let nt = -m.torque;
        let n2 = nt.if_gt(zero, nt, zero);
        let dn2 = [nt.if_gt(zero, -t_u, zero), nt.if_gt(zero, -t_w, zero)];
        let ew = c(MIN_BIT_SPEED);
        let d2 = w.if_gt(ew, w, ew);
        let dd2 = [zero, w.if_gt(ew, one, zero)];
        // one division: 1/(d_1 d_2) gives both reciprocals.
        let inv_d = one / (d1 * d2);
        let (inv_d1, inv_d2) = (d2 * inv_d, d1 * inv_d);
        let a1 = n1 * inv_d1;
        let a2 = n2 * inv_d2;
        let s = ((n1 * n2) * inv_d).sqrt();
        // ds, zero where s = 0 (there 1/s is infinite and the lane is replaced).
        let half_inv_s = c(0.5) / s;
        // (a loop, not a closure: a closure that is not inlined is compiled for the baseline
        // instruction set, not the kernel's, and called.)
        let mut ds = [zero; 2];
        for k in 0..2 {
            // d(n/d) = (dn - (n/d) dd) / d
            let da1 = (dn1[k] - a1 * dd1[k]) * inv_d1;
            let da2 = (dn2[k] - a2 * dd2[k]) * inv_d2;
            ds[k] = s.if_gt(zero, (da1 * a2 + a1 * da2) * half_inv_s, zero);
        }
        let force = g[0][0] * m.force - (g[0][1] * w) * s;
        let torque = g[1][1] * m.torque - (g[1][0] * ud) * s;
        BitForces {
            force,
            torque,
            jacobian: [
                [
                    g[0][0] * f_u - g[0][1] * w * ds[0],
                    g[0][0] * f_w - g[0][1] * (w * ds[1] + s),
                ],
                [
                    g[1][1] * t_u - g[1][0] * (ud * ds[0] + s),
                    g[1][1] * t_w - g[1][0] * ud * ds[1],
                ],
            ],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn law(germ: Option<[[f64; 2]; 2]>) -> BitRock {
        BitRock::new(&BitRockParams::default(), germ)
    }

    fn check_jacobian(b: &BitRock, ud: f64, w: f64) {
        let j = b.eval(ud, w).jacobian;
        let steps = [1e-7 * ud.abs().max(1e-4), 1e-7 * w.abs().max(1e-2)];
        for k in 0..2 {
            let (mut p, mut m) = ([ud, w], [ud, w]);
            p[k] += steps[k];
            m[k] -= steps[k];
            let fp = b.eval(p[0], p[1]);
            let fm = b.eval(m[0], m[1]);
            let df = (fp.force - fm.force) / (2.0 * steps[k]);
            let dt = (fp.torque - fm.torque) / (2.0 * steps[k]);
            assert!(
                (df - j[0][k]).abs() <= 1e-5 * df.abs().max(1.0),
                "df/dx{k}: {df} vs {}",
                j[0][k]
            );
            assert!(
                (dt - j[1][k]).abs() <= 1e-5 * dt.abs().max(1.0),
                "dt/dx{k}: {dt} vs {}",
                j[1][k]
            );
        }
    }

    #[test]
    fn jacobians_match_finite_differences() {
        let g = [[1.01, 0.004], [0.004, 0.99]];
        for &(ud, w) in &[
            (3e-3, 10.0),
            (1e-3, 1.5),
            (-2e-3, 8.0),
            (5e-3, 0.5),
            (5e-5, 0.005),
        ] {
            check_jacobian(&law(None), ud, w);
            check_jacobian(&law(Some(g)), ud, w);
        }
    }

    #[test]
    fn law_inverts_eq17_away_from_regularization() {
        // for ω >> e, Z ≈ 1 and u̇ = -a1 - a2 f + a3 ω.
        let b = law(None);
        let (ud, w) = (3e-3, 200.0);
        let f = b.mean_of(ud, w).force;
        let z2 = w * w / (w * w + b.e2);
        let back = z2 * (-b.a1 - b.a2 * f) + b.a3 * w * z2.sqrt();
        assert!((back - ud).abs() < 1e-12);
    }

    #[test]
    fn identity_germ_equals_mean_law_in_normal_drilling() {
        let b = law(Some([[1.0, 0.0], [0.0, 1.0]]));
        let m = law(None).mean_of(3.2e-3, 10.0);
        let r = b.eval(3.2e-3, 10.0);
        assert_eq!(m.force, r.force);
        assert_eq!(m.torque, r.torque);
    }

    #[test]
    fn random_law_equals_lt_g_l_in_normal_drilling() {
        // F = -L_bᵀ G_b L_b ẋ with L_b = diag(s1, s2), A_b = diag(-f/u̇, -t/ω).
        let g = [[1.02, 0.01], [0.01, 0.97]];
        let (ud, w) = (3e-3, 9.0);
        let m = law(None).mean_of(ud, w);
        let (s1, s2) = ((-m.force / ud).sqrt(), (-m.torque / w).sqrt());
        let f1 = -(g[0][0] * s1 * s1 * ud + g[0][1] * s1 * s2 * w);
        let f2 = -(g[1][0] * s1 * s2 * ud + g[1][1] * s2 * s2 * w);
        let r = law(Some(g)).eval(ud, w);
        assert!((r.force - f1).abs() < 1e-9 * f1.abs());
        assert!((r.torque - f2).abs() < 1e-9 * f2.abs());
    }
}
