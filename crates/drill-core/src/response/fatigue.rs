//! fatigue of the monitored point over the window (Appendix C, SPEC 5): `σ_a`, `σ_m` from
//! the extremes of `σ` (Eq. 54), Goodman's equivalent stress (Eq. 53), Wöhler's curve
//! `N σ_eq^b = c` (Eq. 55), Miner's sum `d̃ = n / N` (Eq. 56) and its extrapolation to the
//! penetration `p_r` (Eq. 42). the number of cycles `n` is counted by band crossings (the
//! default), revolutions or rainflow (ASTM E1049).

use crate::params::{CycleCount, FatigueParams};

/// a rainflow cycle: range and mean of the stress, and its count (1 or 0.5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cycle {
    pub range: f64,
    pub mean: f64,
    pub count: f64,
}

/// the turning points (local extrema) of a series, first and last samples included.
fn reversals(x: &[f64]) -> Vec<f64> {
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

/// the fatigue of a window (Appendix C): `σ_a`, `σ_m` (Eq. 54, Pa), the number of cycles `n`
/// and the damage `d̃` of the window (Eq. 56).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fatigue {
    pub amplitude: f64,
    pub mean: f64,
    pub cycles: f64,
    pub damage: f64,
}

/// the damage extrapolated to the penetration `p_r` (Eq. 42): `d = d̃ p_r / p_d`, infinite
/// when the window drilled nothing (`p_d <= 0`).
pub fn extrapolated_damage(window_damage: f64, reference_penetration: f64, drilled: f64) -> f64 {
    if drilled > 0.0 {
        window_damage * reference_penetration / drilled
    } else {
        f64::INFINITY
    }
}

/// miner's damage of `n` cycles of amplitude `a` and mean `m` (MPa, Eq. 53, 55-56):
/// `d̃ = n σ_eq^b / c`, `σ_eq` from Goodman's line.
#[inline]
pub fn miner(n: f64, a: f64, m: f64, f: &FatigueParams) -> f64 {
    if n == 0.0 || a == 0.0 {
        0.0
    } else {
        n * goodman(a, m, f.ultimate_strength * 1e-6).powf(f.wohler_exponent) / f.wohler_coefficient
    }
}

/// fatigue of Appendix C over the window's von Mises stress `sigma` (Pa), the cycles counted
/// as `f.cycles` says (`revolutions`: `Ω (t1 - t0) / 2π`).
pub fn fatigue(sigma: &[f64], f: &FatigueParams, revolutions: f64) -> Fatigue {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for &s in sigma {
        lo = lo.min(s);
        hi = hi.max(s);
    }
    let amp = 0.5 * (hi - lo);
    let mean = 0.5 * (hi + lo);
    let mpa = 1e-6;
    let miner = |n: f64, a: f64, m: f64| miner(n, a, m, f);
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
    Fatigue {
        amplitude: amp,
        mean,
        cycles: n,
        damage,
    }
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
    fn goodman_miner_and_eq_42_give_the_spec_damage() {
        // SPEC 7: σ_a = 57.4 MPa, σ_m = 129.7 MPa, n = 15 and p_d = 40 s × 3.236e-3 m/s give
        // the damage 0.206 extrapolated to 2000 m.
        let f = crate::params::Params::paper().fatigue.clone();
        let d = miner(15.0, 57.4, 129.7, &f);
        let drilled = 40.0 * 3.236e-3;
        let damage = extrapolated_damage(d, f.reference_penetration, drilled);
        assert!((damage - 0.206).abs() < 0.01 * 0.206, "damage {damage}");
        // Goodman's line: σ_eq = σ_a at σ_m = 0, infinite at the ultimate strength.
        assert_eq!(goodman(57.4, 0.0, 650.0), 57.4);
        assert_eq!(goodman(57.4, 650.0, 650.0), f64::INFINITY);
        assert_eq!(extrapolated_damage(d, 2000.0, 0.0), f64::INFINITY);
    }

    #[test]
    fn a_sine_gives_its_amplitude_mean_and_periods() {
        // 10 periods of 100 + 20 sin: σ_a = 20, σ_m = 100, n = 10 crossings, and the damage
        // of 10 cycles at (20, 100) MPa (inputs in Pa).
        let x: Vec<f64> = (0..=10_000)
            .map(|i| 1e6 * (100.0 - 20.0 * (2.0 * std::f64::consts::PI * i as f64 / 1000.0).cos()))
            .collect();
        let f = crate::params::Params::paper().fatigue.clone();
        let r = fatigue(&x, &f, 0.0);
        assert!((r.amplitude - 20e6).abs() < 1.0 && (r.mean - 100e6).abs() < 1.0);
        assert_eq!(r.cycles, 10.0);
        let expected = 10.0 * (20.0f64 / (1.0 - 100.0 / 650.0)).powi(3) / 4.16e11;
        assert!((r.damage - expected).abs() < 1e-9 * expected);
    }
}
