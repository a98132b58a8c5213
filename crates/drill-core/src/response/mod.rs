//! the response of one realization: what it records and the metrics of its window
//! (Section 4, Appendices B-C, SPEC 5).
//!
//! - [`metrics`]: rate of penetration (Eq. 38), stick-slip factor (Eq. 45-46), the metrics;
//! - [`stress`]: von Mises stress at the monitored point (Appendix B, Eq. 51-52);
//! - [`fatigue`]: Goodman-Wöhler-Miner damage and its extrapolation (Eq. 42, 53-56);
//! - [`tracker`]: the step-to-step bookkeeping of a run.

pub mod fatigue;
pub mod metrics;
pub mod stress;
pub(crate) mod tracker;

pub use metrics::Metrics;

/// which time histories to keep.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Record {
    Nothing,
    BitSpeed,
    All,
}

/// decimated time histories (every `integration.history_interval`), SI units.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct History {
    /// s
    pub time: Vec<f64>,
    /// total bit displacement `u_S + ū` (m)
    pub bit_displacement: Vec<f64>,
    /// `u̇_bit` (m/s)
    pub rate_of_penetration: Vec<f64>,
    /// `ω_bit` (rad/s)
    pub bit_speed: Vec<f64>,
    /// `f_bit` (N, negative in compression)
    pub weight_on_bit: Vec<f64>,
    /// `t_bit` (N m)
    pub torque_on_bit: Vec<f64>,
    /// von Mises stress at the monitored point (Pa)
    pub von_mises_stress: Vec<f64>,
}

/// the metrics and histories of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct Simulation {
    pub metrics: Metrics,
    pub history: History,
}
