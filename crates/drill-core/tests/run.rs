//! runs and Monte Carlo (`run`): reproducibility, independence from the threads and the
//! batches, cancellation, and a realization through stick.

mod common;

use std::sync::atomic::{AtomicBool, AtomicUsize};

use common::{default, full, mc, mc_with, paper, short, strip};
use drill_core::kernels::Kernel;
use drill_core::modal::DynamicModel;
use drill_core::params::{Basis, ModelKind};
use drill_core::run::run;
use drill_core::uncertainty::Germs;
use drill_core::{run_monte_carlo, simulate, simulate_speeds, McOptions, Record};

#[test]
fn monte_carlo_is_reproducible_and_thread_independent() {
    let p = short(paper());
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
    let chunk = mc_with(&p, &opts);
    for (i, r) in chunk.results.into_iter().enumerate() {
        assert_eq!(strip(r.unwrap()), strip(one[3 + i]));
    }
}

#[test]
fn zero_dispersions_reproduce_the_deterministic_run_exactly() {
    // five realizations: a batch of four and one alone.
    let p = short(paper()).deterministic();
    let det = simulate(&p, 100.0, 100e3, Record::Nothing).unwrap().metrics;
    for m in mc(&p, 7, 2, 5) {
        assert_eq!(strip(m), strip(det));
    }
}

#[test]
fn batches_give_the_bits_of_single_runs() {
    // all germs random, and the random law alone (mean matrices, reduced and full-order
    // models); two kept bit-speed
    // histories; nine realizations (batches of the widest width and one alone, on two
    // threads), with every width a model may get.
    let all = short(paper());
    let mut law_only = all.clone();
    law_only.uncertainty.mass = 0.0;
    law_only.uncertainty.damping = 0.0;
    law_only.uncertainty.stiffness = 0.0;
    // and the full-order model (the random law only: its lanes share one system).
    let mut full_law = law_only.clone();
    full_law.model.kind = ModelKind::Full;
    for p in [all, law_only, full_law] {
        let run = |batch: bool, lanes: Option<usize>| {
            let mut opts = McOptions::new(0, 9, 11, Some(2));
            opts.keep_bit_speed = 2;
            opts.batch = batch;
            opts.lanes = lanes;
            mc_with(&p, &opts)
        };
        let single = run(false, None);
        for lanes in [None, Some(8), Some(4), Some(2)] {
            let batched = run(true, lanes);
            for (i, (b, s)) in batched.results.iter().zip(&single.results).enumerate() {
                let (b, s) = (b.as_ref().unwrap(), s.as_ref().unwrap());
                assert_eq!(strip(*b), strip(*s), "realization {i}, lanes {lanes:?}");
            }
            assert_eq!(batched.time, single.time);
            assert_eq!(batched.bit_speed, single.bit_speed);
            assert_eq!(batched.bit_speed.len(), 2);
        }
    }
}

#[test]
fn without_the_displacement_norm_every_other_metric_keeps_its_bits() {
    // the paper's free-free 13 modes, the default clamped-top 19 modes and the full-order
    // model (random law only), in batches and one by one: the norm is NaN, not computed, and
    // every other metric is the bits of the run that takes it.
    let mut full_law = short(default());
    full_law.model.kind = ModelKind::Full;
    full_law.uncertainty.mass = 0.0;
    full_law.uncertainty.damping = 0.0;
    full_law.uncertainty.stiffness = 0.0;
    for (case, p) in [
        ("13 modes", short(paper())),
        ("19 modes", short(default())),
        ("full order", full_law),
    ] {
        for batch in [true, false] {
            let run = |norm: bool| {
                let mut opts = McOptions::new(0, 5, 2010, Some(2));
                opts.batch = batch;
                opts.displacement_norm = norm;
                mc_with(&p, &opts).results
            };
            let (with, without) = (run(true), run(false));
            for (i, (a, b)) in with.iter().zip(&without).enumerate() {
                let (a, b) = (strip(*a.as_ref().unwrap()), strip(*b.as_ref().unwrap()));
                let at = format!("{case}, batch {batch}, realization {i}");
                assert!(a.displacement_norm_integral > 0.0, "{at}");
                assert!(b.displacement_norm_integral.is_nan(), "{at}");
                for ((key, x), (_, y)) in a.pairs().into_iter().zip(b.pairs()) {
                    if key != "displacement_norm_integral" {
                        assert_eq!(x.to_bits(), y.to_bits(), "{at}: {key}");
                    }
                }
            }
        }
    }
}

#[test]
fn speeds_side_by_side_give_the_bits_of_each_run_alone() {
    // eleven speeds of the full-order model in both bases (a group of eight lanes, one of two,
    // one alone), with the histories; a speed out of range fails alone (its group then runs
    // one speed at a time); a reduced model runs its speeds one after the other.
    let rpms = [
        80.0, 84.0, 88.0, 92.0, 96.0, 100.0, 104.0, 108.0, 112.0, 116.0, 120.0,
    ];
    for p in [full(Basis::ClampedTop), full(Basis::FreeFree), paper()] {
        let p = short(p);
        let together = simulate_speeds(&p, &rpms, 105e3, Record::All);
        assert_eq!(together.len(), rpms.len());
        for (rpm, t) in rpms.iter().zip(&together) {
            let alone = simulate(&p, *rpm, 105e3, Record::All).unwrap();
            let t = t.as_ref().unwrap();
            assert_eq!(strip(t.metrics), strip(alone.metrics), "{rpm} RPM");
            assert_eq!(t.history, alone.history, "{rpm} RPM");
        }
        // a group's lanes share its wall time (each gets its share): the full-order model's
        // first eight speeds ran together, the reduced model's one by one.
        let walls: Vec<f64> = together[..8]
            .iter()
            .map(|t| t.as_ref().unwrap().metrics.wall_time_s)
            .collect();
        let shared = walls.iter().all(|w| *w == walls[0]);
        assert_eq!(shared, p.model.kind == ModelKind::Full, "{walls:?}");
        let mut bad = rpms;
        bad[1] = -5.0;
        let with_bad = simulate_speeds(&p, &bad, 105e3, Record::Nothing);
        assert!(with_bad[1].is_err(), "a negative speed must fail");
        for i in [0, 2, 9, 10] {
            let m = with_bad[i].as_ref().unwrap().metrics;
            assert_eq!(strip(m), strip(together[i].as_ref().unwrap().metrics));
        }
    }
    assert!(simulate_speeds(&paper(), &[], 100e3, Record::Nothing).is_empty());
}

#[test]
fn cancellation_stops_the_run() {
    let p = paper();
    let opts = McOptions::new(0, 8, 1, Some(2));
    let cancel = AtomicBool::new(true);
    let r = run_monte_carlo(&p, 100.0, 100e3, &opts, &AtomicUsize::new(0), &cancel);
    assert_eq!(r.unwrap_err(), drill_core::DrillError::Cancelled);
}

#[test]
fn zero_threads_is_an_invalid_parameter() {
    let opts = McOptions::new(0, 1, 1, Some(0));
    let r = run_monte_carlo(
        &paper(),
        100.0,
        100e3,
        &opts,
        &AtomicUsize::new(0),
        &AtomicBool::new(false),
    );
    assert!(
        matches!(r, Err(drill_core::DrillError::InvalidParameter { field, .. }) if field == "threads")
    );
}

#[test]
fn a_realization_that_reaches_stick_converges() {
    // realization 36 of seed 2010 at 100 RPM / 110 kN (19-mode clamped-top model) drives the
    // bit speed through zero, where the 2-D Newton stalls on the 1/ω² of the bit law; the
    // bracketed fallback must carry it through.
    let p = default();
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

#[test]
fn simulate_from_the_cache_gives_the_bits_of_a_fresh_model() {
    // the reduced models in both bases and the full-order model; each point asked again
    // after another one, with another record, and with settings outside the cache's key.
    let mut ff = short(paper());
    ff.model.kind = drill_core::params::ModelKind::Full;
    for p in [short(paper()), short(default()), ff] {
        let fresh = |p: &drill_core::Params, rpm: f64, wob: f64, record: Record| {
            let model = DynamicModel::new(p, rpm, wob).unwrap();
            let mut s = run(p, &model, &Germs::default(), record, None).unwrap();
            s.metrics = strip(s.metrics);
            s
        };
        let cached = |p: &drill_core::Params, rpm: f64, wob: f64, record: Record| {
            let mut s = simulate(p, rpm, wob, record).unwrap();
            s.metrics = strip(s.metrics);
            s
        };
        let mut q = p.clone();
        q.integration.duration = 15.0;
        q.integration.window_end = 15.0;
        q.integration.newton_tolerance *= 0.5;
        for (p, rpm, wob, record) in [
            (&p, 100.0, 100e3, Record::All),
            (&p, 120.0, 110e3, Record::Nothing),
            (&p, 100.0, 100e3, Record::All),
            (&p, 100.0, 100e3, Record::BitSpeed),
            (&q, 100.0, 100e3, Record::All),
        ] {
            let (a, b) = (cached(p, rpm, wob, record), fresh(p, rpm, wob, record));
            assert_eq!(a.metrics, b.metrics, "{rpm} RPM, {wob} N, {record:?}");
            assert_eq!(a.history, b.history, "{rpm} RPM, {wob} N, {record:?}");
        }
    }
}

#[test]
fn the_widest_batch_keeps_its_block_coefficients_in_the_l1_budget() {
    // 22 coefficients per block, eight blocks per group (1408 bytes, 1152 in a group of
    // compact pairs, all groups but the last): with eight lanes (avx512) the paper's 13
    // modes (2 groups, 2560 bytes) run eight together, the default 19 (3 groups, 3712
    // bytes) four, 30 + 60 + 1 (12 groups, 14080 bytes) two; with four lanes (avx2,
    // portable) 13 and 19 modes run four, 30 + 60 + 1 two; the full-order model shares one
    // system across its lanes (eight with a vector kernel).
    let at = |p: &drill_core::Params, kernel: Kernel| {
        let model = DynamicModel::new(p, 100.0, 100e3).unwrap();
        (model.n, drill_core::run::widest(kernel, &model))
    };
    assert_eq!(at(&paper(), Kernel::Avx512), (13, 8));
    assert_eq!(at(&paper(), Kernel::Avx2), (13, 4));
    assert_eq!(at(&default(), Kernel::Avx512), (19, 4));
    assert_eq!(at(&default(), Kernel::Avx2), (19, 4));
    let mut large = default();
    large.model.axial_modes = 30;
    large.model.torsional_modes = 60;
    assert_eq!(at(&large, Kernel::Avx512), (91, 2));
    assert_eq!(at(&large, Kernel::Avx2), (91, 2));
    let full = common::full(drill_core::params::Basis::ClampedTop);
    assert_eq!(at(&full, Kernel::Avx512).1, 8);
    assert_eq!(at(&full, Kernel::Avx2).1, 8);
    assert_eq!(at(&full, Kernel::Portable).1, 4);
    assert_eq!(at(&paper(), Kernel::Portable), (13, 4));
    // fewer batches than threads: narrower batches, down to one lane.
    use drill_core::run::width_for;
    assert_eq!(width_for(8, 8, 2), 4);
    assert_eq!(width_for(8, 64, 2), 8);
    assert_eq!(width_for(4, 3, 2), 2);
    assert_eq!(width_for(8, 1, 2), 1);
    assert_eq!(width_for(8, 8, 1), 8);
}
