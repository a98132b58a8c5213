//! wall time of a Monte Carlo of the paper's 13-mode model (the `paper` preset):
//! `cargo run --release --example mc_timing -- [count] [threads]`
use std::sync::atomic::{AtomicBool, AtomicUsize};

use drill_core::{run_monte_carlo, McOptions, Params};

fn main() {
    let count: usize = std::env::args().nth(1).map_or(16, |s| s.parse().unwrap());
    let p = Params::preset("paper").unwrap();
    let threads: usize = std::env::args().nth(2).map_or(1, |s| s.parse().unwrap());
    let opts = McOptions::new(0, count, 2010, Some(threads));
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
        "{count} realizations: {:.1} ms each (integration {:.1} ms), {:.1} realizations/s on {threads} threads, max Newton iterations {iters}",
        wall / count as f64 * 1e3,
        inner / count as f64 * 1e3,
        count as f64 / wall
    );
}
