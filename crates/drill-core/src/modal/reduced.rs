//! the reduced model, Eq. 25-26: `ū = Φ q` on mass-normalised modes of `(K + K_g, M)`, so
//! that `M_r = I`, `K_r = diag(ω_i²)` and `C_r = diag(α + β ω_i²)`.

use super::modes::field_modes;
use super::{DynamicModel, NormFrame, Observations, Row, Structure};
use crate::error::Result;
use crate::fem::FeModel;
use crate::params::{Basis, Params};

impl DynamicModel {
    /// reduced model on mass-normalised modes of `(K + K_g, M)` (Eq. 24-26), coordinates
    /// `[rigid axial, (rigid torsional), axial elastic…, torsional elastic…]`.
    pub(super) fn reduced(params: &Params, fe: &FeModel, omega_top: f64, u0: f64) -> Result<Self> {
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
                norm: NormFrame::new(
                    &gram,
                    &theta_sum,
                    if free_free { t_mass.len() as f64 } else { 0.0 },
                )?,
            },
            obs,
            load,
            v0,
        ))
    }
}
