//! the von Mises stress at the monitored point (Appendix B, SPEC 5): the drill-pipe element
//! that ends at `x = L_dp`, at radius `r_0 = D_odp / 2` (the point `y = z = r_0 cos(π/4)`).
//! with Eq. 12-13 the Green-Lagrange strains reduce there to `ε_xx = u' + ½u'² + ½ r_0² θ'²`
//! and `2 γ = r_0 θ'`, so Eq. 51-52 give `σ = k_f sqrt(σ_xx² + 3 τ²)`.

use crate::kernels::lanes::Real;
use crate::params::Params;

/// von Mises stress at radius `r_0` (Appendix B with Eq. 12-13, SPEC 5):
/// `σ_xx = E (u' + ½u'² + ½ r_0² θ'²)`, `τ = G r_0 θ'`, `σ = k_f sqrt(σ_xx² + 3 τ²)` (Pa).
#[inline(always)]
pub fn von_mises(strain: f64, twist: f64, r0: f64, e: f64, g: f64, kf: f64) -> f64 {
    von_mises_of(strain, twist, [r0, e, g, kf])
}

/// [`von_mises`] lane by lane, with the constants `[r_0, E, G, k_f]` (the same arithmetic).
#[inline(always)]
pub fn von_mises_of<R: Real>(strain: R, twist: R, [r0, e, g, kf]: [f64; 4]) -> R {
    let c = R::splat;
    let sxx = c(e) * (strain + c(0.5) * strain * strain + c(0.5 * r0 * r0) * twist * twist);
    let tau = c(g * r0) * twist;
    c(kf) * (sxx * sxx + c(3.0) * tau * tau).sqrt()
}

/// the constants `[r_0, E, G, k_f]` of [`von_mises`] for `params`.
pub fn stress_constants(params: &Params) -> [f64; 4] {
    let s = &params.string;
    let e = s.young_modulus;
    [
        0.5 * s.pipe_outer_diameter,
        e,
        e / (2.0 * (1.0 + s.poisson_ratio)),
        params.fatigue.stress_concentration,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pure_tension_and_pure_torsion() {
        // ε = 1e-3 without twist: σ = k_f E (ε + ε²/2); twist alone: σ_xx = E r_0² θ'²/2 and
        // τ = G r_0 θ', the von Mises combination of a thin tube in torsion.
        let (r0, e, g, kf) = (0.06, 210e9, 81.4e9, 3.0);
        let s = von_mises(1e-3, 0.0, r0, e, g, kf);
        assert!((s - kf * e * (1e-3 + 0.5e-6)).abs() < 1e-6 * s);
        let tw = 1e-3;
        let sxx = e * 0.5 * r0 * r0 * tw * tw;
        let tau = g * r0 * tw;
        let s = von_mises(0.0, tw, r0, e, g, kf);
        assert!((s - kf * (sxx * sxx + 3.0 * tau * tau).sqrt()).abs() < 1e-9 * s);
        // small twist: σ ≈ k_f sqrt(3) G r_0 θ'.
        assert!((s / (kf * 3f64.sqrt() * g * r0 * tw) - 1.0).abs() < 1e-3);
    }

    #[test]
    fn constants_of_the_paper() {
        let [r0, e, g, kf] = stress_constants(Params::paper());
        assert_eq!((r0, e, kf), (0.06, 210e9, 3.0));
        assert!((g - 210e9 / 2.58).abs() < 1.0);
    }
}
