//! drill-core: the stochastic nonlinear axial-torsional drill-string model of
//! Ritto, Soize & Sampaio (2010), "Robust optimization of the rate of penetration of a
//! drill-string using a stochastic nonlinear dynamical model", and of the project's SPEC.
//!
//! units are SI throughout (m, s, N, rad, Pa); only the Wöhler constants of Appendix C are in
//! MPa, as in the paper.

pub mod bitrock;
pub mod error;
pub mod fem;
pub mod germ;
pub mod integrate;
pub mod lanes;
pub mod linalg;
pub mod metrics;
pub mod model;
pub mod montecarlo;
pub mod params;
pub mod simulate;
pub mod spectral;

pub use error::{DrillError, Result};
pub use montecarlo::{run_monte_carlo, McOptions, McOutput};
pub use params::Params;
pub use simulate::{simulate, Record, Simulation};

/// top speed in rad/s from revolutions per minute: `Ω = 2π ω_RPM / 60`.
pub fn rpm_to_rad_s(rpm: f64) -> f64 {
    2.0 * std::f64::consts::PI * rpm / 60.0
}
