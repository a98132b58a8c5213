//! the full-order model (no reduction): the finite-element DOFs themselves, state
//! `[u_0 … u_N | θ-DOFs]`, two tridiagonal fields.

use super::{DynamicModel, Observations, Row, Structure, TriField};
use crate::error::Result;
use crate::fem::FeModel;
use crate::params::{Basis, Params};

impl DynamicModel {
    /// full-order model: state `[u_0 … u_N | θ_0 … θ_N]` (free-free) or
    /// `[u_0 … u_N | θ_rel,1 … θ_rel,N]` (clamped-top).
    pub(super) fn full(params: &Params, fe: &FeModel, omega_top: f64, u0: f64) -> Result<Self> {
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
}
