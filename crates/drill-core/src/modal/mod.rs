//! the dynamical model about the prestressed state (Eq. 23-26, SPEC 3): the reduced modal
//! model or the full-order finite-element model, with the top rotation imposed either by a
//! Lagrange multiplier on free-free DOFs or by the clamped-top change of variable.
//!
//! - [`modes`]: the normal modes of `(K + K_g(u_S)) φ = ω² M φ`, Eq. 24;
//! - [`reduced`]: the reduced model `ū = Φ q`, Eq. 25-26;
//! - [`full`]: the full-order model (no reduction).

pub mod full;
pub mod modes;
pub mod reduced;

use std::sync::OnceLock;

use crate::error::Result;
use crate::fem::FeModel;
use crate::kernels::forms::RowGroups;
use crate::kernels::lanes::Real;
use crate::linalg::TriSym;
use crate::newmark::near_form::MapForm;
use crate::params::{Basis, ModelKind, Params};
use crate::rpm_to_rad_s;

pub use modes::{frequencies, Frequencies};

/// a sparse row `r` of an observation `r · q`.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    pub idx: Vec<usize>,
    pub val: Vec<f64>,
}

impl Row {
    pub fn unit(i: usize) -> Self {
        Self {
            idx: vec![i],
            val: vec![1.0],
        }
    }

    pub fn dense(values: Vec<f64>) -> Self {
        Self {
            idx: (0..values.len()).collect(),
            val: values,
        }
    }

    #[inline(always)]
    pub fn dot(&self, x: &[f64]) -> f64 {
        if self.idx.len() == x.len() {
            // dense row (reduced model): idx = 0..n
            crate::linalg::dot(&self.val, x)
        } else {
            self.idx.iter().zip(&self.val).map(|(&i, v)| v * x[i]).sum()
        }
    }

    /// [`Row::dot`] lane by lane (the same sums).
    #[inline(always)]
    pub fn dot_of<R: Real>(&self, x: &[R]) -> R {
        if self.idx.len() == x.len() {
            crate::linalg::dot_of(&self.val, x)
        } else {
            // the sum of an iterator starts from -0.0.
            let mut s = R::splat(-0.0);
            for (&i, &v) in self.idx.iter().zip(&self.val) {
                s = s + R::splat(v) * x[i];
            }
            s
        }
    }

    pub fn to_dense(&self, n: usize) -> Vec<f64> {
        let mut d = vec![0.0; n];
        for (&i, v) in self.idx.iter().zip(&self.val) {
            d[i] += v;
        }
        d
    }
}

/// the observed DOFs: the bit (`u`, `θ`), the two nodes of the stress element and the top.
#[derive(Debug, Clone)]
pub struct Observations {
    pub bit_u: Row,
    pub bit_theta: Row,
    /// `u` at the upper and lower node of the stress element.
    pub stress_u: [Row; 2],
    /// `θ` (or `θ_rel`) at the upper and lower node of the stress element.
    pub stress_theta: [Row; 2],
    /// `θ` at the top: the constraint row `b` of the free-free formulation.
    pub top_theta: Option<Row>,
}

/// mass, damping and stiffness of one field as tridiagonal matrices (full-order model).
#[derive(Debug, Clone)]
pub struct TriField {
    pub mass: TriSym,
    pub damping: TriSym,
    pub stiffness: TriSym,
}

/// the squared displacement norm of a reduced model in the coordinates of a Cholesky factor
/// of its Gram matrix: with `Φᵀ Φ = L Lᵀ`, `w = L⁻¹ Φ_θᵀ 1` and `c = |1_θ|² - |w|²`,
/// `‖Φ q - Ω t 1_θ‖² = ‖Lᵀ q - Ω t w‖² + (Ω t)² c` (`w = 0`, `c = 0` in the clamped-top
/// basis; in the free-free one `1_θ` is the rigid rotation, so `c` is zero to round-off).
/// `Lᵀ q` costs half the products of `qᵀ Φᵀ Φ q`, and a linear map of `z` in the spectral
/// step ([`crate::newmark::spectral`]) gives it without `q`.
#[derive(Debug, Clone)]
pub struct NormFrame {
    /// `Lᵀ` (upper triangular) by groups of rows, and row-major (`n × n`).
    pub factor: RowGroups,
    pub upper: Vec<f64>,
    /// `w`, and `c` (clamped at zero).
    pub shift: Vec<f64>,
    pub rest: f64,
}

impl NormFrame {
    /// the frame of the Gram matrix `gram` (row-major `n × n`, positive definite), the
    /// torsional sums `theta_sum = Φ_θᵀ 1` and `theta_count = |1_θ|²`.
    pub fn new(gram: &[f64], theta_sum: &[f64], theta_count: f64) -> Result<Self> {
        let n = theta_sum.len();
        let g = faer::Mat::<f64>::from_fn(n, n, |i, j| gram[i * n + j]);
        let llt = g.llt(faer::Side::Lower).map_err(|e| {
            crate::error::DrillError::Numerical(format!(
                "the Gram matrix of the modes is not positive definite: {e:?}"
            ))
        })?;
        let l = llt.L();
        let upper: Vec<f64> = (0..n * n)
            .map(|k| {
                if k % n >= k / n {
                    l[(k % n, k / n)]
                } else {
                    0.0
                }
            })
            .collect();
        // L w = Φ_θᵀ 1, forward substitution.
        let mut shift = vec![0.0; n];
        for i in 0..n {
            let s: f64 = (0..i).map(|j| l[(i, j)] * shift[j]).sum();
            shift[i] = (theta_sum[i] - s) / l[(i, i)];
        }
        let rest = (theta_count - shift.iter().map(|x| x * x).sum::<f64>()).max(0.0);
        Ok(Self {
            factor: RowGroups::new(n, n, |i, j| upper[i * n + j]),
            upper,
            shift,
            rest,
        })
    }

    /// `‖y - rot w‖² + rot² c` for `y = Lᵀ q`, `rot = Ω t`.
    #[inline(always)]
    pub fn of(&self, y: &[f64], rot: f64) -> f64 {
        let s: f64 = y
            .iter()
            .zip(&self.shift)
            .map(|(yi, wi)| (yi - rot * wi) * (yi - rot * wi))
            .sum();
        s + rot * rot * self.rest
    }
}

/// the structural operators of the model.
#[derive(Debug, Clone)]
pub enum Structure {
    /// mass-normalised modes: `M_r = I`, `K_r = diag(ω_i²)`, `C_r = diag(α + β ω_i²)`;
    /// the `rigid` rigid-body modes come first (`ω = 0`).
    Modal {
        omega: Vec<f64>,
        rigid: usize,
        /// `‖ū - Ω t 1_θ‖²` in the coordinates of a factor of `Φᵀ Φ`.
        norm: NormFrame,
    },
    /// full-order model, state `[u_0 … u_N | θ-DOFs]`.
    Full {
        axial: TriField,
        torsional: TriField,
    },
}

/// the linear part of the dynamics and its observations at one operating point.
#[derive(Debug, Clone)]
pub struct DynamicModel {
    pub n: usize,
    /// top speed `Ω` (rad/s).
    pub omega_top: f64,
    /// reaction `f_c` (N).
    pub reaction: f64,
    pub basis: Basis,
    pub structure: Structure,
    pub obs: Observations,
    /// constant load in the model's coordinates: `f_c` put back at the bit axial DOF and,
    /// with the clamped-top basis, `g = -C Ω 1_θ` (SPEC 3).
    pub load: Vec<f64>,
    /// initial velocity (rigid motion: `Ω` in rotation, `u̇_0` axially), model coordinates.
    pub initial_velocity: Vec<f64>,
    /// `Ω` added to the observed `θ̇` of the clamped-top basis (total bit speed).
    pub speed_offset: f64,
    /// `u_S` at the bit (m).
    pub static_bit_displacement: f64,
    /// static strain `u_S'` of the stress element.
    pub static_strain: f64,
    pub element_length: f64,
    /// `α` and `β` of the damping model (used by the random damping matrix).
    pub alpha: f64,
    pub beta: f64,
    /// the block form of the mean model's step map, with the bits of the time step it was
    /// built for (by the first run that needs it; `None`: no safe block form): the reference
    /// from which the realizations of the random model find theirs
    /// ([`crate::newmark::near_form`]).
    pub mean_map: OnceLock<(u64, Option<MapForm>)>,
}

/// quasi-static rate of penetration of the mean bit law with `f_bit = -f_c` (SPEC 3):
/// `u̇_0 = Z(Ω)² (a_2 f_c - a_1) + a_3 Ω Z(Ω)`.
pub fn initial_rate_of_penetration(params: &Params, omega: f64, reaction: f64) -> f64 {
    let b = &params.bit_rock;
    let z = omega / (omega * omega + b.regularization * b.regularization).sqrt();
    z * z * (b.a2 * reaction - b.a1) + b.a3 * omega * z
}

impl DynamicModel {
    /// the model of `params.model` at top speed `rpm` (rev/min) and reaction `f_c` (N).
    pub fn new(params: &Params, rpm: f64, reaction: f64) -> Result<Self> {
        crate::params::validate_operating_point(rpm, reaction)?;
        let fe = FeModel::new(params, reaction)?;
        let omega_top = rpm_to_rad_s(rpm);
        let u0 = initial_rate_of_penetration(params, omega_top, reaction);
        match params.model.kind {
            ModelKind::Full => Self::full(params, &fe, omega_top, u0),
            ModelKind::Reduced => Self::reduced(params, &fe, omega_top, u0),
        }
    }

    pub(super) fn common(
        params: &Params,
        fe: &FeModel,
        omega_top: f64,
        structure: Structure,
        obs: Observations,
        load: Vec<f64>,
        initial_velocity: Vec<f64>,
    ) -> Self {
        let e = fe.stress_element();
        let u_s = &fe.static_displacement;
        DynamicModel {
            n: load.len(),
            omega_top,
            reaction: fe.reaction,
            basis: params.model.basis,
            structure,
            obs,
            load,
            initial_velocity,
            speed_offset: match params.model.basis {
                Basis::FreeFree => 0.0,
                Basis::ClampedTop => omega_top,
            },
            static_bit_displacement: u_s[fe.elements],
            static_strain: (u_s[e + 1] - u_s[e]) / fe.element_length,
            element_length: fe.element_length,
            alpha: params.damping.alpha,
            beta: params.damping.beta,
            mean_map: OnceLock::new(),
        }
    }
}

impl DynamicModel {
    /// `‖ū - Ω t 1_θ‖²` at the generalized displacements `q` and time `t`: the displacement
    /// from the prestressed state without the imposed rigid rotation (the integrand of the
    /// paper's `conv(n_s)`, Fig. 11; axial DOFs in m, torsional in rad).
    pub fn displacement_norm(&self, q: &[f64], t: f64) -> f64 {
        let mut out = [0.0];
        self.displacement_norms(q, &[t], &mut Vec::new(), &mut out);
        out[0]
    }

    /// [`DynamicModel::displacement_norm`] at the times `ts` of the generalized displacements
    /// `q[c n..(c + 1) n]` (`n` of them per time), into `out` (the same bits as one at a
    /// time); `scratch` is working memory.
    #[inline(always)]
    pub fn displacement_norms(
        &self,
        q: &[f64],
        ts: &[f64],
        scratch: &mut Vec<f64>,
        out: &mut [f64],
    ) {
        let n = (q.len() / ts.len().max(1)).max(1);
        match &self.structure {
            Structure::Modal { norm, .. } => {
                // y = Lᵀ q, the rows' dots eight at a time, for every time at once.
                scratch.resize(q.len(), 0.0);
                norm.factor.dots_many(q, ts.len(), scratch);
                for ((o, &t), y) in out.iter_mut().zip(ts).zip(scratch.chunks_exact(n)) {
                    *o = norm.of(y, self.omega_top * t);
                }
            }
            Structure::Full { axial, .. } => {
                let na = axial.mass.len();
                for (o, (q, &t)) in out.iter_mut().zip(q.chunks_exact(n).zip(ts)) {
                    let rot = self.omega_top * t;
                    let sub = if self.basis == Basis::FreeFree {
                        rot
                    } else {
                        0.0
                    };
                    *o = q[..na].iter().map(|x| x * x).sum::<f64>()
                        + q[na..].iter().map(|x| (x - sub).powi(2)).sum::<f64>();
                }
            }
        }
    }
}
