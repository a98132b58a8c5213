//! the time step (`newmark`) against known results: the spectral and the dense forms of the
//! reduced model's step, and the convergence in the time step.

mod common;

use common::{default, full, paper, short, within};
use drill_core::modal::{DynamicModel, Structure};
use drill_core::params::Basis;
use drill_core::run::{
    compact_chunks, run_with, uses_near_form, uses_spectral_step, RunOptions, StepForm,
};
use drill_core::uncertainty::{draw_germs, Germs};
use drill_core::{simulate, Record};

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

/// the spectral step (eigenbasis of the Newmark map) and the dense step are the same
/// recurrence: metrics agree to round-off, for the mean model and for dense random matrices,
/// in both ways of imposing the top rotation.
#[test]
fn spectral_and_dense_steps_agree() {
    for basis in [Basis::FreeFree, Basis::ClampedTop] {
        let mut p = short(paper());
        p.model.basis = basis;
        let model = DynamicModel::new(&p, 100.0, 100e3).unwrap();
        let Structure::Modal { rigid, .. } = &model.structure else {
            unreachable!()
        };
        let random = draw_germs(&p, model.n, *rigid, 2010, 3).unwrap();
        for germs in [Germs::default(), random] {
            assert!(uses_spectral_step(&p, &model, &germs).unwrap(), "{basis:?}");
            let (a, b) = auto_and_dense(&p, &model, &germs, &format!("{basis:?}"));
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

/// the runs of `germs` with the step chosen (`Auto`) and with the dense step, their metrics
/// asserted equal to 1e-8 (the same recurrence to round-off).
fn auto_and_dense(
    p: &drill_core::Params,
    model: &DynamicModel,
    germs: &Germs,
    case: &str,
) -> (drill_core::Simulation, drill_core::Simulation) {
    let a = run_with(p, model, germs, Record::All, None, form(StepForm::Auto)).unwrap();
    let b = run_with(p, model, germs, Record::All, None, form(StepForm::Dense)).unwrap();
    for ((k, x), (_, y)) in a.metrics.pairs().iter().zip(b.metrics.pairs().iter()) {
        if *k == "wall_time_s" || *k == "newton_iterations_max" || *k == "fatigue_cycles" {
            continue;
        }
        assert!(
            (x - y).abs() <= 1e-8 * y.abs().max(1e-9),
            "{case} {k}: {x} vs {y}"
        );
    }
    assert_eq!(a.metrics.fatigue_cycles, b.metrics.fatigue_cycles, "{case}");
    (a, b)
}

fn form(form: StepForm) -> RunOptions {
    RunOptions {
        form,
        ..RunOptions::default()
    }
}

/// the default preset's 19-mode model on the clamped-top basis takes the spectral step too.
#[test]
fn the_default_model_takes_the_spectral_step() {
    let p = default();
    let model = DynamicModel::new(&p, 100.0, 100e3).unwrap();
    assert!(uses_spectral_step(&p, &model, &Germs::default()).unwrap());
}

/// the realizations of the random 30 + 60-mode model find the block form of their step map
/// from the mean model's (no dense eigendecomposition): the same recurrence as the dense step
/// to round-off. with dispersions of 0.3 (far from the mean) the map's own eigendecomposition
/// is used instead, with the same agreement.
#[test]
fn the_near_form_gives_the_dense_step_of_the_random_model() {
    for dispersion in [None, Some(0.3)] {
        let mut p = default();
        p.model.axial_modes = 30;
        p.model.torsional_modes = 60;
        p.integration.duration = 2.0;
        p.integration.window_start = 1.0;
        p.integration.window_end = 2.0;
        if let Some(d) = dispersion {
            p.uncertainty.mass = d;
            p.uncertainty.damping = d;
            p.uncertainty.stiffness = d;
        }
        let model = DynamicModel::new(&p, 120.0, 105e3).unwrap();
        let Structure::Modal { rigid, .. } = &model.structure else {
            unreachable!()
        };
        for i in 0..3 {
            let germs = draw_germs(&p, model.n, *rigid, 2010, i).unwrap();
            assert_eq!(
                uses_near_form(&p, &model, &germs).unwrap(),
                dispersion.is_none(),
                "{dispersion:?} {i}"
            );
            assert!(uses_spectral_step(&p, &model, &germs).unwrap());
            // 91 blocks in 12 chunks of eight: all but the last (three blocks and five of
            // padding) in the compact form, whichever way the block form was found.
            assert_eq!(
                compact_chunks(&p, &model, &germs).unwrap(),
                (11, 12),
                "{dispersion:?} {i}"
            );
            auto_and_dense(&p, &model, &germs, &format!("{dispersion:?} {i}"));
        }
    }
}
