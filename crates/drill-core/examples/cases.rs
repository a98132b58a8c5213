//! wall time of the cases of the speed targets (issue 13 part 2), one line per case:
//! `cargo run --release --example cases -- CASE [count] [threads] [repeats] [lanes]`
//!
//! cases: `paper` (13-mode Monte Carlo, every dispersion), `default` (19 modes), `full` (one
//! deterministic full-order run), `fullmc` (full-order Monte Carlo, bit-rock law only), `big`
//! (30 + 60 modes, clamped-top, every dispersion), `sim` (one `simulate` call of the default
//! preset, model included), `simfull` (the same for the full-order model).
use std::sync::atomic::{AtomicBool, AtomicUsize};

use drill_core::params::{Basis, ModelKind};
use drill_core::{run_monte_carlo, simulate, McOptions, Params, Record};

fn params(case: &str) -> Params {
    let mut p = Params::preset(if case == "paper" { "paper" } else { "default" }).unwrap();
    match case {
        "full" | "fullmc" | "simfull" => {
            p.model.kind = ModelKind::Full;
            p.model.basis = Basis::ClampedTop;
            p.uncertainty.mass = 0.0;
            p.uncertainty.damping = 0.0;
            p.uncertainty.stiffness = 0.0;
        }
        "big" => {
            p.model.axial_modes = 30;
            p.model.torsional_modes = 60;
        }
        _ => {}
    }
    p
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let case = a.get(1).map_or("paper", |s| s.as_str()).to_string();
    let count: usize = a.get(2).map_or(16, |s| s.parse().unwrap());
    let threads: usize = a.get(3).map_or(1, |s| s.parse().unwrap());
    let repeats: usize = a.get(4).map_or(1, |s| s.parse().unwrap());
    // the widest batch (default: the kernel's).
    let lanes: Option<usize> = a.get(5).map(|s| s.parse().unwrap());
    let p = params(&case);
    let (rpm, wob) = (100.0, 100e3);
    for _ in 0..repeats {
        let t = std::time::Instant::now();
        match case.as_str() {
            "full" | "sim" | "simfull" => {
                for _ in 0..count {
                    std::hint::black_box(simulate(&p, rpm, wob, Record::All).unwrap());
                }
            }
            _ => {
                let mut opts = McOptions::new(0, count, 2010, Some(threads));
                opts.lanes = lanes;
                let out = run_monte_carlo(
                    &p,
                    rpm,
                    wob,
                    &opts,
                    &AtomicUsize::new(0),
                    &AtomicBool::new(false),
                )
                .unwrap();
                assert!(out.results.iter().all(|r| r.is_ok()));
            }
        }
        let wall = t.elapsed().as_secs_f64();
        println!(
            "{case}: {count} in {wall:.3} s on {threads} threads: {:.2} ms each, {:.1}/s",
            wall / count as f64 * 1e3,
            count as f64 / wall
        );
    }
}
