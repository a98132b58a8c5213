//! parameters of one computation, section by section as in the TOML presets.
//!
//! - [`presets`]: the `paper` and `default` presets, embedded from
//!   `python/drillopt/presets/*.toml`, the one source of every default value;
//! - [`json`]: parameters from the JSON the bindings receive, errors naming the field;
//! - [`validate`]: the allowed range of every field.

use serde::{Deserialize, Serialize};

pub mod json;
pub mod presets;
pub mod validate;

pub use validate::{max_dispersion, validate_operating_point};

/// geometry and material of the string (Appendix D).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StringParams {
    /// length of the drill pipe `L_dp` (m).
    pub drill_pipe_length: f64,
    /// length of the drill collar `L_dc` (m).
    pub drill_collar_length: f64,
    /// inner diameter `D_i` of pipe and collar (m).
    pub inner_diameter: f64,
    /// outer diameter of the drill pipe `D_odp` (m).
    pub pipe_outer_diameter: f64,
    /// outer diameter of the drill collar `D_odc` (m).
    pub collar_outer_diameter: f64,
    /// young's modulus `E` (Pa).
    pub young_modulus: f64,
    /// mass density `ρ` (kg/m³).
    pub density: f64,
    /// poisson's ratio `ν`.
    pub poisson_ratio: f64,
    /// gravity acceleration `g` (m/s²).
    pub gravity: f64,
    /// number of two-node finite elements of equal length.
    pub elements: usize,
}

impl Default for StringParams {
    /// the `paper` preset's values.
    fn default() -> Self {
        Params::paper().string.clone()
    }
}

/// constants of the bit-rock interaction law, Eq. 17-18.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BitRockParams {
    /// `a_1` (m/s).
    pub a1: f64,
    /// `a_2` (m/(N s)).
    pub a2: f64,
    /// `a_3` (m/rad).
    pub a3: f64,
    /// `a_4` (N rad).
    pub a4: f64,
    /// `a_5` (N m).
    pub a5: f64,
    /// regularization `e` of `Z(ω) = ω / sqrt(ω² + e²)` (rad/s).
    pub regularization: f64,
}

impl Default for BitRockParams {
    /// the `paper` preset's values.
    fn default() -> Self {
        Params::paper().bit_rock.clone()
    }
}

/// proportional damping `C = α M + β (K + K_g)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DampingParams {
    /// `α` (1/s).
    pub alpha: f64,
    /// `β` (s).
    pub beta: f64,
}

impl Default for DampingParams {
    /// the `paper` preset's values.
    fn default() -> Self {
        Params::paper().damping.clone()
    }
}

/// reduced modal model or full-order finite-element model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelKind {
    Reduced,
    Full,
}

impl ModelKind {
    /// the names of the variants in the parameter files.
    pub const NAMES: [&'static str; 2] = ["reduced", "full"];
}

/// how the imposed top rotation `θ(0, t) = Ω t` enters the equations (SPEC 3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Basis {
    /// free-free modes with two rigid-body modes, the rotation imposed by a Lagrange multiplier.
    FreeFree,
    /// `θ = Ω t + θ_rel` with `θ_rel(0, t) = 0`: top-clamped torsional modes, load `-C Ω 1_θ`.
    ClampedTop,
}

impl Basis {
    /// the names of the variants in the parameter files.
    pub const NAMES: [&'static str; 2] = ["free-free", "clamped-top"];
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelParams {
    pub kind: ModelKind,
    pub basis: Basis,
    /// elastic axial modes kept (the rigid axial mode is always kept).
    pub axial_modes: usize,
    /// elastic torsional modes kept (with the free-free basis the rigid one is added).
    pub torsional_modes: usize,
}

impl Default for ModelParams {
    /// the `paper` preset's values.
    fn default() -> Self {
        Params::paper().model.clone()
    }
}

/// implicit Newmark (average acceleration) settings and the analysis window `(t0, t1)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntegrationParams {
    /// `Δt` (s).
    pub time_step: f64,
    /// simulated time `T` (s).
    pub duration: f64,
    /// `t0` (s).
    pub window_start: f64,
    /// `t1` (s).
    pub window_end: f64,
    /// spacing of the stored time histories (s); metrics use every step.
    pub history_interval: f64,
    /// relative tolerance of the Newton iteration on the bit velocities.
    pub newton_tolerance: f64,
    pub newton_max_iterations: usize,
}

impl Default for IntegrationParams {
    /// the `paper` preset's values.
    fn default() -> Self {
        Params::paper().integration.clone()
    }
}

/// how the number of stress cycles `n` of Miner's rule (Eq. 56) is counted (SPEC 5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CycleCount {
    /// up-crossings of `σ_m` with a hysteresis band of `± hysteresis σ_a`.
    Crossings,
    /// revolutions of the top, `Ω (t1 - t0) / 2π`.
    Revolutions,
    /// ASTM E1049 rainflow cycles, Goodman per cycle, Miner sum.
    Rainflow,
}

impl CycleCount {
    /// the names of the variants in the parameter files.
    pub const NAMES: [&'static str; 3] = ["crossings", "revolutions", "rainflow"];
}

/// the Goodman-Wöhler-Miner fatigue model of Appendix C.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FatigueParams {
    /// stress concentration factor `k_f`.
    pub stress_concentration: f64,
    /// ultimate strength `σ_max` of Goodman's line, Eq. 53 (Pa).
    pub ultimate_strength: f64,
    /// wöhler exponent `b`, Eq. 55.
    pub wohler_exponent: f64,
    /// wöhler coefficient `c`, Eq. 55, with the stress in MPa.
    pub wohler_coefficient: f64,
    /// penetration `p_r` the damage is extrapolated to, Eq. 42 (m).
    pub reference_penetration: f64,
    pub cycles: CycleCount,
    /// half-width of the crossing band as a fraction of `σ_a`.
    pub hysteresis: f64,
}

impl Default for FatigueParams {
    /// the `paper` preset's values.
    fn default() -> Self {
        Params::paper().fatigue.clone()
    }
}

/// dispersions `δ` of the SE⁺ germs (Eq. 29); zero means deterministic.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UncertaintyParams {
    pub mass: f64,
    pub damping: f64,
    pub stiffness: f64,
    pub bit_rock: f64,
}

impl Default for UncertaintyParams {
    /// the `paper` preset's values.
    fn default() -> Self {
        Params::paper().uncertainty.clone()
    }
}

/// every parameter of one computation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Params {
    pub string: StringParams,
    pub bit_rock: BitRockParams,
    pub damping: DampingParams,
    pub model: ModelParams,
    pub integration: IntegrationParams,
    pub fatigue: FatigueParams,
    pub uncertainty: UncertaintyParams,
}

impl Default for Params {
    /// the `paper` preset.
    fn default() -> Self {
        Params::paper().clone()
    }
}

impl Params {
    /// total length `L = L_dp + L_dc` (m).
    pub fn length(&self) -> f64 {
        self.string.drill_pipe_length + self.string.drill_collar_length
    }

    /// number of kept modes `n` and of rigid-body modes `μ_rig` of the reduced model.
    pub fn reduced_size(&self) -> (usize, usize) {
        let rigid = match self.model.basis {
            Basis::FreeFree => 2,
            Basis::ClampedTop => 1,
        };
        (
            self.model.axial_modes + self.model.torsional_modes + rigid,
            rigid,
        )
    }

    /// the parameters with every dispersion set to zero (the deterministic model).
    pub fn deterministic(&self) -> Params {
        let mut p = self.clone();
        p.uncertainty = UncertaintyParams {
            mass: 0.0,
            damping: 0.0,
            stiffness: 0.0,
            bit_rock: 0.0,
        };
        p
    }
}
