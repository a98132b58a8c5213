//! the deterministic runs of the full-order model at several top speeds and one weight on
//! bit, side by side in the lanes of one loop ([`TriBatch`]).
//!
//! the string, the weight on bit and the time step fix the tridiagonal step (`M`, `C`,
//! `K + K_g(f_c)`), so the speeds share it; each lane has its own drive (`Ω`) and its own
//! load (which holds `Ω` in the clamped-top basis). every lane runs the arithmetic of the
//! run alone ([`super::simulate`]), so each speed gives the bits of its own run.

use std::marker::PhantomData;
use std::sync::Arc;

use super::batch::next_group;
use super::cache::{self, Entry, MeanStep};
use super::setup::{bit_solver, Run, Start};
use super::time_loop::{Lane, TimeLoop};
use super::{simulate, widest, Record, Simulation};
use crate::bitrock::BitRock;
use crate::error::Result;
use crate::kernels::lanes::{Lanes, Pack};
use crate::kernels::{self, Kernel, Task};
use crate::modal::Structure;
use crate::newmark::{TriBatch, TriSystem};
use crate::params::Params;

/// the deterministic run at each of `rpms` (rev/min) with `f_c = wob` (N): the results of
/// [`simulate`] at each speed, in order, with the same bits. the full-order model runs its
/// speeds in groups of up to eight lanes of one loop (with AVX2, eight speeds in about half
/// the time per speed of a run alone: 60 against 125 ms); a reduced model, or speeds whose
/// steps differ, run one after the other. a speed that fails does not stop the others.
pub fn simulate_speeds(
    params: &Params,
    rpms: &[f64],
    wob: f64,
    record: Record,
) -> Vec<Result<Simulation>> {
    let alone = |rpms: &[f64]| -> Vec<Result<Simulation>> {
        rpms.iter()
            .map(|&rpm| simulate(params, rpm, wob, record))
            .collect()
    };
    let Some(&first) = rpms.first() else {
        return Vec::new();
    };
    let Ok(kernel) = kernels::active() else {
        return alone(rpms);
    };
    let Ok(entry) = cache::entry(params, first, wob, kernel) else {
        return alone(rpms);
    };
    if !matches!(entry.model.structure, Structure::Full { .. }) {
        return alone(rpms);
    }
    let widest = widest(kernel, &entry.model);
    let mut out = Vec::with_capacity(rpms.len());
    let mut i = 0;
    while i < rpms.len() {
        let n = next_group(rpms.len() - i, widest);
        let chunk = &rpms[i..i + n];
        let together = match n {
            8 => group::<Lanes<8>, 8>(params, chunk, wob, record, kernel).map(Vec::from),
            4 => group::<Lanes<4>, 4>(params, chunk, wob, record, kernel).map(Vec::from),
            2 => group::<Lanes<2>, 2>(params, chunk, wob, record, kernel).map(Vec::from),
            _ => None,
        };
        out.extend(together.unwrap_or_else(|| alone(chunk)));
        i += n;
    }
    out
}

/// the runs at the `N` speeds of `rpms` in the lanes of one loop, or `None` when they cannot
/// run together (a model or step that cannot be built: each run alone then reports it; steps
/// that differ).
fn group<R: Pack<N>, const N: usize>(
    params: &Params,
    rpms: &[f64],
    wob: f64,
    record: Record,
    kernel: Kernel,
) -> Option<[Result<Simulation>; N]> {
    let entries: Vec<Arc<Entry>> = rpms
        .iter()
        .map(|&rpm| cache::entry(params, rpm, wob, kernel).ok())
        .collect::<Option<_>>()?;
    let means: Vec<(&TriSystem, &Start)> = entries
        .iter()
        .map(|e| match e.mean(params, kernel).ok()? {
            MeanStep::Full { sys, start } => Some((sys, start)),
            MeanStep::Reduced { .. } => None,
        })
        .collect::<Option<_>>()?;
    let sys = means[0].0;
    if means.iter().any(|(s, _)| !s.same_step(sys))
        || entries.iter().any(|e| e.rows != entries[0].rows)
    {
        return None;
    }
    let entries: &[Arc<Entry>; N] = entries.as_slice().try_into().ok()?;
    let starts: [&Start; N] = std::array::from_fn(|l| means[l].1);
    kernels::dispatch(
        kernel,
        Speeds::<R, N> {
            params,
            sys,
            entries,
            starts,
            record,
            pack: PhantomData,
        },
    )
}

/// [`group`]'s time loop as a [`Task`] (compiled for the kernel that runs it).
struct Speeds<'s, R, const N: usize> {
    params: &'s Params,
    sys: &'s TriSystem,
    entries: &'s [Arc<Entry>; N],
    starts: [&'s Start; N],
    record: Record,
    pack: PhantomData<R>,
}

impl<R: Pack<N>, const N: usize> Task for Speeds<'_, R, N> {
    type Output = Option<[Result<Simulation>; N]>;

    #[inline(always)]
    fn run(self, kernel: Kernel) -> Self::Output {
        let Self {
            params,
            sys,
            entries,
            starts,
            record,
            ..
        } = self;
        let law = BitRock::new(&params.bit_rock, None);
        let lanes: [Lane; N] = std::array::from_fn(|l| {
            let e = &entries[l];
            Lane {
                run: Run::new(params, &e.model, &e.rows, record, None),
                solver: bit_solver(params, &e.model, sys, law),
                s0: starts[l].clone(),
            }
        });
        let drives: [_; N] = std::array::from_fn(|l| lanes[l].run.drive());
        let mut batch = TriBatch::<R, N>::new(
            sys,
            std::array::from_fn(|l| &drives[l]),
            std::array::from_fn(|l| &entries[l].model.load[..]),
            std::array::from_fn(|l| &lanes[l].s0.state),
        );
        Some(TimeLoop::<_, R, N>::new(&lanes, &mut batch).run(kernel))
    }
}
