//! the kernels (`kernels`): the portable scalar reference against the detected kernel. each
//! test names its kernel (the process-wide choice is tested in `kernel_choice.rs`, alone in
//! its process).

mod common;

use common::{mc_with, paper, short, strip};
use drill_core::kernels::Kernel;
use drill_core::modal::DynamicModel;
use drill_core::run::{run_with, RunOptions};
use drill_core::uncertainty::draw_germs;
use drill_core::{McOptions, Record};

fn options(kernel: Kernel) -> RunOptions {
    RunOptions {
        kernel: Some(kernel),
        ..RunOptions::default()
    }
}

#[test]
fn the_portable_reference_and_the_detected_kernel_agree_to_round_off() {
    // the AVX2 block loop fuses multiply-adds: not the same bits, the same trajectory.
    let p = short(paper());
    let model = DynamicModel::new(&p, 100.0, 100e3).unwrap();
    let germs = draw_germs(&p, model.n, 2, 2010, 1).unwrap();
    let run = |k: Kernel| {
        run_with(&p, &model, &germs, Record::All, None, options(k))
            .unwrap()
            .metrics
    };
    let (a, b) = (run(Kernel::Portable), run(Kernel::detect()));
    for ((k, x), (_, y)) in a.pairs().iter().zip(b.pairs().iter()) {
        if *k == "wall_time_s" || *k == "newton_iterations_max" || *k == "fatigue_cycles" {
            continue;
        }
        assert!((x - y).abs() <= 1e-8 * y.abs().max(1e-9), "{k}: {x} vs {y}");
    }
}

#[test]
fn within_the_portable_kernel_a_realization_has_the_same_bits_everywhere() {
    // alone or in a batch of four, on one or two threads.
    let p = short(paper());
    let run = |batch: bool, threads: usize| {
        let mut opts = McOptions::new(0, 5, 11, Some(threads));
        opts.batch = batch;
        opts.kernel = Some(Kernel::Portable);
        mc_with(&p, &opts)
            .results
            .into_iter()
            .map(|r| strip(r.unwrap()))
            .collect::<Vec<_>>()
    };
    let reference = run(false, 1);
    assert_eq!(run(true, 1), reference);
    assert_eq!(run(true, 2), reference);
}
