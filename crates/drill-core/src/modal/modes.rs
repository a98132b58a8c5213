//! the normal modes of the prestressed string, Eq. 24: `(K + K_g(u_S)) φ = ω² M φ`, field by
//! field (the axial and torsional problems decouple in the prestressed state, SPEC 2).

use faer::Mat;

use crate::error::{DrillError, Result};
use crate::fem::FeModel;
use crate::linalg::{generalized_eigen, TriSym};
use crate::params::Params;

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
