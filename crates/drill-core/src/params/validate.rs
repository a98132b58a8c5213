//! the allowed range of every parameter. every error names the field (`section.key`), the
//! allowed range and the value.

use super::{ModelKind, Params};
use crate::error::{DrillError, Result};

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
