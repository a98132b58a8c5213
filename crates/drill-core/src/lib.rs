//! drill-core: the stochastic nonlinear axial-torsional drill-string model of
//! Ritto, Soize & Sampaio (2010), "Robust optimization of the rate of penetration of a
//! drill-string using a stochastic nonlinear dynamical model", and of the project's SPEC.
//!
//! units are SI throughout (m, s, N, rad, Pa); only the Wöhler constants of Appendix C are in
//! MPa, as in the paper.
//!
//! # where each equation lives
//!
//! | paper | what | module |
//! | --- | --- | --- |
//! | Eq. 3-5, 8, 15 | shape functions, element mass and stiffness | [`fem`] |
//! | Eq. 16, 21, 22 | geometric stiffness, gravity load, prestressed state `u_S` | [`fem`] |
//! | Eq. 17-18 | the bit-rock law | [`bitrock::law`] |
//! | Eq. 23 | the dynamical model about `u_S` | [`modal`] |
//! | Eq. 24 | normal modes of `(K + K_g, M)` | [`modal::modes`] |
//! | Eq. 25-26 | the reduced model | [`modal::reduced`] (full order: [`modal::full`]) |
//! | Eq. 27-28 | random reduced matrices | [`uncertainty::random_matrices`] |
//! | Eq. 29, App. A | the SE⁺ germ and its dispersion | [`uncertainty::germ`] |
//! | Eq. 31-35 | the random bit-rock law | [`bitrock::law`] |
//! | Eq. 36 | the stochastic reduced model, integrated in time | [`newmark`], [`bitrock::newton`], [`run`] |
//! | Eq. 38 | mean rate of penetration | [`response::metrics`] |
//! | Eq. 45-46 | stick-slip factor | [`response::metrics`] |
//! | Eq. 51-52, App. B | von Mises stress | [`response::stress`] |
//! | Eq. 42, 53-56, App. C | fatigue damage | [`response::fatigue`] |
//!
//! `docs/model.md` maps each equation to its function. the SIMD kernels and their one
//! dispatch point are in [`kernels`]; every default value comes from the presets
//! ([`params::presets`]).

pub mod bitrock;
pub mod error;
pub mod fem;
pub mod kernels;
pub mod linalg;
pub mod modal;
pub mod newmark;
pub mod params;
pub mod response;
pub mod run;
pub mod uncertainty;

pub use error::{DrillError, Result};
pub use params::Params;
pub use response::{Metrics, Record, Simulation};
pub use run::{run_monte_carlo, simulate, simulate_speeds, McOptions, McOutput};

/// top speed in rad/s from revolutions per minute: `Ω = 2π ω_RPM / 60`.
pub fn rpm_to_rad_s(rpm: f64) -> f64 {
    2.0 * std::f64::consts::PI * rpm / 60.0
}
