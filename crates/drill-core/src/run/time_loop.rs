//! the one time loop, over a batch of `N` realizations (`N = 1`: one realization; `N = 4` or
//! `8`: side by side, [`super::batch`]).
//!
//! per step: the linear part of the step of every lane (the [`Batch`]: one stepper per lane,
//! or one system stepped in all lanes at once), then the first Newton iteration of the `N` bit
//! solves and its conclusion in one [`Pack`] of `N` lanes, the full solve lane by lane where
//! that iteration does not decide the step, then the correction of the step and the
//! bookkeeping (in lanes too). a batch that knows the bit velocities of a step's linear part
//! before that part ([`Batch::y_lin_ahead`]: the spectral step) solves first and advances
//! after, the same operations in another order (the same bits). the law's divisions and
//! square roots make a step one long chain of dependent operations: `N` independent chains
//! side by side keep the core busy. each lane runs the arithmetic of one realization alone,
//! so a realization gives the same bits in a batch as alone; one that fails stops alone.

use std::marker::PhantomData;
use std::sync::atomic::{AtomicBool, Ordering};

use super::setup::{Run, Start};
use super::Simulation;
use crate::bitrock::{AtGuess, BitSolver, Concluded, FirstIteration};
use crate::error::{DrillError, Result};
use crate::kernels::lanes::{Mask, Pack};
use crate::kernels::{Kernel, Task};
use crate::newmark::Batch;
use crate::response::tracker::Tracker;

/// one realization of a batch: its run, bit solver and start (its linear part is in the
/// [`Batch`]).
pub struct Lane<'a> {
    pub run: Run<'a>,
    pub solver: BitSolver,
    pub s0: Start,
}

/// the time loop of `N` lanes with their linear parts `batch`, the bit solves in the lanes of
/// `R`, as a [`Task`] (compiled for the kernel that runs it).
pub struct TimeLoop<'l, 'a, B, R, const N: usize> {
    lanes: &'l [Lane<'a>; N],
    batch: &'l mut B,
    pack: PhantomData<R>,
}

impl<'l, 'a, B, R, const N: usize> TimeLoop<'l, 'a, B, R, N> {
    pub fn new(lanes: &'l [Lane<'a>; N], batch: &'l mut B) -> Self {
        Self {
            lanes,
            batch,
            pack: PhantomData,
        }
    }
}

impl<B: Batch<R, N>, R: Pack<N>, const N: usize> Task for TimeLoop<'_, '_, B, R, N> {
    type Output = [Result<Simulation>; N];

    #[inline(always)]
    fn run(self, _kernel: Kernel) -> Self::Output {
        time_loop::<B, R, N>(self.lanes, self.batch)
    }
}

/// the displacement norms of the pending checkpoints of the lanes of `live`, from what
/// `batch` kept of them.
#[inline(always)]
fn norms<B: Batch<R, N>, R: Pack<N>, const N: usize>(
    tk: &mut Tracker<'_, R, N>,
    batch: &mut B,
    live: Mask,
) {
    for l in (0..N).filter(|l| (live >> l) & 1 != 0) {
        let count = batch.staged_norms(l, tk.norm_buffers(l));
        tk.add_norms(l, count);
    }
    tk.norms_taken();
}

/// whether the run should stop, checked every 1024 steps.
#[inline(always)]
fn cancelled(step: usize, cancel: Option<&AtomicBool>) -> bool {
    step.is_multiple_of(1024) && cancel.is_some_and(|c| c.load(Ordering::Relaxed))
}

/// the bit solves of the step `step` (to time `t`) of the lanes of `live` from `y_lin`: the
/// first iteration in every lane at once, the full solve lane by lane where it does not
/// decide the step. a lane that does not converge gets its error in `failed` and leaves
/// `live`. returns the end of the step and the iteration counts of the full solves.
#[inline(always)]
fn solve_bits<R: Pack<N>, const N: usize>(
    lanes: &[Lane<'_>; N],
    first: &FirstIteration<R>,
    at_guess: &AtGuess<R>,
    y_lin: [R; 2],
    (step, t): (usize, f64),
    live: &mut Mask,
    failed: &mut [Option<DrillError>; N],
) -> (Concluded<R>, [Option<usize>; N]) {
    let iterate = first.iterate(at_guess, y_lin);
    let mut end = first.conclude(y_lin, at_guess, &iterate);
    let mut full = [None; N];
    let rest = *live & !(end.guess | end.iterate);
    if rest != 0 {
        for l in (0..N).filter(|l| (rest >> l) & 1 != 0) {
            let yl = [y_lin[0].lane(l), y_lin[1].lane(l)];
            match lanes[l].solver.solve_from(yl, at_guess, l) {
                Ok(s) => {
                    end.y[0].set_lane(l, s.y[0]);
                    end.y[1].set_lane(l, s.y[1]);
                    end.forces[0].set_lane(l, s.forces.force);
                    end.forces[1].set_lane(l, s.forces.torque);
                    full[l] = Some(s.iterations);
                }
                Err(message) => {
                    failed[l] = Some(DrillError::NonConvergence {
                        step,
                        time: t,
                        message,
                    });
                    *live &= !(1 << l);
                }
            }
        }
    }
    (end, full)
}

#[inline(always)]
fn time_loop<B: Batch<R, N>, R: Pack<N>, const N: usize>(
    lanes: &[Lane<'_>; N],
    batch: &mut B,
) -> [Result<Simulation>; N] {
    let run = lanes[0].run;
    let first = FirstIteration::<R>::of(std::array::from_fn(|l| &lanes[l].solver));
    let mut tk = Tracker::<R, N>::new(
        std::array::from_fn(|l| &lanes[l].run),
        std::array::from_fn(|l| &lanes[l].s0),
    );
    // the first iteration of the current step, prepared during the previous one.
    let mut at_guess = first.at_guess(tk.y());
    // the error of each realization that stopped (`None` while it runs), and those running.
    let mut failed: [Option<DrillError>; N] = std::array::from_fn(|_| None);
    let mut live: Mask = R::ALL;
    let (steps, dt) = (tk.steps(), run.dt);
    for step in 1..=steps {
        let t = step as f64 * dt;
        tk.begin();
        // the guesses of the next step are known before this step's solve.
        let guesses = tk.next_guess();
        // a batch that knows the step's `y_lin` before its linear part (the spectral step)
        // solves first, then prepares the next step's first iteration, then advances (the
        // linear part does not need this step's forces): the latency of the law's divisions
        // and square roots overlaps the block loop's loads and multiply-adds instead of
        // following them.
        let ahead = batch.y_lin_ahead(t);
        let running = live;
        let y_lin = match ahead {
            Some(y_lin) => y_lin,
            None => {
                batch.advance(t, live);
                batch.y_lin()
            }
        };
        let (end, full) = solve_bits(
            lanes,
            &first,
            &at_guess,
            y_lin,
            (step, t),
            &mut live,
            &mut failed,
        );
        let next_at_guess = if ahead.is_some() {
            let next = first.at_guess(guesses);
            batch.advance(t, running);
            Some(next)
        } else {
            None
        };
        tk.solved(end.y, end.forces, end.iterate & live, &full);
        batch.correct(end.forces, live, tk.checkpoint(step));
        let out = batch.outputs();
        // (a loop here, not a closure given to `end`: a closure that is not inlined is
        // compiled for the baseline instruction set, not the kernel's.)
        let mut finite: Mask = 0;
        if tk.checks_state() {
            for l in (0..N).filter(|l| (live >> l) & 1 != 0) {
                finite |= (batch.is_finite(l) as Mask) << l;
            }
        }
        live &= !tk.end(step, t, out, live, finite, &mut failed);
        if tk.norms_due(step == steps) {
            norms(&mut tk, batch, live);
        }
        // the next step's first iteration: it does not depend on this step's solve.
        at_guess = match next_at_guess {
            Some(next) => next,
            None => first.at_guess(guesses),
        };
        if live == 0 {
            break;
        }
        if cancelled(step, run.cancel) {
            for f in failed.iter_mut().filter(|f| f.is_none()) {
                *f = Some(DrillError::Cancelled);
            }
            break;
        }
    }
    // each realization's share of the batch's time.
    let wall = run.clock.elapsed().as_secs_f64() / N as f64;
    tk.finish(wall, failed)
}
