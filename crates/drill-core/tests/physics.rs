//! physics checks of the engine against known results: analytic bar frequencies, the SPEC
//! check values (computed independently of this code), the agreement of the two ways of
//! imposing the top rotation, the reduced model with all modes against the full-order model,
//! and the time-step convergence.

use std::f64::consts::PI;
use std::sync::atomic::{AtomicBool, AtomicUsize};

use drill_core::model::frequencies;
use drill_core::params::{Basis, CycleCount, ModelKind};
use drill_core::{run_monte_carlo, simulate, McOptions, Params, Record};

fn uniform_bar() -> Params {
    let mut p = Params::default();
    p.string.collar_outer_diameter = p.string.pipe_outer_diameter;
    p.string.gravity = 0.0;
    p
}

fn hz(w: &[f64]) -> Vec<f64> {
    w.iter().map(|x| x / (2.0 * PI)).collect()
}

/// relative error of the FE frequencies of a uniform bar (no prestress) against
/// free-free `k c / 2L` and clamped-free `(2k - 1) c / 4L`, for the lowest 5 modes.
fn bar_errors(elements: usize) -> (f64, f64, f64) {
    let mut p = uniform_bar();
    p.string.elements = elements;
    p.string.drill_pipe_length = 1400.0;
    let l = p.length();
    let s = &p.string;
    let c_axial = (s.young_modulus / s.density).sqrt();
    let g = s.young_modulus / (2.0 * (1.0 + s.poisson_ratio));
    let c_tors = (g / s.density).sqrt();
    let f = frequencies(&p, 0.0).unwrap();
    let (ax, tf, tc) = (
        hz(&f.free_free_axial),
        hz(&f.free_free_torsional),
        hz(&f.clamped_top_torsional),
    );
    let mut e = (0.0f64, 0.0f64, 0.0f64);
    for k in 1..=5 {
        let kf = k as f64;
        e.0 =
            e.0.max((ax[k] - kf * c_axial / (2.0 * l)).abs() / (kf * c_axial / (2.0 * l)));
        e.1 =
            e.1.max((tf[k] - kf * c_tors / (2.0 * l)).abs() / (kf * c_tors / (2.0 * l)));
        let exact = (2.0 * kf - 1.0) * c_tors / (4.0 * l);
        e.2 = e.2.max((tc[k - 1] - exact).abs() / exact);
    }
    assert!(
        ax[0].abs() < 1e-6 && tf[0].abs() < 1e-6,
        "rigid modes at zero"
    );
    e
}

#[test]
fn uniform_bar_frequencies_match_the_analytic_ones() {
    // the error of mode k is about (k π h / L)² / 24: 7e-4 for k = 5 with 120 elements.
    let coarse = bar_errors(120);
    let fine = bar_errors(240);
    for (c, f) in [(coarse.0, fine.0), (coarse.1, fine.1), (coarse.2, fine.2)] {
        assert!(c < 1e-3, "error {c} with 120 elements");
        // linear elements with a consistent mass converge at second order.
        let order = (c / f).log2();
        assert!((order - 2.0).abs() < 0.15, "observed order {order}");
    }
}

fn full(basis: Basis) -> Params {
    let mut p = Params::default();
    p.model.kind = ModelKind::Full;
    p.model.basis = basis;
    p
}

fn within(name: &str, got: f64, expected: f64, tol: f64) {
    let rel = (got - expected).abs() / expected.abs();
    assert!(
        rel <= tol,
        "{name}: {got} vs {expected} (relative error {rel:.2e} > {tol})"
    );
}

#[test]
fn spec_check_values_full_order() {
    let p = full(Basis::FreeFree);
    let f = frequencies(&p, 100e3).unwrap();
    let tf = hz(&f.free_free_torsional);
    let ax = hz(&f.free_free_axial);
    let tc = hz(&f.clamped_top_torsional);
    let spec_tf = [0.838, 1.845, 2.926, 4.029, 5.132, 6.215, 7.225];
    let spec_ax = [1.417, 3.018, 4.726, 6.471];
    let spec_tc = [0.398, 1.326, 2.381, 3.476, 4.581, 5.678, 6.735];
    for (k, v) in spec_tf.iter().enumerate() {
        within("free-free torsional", tf[k + 1], *v, 0.01);
    }
    for (k, v) in spec_ax.iter().enumerate() {
        within("free-free axial", ax[k + 1], *v, 0.01);
    }
    for (k, v) in spec_tc.iter().enumerate() {
        within("clamped-top torsional", tc[k], *v, 0.01);
    }
    let fe = drill_core::fem::FeModel::new(&p, 100e3).unwrap();
    within(
        "u_S at the bit",
        fe.static_displacement[fe.elements],
        0.4572,
        0.01,
    );

    let m = simulate(&p, 100.0, 100e3, Record::Nothing).unwrap().metrics;
    within("rate of penetration", m.rate_of_penetration, 3.236e-3, 0.01);
    within("stick-slip factor", m.stick_slip_factor, 0.921, 0.01);
    within("max von Mises", m.von_mises_max * 1e-6, 187.1, 0.01);
    within("stress amplitude", m.stress_amplitude * 1e-6, 57.4, 0.01);
    within("stress mean", m.stress_mean * 1e-6, 129.7, 0.01);
    within("bit speed min", m.bit_speed_min, 0.954, 0.01);
    within("bit speed max", m.bit_speed_max, 23.11, 0.01);
    within("stress cycles", m.fatigue_cycles, 15.0, 0.01);
    within("damage", m.fatigue_damage, 0.206, 0.01);
    within("mean bit force", -m.weight_on_bit_mean * 1e-3, -99.98, 0.01);
}

#[test]
fn free_free_and_clamped_top_agree_in_the_full_order_model() {
    let a = simulate(&full(Basis::FreeFree), 100.0, 100e3, Record::All).unwrap();
    let b = simulate(&full(Basis::ClampedTop), 100.0, 100e3, Record::All).unwrap();
    let (ma, mb) = (a.metrics.pairs(), b.metrics.pairs());
    for ((k, x), (_, y)) in ma.iter().zip(mb.iter()) {
        if *k == "wall_time_s"
            || *k == "newton_iterations_max"
            || *k == "displacement_norm_integral"
        {
            continue;
        }
        assert!(
            (x - y).abs() <= 1e-7 * x.abs().max(1e-12),
            "{k}: {x} vs {y}"
        );
    }
    for (x, y) in a.history.bit_speed.iter().zip(&b.history.bit_speed) {
        assert!((x - y).abs() < 1e-7 * x.abs().max(1.0));
    }
}

fn short(mut p: Params) -> Params {
    p.integration.duration = 20.0;
    p.integration.window_start = 10.0;
    p.integration.window_end = 20.0;
    p
}

#[test]
fn reduced_model_with_every_mode_equals_the_full_order_model() {
    for basis in [Basis::FreeFree, Basis::ClampedTop] {
        let reference = simulate(&short(full(basis)), 100.0, 100e3, Record::All).unwrap();
        let mut p = short(Params::default());
        p.model.basis = basis;
        p.model.axial_modes = p.string.elements;
        p.model.torsional_modes = p.string.elements;
        let r = simulate(&p, 100.0, 100e3, Record::All).unwrap();
        for ((k, x), (_, y)) in r
            .metrics
            .pairs()
            .iter()
            .zip(reference.metrics.pairs().iter())
        {
            if *k == "wall_time_s" || *k == "newton_iterations_max" {
                continue;
            }
            assert!(
                (x - y).abs() <= 1e-6 * y.abs().max(1e-9),
                "{basis:?} {k}: {x} vs {y}"
            );
        }
    }
}

#[test]
fn halving_the_time_step_changes_the_metrics_by_less_than_one_percent() {
    let p = full(Basis::ClampedTop);
    let a = simulate(&p, 100.0, 100e3, Record::Nothing).unwrap().metrics;
    let mut q = p.clone();
    q.integration.time_step = 5e-4;
    let b = simulate(&q, 100.0, 100e3, Record::Nothing).unwrap().metrics;
    for (name, x, y) in [
        (
            "rate_of_penetration",
            a.rate_of_penetration,
            b.rate_of_penetration,
        ),
        (
            "stick_slip_factor",
            a.stick_slip_factor,
            b.stick_slip_factor,
        ),
        ("von_mises_max", a.von_mises_max, b.von_mises_max),
        ("stress_amplitude", a.stress_amplitude, b.stress_amplitude),
        ("fatigue_damage", a.fatigue_damage, b.fatigue_damage),
    ] {
        within(name, x, y, 0.01);
    }
}

#[test]
fn fatigue_cycle_counts_are_consistent() {
    let mut p = full(Basis::ClampedTop);
    let base = simulate(&p, 100.0, 100e3, Record::Nothing).unwrap().metrics;
    p.fatigue.cycles = CycleCount::Revolutions;
    let rev = simulate(&p, 100.0, 100e3, Record::Nothing).unwrap().metrics;
    // revolutions: Ω (t1 - t0) / 2π = 100/60 * 40 (and the damage scales with n).
    within(
        "revolutions",
        rev.fatigue_cycles,
        100.0 / 60.0 * 40.0,
        1e-12,
    );
    within(
        "damage ∝ n",
        rev.fatigue_damage / base.fatigue_damage,
        rev.fatigue_cycles / base.fatigue_cycles,
        1e-9,
    );
    p.fatigue.cycles = CycleCount::Rainflow;
    let rf = simulate(&p, 100.0, 100e3, Record::Nothing).unwrap().metrics;
    assert!(rf.fatigue_cycles >= base.fatigue_cycles);
    assert!(rf.fatigue_damage > 0.0 && rf.fatigue_damage.is_finite());
}

fn mc(p: &Params, seed: u64, threads: usize, count: usize) -> Vec<drill_core::metrics::Metrics> {
    let opts = McOptions::new(0, count, seed, Some(threads));
    let out = run_monte_carlo(
        p,
        100.0,
        100e3,
        &opts,
        &AtomicUsize::new(0),
        &AtomicBool::new(false),
    )
    .unwrap();
    out.results.into_iter().map(|r| r.unwrap()).collect()
}

fn strip(mut m: drill_core::metrics::Metrics) -> drill_core::metrics::Metrics {
    m.wall_time_s = 0.0;
    m
}

#[test]
fn monte_carlo_is_reproducible_and_thread_independent() {
    let p = Params::default();
    let p = short(p);
    let one = mc(&p, 42, 1, 6);
    let two = mc(&p, 42, 2, 6);
    let again = mc(&p, 42, 2, 6);
    let other = mc(&p, 43, 2, 6);
    for i in 0..6 {
        assert_eq!(
            strip(one[i]),
            strip(two[i]),
            "realization {i} depends on the threads"
        );
        assert_eq!(strip(two[i]), strip(again[i]));
        assert_ne!(
            strip(two[i]).rate_of_penetration,
            strip(other[i]).rate_of_penetration
        );
    }
    // chunking: realizations 3..6 run alone are the same as inside 0..6.
    let opts = McOptions::new(3, 3, 42, Some(2));
    let chunk = run_monte_carlo(
        &p,
        100.0,
        100e3,
        &opts,
        &AtomicUsize::new(0),
        &AtomicBool::new(false),
    )
    .unwrap();
    for (i, r) in chunk.results.into_iter().enumerate() {
        assert_eq!(strip(r.unwrap()), strip(one[3 + i]));
    }
}

#[test]
fn zero_dispersions_reproduce_the_deterministic_run_exactly() {
    // five realizations: a batch of four and one alone.
    let p = short(Params::default()).deterministic();
    let det = simulate(&p, 100.0, 100e3, Record::Nothing).unwrap().metrics;
    for m in mc(&p, 7, 2, 5) {
        assert_eq!(strip(m), strip(det));
    }
}

#[test]
fn batches_give_the_bits_of_single_runs() {
    // all germs random, and the random law alone (mean matrices); two kept bit-speed
    // histories; nine realizations (two batches and one alone, on two threads).
    let all = short(Params::default());
    let mut law_only = all.clone();
    law_only.uncertainty.mass = 0.0;
    law_only.uncertainty.damping = 0.0;
    law_only.uncertainty.stiffness = 0.0;
    for p in [all, law_only] {
        let run = |batch: bool| {
            let mut opts = McOptions::new(0, 9, 11, Some(2));
            opts.keep_bit_speed = 2;
            opts.batch = batch;
            run_monte_carlo(
                &p,
                100.0,
                100e3,
                &opts,
                &AtomicUsize::new(0),
                &AtomicBool::new(false),
            )
            .unwrap()
        };
        let (batched, single) = (run(true), run(false));
        for (i, (b, s)) in batched.results.iter().zip(&single.results).enumerate() {
            let (b, s) = (b.as_ref().unwrap(), s.as_ref().unwrap());
            assert_eq!(strip(*b), strip(*s), "realization {i}");
        }
        assert_eq!(batched.time, single.time);
        assert_eq!(batched.bit_speed, single.bit_speed);
        assert_eq!(batched.bit_speed.len(), 2);
    }
}

#[test]
fn cancellation_stops_the_run() {
    let p = Params::default();
    let opts = McOptions::new(0, 8, 1, Some(2));
    let cancel = AtomicBool::new(true);
    let r = run_monte_carlo(&p, 100.0, 100e3, &opts, &AtomicUsize::new(0), &cancel);
    assert_eq!(r.unwrap_err(), drill_core::DrillError::Cancelled);
}

#[test]
fn a_realization_that_reaches_stick_converges() {
    // realization 36 of seed 2010 at 100 RPM / 110 kN (19-mode clamped-top model) drives the
    // bit speed through zero, where the 2-D Newton stalls on the 1/ω² of the bit law; the
    // bracketed fallback must carry it through.
    let mut p = Params::default();
    p.model.basis = Basis::ClampedTop;
    p.model.axial_modes = 6;
    p.model.torsional_modes = 12;
    let opts = McOptions::new(36, 1, 2010, Some(1));
    let out = run_monte_carlo(
        &p,
        100.0,
        110e3,
        &opts,
        &AtomicUsize::new(0),
        &AtomicBool::new(false),
    )
    .unwrap();
    let m = out.results[0].clone().unwrap();
    assert!(
        m.bit_speed_min < 0.1,
        "expected a stick phase, min bit speed {}",
        m.bit_speed_min
    );
    assert!(m.stick_fraction > 0.0);
    assert!(m.rate_of_penetration.is_finite() && m.rate_of_penetration > 0.0);
}

/// the spectral step (eigenbasis of the Newmark map) and the dense step are the same
/// recurrence: metrics agree to round-off, for the mean model and for dense random matrices,
/// in both ways of imposing the top rotation.
#[test]
fn spectral_and_dense_steps_agree() {
    use drill_core::model::{DynamicModel, Structure};
    use drill_core::montecarlo::draw_germs;
    use drill_core::simulate::{run_with, uses_spectral_step, Germs, StepForm};
    for basis in [Basis::FreeFree, Basis::ClampedTop] {
        let mut p = short(Params::default());
        p.model.basis = basis;
        let model = DynamicModel::new(&p, 100.0, 100e3).unwrap();
        let Structure::Modal { rigid, .. } = &model.structure else {
            unreachable!()
        };
        let random = draw_germs(&p, model.n, *rigid, 2010, 3).unwrap();
        for germs in [Germs::default(), random] {
            assert!(uses_spectral_step(&p, &model, &germs).unwrap(), "{basis:?}");
            let a = run_with(&p, &model, &germs, Record::All, None, StepForm::Auto).unwrap();
            let b = run_with(&p, &model, &germs, Record::All, None, StepForm::Dense).unwrap();
            for ((k, x), (_, y)) in a.metrics.pairs().iter().zip(b.metrics.pairs().iter()) {
                if *k == "wall_time_s" || *k == "newton_iterations_max" || *k == "fatigue_cycles" {
                    continue;
                }
                assert!(
                    (x - y).abs() <= 1e-8 * y.abs().max(1e-9),
                    "{basis:?} {k}: {x} vs {y}"
                );
            }
            assert_eq!(a.metrics.fatigue_cycles, b.metrics.fatigue_cycles);
            for (x, y) in a
                .history
                .von_mises_stress
                .iter()
                .zip(&b.history.von_mises_stress)
            {
                assert!((x - y).abs() <= 1e-8 * y.abs());
            }
        }
    }
}
