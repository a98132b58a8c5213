//! the metrics of one realization over the window `(t0, t1)` (Section 4, SPEC 5): the mean
//! rate of penetration `R` (Eq. 38), the stick-slip factor (Eq. 45-46), the maximum von
//! Mises stress (Eq. 39, Appendix B) and the fatigue damage (Eq. 42, Appendix C), with the
//! diagnostics of SPEC 5, from what [`super::tracker::Tracker`] sampled at every step.

use super::fatigue::{extrapolated_damage, fatigue};
use crate::params::Params;

/// metrics of one run, SI units (stresses in Pa).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Metrics {
    /// mean rate of penetration `R`, Eq. 38 (m/s).
    pub rate_of_penetration: f64,
    /// stick-slip factor, Eq. 45.
    pub stick_slip_factor: f64,
    /// max von Mises stress at the monitored point (Pa).
    pub von_mises_max: f64,
    /// `σ_a`, Eq. 54 (Pa).
    pub stress_amplitude: f64,
    /// `σ_m`, Eq. 54 (Pa).
    pub stress_mean: f64,
    /// number of cycles `n` of Miner's rule.
    pub fatigue_cycles: f64,
    /// damage extrapolated to `p_r`, Eq. 42.
    pub fatigue_damage: f64,
    /// min and max of the bit speed (rad/s), Eq. 46.
    pub bit_speed_min: f64,
    pub bit_speed_max: f64,
    /// mean weight on bit, `-mean(f_bit)` (N, positive in compression).
    pub weight_on_bit_mean: f64,
    /// fraction of the window with `u̇_bit < 0` or `f_bit > 0`.
    pub bounce_fraction: f64,
    /// fraction of the window with `|ω_bit| < 0.1 rad/s`.
    pub stick_fraction: f64,
    /// drilled length `p_d` in the window (m).
    pub drilled_length: f64,
    /// `∫ ‖ū‖² dt` over the window (m² s), for `conv(n_s)` of Fig. 11; NaN for a run
    /// without the displacement norm ([`crate::run::McOptions::displacement_norm`]).
    pub displacement_norm_integral: f64,
    /// largest number of Newton iterations in one step.
    pub newton_iterations_max: f64,
    /// wall time of the run (s); for a realization integrated in a batch
    /// ([`crate::run::run_batch`]), its share of the batch's.
    pub wall_time_s: f64,
}

impl Metrics {
    /// (name, value) pairs in a fixed order; the names are the public keys.
    pub fn pairs(&self) -> [(&'static str, f64); 16] {
        [
            ("rate_of_penetration", self.rate_of_penetration),
            ("stick_slip_factor", self.stick_slip_factor),
            ("von_mises_max", self.von_mises_max),
            ("stress_amplitude", self.stress_amplitude),
            ("stress_mean", self.stress_mean),
            ("fatigue_cycles", self.fatigue_cycles),
            ("fatigue_damage", self.fatigue_damage),
            ("bit_speed_min", self.bit_speed_min),
            ("bit_speed_max", self.bit_speed_max),
            ("weight_on_bit_mean", self.weight_on_bit_mean),
            ("bounce_fraction", self.bounce_fraction),
            ("stick_fraction", self.stick_fraction),
            ("drilled_length", self.drilled_length),
            (
                "displacement_norm_integral",
                self.displacement_norm_integral,
            ),
            ("newton_iterations_max", self.newton_iterations_max),
            ("wall_time_s", self.wall_time_s),
        ]
    }

    /// the public keys, in the order of [`Metrics::pairs`].
    pub fn names() -> [&'static str; 16] {
        Metrics::default().pairs().map(|(k, _)| k)
    }
}

/// the mean rate of penetration over `(t0, t1)`, Eq. 38:
/// `R = 1/(t1 - t0) ∫ u̇_bit dt = (u_bit(t1) - u_bit(t0)) / (t1 - t0)` (m/s).
#[inline]
pub fn rate_of_penetration(u_t0: f64, u_t1: f64, span: f64) -> f64 {
    (u_t1 - u_t0) / span
}

/// the stick-slip factor, Eq. 45: `(ω_max - ω_min) / (ω_max + ω_min)` with the extremes of
/// the bit speed over the window (Eq. 46); it exceeds 1 when the bit turns backwards.
#[inline]
pub fn stick_slip_factor(w_min: f64, w_max: f64) -> f64 {
    (w_max - w_min) / (w_max + w_min)
}

/// what a run samples over its window `(t0, t1)`, at every step.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Window {
    /// `t1 - t0` (s).
    pub span: f64,
    /// the dynamic bit displacement at `t0` and `t1` (m; `u_S` cancels in differences).
    pub u_t0: f64,
    pub u_t1: f64,
    /// the von Mises stress at every step (Pa).
    pub stress: Vec<f64>,
    /// extremes of the bit speed (rad/s).
    pub w_min: f64,
    pub w_max: f64,
    /// `Σ f_bit` (N) and the number of steps with bounce, with stick.
    pub sum_force: f64,
    pub bounce: usize,
    pub stick: usize,
    /// `∫ ‖ū - Ω t 1_θ‖² dt` (trapezoids on the history checkpoints).
    pub norm_integral: f64,
    pub newton_iterations_max: usize,
}

impl Metrics {
    /// the metrics of a window of a run of `params` at the top speed `omega_top` (rad/s);
    /// `wall_time_s` (s) is the time spent on it.
    pub fn of_window(w: &Window, params: &Params, omega_top: f64, wall_time_s: f64) -> Metrics {
        let drilled = w.u_t1 - w.u_t0;
        let revolutions = omega_top * w.span / (2.0 * std::f64::consts::PI);
        let fp = &params.fatigue;
        let sigma = &w.stress;
        let fat = fatigue(sigma, fp, revolutions);
        let smax = sigma.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let count = sigma.len() as f64;
        Metrics {
            rate_of_penetration: rate_of_penetration(w.u_t0, w.u_t1, w.span),
            stick_slip_factor: stick_slip_factor(w.w_min, w.w_max),
            von_mises_max: smax,
            stress_amplitude: fat.amplitude,
            stress_mean: fat.mean,
            fatigue_cycles: fat.cycles,
            fatigue_damage: extrapolated_damage(fat.damage, fp.reference_penetration, drilled),
            bit_speed_min: w.w_min,
            bit_speed_max: w.w_max,
            weight_on_bit_mean: -w.sum_force / count,
            bounce_fraction: w.bounce as f64 / count,
            stick_fraction: w.stick as f64 / count,
            drilled_length: drilled,
            displacement_norm_integral: w.norm_integral,
            newton_iterations_max: w.newton_iterations_max as f64,
            wall_time_s,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq_38_and_eq_45_on_known_motions() {
        // a bit drilling 0.12944 m in 40 s: the SPEC's R = 3.236e-3 m/s.
        assert!((rate_of_penetration(0.5, 0.5 + 0.12944, 40.0) - 3.236e-3).abs() < 1e-15);
        // SPEC 7: ω between 0.954 and 23.11 rad/s gives ss = 0.921; a constant speed 0; a bit
        // that stops 1; one that turns backwards more than 1.
        assert!((stick_slip_factor(0.954, 23.11) - 0.921).abs() < 1e-3);
        assert_eq!(stick_slip_factor(10.0, 10.0), 0.0);
        assert_eq!(stick_slip_factor(0.0, 10.0), 1.0);
        assert!(stick_slip_factor(-1.0, 10.0) > 1.0);
    }

    #[test]
    fn a_window_gives_its_metrics() {
        let w = Window {
            span: 2.0,
            u_t0: 0.1,
            u_t1: 0.104,
            stress: vec![100e6, 140e6, 100e6, 140e6, 100e6],
            w_min: 5.0,
            w_max: 15.0,
            sum_force: -5e5,
            bounce: 1,
            stick: 0,
            norm_integral: 3.0,
            newton_iterations_max: 2,
        };
        let m = Metrics::of_window(&w, Params::paper(), 10.0, 0.5);
        assert!((m.rate_of_penetration - 2e-3).abs() < 1e-15);
        assert_eq!(m.stick_slip_factor, 0.5);
        assert_eq!(
            (m.von_mises_max, m.stress_amplitude, m.stress_mean),
            (140e6, 20e6, 120e6)
        );
        assert_eq!(m.fatigue_cycles, 2.0);
        assert_eq!(m.weight_on_bit_mean, 1e5);
        assert_eq!(m.bounce_fraction, 0.2);
        assert!((m.drilled_length - 0.004).abs() < 1e-15);
        let seq = 20.0f64 / (1.0 - 120.0 / 650.0);
        let damage = 2.0 * seq.powi(3) / 4.16e11 * 2000.0 / m.drilled_length;
        assert!((m.fatigue_damage - damage).abs() < 1e-9 * damage);
    }
}
