//! the step-to-step bookkeeping of a batch of `N` realizations besides their steppers: the
//! bit velocities and forces, the history of the Newton guesses, the window's samples
//! ([`super::metrics::Window`]) and the decimated histories. what every step does is computed
//! for the `N` lanes at once in a [`Pack`] (the same arithmetic in each lane as for one
//! realization alone); what only some steps do (the displacement norm, the histories) lane by
//! lane.

use super::metrics::{Metrics, Window};
use super::stress::{stress_constants, von_mises_of};
use super::{History, Record, Simulation};
use crate::error::{DrillError, Result};
use crate::kernels::lanes::{Mask, Pack, Real};
use crate::modal::DynamicModel;
use crate::newmark::{NormBuffers, Schedule, STAGED};
use crate::params::Params;
use crate::run::{Run, Start};

/// the bookkeeping of `N` realizations that share their run settings (see the module doc).
pub struct Tracker<'a, R, const N: usize> {
    params: &'a Params,
    models: [&'a DynamicModel; N],
    record: Record,
    dt: f64,
    steps: usize,
    schedule: Schedule,
    /// `[r_0, E, G, k_f]` of the von Mises stress.
    stress: [f64; 4],
    /// the static strain of each lane's model.
    static_strain: R,
    /// `step % every` of the current step.
    phase: usize,
    y: [R; 2],
    f: [R; 2],
    /// `y_{n-1}, .., y_{n-4}` at the start of step `n`.
    past: [[R; 2]; 4],
    /// the times of the window's checkpoints whose displacement norm is pending (their
    /// `q_{n+1}` kept by the batch, see [`Tracker::checkpoint`]), and the buffers they are
    /// read into.
    pending: Vec<f64>,
    q: Vec<f64>,
    norms: [f64; STAGED],
    hist: [History; N],
    /// the window's samples of each lane; its extremes, sums and counts below, in lanes.
    stress_samples: [Vec<f64>; N],
    w_min: R,
    w_max: R,
    sum_force: R,
    bounce: R,
    stick: R,
    u_t0: R,
    u_t1: R,
    norm_integral: [f64; N],
    norm_prev: [Option<f64>; N],
    /// the largest Newton iteration count of the full solves, and the lanes that took one
    /// iteration (the iterate) at least once.
    newton_max: [usize; N],
    iterated: Mask,
    scratch: Vec<f64>,
}

/// `[a_0, a_1]` of `N` lanes as two packs.
#[inline(always)]
pub fn pack2<R: Pack<N>, const N: usize>(y: [[f64; 2]; N]) -> [R; 2] {
    [
        R::pack(std::array::from_fn(|l| y[l][0])),
        R::pack(std::array::from_fn(|l| y[l][1])),
    ]
}

impl<'a, R: Pack<N>, const N: usize> Tracker<'a, R, N> {
    /// the bookkeeping of the lanes `runs` (the same settings, each with its model) from their
    /// starts `s0` (recorded at `t = 0` when asked).
    pub fn new(runs: [&Run<'a>; N], s0: [&Start; N]) -> Self {
        let run = runs[0];
        let params = run.params;
        let models = std::array::from_fn(|l| runs[l].model);
        let schedule = run.schedule;
        let (i0, i1) = (schedule.first, schedule.last);
        let y = pack2(std::array::from_fn(|l| s0[l].y));
        let mut tk = Self {
            params,
            models,
            record: run.record,
            dt: run.dt,
            steps: run.steps,
            schedule,
            stress: stress_constants(params),
            static_strain: R::pack(std::array::from_fn(|l| models[l].static_strain)),
            phase: 0,
            y,
            f: pack2(std::array::from_fn(|l| s0[l].forces)),
            past: [y; 4],
            pending: Vec::with_capacity(STAGED),
            q: Vec::new(),
            norms: [0.0; STAGED],
            hist: std::array::from_fn(|_| History::default()),
            stress_samples: std::array::from_fn(|_| Vec::with_capacity(i1 - i0 + 1)),
            w_min: R::splat(f64::INFINITY),
            w_max: R::splat(f64::NEG_INFINITY),
            sum_force: R::splat(0.0),
            bounce: R::splat(0.0),
            stick: R::splat(0.0),
            u_t0: R::splat(0.0),
            u_t1: R::splat(0.0),
            norm_integral: [0.0; N],
            norm_prev: [None; N],
            newton_max: [0; N],
            iterated: 0,
            scratch: Vec::new(),
        };
        let out0: [[f64; 3]; N] = std::array::from_fn(|l| {
            let (rows, q0) = (runs[l].rows, &s0[l].state.q);
            [rows.bit_u.dot(q0), rows.strain.dot(q0), rows.twist.dot(q0)]
        });
        let out0: [R; 3] = std::array::from_fn(|k| R::pack(std::array::from_fn(|l| out0[l][k])));
        if tk.record != Record::Nothing {
            for l in 0..N {
                tk.push(l, 0.0, out0);
            }
        }
        if i0 == 0 {
            tk.sample(0, out0);
        }
        tk
    }

    /// the number of steps of the run.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// the bit velocities of the last step.
    pub fn y(&self) -> [R; 2] {
        self.y
    }

    /// the von Mises stress (Pa) of the outputs `[bit_u · q, u' (dynamic), θ']`.
    #[inline(always)]
    fn stress(&self, out: [R; 3]) -> R {
        von_mises_of(self.static_strain + out[1], out[2], self.stress)
    }

    /// the decimated histories of lane `l` at `t`.
    fn push(&mut self, l: usize, t: f64, out: [R; 3]) {
        let (y, f) = (self.y, self.f);
        let bit_u = self.models[l].static_bit_displacement + out[0].lane(l);
        let sigma = self.stress(out).lane(l);
        let h = &mut self.hist[l];
        h.time.push(t);
        h.bit_speed.push(y[1].lane(l));
        if self.record == Record::All {
            h.bit_displacement.push(bit_u);
            h.rate_of_penetration.push(y[0].lane(l));
            h.weight_on_bit.push(f[0].lane(l));
            h.torque_on_bit.push(f[1].lane(l));
            h.von_mises_stress.push(sigma);
        }
    }

    /// the window's samples at step `i`.
    #[inline(always)]
    fn sample(&mut self, i: usize, out: [R; 3]) {
        let (y, ff) = (self.y, self.f[0]);
        let sigma = self.stress(out);
        for (l, s) in self.stress_samples.iter_mut().enumerate() {
            s.push(sigma.lane(l));
        }
        self.w_min = Real::min(self.w_min, y[1]);
        self.w_max = Real::max(self.w_max, y[1]);
        self.sum_force = self.sum_force + ff;
        let (zero, one) = (R::splat(0.0), R::splat(1.0));
        let bounce = y[0].lt(zero) | zero.lt(ff);
        self.bounce = self.bounce + R::select(bounce, one, zero);
        let stick = y[1].abs().lt(R::splat(0.1));
        self.stick = self.stick + R::select(stick, one, zero);
        if i == self.schedule.first {
            self.u_t0 = out[0];
        }
        if i == self.schedule.last {
            self.u_t1 = out[0];
        }
    }

    /// starts `step`.
    #[inline(always)]
    pub fn begin(&mut self) {
        // `phase = step % every`, kept by a counter (no integer division in the loop).
        self.phase += 1;
        if self.phase == self.schedule.every {
            self.phase = 0;
        }
    }

    /// the Newton guess of the step after this one: the cubic through `y_{n-1}, .., y_{n-4}`
    /// extrapolated to `t_{n+1}` (an O(Δt⁴) guess, so one iteration converges in almost
    /// every step). it does not depend on this step's solve, so the law, its jacobian and the
    /// Newton matrix there are computed while this step runs.
    #[inline(always)]
    pub fn next_guess(&self) -> [R; 2] {
        let p = &self.past;
        let c = R::splat;
        let cubic =
            |k: usize| c(10.0) * p[0][k] - c(20.0) * p[1][k] + c(15.0) * p[2][k] - c(4.0) * p[3][k];
        [cubic(0), cubic(1)]
    }

    /// records the bit solves of this step: `y` and the forces in every lane, the lanes that
    /// took the iterate, and `full[l]` the iteration count of lane `l` where it took the full
    /// solve.
    #[inline(always)]
    pub fn solved(&mut self, y: [R; 2], f: [R; 2], iterate: Mask, full: &[Option<usize>; N]) {
        self.iterated |= iterate;
        for (m, it) in self.newton_max.iter_mut().zip(full) {
            if let Some(it) = it {
                *m = (*m).max(*it);
            }
        }
        self.past = [y, self.past[0], self.past[1], self.past[2]];
        self.y = y;
        self.f = f;
    }

    /// whether [`Tracker::end`] of this step reads which states are finite (a checkpoint).
    #[inline(always)]
    pub fn checks_state(&self) -> bool {
        self.phase == 0
    }

    /// whether the batch should keep `q_{n+1}` of `step` (the displacement norm, on the
    /// window's checkpoints).
    #[inline(always)]
    pub fn checkpoint(&self, step: usize) -> bool {
        let s = &self.schedule;
        s.norm && self.phase == 0 && step >= s.first && step <= s.last
    }

    /// whether the norms of the checkpoints kept so far should be taken now: [`STAGED`] of
    /// them, or (`last`) the run ends with some.
    #[inline(always)]
    pub fn norms_due(&self, last: bool) -> bool {
        self.pending.len() == STAGED || (last && !self.pending.is_empty())
    }

    /// what [`crate::newmark::Batch::staged_norms`] takes for lane `l`: its model, the times
    /// of the pending checkpoints, working memory and the buffer of their norms.
    #[inline(always)]
    pub fn norm_buffers(&mut self, l: usize) -> NormBuffers<'_> {
        NormBuffers {
            model: self.models[l],
            ts: &self.pending,
            q: &mut self.q,
            scratch: &mut self.scratch,
            out: &mut self.norms,
        }
    }

    /// adds the `count` displacement norms in [`Tracker::norm_buffers`] (those of every
    /// pending checkpoint of lane `l`) to the window's integral of lane `l` (trapezoids, in
    /// order).
    #[inline(always)]
    pub fn add_norms(&mut self, l: usize, count: usize) {
        debug_assert_eq!(
            count,
            self.pending.len(),
            "a lane kept every pending checkpoint"
        );
        let every = self.schedule.every as f64;
        for &nrm in &self.norms[..count] {
            if let Some(p) = self.norm_prev[l] {
                self.norm_integral[l] += 0.5 * (p + nrm) * every * self.dt;
            }
            self.norm_prev[l] = Some(nrm);
        }
    }

    /// forgets the pending checkpoints (their norms taken in every running lane).
    #[inline(always)]
    pub fn norms_taken(&mut self) {
        self.pending.clear();
    }

    /// ends `step` at time `t` with the steppers' outputs (a pending checkpoint when
    /// [`Tracker::checkpoint`])
    /// in the lanes of `live`; the lanes whose state is not finite (not in `finite`, read at
    /// the checkpoints: [`Tracker::checks_state`]) are returned with their error.
    #[inline(always)]
    pub fn end(
        &mut self,
        step: usize,
        t: f64,
        out: [R; 3],
        live: Mask,
        finite: Mask,
        failed: &mut [Option<DrillError>; N],
    ) -> Mask {
        let in_window = step >= self.schedule.first && step <= self.schedule.last;
        if in_window {
            self.sample(step, out);
        }
        let mut stopped = 0;
        if self.phase == 0 {
            let y_finite = self.y[0].finite() & self.y[1].finite();
            for l in (0..N).filter(|l| (live >> l) & 1 != 0) {
                if ((y_finite & finite) >> l) & 1 == 0 {
                    failed[l] = Some(DrillError::NonFinite {
                        step,
                        time: t,
                        what: "state".into(),
                    });
                    stopped |= 1 << l;
                    continue;
                }
                if self.record != Record::Nothing {
                    self.push(l, t, out);
                }
            }
            if self.checkpoint(step) {
                self.pending.push(t);
            }
        }
        stopped
    }

    /// the metrics of lane `l`; `wall_time_s` (s) is the time spent on it.
    fn finish_lane(&mut self, l: usize, wall_time_s: f64) -> Result<Simulation> {
        let newton_iterations_max = self.newton_max[l].max(((self.iterated >> l) & 1) as usize);
        let window = Window {
            span: (self.schedule.last - self.schedule.first) as f64 * self.dt,
            u_t0: self.u_t0.lane(l),
            u_t1: self.u_t1.lane(l),
            stress: std::mem::take(&mut self.stress_samples[l]),
            w_min: self.w_min.lane(l),
            w_max: self.w_max.lane(l),
            sum_force: self.sum_force.lane(l),
            bounce: self.bounce.lane(l) as usize,
            stick: self.stick.lane(l) as usize,
            norm_integral: if self.schedule.norm {
                self.norm_integral[l]
            } else {
                f64::NAN
            },
            newton_iterations_max,
        };
        let model = self.models[l];
        let metrics = Metrics::of_window(&window, self.params, model.omega_top, wall_time_s);
        if !(metrics.rate_of_penetration.is_finite() && metrics.von_mises_max.is_finite()) {
            return Err(DrillError::NonFinite {
                step: self.steps,
                time: self.steps as f64 * self.dt,
                what: "metrics".into(),
            });
        }
        Ok(Simulation {
            metrics,
            history: std::mem::take(&mut self.hist[l]),
        })
    }

    /// the results of the lanes, those of `failed` with their error; `wall_time_s` (s) is
    /// each lane's share of the batch's time.
    pub fn finish(
        mut self,
        wall_time_s: f64,
        mut failed: [Option<DrillError>; N],
    ) -> [Result<Simulation>; N] {
        std::array::from_fn(|l| match failed[l].take() {
            Some(e) => Err(e),
            None => self.finish_lane(l, wall_time_s),
        })
    }
}
