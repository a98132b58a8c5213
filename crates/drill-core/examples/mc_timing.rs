//! wall time of a Monte Carlo on one thread: `cargo run --release --example mc_timing -- [count]`
use std::sync::atomic::{AtomicBool, AtomicUsize};

use drill_core::{run_monte_carlo, McOptions, Params};

fn main() {
    let count: usize = std::env::args().nth(1).map_or(16, |s| s.parse().unwrap());
    let p = Params::default();
    let opts = McOptions::new(0, count, 2010, Some(1));
    let t = std::time::Instant::now();
    let out = run_monte_carlo(
        &p,
        100.0,
        100e3,
        &opts,
        &AtomicUsize::new(0),
        &AtomicBool::new(false),
    )
    .unwrap();
    let wall = t.elapsed().as_secs_f64();
    let inner: f64 = out
        .results
        .iter()
        .map(|r| r.as_ref().unwrap().wall_time_s)
        .sum();
    let iters: f64 = out
        .results
        .iter()
        .map(|r| r.as_ref().unwrap().newton_iterations_max)
        .fold(0.0, f64::max);
    println!(
        "{count} realizations: {:.1} ms each (integration {:.1} ms), max Newton iterations {iters}",
        wall / count as f64 * 1e3,
        inner / count as f64 * 1e3
    );
}
