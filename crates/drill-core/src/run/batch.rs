//! batches of realizations integrated together by the one time loop: eight, four or two
//! lanes of a [`crate::kernels::lanes::Lanes`] pack, each lane one realization with its own
//! spectral stepper ([`crate::newmark::SpectralBatch`]), or, for the full-order model, one
//! tridiagonal system stepped in every lane ([`crate::newmark::TriBatch`]).
//!
//! a batch shares its vector instructions (the bit-rock law, the Newton iteration) across
//! its lanes, but every step reads the block coefficients of all its realizations: the
//! widest batch of a model ([`widest`]) keeps these in the L1 data cache.

use std::marker::PhantomData;
use std::sync::atomic::AtomicBool;

use super::setup::{bit_solver, dense_system, mean_map, output_rows, tri_system, Run, Start};
use super::time_loop::{Lane, TimeLoop};
use super::{run_with, Record, RunOptions, Simulation, StepForm};
use crate::bitrock::BitRock;
use crate::error::Result;
use crate::kernels::blocks::{Blocks, LANES};
use crate::kernels::lanes::{Lanes, Pack};
use crate::kernels::{self, Kernel, Task};
use crate::modal::{DynamicModel, Structure};
use crate::newmark::{SpectralBatch, SpectralStepper, TriBatch};
use crate::params::Params;
use crate::uncertainty::Germs;

/// the realizations of a batch of four: one lane each (a batch of eight with
/// [`Kernel::batch`]).
pub const BATCH: usize = 4;

/// the block coefficients a batch may keep in the L1 data cache: 28 KiB (the AVX2 machine
/// has 32 KiB, the AVX-512 ones 48). with [`coefficient_bytes`], it keeps what was measured
/// fastest:
/// - on the AVX-512 machines (CPU time per realization, one thread): 30 + 60 modes, 41 ms
///   with one lane against 47 ms with eight (whose 135 KB come from L2 at every step); 19
///   modes, 4 lanes 8 % faster than 8 (8 × 3.7 KB); 13 modes, 8 lanes fastest (8 × 2.6 KB);
/// - on the AVX2 machine, with compact pairs (`ab.py`, 30 + 60 modes, one lane against two,
///   2 × 14.1 KB; the same bits): two lanes 1.040 times faster (6 rounds of 16, 5 faster).
///   before compact pairs (2 × 16.9 KB), two lanes were 0.98 times as fast.
pub const L1_BUDGET: usize = 28 * 1024;

/// the bytes of block coefficients a step of one realization reads, at most: its chunks'
/// [`Blocks`], less the four lines (of 64 bytes) that a chunk of compact pairs does not read
/// ([`crate::kernels::blocks`]). all chunks but the last are taken as compact: at 30 + 60
/// modes 11 of 12 are (tested), and a realization whose form has fewer compact pairs reads
/// a few lines more.
pub fn coefficient_bytes(model: &DynamicModel) -> usize {
    const COMPACT_SAVES: usize = 4 * 64;
    let chunks = model.n.div_ceil(LANES);
    chunks * std::mem::size_of::<Blocks>() - chunks.saturating_sub(1) * COMPACT_SAVES
}

/// the widest batch of `model` with `kernel`: [`Kernel::batch`], halved while the block
/// coefficients of its realizations ([`coefficient_bytes`]) exceed [`L1_BUDGET`]. the
/// full-order model's lanes share one system and its tridiagonal solves keep few lane
/// values live: eight with either vector kernel (with AVX2, in two registers: 58.6 against
/// 77.9 ms per realization with four, one thread, medians of five interleaved rounds), four
/// with the portable one.
pub fn widest(kernel: Kernel, model: &DynamicModel) -> usize {
    let Structure::Modal { .. } = model.structure else {
        return match kernel {
            Kernel::Portable => kernel.batch(),
            Kernel::Avx2 | Kernel::Avx512 => 8,
        };
    };
    let mut lanes = kernel.batch();
    let each = coefficient_bytes(model);
    while lanes > 1 && lanes * each > L1_BUDGET {
        lanes /= 2;
    }
    lanes
}

/// the batch width for `count` realizations on `threads` threads: `widest`, halved while
/// the batches are fewer than the threads (eight realizations of the full-order model on two
/// threads run as two batches of four, not one of eight on one thread). the bits of a
/// realization never depend on its batch.
pub fn width_for(widest: usize, count: usize, threads: usize) -> usize {
    let mut lanes = widest.max(1);
    while lanes > 1 && count.div_ceil(lanes) < threads {
        lanes /= 2;
    }
    lanes
}

/// the lanes of the next group of a batch of `rest` runs at most `widest` wide: eight, four,
/// two or one.
pub(crate) fn next_group(rest: usize, widest: usize) -> usize {
    if rest >= 8 && widest >= 8 {
        8
    } else if rest >= BATCH && widest >= BATCH {
        BATCH
    } else if rest >= 2 && widest >= 2 {
        2
    } else {
        1
    }
}

/// integrates the realizations of `model` with each of `germs` (recording `records`), in
/// groups of [`widest`] (then four, two) in the lanes of one loop when every one of them
/// takes the spectral step and the random law is on in all or in none of a group; one after
/// the other otherwise. either way each realization gives the same bits as [`super::run`]
/// with the same kernel, and a realization that fails does not stop the others.
pub fn run_batch(
    params: &Params,
    model: &DynamicModel,
    germs: &[Germs],
    records: &[Record],
    cancel: Option<&AtomicBool>,
) -> Vec<Result<Simulation>> {
    let options = RunOptions::default();
    run_batch_with(params, model, germs, records, cancel, options, None)
}

/// [`run_batch`] with `options` (its kernel, and whether the runs take the displacement
/// norm; its step form is not read: a batch takes the spectral step), in groups of at most
/// `lanes` (`None`: [`widest`]).
pub(crate) fn run_batch_with(
    params: &Params,
    model: &DynamicModel,
    germs: &[Germs],
    records: &[Record],
    cancel: Option<&AtomicBool>,
    options: RunOptions,
    lanes: Option<usize>,
) -> Vec<Result<Simulation>> {
    assert_eq!(germs.len(), records.len(), "one record per realization");
    let kernel = match options.kernel() {
        Ok(kernel) => kernel,
        Err(e) => return germs.iter().map(|_| Err(e.clone())).collect(),
    };
    let norm = options.displacement_norm;
    let widest = lanes.unwrap_or_else(|| widest(kernel, model));
    let mut out = Vec::with_capacity(germs.len());
    let mut i = 0;
    while i < germs.len() {
        let n = next_group(germs.len() - i, widest);
        let (g, r) = (&germs[i..i + n], &records[i..i + n]);
        let together = match n {
            8 => group::<Lanes<8>, 8>(params, model, (g, r, norm), cancel, kernel).map(Vec::from),
            BATCH => group::<Lanes<BATCH>, BATCH>(params, model, (g, r, norm), cancel, kernel)
                .map(Vec::from),
            2 => group::<Lanes<2>, 2>(params, model, (g, r, norm), cancel, kernel).map(Vec::from),
            _ => None,
        };
        out.extend(together.unwrap_or_else(|| {
            let options = RunOptions {
                kernel: Some(kernel),
                form: StepForm::Auto,
                ..options
            };
            g.iter()
                .zip(r)
                .map(|(g, &r)| run_with(params, model, g, r, cancel, options))
                .collect()
        }));
        i += n;
    }
    out
}

/// the `N` realizations of `germs` (recording `records`, with the displacement norm when
/// `norm`) in the lanes of one loop, or `None` when they cannot run together (a dense step, a
/// law random in some only, structural germs on the full-order model).
fn group<R: Pack<N>, const N: usize>(
    params: &Params,
    model: &DynamicModel,
    (germs, records, norm): (&[Germs], &[Record], bool),
    cancel: Option<&AtomicBool>,
    kernel: Kernel,
) -> Option<[Result<Simulation>; N]> {
    kernels::dispatch(
        kernel,
        Group::<R, N> {
            params,
            model,
            germs,
            records,
            norm,
            cancel,
            pack: PhantomData,
        },
    )
}

/// [`group`] as a [`Task`]: the setup of the lanes (the step maps, their block forms) is
/// compiled for the kernel too.
struct Group<'g, R, const N: usize> {
    params: &'g Params,
    model: &'g DynamicModel,
    germs: &'g [Germs],
    records: &'g [Record],
    norm: bool,
    cancel: Option<&'g AtomicBool>,
    pack: PhantomData<R>,
}

impl<R: Pack<N>, const N: usize> Task for Group<'_, R, N> {
    type Output = Option<[Result<Simulation>; N]>;

    #[inline(always)]
    fn run(self, kernel: Kernel) -> Self::Output {
        let Self {
            params,
            model,
            germs,
            records,
            norm,
            cancel,
            ..
        } = self;
        group_in::<R, N>(params, model, (germs, records, norm), cancel, kernel)
    }
}

#[inline(always)]
fn group_in<R: Pack<N>, const N: usize>(
    params: &Params,
    model: &DynamicModel,
    (germs, records, norm): (&[Germs], &[Record], bool),
    cancel: Option<&AtomicBool>,
    kernel: Kernel,
) -> Option<[Result<Simulation>; N]> {
    let uniform_law =
        germs.iter().all(|g| g.bit_rock.is_some()) || germs.iter().all(|g| g.bit_rock.is_none());
    if !uniform_law {
        return None;
    }
    let dt = params.integration.time_step;
    let rows = output_rows(model);
    let Structure::Modal { omega, rigid, .. } = &model.structure else {
        // the full-order model: one system for every lane (the structural germs need a
        // reduced model), the lanes differ by their bit-rock law.
        let sys = tri_system(model, &germs[0], dt).ok()?;
        let lanes: Vec<Lane> = germs
            .iter()
            .zip(records)
            .map(|(g, &record)| {
                let law = BitRock::new(&params.bit_rock, g.bit_rock);
                let s0 = Start::new(model, &sys, &law);
                let run =
                    Run::new(params, model, &rows, record, cancel).with_displacement_norm(norm);
                let solver = bit_solver(params, model, &sys, law);
                Lane { run, solver, s0 }
            })
            .collect();
        let lanes: [Lane; N] = lanes.try_into().ok()?;
        let drives: [_; N] = std::array::from_fn(|l| lanes[l].run.drive());
        let mut batch = TriBatch::<R, N>::new(
            &sys,
            std::array::from_fn(|l| &drives[l]),
            [&model.load[..]; N],
            std::array::from_fn(|l| &lanes[l].s0.state),
        );
        return Some(TimeLoop::<_, R, N>::new(&lanes, &mut batch).run(kernel));
    };
    let lane = |g: &Germs, record: Record| -> Option<(Lane, SpectralStepper)> {
        let law = BitRock::new(&params.bit_rock, g.bit_rock);
        let sys = dense_system(model, omega, *rigid, g, dt).ok()?;
        let s0 = Start::new(model, &sys, &law);
        let run = Run::new(params, model, &rows, record, cancel).with_displacement_norm(norm);
        let drive = run.drive();
        let near = mean_map(model, omega, *rigid, &drive);
        let stepper = SpectralStepper::near(&sys, &drive, &s0.state, kernel, near).ok()?;
        let solver = bit_solver(params, model, &sys, law);
        Some((Lane { run, solver, s0 }, stepper))
    };
    let built: Vec<(Lane, SpectralStepper)> = germs
        .iter()
        .zip(records)
        .map(|(g, &r)| lane(g, r))
        .collect::<Option<_>>()?;
    let (lanes, steppers): (Vec<Lane>, Vec<SpectralStepper>) = built.into_iter().unzip();
    let lanes: [Lane; N] = lanes.try_into().ok()?;
    let mut batch = SpectralBatch::<R, N>::new(steppers.try_into().ok()?);
    Some(TimeLoop::<_, R, N>::new(&lanes, &mut batch).run(kernel))
}
