//! the random reduced matrices of the nonparametric approach, Eq. 27-28 (SPEC 4):
//! `M_r = L_Mᵀ G_M L_M`, `C_r = L_Cᵀ G_C L_C`, `K_r = L_Kᵀ G_K L_K`, with the factors of the
//! mean reduced matrices (Eq. 27) of mass-normalised modes, `L_M = I`,
//! `L_C = diag(sqrt(α + β ω_i²))` and `L_K = [0 | diag(ω_i)]` (`p × n`, `p = n - μ_rig`).

/// realizations of the germs of one run (`None`: the mean model for that operator).
#[derive(Debug, Clone, Default)]
pub struct Germs {
    /// `G_M` (`n × n`, row-major).
    pub mass: Option<Vec<f64>>,
    /// `G_C` (`n × n`).
    pub damping: Option<Vec<f64>>,
    /// `G_K` (`p × p`, `p = n - μ_rig`).
    pub stiffness: Option<Vec<f64>>,
    /// `G_b` of the bit-rock law (Eq. 35).
    pub bit_rock: Option<[[f64; 2]; 2]>,
}

impl Germs {
    /// whether a structural germ is random (they need a reduced model).
    pub fn structural(&self) -> bool {
        self.mass.is_some() || self.damping.is_some() || self.stiffness.is_some()
    }
}

/// `(M_r, C_r, K_r)` row-major `n × n` (Eq. 28) for the modes of frequencies `omega` (rad/s,
/// the `rigid` rigid-body modes first) and the damping `C = α M + β (K + K_g)`.
#[inline(always)]
pub fn reduced_matrices(
    omega: &[f64],
    rigid: usize,
    alpha: f64,
    beta: f64,
    germs: &Germs,
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let n = omega.len();
    let mut m = vec![0.0; n * n];
    let mut c = vec![0.0; n * n];
    let mut k = vec![0.0; n * n];
    let lc: Vec<f64> = omega
        .iter()
        .map(|w| (alpha + beta * w * w).sqrt())
        .collect();
    for i in 0..n {
        for j in 0..n {
            let id = if i == j { 1.0 } else { 0.0 };
            m[i * n + j] = germs.mass.as_ref().map_or(id, |g| g[i * n + j]);
            c[i * n + j] = lc[i] * lc[j] * germs.damping.as_ref().map_or(id, |g| g[i * n + j]);
            if i >= rigid && j >= rigid {
                let p = n - rigid;
                let gk = germs
                    .stiffness
                    .as_ref()
                    .map_or(id, |g| g[(i - rigid) * p + (j - rigid)]);
                k[i * n + j] = omega[i] * omega[j] * gk;
            }
        }
    }
    (m, c, k)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_germs_give_the_modal_matrices() {
        // M_r = I, C_r = diag(α + β ω²), K_r = diag(ω²) with zeros on the rigid mode.
        let omega = [0.0, 2.0, 5.0];
        let (m, c, k) = reduced_matrices(&omega, 1, 0.1, 8e-5, &Germs::default());
        for i in 0..3 {
            for j in 0..3 {
                let d = if i == j { 1.0 } else { 0.0 };
                assert_eq!(m[i * 3 + j], d);
                let ce = d * (0.1 + 8e-5 * omega[i] * omega[i]);
                assert!((c[i * 3 + j] - ce).abs() <= 1e-15 * ce.max(1.0));
                assert_eq!(k[i * 3 + j], d * omega[i] * omega[i]);
            }
        }
    }

    #[test]
    fn random_germs_give_l_transpose_g_l() {
        // K_r = L_Kᵀ G_K L_K with L_K = [0 | diag(ω)] (p × n), computed as a matrix product.
        let omega = [0.0, 0.0, 3.0, 7.0];
        let (n, rigid, p) = (4, 2, 2);
        let gk = vec![1.1, 0.2, 0.2, 0.9];
        let gc: Vec<f64> = (0..16)
            .map(|x| if x % 5 == 0 { 1.0 } else { 0.01 })
            .collect();
        let germs = Germs {
            stiffness: Some(gk.clone()),
            damping: Some(gc.clone()),
            ..Germs::default()
        };
        let (alpha, beta) = (0.1, 8e-5);
        let (_, c, k) = reduced_matrices(&omega, rigid, alpha, beta, &germs);
        let lk = |a: usize, i: usize| if i == a + rigid { omega[i] } else { 0.0 };
        for i in 0..n {
            for j in 0..n {
                let mut e = 0.0;
                for a in 0..p {
                    for b in 0..p {
                        e += lk(a, i) * gk[a * p + b] * lk(b, j);
                    }
                }
                assert!((k[i * n + j] - e).abs() <= 1e-12 * e.abs().max(1.0));
                let lc = |i: usize| (alpha + beta * omega[i] * omega[i]).sqrt();
                let ce = lc(i) * gc[i * n + j] * lc(j);
                assert!((c[i * n + j] - ce).abs() <= 1e-15);
            }
        }
    }
}
