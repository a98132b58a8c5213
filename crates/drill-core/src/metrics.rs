//! metrics of one realization over the window `(t0, t1)` (Section 4, Appendices B-C, SPEC 5).

use crate::params::{CycleCount, FatigueParams};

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
    /// `∫ ‖ū‖² dt` over the window (m² s), for `conv(n_s)` of Fig. 11.
    pub displacement_norm_integral: f64,
    /// largest number of Newton iterations in one step.
    pub newton_iterations_max: f64,
    /// wall time of the run (s); for a realization integrated in a batch of four
    /// ([`crate::simulate::run_batch`]), a quarter of the batch's.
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

/// von Mises stress at radius `r_0` (Appendix B with Eq. 12-13, SPEC 5):
/// `σ_xx = E (u' + ½u'² + ½ r_0² θ'²)`, `τ = G r_0 θ'`, `σ = k_f sqrt(σ_xx² + 3 τ²)` (Pa).
#[inline(always)]
pub fn von_mises(strain: f64, twist: f64, r0: f64, e: f64, g: f64, kf: f64) -> f64 {
    let sxx = e * (strain + 0.5 * strain * strain + 0.5 * r0 * r0 * twist * twist);
    let tau = g * r0 * twist;
    kf * (sxx * sxx + 3.0 * tau * tau).sqrt()
}

/// a rainflow cycle: range and mean of the stress, and its count (1 or 0.5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cycle {
    pub range: f64,
    pub mean: f64,
    pub count: f64,
}

/// the turning points (local extrema) of a series, first and last samples included.
pub fn reversals(x: &[f64]) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::new();
    for &v in x {
        match out.len() {
            0 => out.push(v),
            1 => {
                if v != out[0] {
                    out.push(v)
                }
            }
            _ => {
                let n = out.len();
                let (a, b) = (out[n - 2], out[n - 1]);
                if v == b {
                    continue;
                }
                if (b - a) * (v - b) > 0.0 {
                    out[n - 1] = v; // still monotone: extend
                } else {
                    out.push(v);
                }
            }
        }
    }
    out
}

/// rainflow counting of ASTM E1049-85 (5.4.4) on the reversals of `x`: full cycles
/// (count 1) and the residue as half cycles (count 0.5).
pub fn rainflow(x: &[f64]) -> Vec<Cycle> {
    let mut cycles = Vec::new();
    let mut stack: Vec<f64> = Vec::new();
    for r in reversals(x) {
        stack.push(r);
        while stack.len() >= 3 {
            let n = stack.len();
            let xr = (stack[n - 1] - stack[n - 2]).abs();
            let yr = (stack[n - 2] - stack[n - 3]).abs();
            if xr < yr {
                break;
            }
            if n == 3 {
                // Y contains the starting point: count it as a half cycle, drop the start.
                cycles.push(Cycle {
                    range: yr,
                    mean: 0.5 * (stack[0] + stack[1]),
                    count: 0.5,
                });
                stack.remove(0);
            } else {
                cycles.push(Cycle {
                    range: yr,
                    mean: 0.5 * (stack[n - 2] + stack[n - 3]),
                    count: 1.0,
                });
                let last = stack[n - 1];
                stack.truncate(n - 3);
                stack.push(last);
            }
        }
    }
    for w in stack.windows(2) {
        cycles.push(Cycle {
            range: (w[1] - w[0]).abs(),
            mean: 0.5 * (w[0] + w[1]),
            count: 0.5,
        });
    }
    cycles
}

/// up-crossings of `σ_m` with the band `± h σ_a` (SPEC 5): a cycle counts when `σ` rises
/// above `σ_m + h σ_a` after having been below `σ_m - h σ_a`.
pub fn band_crossings(x: &[f64], mean: f64, amplitude: f64, hysteresis: f64) -> f64 {
    let (lo, hi) = (mean - hysteresis * amplitude, mean + hysteresis * amplitude);
    let mut armed = false;
    let mut n = 0usize;
    for &v in x {
        if v < lo {
            armed = true;
        } else if armed && v > hi {
            n += 1;
            armed = false;
        }
    }
    n as f64
}

/// goodman's equivalent alternating stress, Eq. 53 (same unit as the inputs);
/// infinite when the mean stress reaches the ultimate strength.
#[inline]
pub fn goodman(amplitude: f64, mean: f64, ultimate: f64) -> f64 {
    let d = 1.0 - mean / ultimate;
    if d <= 0.0 {
        f64::INFINITY
    } else {
        amplitude / d
    }
}

/// fatigue of Appendix C over the window's von Mises stress `sigma` (Pa): returns
/// `(σ_a, σ_m, n, d̃)` with `d̃ = n σ_eq^b / c` (Eq. 56, stress in MPa).
pub fn fatigue(sigma: &[f64], f: &FatigueParams, revolutions: f64) -> (f64, f64, f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for &s in sigma {
        lo = lo.min(s);
        hi = hi.max(s);
    }
    let amp = 0.5 * (hi - lo);
    let mean = 0.5 * (hi + lo);
    let mpa = 1e-6;
    let ult = f.ultimate_strength * mpa;
    let miner = |n: f64, a: f64, m: f64| {
        if n == 0.0 || a == 0.0 {
            0.0
        } else {
            n * goodman(a, m, ult).powf(f.wohler_exponent) / f.wohler_coefficient
        }
    };
    let (n, damage) = match f.cycles {
        CycleCount::Crossings => {
            let n = band_crossings(sigma, mean, amp, f.hysteresis);
            (n, miner(n, amp * mpa, mean * mpa))
        }
        CycleCount::Revolutions => (revolutions, miner(revolutions, amp * mpa, mean * mpa)),
        CycleCount::Rainflow => {
            let cycles = rainflow(sigma);
            let n: f64 = cycles.iter().map(|c| c.count).sum();
            let d = cycles
                .iter()
                .map(|c| miner(c.count, 0.5 * c.range * mpa, c.mean * mpa))
                .sum();
            (n, d)
        }
    };
    (amp, mean, n, damage)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rainflow_astm_example() {
        // ASTM E1049-85, Fig. 6: ranges 3 (0.5), 4 (1.5), 6 (0.5), 8 (1.0), 9 (0.5).
        let x = [-2.0, 1.0, -3.0, 5.0, -1.0, 3.0, -4.0, 4.0, -2.0];
        let mut by_range = std::collections::BTreeMap::new();
        for c in rainflow(&x) {
            *by_range.entry(c.range as i64).or_insert(0.0) += c.count;
        }
        let expected: Vec<(i64, f64)> = vec![(3, 0.5), (4, 1.5), (6, 0.5), (8, 1.0), (9, 0.5)];
        assert_eq!(by_range.into_iter().collect::<Vec<_>>(), expected);
    }

    #[test]
    fn crossings_count_the_periods_of_a_noisy_sine() {
        let n = 40_000;
        let x: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 * 1e-3;
                // 15 periods in 40 s, starting at the minimum, plus a small fast ripple that
                // must not be counted.
                100.0 - 50.0 * (2.0 * std::f64::consts::PI * 15.0 / 40.0 * t).cos()
                    + 2.0 * (2.0 * std::f64::consts::PI * 7.0 * t).sin()
            })
            .collect();
        let (lo, hi) = x
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
        let (m, a) = (0.5 * (hi + lo), 0.5 * (hi - lo));
        assert_eq!(band_crossings(&x, m, a, 0.1), 15.0);
        assert!(band_crossings(&x, m, a, 0.0) >= 15.0);
    }

    #[test]
    fn goodman_and_miner_match_appendix_c() {
        // σ_a = 57.4 MPa, σ_m = 129.7 MPa, n = 15: d̃ = n (σ_a / (1 - σ_m/650))³ / 4.16e11.
        let seq = goodman(57.4, 129.7, 650.0);
        assert!((seq - 57.4 / (1.0 - 129.7 / 650.0)).abs() < 1e-12);
        let d = 15.0 * seq.powi(3) / 4.16e11;
        assert!((d * 2000.0 / 0.12944 - 0.2055).abs() < 2e-3);
    }
}
