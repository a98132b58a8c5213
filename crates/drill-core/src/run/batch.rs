//! a batch of [`BATCH`] realizations integrated together by the one time loop, the first
//! Newton iteration of their bit solves lane by lane ([`crate::kernels::lanes::F64x4`]).

use std::sync::atomic::AtomicBool;

use super::setup::{bit_solver, dense_system, output_rows, Run, Start};
use super::time_loop::{Lane, TimeLoop};
use super::{run_with, Record, RunOptions, Simulation};
use crate::bitrock::BitRock;
use crate::error::Result;
use crate::kernels::lanes::F64x4;
use crate::kernels::{self, Kernel};
use crate::modal::{DynamicModel, Structure};
use crate::newmark::SpectralStepper;
use crate::params::Params;
use crate::uncertainty::Germs;

/// the realizations of a batch: one [`F64x4`] lane each.
pub const BATCH: usize = 4;

/// integrates the realizations of `model` with each of `germs` (recording `records`), four
/// at a time in the lanes of one loop when every one of them takes the spectral step and the
/// random law is on in all or in none; one after the other otherwise. either way each
/// realization gives the same bits as [`super::run`] with the same kernel, and a realization
/// that fails does not stop the others.
pub fn run_batch(
    params: &Params,
    model: &DynamicModel,
    germs: &[Germs],
    records: &[Record],
    cancel: Option<&AtomicBool>,
) -> Vec<Result<Simulation>> {
    match kernels::active() {
        Ok(kernel) => run_batch_with(params, model, germs, records, cancel, kernel),
        Err(e) => germs.iter().map(|_| Err(e.clone())).collect(),
    }
}

/// [`run_batch`] with `kernel`.
pub(crate) fn run_batch_with(
    params: &Params,
    model: &DynamicModel,
    germs: &[Germs],
    records: &[Record],
    cancel: Option<&AtomicBool>,
    kernel: Kernel,
) -> Vec<Result<Simulation>> {
    assert_eq!(germs.len(), records.len(), "one record per realization");
    let options = RunOptions {
        kernel: Some(kernel),
        ..RunOptions::default()
    };
    let one_by_one = || {
        germs
            .iter()
            .zip(records)
            .map(|(g, &r)| run_with(params, model, g, r, cancel, options))
            .collect()
    };
    let uniform_law =
        germs.iter().all(|g| g.bit_rock.is_some()) || germs.iter().all(|g| g.bit_rock.is_none());
    if germs.len() != BATCH || !uniform_law {
        return one_by_one();
    }
    let Structure::Modal { omega, rigid, .. } = &model.structure else {
        return one_by_one();
    };
    let dt = params.integration.time_step;
    let rows = output_rows(model);
    let lane = |g: &Germs, record: Record| -> Option<Lane<SpectralStepper>> {
        let law = BitRock::new(&params.bit_rock, g.bit_rock);
        let sys = dense_system(model, omega, *rigid, g, dt).ok()?;
        let s0 = Start::new(model, &sys, &law);
        let run = Run::new(params, model, &rows, record, cancel);
        let stepper = SpectralStepper::new(&sys, &run.drive(), &s0.state, kernel).ok()?;
        let solver = bit_solver(params, model, &sys, law);
        Some(Lane {
            run,
            stepper,
            solver,
            s0,
        })
    };
    let lanes: Option<Vec<Lane<SpectralStepper>>> = germs
        .iter()
        .zip(records)
        .map(|(g, &r)| lane(g, r))
        .collect();
    let Some(lanes) = lanes else {
        return one_by_one();
    };
    let Ok(mut lanes) = <[Lane<SpectralStepper>; BATCH]>::try_from(lanes) else {
        unreachable!("BATCH lanes")
    };
    kernels::dispatch(
        kernel,
        TimeLoop::<SpectralStepper, F64x4, BATCH>::new(&mut lanes),
    )
    .into()
}
