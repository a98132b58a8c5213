//! the one time loop, over a batch of `N` realizations (`N = 1`: one realization; `N = 4`:
//! four side by side, [`super::batch`]).
//!
//! per step, realization by realization: the linear part of the step (the stepper), then the
//! first Newton iteration of the `N` bit solves lane by lane in one [`Pack`] of `N` lanes,
//! then realization by realization the end of the bit solve, the correction of the step and
//! the bookkeeping. the law's divisions and square roots make a step one long chain of
//! dependent operations: `N` independent chains side by side keep the core busy. each lane
//! runs the arithmetic of one realization alone, so a realization gives the same bits in a
//! batch as alone; one that fails stops alone.

use std::marker::PhantomData;
use std::sync::atomic::{AtomicBool, Ordering};

use super::setup::{Run, Start};
use super::Simulation;
use crate::bitrock::{BitSolver, FirstIteration};
use crate::error::{DrillError, Result};
use crate::kernels::lanes::Pack;
use crate::kernels::{Kernel, Task};
use crate::newmark::Stepper;
use crate::response::tracker::Tracker;

/// one realization of a batch: its run, stepper, bit solver and start.
pub struct Lane<'a, S> {
    pub run: Run<'a>,
    pub stepper: S,
    pub solver: BitSolver,
    pub s0: Start,
}

/// the time loop of `N` lanes, the bit solves in the lanes of `R`, as a [`Task`] (compiled for
/// the kernel that runs it).
pub struct TimeLoop<'l, 'a, S, R, const N: usize> {
    lanes: &'l mut [Lane<'a, S>; N],
    pack: PhantomData<R>,
}

impl<'l, 'a, S, R, const N: usize> TimeLoop<'l, 'a, S, R, N> {
    pub fn new(lanes: &'l mut [Lane<'a, S>; N]) -> Self {
        Self {
            lanes,
            pack: PhantomData,
        }
    }
}

impl<S: Stepper, R: Pack<N>, const N: usize> Task for TimeLoop<'_, '_, S, R, N> {
    type Output = [Result<Simulation>; N];

    #[inline(always)]
    fn run(self, _kernel: Kernel) -> Self::Output {
        time_loop::<S, R, N>(self.lanes)
    }
}

/// `[y_0, y_1]` of `N` lanes as two packs.
#[inline(always)]
fn pack2<R: Pack<N>, const N: usize>(y: [[f64; 2]; N]) -> [R; 2] {
    [
        R::pack(std::array::from_fn(|l| y[l][0])),
        R::pack(std::array::from_fn(|l| y[l][1])),
    ]
}

/// whether the run should stop, checked every 1024 steps.
#[inline(always)]
fn cancelled(step: usize, cancel: Option<&AtomicBool>) -> bool {
    step % 1024 == 0 && cancel.is_some_and(|c| c.load(Ordering::Relaxed))
}

#[inline(always)]
fn time_loop<S: Stepper, R: Pack<N>, const N: usize>(
    lanes: &mut [Lane<'_, S>; N],
) -> [Result<Simulation>; N] {
    let run = lanes[0].run;
    let first = FirstIteration::<R>::of(std::array::from_fn(|l| &lanes[l].solver));
    let mut tks: [Tracker; N] = std::array::from_fn(|l| Tracker::new(&lanes[l].run, &lanes[l].s0));
    // the first iteration of the current step, prepared during the previous one.
    let mut at_guess = first.at_guess(pack2(std::array::from_fn(|l| tks[l].y())));
    // the error of each realization that stopped (`None` while it runs).
    let mut failed: [Option<DrillError>; N] = std::array::from_fn(|_| None);
    let (steps, dt) = (tks[0].steps(), run.dt);
    for step in 1..=steps {
        let t = step as f64 * dt;
        let mut y_lin = [[0.0; 2]; N];
        for l in 0..N {
            if failed[l].is_none() {
                tks[l].begin();
                lanes[l].stepper.advance(t);
                y_lin[l] = lanes[l].stepper.y_lin();
            }
        }
        // the guesses of the next step are known before this step's solve.
        let guesses = std::array::from_fn(|l| tks[l].next_guess());
        let iterate = first.iterate(&at_guess, pack2(y_lin));
        let mut running = false;
        for l in 0..N {
            if failed[l].is_some() {
                continue;
            }
            let (lane, tk) = (&mut lanes[l], &mut tks[l]);
            let s = match lane.solver.conclude(y_lin[l], &at_guess, &iterate, l) {
                Ok(s) => s,
                Err(message) => {
                    failed[l] = Some(DrillError::NonConvergence {
                        step,
                        time: t,
                        message,
                    });
                    continue;
                }
            };
            tk.solved(&s);
            let q = tk.wants_q(step);
            lane.stepper.correct(s.forces.force, s.forces.torque, q);
            let st = &lane.stepper;
            if let Err(e) = tk.end(step, t, st.outputs(), || st.is_finite()) {
                failed[l] = Some(e);
                continue;
            }
            running = true;
        }
        // the next step's first iteration: it does not depend on this step's solve.
        at_guess = first.at_guess(pack2(guesses));
        if !running {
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
    let mut tks = tks.map(Some);
    std::array::from_fn(|l| {
        let tk = tks[l].take().expect("one finish per lane");
        match failed[l].take() {
            Some(e) => Err(e),
            None => tk.finish(wall),
        }
    })
}
