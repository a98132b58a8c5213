//! helpers shared by the integration tests: the presets' models and comparisons.
#![allow(dead_code)]

use std::sync::atomic::{AtomicBool, AtomicUsize};

use drill_core::params::{Basis, ModelKind};
use drill_core::{run_monte_carlo, McOptions, McOutput, Metrics, Params};

/// the paper's 13-mode model (the `paper` preset).
pub fn paper() -> Params {
    Params::preset("paper").unwrap()
}

/// the project's 19-mode model (the `default` preset).
pub fn default() -> Params {
    Params::preset("default").unwrap()
}

/// the full-order model of the `paper` data in `basis`.
pub fn full(basis: Basis) -> Params {
    let mut p = paper();
    p.model.kind = ModelKind::Full;
    p.model.basis = basis;
    p
}

/// `p` on a 20 s run, window (10, 20) s.
pub fn short(mut p: Params) -> Params {
    p.integration.duration = 20.0;
    p.integration.window_start = 10.0;
    p.integration.window_end = 20.0;
    p
}

/// asserts `|got - expected| <= tol |expected|`.
pub fn within(name: &str, got: f64, expected: f64, tol: f64) {
    let rel = (got - expected).abs() / expected.abs();
    assert!(
        rel <= tol,
        "{name}: {got} vs {expected} (relative error {rel:.2e} > {tol})"
    );
}

/// the Monte Carlo with `opts` at 100 RPM / 100 kN.
pub fn mc_with(p: &Params, opts: &McOptions) -> McOutput {
    run_monte_carlo(
        p,
        100.0,
        100e3,
        opts,
        &AtomicUsize::new(0),
        &AtomicBool::new(false),
    )
    .unwrap()
}

/// the metrics of realizations `0 .. count` of `seed` on `threads` threads.
pub fn mc(p: &Params, seed: u64, threads: usize, count: usize) -> Vec<Metrics> {
    let out = mc_with(p, &McOptions::new(0, count, seed, Some(threads)));
    out.results.into_iter().map(|r| r.unwrap()).collect()
}

/// the metrics without the wall time (which differs between runs).
pub fn strip(mut m: Metrics) -> Metrics {
    m.wall_time_s = 0.0;
    m
}
