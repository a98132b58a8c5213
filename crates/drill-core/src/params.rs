//! parameters of the model with the defaults of the paper (Appendix D, Section 5) and their
//! validation. every error names the field (`section.key`) and the allowed range.

use serde::{Deserialize, Serialize};

use crate::error::{DrillError, Result};

/// geometry and material of the string (Appendix D).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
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
    fn default() -> Self {
        Self {
            drill_pipe_length: 1400.0,
            drill_collar_length: 200.0,
            inner_diameter: 0.095,
            pipe_outer_diameter: 0.12,
            collar_outer_diameter: 0.15,
            young_modulus: 210e9,
            density: 7850.0,
            poisson_ratio: 0.29,
            gravity: 9.81,
            elements: 120,
        }
    }
}

/// constants of the bit-rock interaction law, Eq. 17-18.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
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
    fn default() -> Self {
        Self {
            a1: 3.429e-3,
            a2: 5.672e-8,
            a3: 1.374e-4,
            a4: 9.537e6,
            a5: 1.475e3,
            regularization: 2.0,
        }
    }
}

/// proportional damping `C = α M + β (K + K_g)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DampingParams {
    /// `α` (1/s).
    pub alpha: f64,
    /// `β` (s).
    pub beta: f64,
}

impl Default for DampingParams {
    fn default() -> Self {
        Self {
            alpha: 0.1,
            beta: 8e-5,
        }
    }
}

/// reduced modal model or full-order finite-element model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModelKind {
    Reduced,
    Full,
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

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModelParams {
    pub kind: ModelKind,
    pub basis: Basis,
    /// elastic axial modes kept (the rigid axial mode is always kept).
    pub axial_modes: usize,
    /// elastic torsional modes kept (with the free-free basis the rigid one is added).
    pub torsional_modes: usize,
}

impl Default for ModelParams {
    fn default() -> Self {
        Self {
            kind: ModelKind::Reduced,
            basis: Basis::FreeFree,
            axial_modes: 4,
            torsional_modes: 7,
        }
    }
}

/// implicit Newmark (average acceleration) settings and the analysis window `(t0, t1)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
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
    fn default() -> Self {
        Self {
            time_step: 1e-3,
            duration: 100.0,
            window_start: 60.0,
            window_end: 100.0,
            history_interval: 0.01,
            newton_tolerance: 1e-10,
            newton_max_iterations: 50,
        }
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

/// the Goodman-Wöhler-Miner fatigue model of Appendix C.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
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
    fn default() -> Self {
        Self {
            stress_concentration: 3.0,
            ultimate_strength: 650e6,
            wohler_exponent: 3.0,
            wohler_coefficient: 4.16e11,
            reference_penetration: 2000.0,
            cycles: CycleCount::Crossings,
            hysteresis: 0.1,
        }
    }
}

/// dispersions `δ` of the SE⁺ germs (Eq. 29); zero means deterministic.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct UncertaintyParams {
    pub mass: f64,
    pub damping: f64,
    pub stiffness: f64,
    pub bit_rock: f64,
}

impl Default for UncertaintyParams {
    fn default() -> Self {
        Self {
            mass: 0.001,
            damping: 0.001,
            stiffness: 0.001,
            bit_rock: 0.005,
        }
    }
}

/// every parameter of one computation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct Params {
    pub string: StringParams,
    pub bit_rock: BitRockParams,
    pub damping: DampingParams,
    pub model: ModelParams,
    pub integration: IntegrationParams,
    pub fatigue: FatigueParams,
    pub uncertainty: UncertaintyParams,
}

/// largest admissible dispersion of an SE⁺ germ of size `p`: `sqrt((p+1)/(p+5))`.
pub fn max_dispersion(p: usize) -> f64 {
    ((p as f64 + 1.0) / (p as f64 + 5.0)).sqrt()
}

fn check(ok: bool, field: &str, message: impl FnOnce() -> String) -> Result<()> {
    if ok {
        Ok(())
    } else {
        Err(DrillError::invalid(field, message()))
    }
}

fn positive(v: f64, field: &str, unit: &str) -> Result<()> {
    check(v.is_finite() && v > 0.0, field, || {
        format!("must be a finite number > 0 {unit}, got {v}")
    })
}

fn non_negative(v: f64, field: &str, unit: &str) -> Result<()> {
    check(v.is_finite() && v >= 0.0, field, || {
        format!("must be a finite number >= 0 {unit}, got {v}")
    })
}

/// number of steps `round(x / dt)` if `x` is a whole number of steps (relative 1e-9).
pub(crate) fn whole_steps(x: f64, dt: f64) -> Option<usize> {
    let n = (x / dt).round();
    if (n * dt - x).abs() <= 1e-9 * x.abs().max(dt) {
        Some(n as usize)
    } else {
        None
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

    /// checks every field; the error names the first offending field and its allowed range.
    pub fn validate(&self) -> Result<()> {
        let s = &self.string;
        positive(s.drill_pipe_length, "string.drill_pipe_length", "m")?;
        non_negative(s.drill_collar_length, "string.drill_collar_length", "m")?;
        non_negative(s.inner_diameter, "string.inner_diameter", "m")?;
        positive(s.pipe_outer_diameter, "string.pipe_outer_diameter", "m")?;
        positive(s.collar_outer_diameter, "string.collar_outer_diameter", "m")?;
        check(
            s.inner_diameter < s.pipe_outer_diameter,
            "string.inner_diameter",
            || {
                format!(
                    "must be smaller than string.pipe_outer_diameter ({} m), got {} m",
                    s.pipe_outer_diameter, s.inner_diameter
                )
            },
        )?;
        check(
            s.inner_diameter < s.collar_outer_diameter,
            "string.inner_diameter",
            || {
                format!(
                    "must be smaller than string.collar_outer_diameter ({} m), got {} m",
                    s.collar_outer_diameter, s.inner_diameter
                )
            },
        )?;
        positive(s.young_modulus, "string.young_modulus", "Pa")?;
        positive(s.density, "string.density", "kg/m^3")?;
        check(
            s.poisson_ratio.is_finite() && s.poisson_ratio > -1.0 && s.poisson_ratio < 0.5,
            "string.poisson_ratio",
            || format!("must be in (-1, 0.5), got {}", s.poisson_ratio),
        )?;
        non_negative(s.gravity, "string.gravity", "m/s^2")?;
        check(
            (2..=100_000).contains(&s.elements),
            "string.elements",
            || format!("must be between 2 and 100000, got {}", s.elements),
        )?;
        let pipe_elements = s.drill_pipe_length / self.length() * s.elements as f64;
        check(
            (pipe_elements - pipe_elements.round()).abs() < 1e-6 && pipe_elements.round() >= 1.0,
            "string.elements",
            || {
                format!(
                    "the pipe/collar junction at x = {} m must fall on a node: \
                     elements * drill_pipe_length / length must be a whole number >= 1, got {pipe_elements}",
                    s.drill_pipe_length
                )
            },
        )?;

        let b = &self.bit_rock;
        non_negative(b.a1, "bit_rock.a1", "m/s")?;
        positive(b.a2, "bit_rock.a2", "m/(N s)")?;
        non_negative(b.a3, "bit_rock.a3", "m/rad")?;
        non_negative(b.a4, "bit_rock.a4", "N rad")?;
        non_negative(b.a5, "bit_rock.a5", "N m")?;
        positive(b.regularization, "bit_rock.regularization", "rad/s")?;

        non_negative(self.damping.alpha, "damping.alpha", "1/s")?;
        non_negative(self.damping.beta, "damping.beta", "s")?;

        let m = &self.model;
        let max_modes = s.elements;
        check(m.axial_modes <= max_modes, "model.axial_modes", || {
            format!(
                "must be between 0 and {max_modes} (the elastic axial modes of {} elements), got {}",
                s.elements, m.axial_modes
            )
        })?;
        check(
            m.torsional_modes <= max_modes,
            "model.torsional_modes",
            || {
                format!(
                    "must be between 0 and {max_modes} (the elastic torsional modes of {} elements), got {}",
                    s.elements, m.torsional_modes
                )
            },
        )?;

        let i = &self.integration;
        positive(i.time_step, "integration.time_step", "s")?;
        positive(i.duration, "integration.duration", "s")?;
        check(i.time_step <= i.duration, "integration.time_step", || {
            format!(
                "must not exceed integration.duration ({} s), got {} s",
                i.duration, i.time_step
            )
        })?;
        check(
            whole_steps(i.duration, i.time_step).is_some(),
            "integration.duration",
            || {
                format!(
                    "must be a whole number of time steps ({} s), got {} s",
                    i.time_step, i.duration
                )
            },
        )?;
        check(
            i.window_start.is_finite() && i.window_start >= 0.0 && i.window_start < i.duration,
            "integration.window_start",
            || {
                format!(
                    "must be in [0, integration.duration = {} s), got {} s",
                    i.duration, i.window_start
                )
            },
        )?;
        check(
            i.window_end.is_finite()
                && i.window_end > i.window_start
                && i.window_end <= i.duration * (1.0 + 1e-12),
            "integration.window_end",
            || {
                format!(
                    "must be in (integration.window_start = {} s, integration.duration = {} s], got {} s",
                    i.window_start, i.duration, i.window_end
                )
            },
        )?;
        check(
            whole_steps(i.window_start, i.time_step).is_some()
                && whole_steps(i.window_end, i.time_step).is_some(),
            "integration.window_start",
            || "the window bounds must be whole numbers of time steps".to_string(),
        )?;
        check(
            (i.window_end - i.window_start) >= 2.0 * i.time_step,
            "integration.window_end",
            || "the window must hold at least two time steps".to_string(),
        )?;
        check(
            i.history_interval.is_finite() && i.history_interval >= i.time_step * (1.0 - 1e-9),
            "integration.history_interval",
            || {
                format!(
                    "must be >= integration.time_step ({} s), got {} s",
                    i.time_step, i.history_interval
                )
            },
        )?;
        check(
            i.newton_tolerance.is_finite() && i.newton_tolerance > 0.0 && i.newton_tolerance < 1e-2,
            "integration.newton_tolerance",
            || format!("must be in (0, 1e-2), got {}", i.newton_tolerance),
        )?;
        check(
            (1..=1000).contains(&i.newton_max_iterations),
            "integration.newton_max_iterations",
            || {
                format!(
                    "must be between 1 and 1000, got {}",
                    i.newton_max_iterations
                )
            },
        )?;

        let f = &self.fatigue;
        positive(f.stress_concentration, "fatigue.stress_concentration", "")?;
        positive(f.ultimate_strength, "fatigue.ultimate_strength", "Pa")?;
        positive(f.wohler_exponent, "fatigue.wohler_exponent", "")?;
        positive(
            f.wohler_coefficient,
            "fatigue.wohler_coefficient",
            "(MPa units)",
        )?;
        positive(
            f.reference_penetration,
            "fatigue.reference_penetration",
            "m",
        )?;
        check(
            f.hysteresis.is_finite() && (0.0..1.0).contains(&f.hysteresis),
            "fatigue.hysteresis",
            || format!("must be in [0, 1), got {}", f.hysteresis),
        )?;

        let u = &self.uncertainty;
        let (n, rigid) = self.reduced_size();
        let structural = [
            ("uncertainty.mass", u.mass, n),
            ("uncertainty.damping", u.damping, n),
            ("uncertainty.stiffness", u.stiffness, n - rigid),
        ];
        for (field, d, p) in structural {
            non_negative(d, field, "")?;
            if m.kind == ModelKind::Reduced {
                let dmax = max_dispersion(p);
                check(d < dmax, field, || {
                    format!(
                        "must be in [0, sqrt((p+1)/(p+5)) = {dmax:.6}) for a germ of size p = {p}, got {d}"
                    )
                })?;
            }
        }
        non_negative(u.bit_rock, "uncertainty.bit_rock", "")?;
        let dmax = max_dispersion(2);
        check(u.bit_rock < dmax, "uncertainty.bit_rock", || {
            format!(
                "must be in [0, sqrt(3/7) = {dmax:.6}) for the 2 x 2 bit-rock germ, got {}",
                u.bit_rock
            )
        })?;
        Ok(())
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

/// validates the operating point: top speed (RPM) and weight on bit `f_c` (N).
pub fn validate_operating_point(rpm: f64, wob: f64) -> Result<()> {
    check(rpm.is_finite() && rpm > 0.0 && rpm <= 1000.0, "rpm", || {
        format!("must be in (0, 1000] rev/min, got {rpm}")
    })?;
    check((0.0..=1e7).contains(&wob), "wob", || {
        format!("must be in [0, 1e7] N, got {wob}")
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        Params::default().validate().unwrap();
    }

    fn field_of(p: &Params) -> String {
        match p.validate() {
            Err(DrillError::InvalidParameter { field, .. }) => field,
            other => panic!("expected an invalid parameter, got {other:?}"),
        }
    }

    #[test]
    fn bad_inputs_name_their_field() {
        let mut p = Params::default();
        p.string.drill_pipe_length = -1.0;
        assert_eq!(field_of(&p), "string.drill_pipe_length");
        let mut p = Params::default();
        p.string.inner_diameter = 0.2;
        assert_eq!(field_of(&p), "string.inner_diameter");
        let mut p = Params::default();
        p.string.elements = 0;
        assert_eq!(field_of(&p), "string.elements");
        let mut p = Params::default();
        p.model.torsional_modes = 500;
        assert_eq!(field_of(&p), "model.torsional_modes");
        let mut p = Params::default();
        p.integration.time_step = 0.0;
        assert_eq!(field_of(&p), "integration.time_step");
        let mut p = Params::default();
        p.integration.window_end = 120.0;
        assert_eq!(field_of(&p), "integration.window_end");
        let mut p = Params::default();
        p.uncertainty.bit_rock = 0.7;
        assert_eq!(field_of(&p), "uncertainty.bit_rock");
    }
}
