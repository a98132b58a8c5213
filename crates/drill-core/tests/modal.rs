//! the models (`modal`, `fem`) against known results: analytic bar frequencies, the SPEC
//! check values (computed independently of this code), the agreement of the two ways of
//! imposing the top rotation and the reduced model with all modes against the full-order
//! model.

mod common;

use std::f64::consts::PI;

use common::{full, paper, short, within};
use drill_core::modal::frequencies;
use drill_core::params::Basis;
use drill_core::{simulate, Params, Record};

fn uniform_bar() -> Params {
    let mut p = paper();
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

#[test]
fn reduced_model_with_every_mode_equals_the_full_order_model() {
    for basis in [Basis::FreeFree, Basis::ClampedTop] {
        let reference = simulate(&short(full(basis)), 100.0, 100e3, Record::All).unwrap();
        let mut p = short(paper());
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
fn the_norm_frame_gives_the_displacement_norm_of_the_modes() {
    // ‖Φ q - rot 1_θ‖² directly from a tall Φ (40 DOFs, the last 24 torsional, 7 modes)
    // against the frame of Φᵀ Φ: with 1_θ outside span(Φ) (c > 0) and inside it (a rigid
    // rotation column, c = 0 to round-off).
    use drill_core::modal::NormFrame;
    let fill = |k: usize| ((k as f64 * 0.618_033_988_7).fract() - 0.5) * (1.0 + (k % 5) as f64);
    let (dofs, torsional, n) = (40usize, 24usize, 7usize);
    for rigid in [false, true] {
        let phi = |i: usize, j: usize| {
            if rigid && j == 0 {
                if i >= dofs - torsional {
                    1.0
                } else {
                    0.0
                }
            } else {
                fill(i * 31 + j * 7 + 1)
            }
        };
        let gram: Vec<f64> = (0..n * n)
            .map(|k| (0..dofs).map(|i| phi(i, k / n) * phi(i, k % n)).sum())
            .collect();
        let theta_sum: Vec<f64> = (0..n)
            .map(|j| (dofs - torsional..dofs).map(|i| phi(i, j)).sum())
            .collect();
        let frame = NormFrame::new(&gram, &theta_sum, torsional as f64).unwrap();
        assert_eq!(frame.rest < 1e-9, rigid, "c = {}", frame.rest);
        for (s, rot) in [(0usize, 0.0), (1, 0.7), (2, -3.0), (3, 250.0)] {
            let q: Vec<f64> = (0..n).map(|j| fill(s * 97 + j * 13 + 5)).collect();
            let direct: f64 = (0..dofs)
                .map(|i| {
                    let u: f64 = (0..n).map(|j| phi(i, j) * q[j]).sum();
                    let sub = if i >= dofs - torsional { rot } else { 0.0 };
                    (u - sub) * (u - sub)
                })
                .sum();
            let y: Vec<f64> = (0..n)
                .map(|i| (0..n).map(|k| frame.upper[i * n + k] * q[k]).sum())
                .collect();
            let got = frame.of(&y, rot);
            let scale = 1.0 + rot * rot * torsional as f64;
            assert!(
                (got - direct).abs() <= 1e-12 * scale,
                "rigid {rigid}, rot {rot}: {got} vs {direct}"
            );
        }
    }
}
