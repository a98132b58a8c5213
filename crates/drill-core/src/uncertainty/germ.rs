//! realizations of the SE⁺ germ `[G]` of the nonparametric probabilistic approach
//! (Appendix A, SPEC 4): `G = Lᵀ L`, `L` upper triangular, `σ = δ / sqrt(p + 1)`,
//! `L_jj' = σ N(0, 1)` for `j < j'`, `L_jj = σ sqrt(2 V_j)`,
//! `V_j ~ Gamma((p + 1) / (2δ²) + (1 - j) / 2, 1)` for `j = 1..p`. then `E[G] = I` and
//! `δ² = E‖G - I‖²_F / p` (Eq. 29).

use rand::Rng;
use rand_distr::{Distribution, Gamma, StandardNormal};

use super::streams::realization_rng;
use crate::error::{DrillError, Result};
use crate::params::max_dispersion;

/// one realization of `[G]` of size `p` and dispersion `δ`, row-major. `δ = 0` gives `I`.
pub fn sample_germ<R: Rng + ?Sized>(p: usize, delta: f64, rng: &mut R) -> Result<Vec<f64>> {
    check_dispersion(p, delta)?;
    let mut g = vec![0.0; p * p];
    if delta == 0.0 {
        for j in 0..p {
            g[j * p + j] = 1.0;
        }
        return Ok(g);
    }
    let sigma = delta / ((p + 1) as f64).sqrt();
    // upper-triangular L, row-major.
    let mut l = vec![0.0; p * p];
    for j in 0..p {
        // 0-based j: shape (p+1)/(2δ²) - j/2, i.e. (1 - j)/2 with the paper's 1-based j.
        let shape = (p + 1) as f64 / (2.0 * delta * delta) - j as f64 / 2.0;
        let gamma = Gamma::new(shape, 1.0)
            .map_err(|e| DrillError::Numerical(format!("gamma law of shape {shape}: {e}")))?;
        let v: f64 = gamma.sample(rng);
        l[j * p + j] = sigma * (2.0 * v).sqrt();
        for jp in j + 1..p {
            let x: f64 = StandardNormal.sample(rng);
            l[j * p + jp] = sigma * x;
        }
    }
    // G = Lᵀ L: G_ab = Σ_k L_ka L_kb, k <= min(a, b), summed in the order of k, row k of L
    // at a time (the upper triangle, then mirrored).
    for k in 0..p {
        let lk = &l[k * p..(k + 1) * p];
        for a in k..p {
            let x = lk[a];
            for (gab, y) in g[a * p + a..(a + 1) * p].iter_mut().zip(&lk[a..]) {
                *gab += x * y;
            }
        }
    }
    for a in 0..p {
        for b in a + 1..p {
            g[b * p + a] = g[a * p + b];
        }
    }
    Ok(g)
}

/// rejects a dispersion outside `0 <= δ < sqrt((p+1)/(p+5))`.
fn check_dispersion(p: usize, delta: f64) -> Result<()> {
    if p == 0 {
        return Err(DrillError::invalid("dim", "must be >= 1"));
    }
    let dmax = max_dispersion(p);
    if !(delta.is_finite() && delta >= 0.0 && delta < dmax) {
        return Err(DrillError::invalid(
            "dispersion",
            format!("must be in [0, sqrt((p+1)/(p+5)) = {dmax:.6}) for p = {p}, got {delta}"),
        ));
    }
    Ok(())
}

/// `size` independent germs (realization `s` on stream `s`), flattened `(size, p, p)`.
pub fn se_plus(p: usize, delta: f64, size: usize, seed: u64) -> Result<Vec<f64>> {
    check_dispersion(p, delta)?;
    let mut out = Vec::with_capacity(size * p * p);
    for s in 0..size {
        let mut rng = realization_rng(seed, s as u64, 0);
        out.extend(sample_germ(p, delta, &mut rng)?);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stats(p: usize, delta: f64, n: usize) -> (f64, f64) {
        // returns (max |E[G] - I| entry, estimated δ by Eq. 29).
        let g = se_plus(p, delta, n, 7).unwrap();
        let mut mean = vec![0.0; p * p];
        let mut fro = 0.0;
        for s in 0..n {
            let gs = &g[s * p * p..(s + 1) * p * p];
            for i in 0..p * p {
                mean[i] += gs[i] / n as f64;
                let id = if i % (p + 1) == 0 { 1.0 } else { 0.0 };
                fro += (gs[i] - id).powi(2) / n as f64;
            }
        }
        let dev = mean
            .iter()
            .enumerate()
            .map(|(i, m)| (m - if i % (p + 1) == 0 { 1.0 } else { 0.0 }).abs())
            .fold(0.0, f64::max);
        (dev, (fro / p as f64).sqrt())
    }

    #[test]
    fn mean_is_identity_and_dispersion_is_recovered() {
        for &(p, delta) in &[(2, 0.3), (5, 0.1), (13, 0.4), (11, 0.005)] {
            let n = 4000;
            let (dev, d_hat) = stats(p, delta, n);
            // entries have a standard deviation of about δ / sqrt(p+1) * sqrt(2): 6 sigma.
            let tol = 6.0 * delta * (2.0 / (p as f64 + 1.0)).sqrt() / (n as f64).sqrt();
            assert!(dev < tol, "p={p} δ={delta}: mean deviates by {dev} > {tol}");
            assert!(
                (d_hat - delta).abs() < 0.05 * delta,
                "p={p}: δ̂ = {d_hat} vs {delta}"
            );
        }
    }

    #[test]
    fn shape_off_by_one_half_is_detected() {
        // E[G_jj] = 2σ² shape_j + σ² j (0-based j): 1 with the right shapes. a slip of half a
        // unit in the shape (the 1-based formula run with a 0-based j gives +1/2, the 0-based
        // one with a 1-based j gives -1/2) moves every diagonal mean by ±σ², the trace by
        // ±p δ²/(p+1); for a large δ that is visible.
        let (p, delta, n) = (3, 0.6, 20000);
        let g = se_plus(p, delta, n, 3).unwrap();
        let tr_mean: f64 = (0..n)
            .map(|s| (0..p).map(|j| g[s * p * p + j * p + j]).sum::<f64>())
            .sum::<f64>()
            / n as f64;
        let slip = p as f64 * delta * delta / (p as f64 + 1.0);
        // the standard error of the mean trace is about 0.005 here: 6 sigma.
        assert!((tr_mean - p as f64).abs() < 0.03, "E[tr G] = {tr_mean}");
        assert!((tr_mean - (p as f64 + slip)).abs() > 0.2);
        assert!((tr_mean - (p as f64 - slip)).abs() > 0.2);
    }

    #[test]
    fn realizations_are_positive_definite() {
        let p = 13;
        let g = se_plus(p, 0.5, 200, 11).unwrap();
        for s in 0..200 {
            let m = faer::Mat::from_fn(p, p, |i, j| g[s * p * p + i * p + j]);
            assert!(
                m.llt(faer::Side::Lower).is_ok(),
                "realization {s} is not SPD"
            );
        }
    }

    #[test]
    fn bad_dispersions_are_rejected() {
        assert!(se_plus(3, (4.0f64 / 8.0).sqrt(), 1, 0).is_err());
        assert!(se_plus(3, -0.1, 1, 0).is_err());
        assert!(se_plus(3, f64::NAN, 1, 0).is_err());
        assert!(se_plus(0, 0.1, 1, 0).is_err());
    }

    #[test]
    fn zero_dispersion_is_identity_and_seeds_matter() {
        let g = se_plus(4, 0.0, 2, 0).unwrap();
        for s in 0..2 {
            for i in 0..4 {
                for j in 0..4 {
                    assert_eq!(g[s * 16 + i * 4 + j], if i == j { 1.0 } else { 0.0 });
                }
            }
        }
        assert_eq!(
            se_plus(4, 0.2, 3, 5).unwrap(),
            se_plus(4, 0.2, 3, 5).unwrap()
        );
        assert_ne!(
            se_plus(4, 0.2, 3, 5).unwrap(),
            se_plus(4, 0.2, 3, 6).unwrap()
        );
    }
}
