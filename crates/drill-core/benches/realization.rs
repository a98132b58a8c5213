//! criterion benchmarks of one 100 s realization (1e5 steps, one thread) and of the Monte Carlo
//! throughput on 1 and 2 threads. `cargo bench -p drill-core`.

use std::sync::atomic::{AtomicBool, AtomicUsize};
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use drill_core::modal::DynamicModel;
use drill_core::params::{Basis, ModelKind};
use drill_core::run::{run, run_with, RunOptions, StepForm};
use drill_core::uncertainty::Germs;
use drill_core::{run_monte_carlo, McOptions, Params, Record};

/// the paper's 13-mode model, the default reduced model (the two presets), and the full-order
/// model.
fn models() -> Vec<(&'static str, Params)> {
    let paper = Params::preset("paper").unwrap();
    let default = Params::preset("default").unwrap();
    let mut full = paper.clone();
    full.model.kind = ModelKind::Full;
    full.model.basis = Basis::ClampedTop;
    vec![
        ("paper_13_modes", paper),
        ("default_19_modes", default),
        ("full_order_241_dofs", full),
    ]
}

fn realization(c: &mut Criterion) {
    let mut g = c.benchmark_group("realization_100s");
    g.sample_size(10).measurement_time(Duration::from_secs(8));
    for (name, p) in models() {
        let model = DynamicModel::new(&p, 100.0, 100e3).unwrap();
        g.bench_function(name, |b| {
            b.iter(|| run(&p, &model, &Germs::default(), Record::Nothing, None).unwrap())
        });
        if name != "full_order_241_dofs" {
            // the baseline in the same run: the dense `2 n²` step instead of the spectral one.
            g.bench_function(format!("{name}_dense_step"), |b| {
                b.iter(|| {
                    run_with(
                        &p,
                        &model,
                        &Germs::default(),
                        Record::Nothing,
                        None,
                        RunOptions {
                            form: StepForm::Dense,
                            ..RunOptions::default()
                        },
                    )
                    .unwrap()
                })
            });
        }
    }
    g.finish();
}

fn monte_carlo(c: &mut Criterion) {
    let mut g = c.benchmark_group("monte_carlo_paper_13_modes");
    let count = 16;
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    g.throughput(Throughput::Elements(count as u64));
    let p = Params::preset("paper").unwrap();
    // the baseline in the same run: realizations one by one instead of in batches of four.
    for (threads, batch) in [(1usize, true), (2, true), (1, false), (2, false)] {
        let mut opts = McOptions::new(0, count, 2010, Some(threads));
        opts.batch = batch;
        let name = if batch {
            format!("{threads}_threads")
        } else {
            format!("{threads}_threads_one_by_one")
        };
        g.bench_function(name, |b| {
            b.iter(|| {
                run_monte_carlo(
                    &p,
                    100.0,
                    100e3,
                    &opts,
                    &AtomicUsize::new(0),
                    &AtomicBool::new(false),
                )
                .unwrap()
            })
        });
    }
    g.finish();
}

criterion_group!(benches, realization, monte_carlo);
criterion_main!(benches);
