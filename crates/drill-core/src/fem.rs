//! axial-torsional finite elements of the string (Section 2, Eq. 3-22, SPEC 1-2).
//!
//! two-node elements of equal length `l_e` with linear shape functions; per node the DOFs
//! `(u, θ)`. the axial and torsional fields decouple in `M`, `K`, `K_g(u_S)` and `C`, so each
//! field is stored as its own symmetric tridiagonal matrix over the nodes `0..=N`
//! (node 0 at the top, node N at the bit).

use std::f64::consts::PI;

use crate::error::Result;
use crate::linalg::TriSym;
use crate::params::Params;

/// one field (axial or torsional) of the linearised prestressed model.
#[derive(Debug, Clone)]
pub struct Field {
    /// consistent mass, Eq. 8.
    pub mass: TriSym,
    /// elastic stiffness `K`, Eq. 15.
    pub stiffness: TriSym,
    /// geometric stiffness `K_g(u_S)`, Eq. 16 in the prestressed state.
    pub geometric: TriSym,
}

impl Field {
    /// `K + K_g`.
    pub fn tangent(&self) -> TriSym {
        TriSym::combine(1.0, &self.stiffness, 1.0, &self.geometric)
    }

    /// `C = α M + β (K + K_g)`.
    pub fn damping(&self, alpha: f64, beta: f64) -> TriSym {
        TriSym::combine(alpha, &self.mass, beta, &self.tangent())
    }
}

/// the discretised string in its prestressed state for a given reaction `f_c`.
#[derive(Debug, Clone)]
pub struct FeModel {
    pub elements: usize,
    /// element length `l_e` (m).
    pub element_length: f64,
    /// elements on the drill pipe `[0, L_dp]`; element `pipe_elements - 1` ends at `x = L_dp`.
    pub pipe_elements: usize,
    /// cross-section area per element `A` (m²).
    pub area: Vec<f64>,
    /// polar moment per element `I_p` (m⁴).
    pub polar_moment: Vec<f64>,
    /// gravity load on the axial DOFs, Eq. 21 (N).
    pub gravity_load: Vec<f64>,
    /// reaction at the bit `f_c` (N, positive upward on the string).
    pub reaction: f64,
    /// prestressed axial displacement `u_S` per node (m), Eq. 22, top clamped.
    pub static_displacement: Vec<f64>,
    pub axial: Field,
    pub torsional: Field,
}

/// `A = π/4 (D_o² - D_i²)` and `I_p = π/32 (D_o⁴ - D_i⁴)`.
pub fn section(outer: f64, inner: f64) -> (f64, f64) {
    (
        PI / 4.0 * (outer.powi(2) - inner.powi(2)),
        PI / 32.0 * (outer.powi(4) - inner.powi(4)),
    )
}

impl FeModel {
    /// assembles `M`, `K`, `f_g`, solves `K u_S = f_g + f_c` with the top clamped and builds
    /// `K_g(u_S)`; `reaction` is `f_c` in N.
    pub fn new(params: &Params, reaction: f64) -> Result<Self> {
        params.validate()?;
        let s = &params.string;
        let n = s.elements;
        let length = params.length();
        let le = length / n as f64;
        let pipe_elements = (s.drill_pipe_length / le).round() as usize;
        let e = s.young_modulus;
        let g_mod = e / (2.0 * (1.0 + s.poisson_ratio));
        let rho = s.density;
        let (a_dp, ip_dp) = section(s.pipe_outer_diameter, s.inner_diameter);
        let (a_dc, ip_dc) = section(s.collar_outer_diameter, s.inner_diameter);
        let area: Vec<f64> = (0..n)
            .map(|i| if i < pipe_elements { a_dp } else { a_dc })
            .collect();
        let polar: Vec<f64> = (0..n)
            .map(|i| if i < pipe_elements { ip_dp } else { ip_dc })
            .collect();

        let nodes = n + 1;
        let mut m_u = TriSym::zeros(nodes);
        let mut m_t = TriSym::zeros(nodes);
        let mut k_u = TriSym::zeros(nodes);
        let mut k_t = TriSym::zeros(nodes);
        let mut fg = vec![0.0; nodes];
        for i in 0..n {
            // consistent mass ρ A l_e / 6 [2 1; 1 2] and stiffness EA / l_e [1 -1; -1 1].
            let mu = rho * area[i] * le / 6.0;
            m_u.add_element(i, 2.0 * mu, mu, 2.0 * mu);
            let mt = rho * polar[i] * le / 6.0;
            m_t.add_element(i, 2.0 * mt, mt, 2.0 * mt);
            let ku = e * area[i] / le;
            k_u.add_element(i, ku, -ku, ku);
            let kt = g_mod * polar[i] / le;
            k_t.add_element(i, kt, -kt, kt);
            let w = rho * s.gravity * area[i] * le / 2.0;
            fg[i] += w;
            fg[i + 1] += w;
        }

        // u_S = K⁻¹ (f_g + f_c), top clamped, f_c = [0 … -f_c 0]ᵀ.
        let mut rhs: Vec<f64> = fg[1..].to_vec();
        *rhs.last_mut().unwrap() -= reaction;
        k_u.drop_first().factor()?.solve_in_place(&mut rhs);
        let mut u_s = vec![0.0; nodes];
        u_s[1..].copy_from_slice(&rhs);

        // K_g(u_S) with θ' = 0 (SPEC 2): axial EA (3u' + 1.5u'²), torsional E I_p (u' + 0.5u'²),
        // each times N'ᵀN' / l_e.
        let mut kg_u = TriSym::zeros(nodes);
        let mut kg_t = TriSym::zeros(nodes);
        for i in 0..n {
            let du = (u_s[i + 1] - u_s[i]) / le;
            let cu = e * area[i] * (3.0 * du + 1.5 * du * du) / le;
            kg_u.add_element(i, cu, -cu, cu);
            let ct = e * polar[i] * (du + 0.5 * du * du) / le;
            kg_t.add_element(i, ct, -ct, ct);
        }

        Ok(Self {
            elements: n,
            element_length: le,
            pipe_elements,
            area,
            polar_moment: polar,
            gravity_load: fg,
            reaction,
            static_displacement: u_s,
            axial: Field {
                mass: m_u,
                stiffness: k_u,
                geometric: kg_u,
            },
            torsional: Field {
                mass: m_t,
                stiffness: k_t,
                geometric: kg_t,
            },
        })
    }

    pub fn nodes(&self) -> usize {
        self.elements + 1
    }

    /// the element whose stress is monitored: the drill-pipe element that ends at `x = L_dp`.
    pub fn stress_element(&self) -> usize {
        self.pipe_elements - 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn uniform_bar(gravity: f64) -> Params {
        let mut p = Params::default();
        p.string.collar_outer_diameter = p.string.pipe_outer_diameter;
        p.string.gravity = gravity;
        p
    }

    /// hanging bar, top clamped, own weight and a tip force f_c upward:
    /// u(x) = ρ g / E (L x - x²/2) - f_c x / (E A). linear elements are nodally exact.
    #[test]
    fn hanging_bar_static_solution() {
        let p = uniform_bar(9.81);
        let fc = 50e3;
        let fe = FeModel::new(&p, fc).unwrap();
        let s = &p.string;
        let (a, _) = section(s.pipe_outer_diameter, s.inner_diameter);
        let l = p.length();
        for (i, u) in fe.static_displacement.iter().enumerate() {
            let x = i as f64 * fe.element_length;
            let exact = s.density * s.gravity / s.young_modulus * (l * x - x * x / 2.0)
                - fc * x / (s.young_modulus * a);
            assert!(
                (u - exact).abs() < 1e-9 * exact.abs().max(1e-3),
                "node {i}: {u} vs {exact}"
            );
        }
    }

    #[test]
    fn neutral_point_moves_up_with_the_reaction() {
        // above the neutral point the string is in tension (u' > 0), below in compression.
        let p = Params::default();
        let neutral = |fc: f64| {
            let fe = FeModel::new(&p, fc).unwrap();
            let u = &fe.static_displacement;
            (0..fe.elements).find(|&i| u[i + 1] - u[i] < 0.0).unwrap()
        };
        assert!(neutral(110e3) < neutral(90e3));
    }
}
