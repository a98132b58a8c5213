//! the dynamical model about the prestressed state (Eq. 23-26, SPEC 3): the reduced modal
//! model or the full-order finite-element model, with the top rotation imposed either by a
//! Lagrange multiplier on free-free DOFs or by the clamped-top change of variable.

use faer::Mat;

use crate::error::{DrillError, Result};
use crate::fem::FeModel;
use crate::linalg::{generalized_eigen, TriSym};
use crate::params::{Basis, ModelKind, Params};
use crate::rpm_to_rad_s;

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

/// the structural operators of the model.
#[derive(Debug, Clone)]
pub enum Structure {
    /// mass-normalised modes: `M_r = I`, `K_r = diag(ω_i²)`, `C_r = diag(α + β ω_i²)`;
    /// the `rigid` rigid-body modes come first (`ω = 0`).
    Modal {
        omega: Vec<f64>,
        rigid: usize,
        /// `Φᵀ Φ` (row-major) for `‖ū‖² = qᵀ Φᵀ Φ q`.
        gram: Vec<f64>,
        /// `Φ_θᵀ 1` and the number of torsional DOFs (free-free basis: to remove `Ω t`).
        theta_sum: Vec<f64>,
        theta_count: f64,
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
}

/// natural frequencies of the prestressed string (rad/s), rigid modes first.
#[derive(Debug, Clone)]
pub struct Frequencies {
    pub free_free_axial: Vec<f64>,
    pub free_free_torsional: Vec<f64>,
    pub clamped_top_torsional: Vec<f64>,
}

/// modes of one field: `ω` (rad/s) and mass-normalised shapes (nodes × modes). with
/// `rigid` the first pair is replaced by the exact rigid mode `1 / sqrt(1ᵀ M 1)`, after
/// checking that the solver found it.
pub fn field_modes(mass: &TriSym, tangent: &TriSym, rigid: bool) -> Result<(Vec<f64>, Mat<f64>)> {
    let (lam, mut phi) = generalized_eigen(&tangent.to_dense(), &mass.to_dense())?;
    let n = lam.len();
    let mut omega: Vec<f64> = lam.iter().map(|l| l.max(0.0).sqrt()).collect();
    if rigid {
        let scale = lam[n - 1].abs().max(1.0);
        if lam[0].abs() > 1e-8 * scale {
            return Err(DrillError::Numerical(format!(
                "expected a rigid-body mode, smallest eigenvalue is {}",
                lam[0]
            )));
        }
        let total: f64 = mass.row_sums().iter().sum();
        for i in 0..n {
            phi[(i, 0)] = 1.0 / total.sqrt();
        }
        omega[0] = 0.0;
    } else if lam[0] <= 0.0 {
        return Err(DrillError::Numerical(format!(
            "the clamped problem is not positive definite (eigenvalue {})",
            lam[0]
        )));
    }
    // fix the sign of each mode: positive at the bit (last node), for reproducible outputs.
    for j in 0..n {
        if phi[(n - 1, j)] < 0.0 {
            for i in 0..n {
                phi[(i, j)] = -phi[(i, j)];
            }
        }
    }
    Ok((omega, phi))
}

/// all natural frequencies of the prestressed string at reaction `f_c` (N).
pub fn frequencies(params: &Params, reaction: f64) -> Result<Frequencies> {
    let fe = FeModel::new(params, reaction)?;
    let (ax, _) = field_modes(&fe.axial.mass, &fe.axial.tangent(), true)?;
    let (tf, _) = field_modes(&fe.torsional.mass, &fe.torsional.tangent(), true)?;
    let (tc, _) = field_modes(
        &fe.torsional.mass.drop_first(),
        &fe.torsional.tangent().drop_first(),
        false,
    )?;
    Ok(Frequencies {
        free_free_axial: ax,
        free_free_torsional: tf,
        clamped_top_torsional: tc,
    })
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

    fn common(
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
        }
    }

    /// full-order model: state `[u_0 … u_N | θ_0 … θ_N]` (free-free) or
    /// `[u_0 … u_N | θ_rel,1 … θ_rel,N]` (clamped-top).
    fn full(params: &Params, fe: &FeModel, omega_top: f64, u0: f64) -> Result<Self> {
        let (alpha, beta) = (params.damping.alpha, params.damping.beta);
        let nodes = fe.nodes();
        let axial = TriField {
            mass: fe.axial.mass.clone(),
            damping: fe.axial.damping(alpha, beta),
            stiffness: fe.axial.tangent(),
        };
        let t_damp = fe.torsional.damping(alpha, beta);
        let (torsional, top, offset) = match params.model.basis {
            Basis::FreeFree => (
                TriField {
                    mass: fe.torsional.mass.clone(),
                    damping: t_damp.clone(),
                    stiffness: fe.torsional.tangent(),
                },
                Some(Row::unit(nodes)),
                0usize,
            ),
            Basis::ClampedTop => (
                TriField {
                    mass: fe.torsional.mass.drop_first(),
                    damping: t_damp.drop_first(),
                    stiffness: fe.torsional.tangent().drop_first(),
                },
                None,
                1usize,
            ),
        };
        let nt = torsional.mass.len();
        let n = nodes + nt;
        let mut load = vec![0.0; n];
        load[nodes - 1] = fe.reaction;
        let mut v0 = vec![u0; n];
        match params.model.basis {
            Basis::FreeFree => v0[nodes..].iter_mut().for_each(|v| *v = omega_top),
            Basis::ClampedTop => {
                // g = -C (Ω 1_θ), rows of the free DOFs of the full torsional damping matrix.
                let c1 = t_damp.row_sums();
                for i in 0..nt {
                    load[nodes + i] = -omega_top * c1[i + 1];
                    v0[nodes + i] = 0.0;
                }
            }
        }
        let e = fe.stress_element();
        let th = |node: usize| Row::unit(nodes + node - offset);
        let obs = Observations {
            bit_u: Row::unit(nodes - 1),
            bit_theta: th(nodes - 1),
            stress_u: [Row::unit(e), Row::unit(e + 1)],
            // the stress element never touches the top node (at least one pipe element).
            stress_theta: if offset == 1 && e == 0 {
                [
                    Row {
                        idx: vec![],
                        val: vec![],
                    },
                    th(1),
                ]
            } else {
                [th(e), th(e + 1)]
            },
            top_theta: top,
        };
        Ok(Self::common(
            params,
            fe,
            omega_top,
            Structure::Full { axial, torsional },
            obs,
            load,
            v0,
        ))
    }

    /// reduced model on mass-normalised modes of `(K + K_g, M)` (Eq. 24-26), coordinates
    /// `[rigid axial, (rigid torsional), axial elastic…, torsional elastic…]`.
    fn reduced(params: &Params, fe: &FeModel, omega_top: f64, u0: f64) -> Result<Self> {
        let m = &params.model;
        let nodes = fe.nodes();
        let free_free = m.basis == Basis::FreeFree;
        let (t_mass, t_tan) = if free_free {
            (fe.torsional.mass.clone(), fe.torsional.tangent())
        } else {
            (
                fe.torsional.mass.drop_first(),
                fe.torsional.tangent().drop_first(),
            )
        };
        // the two fields' eigenproblems are independent: on two threads of the current rayon
        // pool when it has them (each one sequential, so the modes do not depend on it).
        let (axial, torsional) = rayon::join(
            || field_modes(&fe.axial.mass, &fe.axial.tangent(), true),
            || field_modes(&t_mass, &t_tan, free_free),
        );
        let ((w_ax, phi_ax), (w_t, phi_t)) = (axial?, torsional?);
        let t_off = usize::from(!free_free); // torsional field starts at node t_off
        let t_first = usize::from(free_free);

        // columns: (field, mode index)
        let mut cols: Vec<(bool, usize)> = vec![(true, 0)];
        if free_free {
            cols.push((false, 0));
        }
        cols.extend((1..=m.axial_modes).map(|j| (true, j)));
        cols.extend((t_first..t_first + m.torsional_modes).map(|j| (false, j)));
        let n = cols.len();
        let rigid = if free_free { 2 } else { 1 };
        let omega: Vec<f64> = cols
            .iter()
            .map(|&(ax, j)| if ax { w_ax[j] } else { w_t[j] })
            .collect();

        // the value of column c at an axial node / torsional node.
        let ax_row = |node: usize| -> Row {
            Row::dense(
                cols.iter()
                    .map(|&(ax, j)| if ax { phi_ax[(node, j)] } else { 0.0 })
                    .collect(),
            )
        };
        let th_row = |node: usize| -> Row {
            Row::dense(
                cols.iter()
                    .map(|&(ax, j)| {
                        if ax || node < t_off {
                            0.0
                        } else {
                            phi_t[(node - t_off, j)]
                        }
                    })
                    .collect(),
            )
        };

        // Φᵀ F: f_c at the bit axial DOF, and g = -C Ω 1_θ for the clamped-top basis.
        let mut load = ax_row(nodes - 1).val;
        load.iter_mut().for_each(|x| *x *= fe.reaction);
        // initial velocity Φᵀ M v_0 (exact: the rigid motion lies in the basis).
        let m_ax_1 = fe.axial.mass.row_sums();
        let mut v0: Vec<f64> = cols
            .iter()
            .map(|&(ax, j)| {
                if ax {
                    u0 * (0..nodes).map(|i| phi_ax[(i, j)] * m_ax_1[i]).sum::<f64>()
                } else {
                    0.0
                }
            })
            .collect();
        let t_damp = fe
            .torsional
            .damping(params.damping.alpha, params.damping.beta);
        let c1 = t_damp.row_sums();
        let m_t_1 = fe.torsional.mass.row_sums();
        for (c, &(ax, j)) in cols.iter().enumerate() {
            if ax {
                continue;
            }
            let nt = t_mass.len();
            if free_free {
                v0[c] = omega_top * (0..nt).map(|i| phi_t[(i, j)] * m_t_1[i]).sum::<f64>();
            } else {
                load[c] += -omega_top * (0..nt).map(|i| phi_t[(i, j)] * c1[i + 1]).sum::<f64>();
            }
        }

        // Φᵀ Φ over all physical DOFs (both fields).
        let mut gram = vec![0.0; n * n];
        for a in 0..n {
            for b in 0..n {
                let (ax_a, ja) = cols[a];
                let (ax_b, jb) = cols[b];
                if ax_a != ax_b {
                    continue;
                }
                gram[a * n + b] = if ax_a {
                    (0..nodes).map(|i| phi_ax[(i, ja)] * phi_ax[(i, jb)]).sum()
                } else {
                    (0..t_mass.len())
                        .map(|i| phi_t[(i, ja)] * phi_t[(i, jb)])
                        .sum()
                };
            }
        }

        let theta_sum: Vec<f64> = cols
            .iter()
            .map(|&(ax, j)| {
                if ax || !free_free {
                    0.0
                } else {
                    (0..t_mass.len()).map(|i| phi_t[(i, j)]).sum()
                }
            })
            .collect();

        let e = fe.stress_element();
        let obs = Observations {
            bit_u: ax_row(nodes - 1),
            bit_theta: th_row(nodes - 1),
            stress_u: [ax_row(e), ax_row(e + 1)],
            stress_theta: [th_row(e), th_row(e + 1)],
            top_theta: if free_free { Some(th_row(0)) } else { None },
        };
        Ok(Self::common(
            params,
            fe,
            omega_top,
            Structure::Modal {
                omega,
                rigid,
                gram,
                theta_sum,
                theta_count: if free_free { t_mass.len() as f64 } else { 0.0 },
            },
            obs,
            load,
            v0,
        ))
    }
}
