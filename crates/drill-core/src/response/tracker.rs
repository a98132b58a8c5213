//! the step-to-step bookkeeping of one realization besides its stepper: the bit velocities
//! and forces, the history of the Newton guesses, the window's samples
//! ([`super::metrics::Window`]) and the decimated histories.

use super::metrics::{Metrics, Window};
use super::stress::{stress_constants, von_mises};
use super::{History, Record, Simulation};
use crate::bitrock::Solved;
use crate::error::{DrillError, Result};
use crate::modal::DynamicModel;
use crate::newmark::Schedule;
use crate::params::Params;
use crate::run::{Run, Start};

/// the bookkeeping of one realization (see the module doc).
pub struct Tracker<'a> {
    params: &'a Params,
    model: &'a DynamicModel,
    record: Record,
    dt: f64,
    steps: usize,
    schedule: Schedule,
    /// `[r_0, E, G, k_f]` of the von Mises stress.
    stress: [f64; 4],
    /// `step % every` of the current step.
    phase: usize,
    y: [f64; 2],
    f: [f64; 2],
    /// `y_{n-1}, .., y_{n-4}` at the start of step `n`.
    past: [[f64; 2]; 4],
    /// `q_{n+1}` on the steps that need it (see [`Tracker::wants_q`]).
    q: Vec<f64>,
    hist: History,
    window: Window,
    norm_prev: Option<f64>,
}

impl<'a> Tracker<'a> {
    /// the bookkeeping of `run` from its start `s0` (recorded at `t = 0` when asked).
    pub fn new(run: &Run<'a>, s0: &Start) -> Self {
        let (params, model, rows) = (run.params, run.model, run.rows);
        let schedule = run.schedule;
        let (i0, i1) = (schedule.first, schedule.last);
        let q0 = &s0.state.q;
        let mut tk = Self {
            params,
            model,
            record: run.record,
            dt: run.dt,
            steps: run.steps,
            schedule,
            stress: stress_constants(params),
            phase: 0,
            y: s0.y,
            f: s0.forces,
            past: [s0.y; 4],
            q: vec![0.0; q0.len()],
            hist: History::default(),
            window: Window {
                span: (i1 - i0) as f64 * run.dt,
                stress: Vec::with_capacity(i1 - i0 + 1),
                w_min: f64::INFINITY,
                w_max: f64::NEG_INFINITY,
                ..Window::default()
            },
            norm_prev: None,
        };
        let out0 = [rows.bit_u.dot(q0), rows.strain.dot(q0), rows.twist.dot(q0)];
        if tk.record != Record::Nothing {
            tk.push(0.0, out0);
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
    pub fn y(&self) -> [f64; 2] {
        self.y
    }

    /// the von Mises stress (Pa) of the outputs `[bit_u · q, u' (dynamic), θ']`.
    #[inline(always)]
    fn stress(&self, out: [f64; 3]) -> f64 {
        let [r0, e, g, kf] = self.stress;
        von_mises(self.model.static_strain + out[1], out[2], r0, e, g, kf)
    }

    fn push(&mut self, t: f64, out: [f64; 3]) {
        let (y, f) = (self.y, self.f);
        let bit_u = self.model.static_bit_displacement + out[0];
        let sigma = self.stress(out);
        let h = &mut self.hist;
        h.time.push(t);
        h.bit_speed.push(y[1]);
        if self.record == Record::All {
            h.bit_displacement.push(bit_u);
            h.rate_of_penetration.push(y[0]);
            h.weight_on_bit.push(f[0]);
            h.torque_on_bit.push(f[1]);
            h.von_mises_stress.push(sigma);
        }
    }

    /// the window's samples at step `i`.
    #[inline(always)]
    fn sample(&mut self, i: usize, out: [f64; 3]) {
        let (y, ff) = (self.y, self.f[0]);
        let sigma = self.stress(out);
        let w = &mut self.window;
        w.stress.push(sigma);
        w.w_min = w.w_min.min(y[1]);
        w.w_max = w.w_max.max(y[1]);
        w.sum_force += ff;
        if y[0] < 0.0 || ff > 0.0 {
            w.bounce += 1;
        }
        if y[1].abs() < 0.1 {
            w.stick += 1;
        }
        if i == self.schedule.first {
            w.u_t0 = out[0];
        }
        if i == self.schedule.last {
            w.u_t1 = out[0];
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
    pub fn next_guess(&self) -> [f64; 2] {
        let p = &self.past;
        let cubic = |k: usize| 10.0 * p[0][k] - 20.0 * p[1][k] + 15.0 * p[2][k] - 4.0 * p[3][k];
        [cubic(0), cubic(1)]
    }

    /// records the bit solve of this step.
    #[inline(always)]
    pub fn solved(&mut self, s: &Solved) {
        let w = &mut self.window;
        w.newton_iterations_max = w.newton_iterations_max.max(s.iterations);
        self.past = [s.y, self.past[0], self.past[1], self.past[2]];
        self.y = s.y;
        self.f = [s.forces.force, s.forces.torque];
    }

    /// the buffer for `q_{n+1}` when `step` needs it (the displacement norm, on the window's
    /// checkpoints).
    #[inline(always)]
    pub fn wants_q(&mut self, step: usize) -> Option<&mut [f64]> {
        let s = &self.schedule;
        (self.phase == 0 && step >= s.first && step <= s.last).then_some(&mut self.q[..])
    }

    /// ends `step` at time `t` with the stepper's outputs (and `q` when [`Tracker::wants_q`]).
    #[inline(always)]
    pub fn end(
        &mut self,
        step: usize,
        t: f64,
        out: [f64; 3],
        finite: impl FnOnce() -> bool,
    ) -> Result<()> {
        let in_window = step >= self.schedule.first && step <= self.schedule.last;
        if in_window {
            self.sample(step, out);
        }
        if self.phase == 0 {
            if !(self.y[0].is_finite() && self.y[1].is_finite() && finite()) {
                return Err(DrillError::NonFinite {
                    step,
                    time: t,
                    what: "state".into(),
                });
            }
            if in_window {
                let nrm = self.model.displacement_norm(&self.q, t);
                if let Some(p) = self.norm_prev {
                    self.window.norm_integral +=
                        0.5 * (p + nrm) * self.schedule.every as f64 * self.dt;
                }
                self.norm_prev = Some(nrm);
            }
            if self.record != Record::Nothing {
                self.push(t, out);
            }
        }
        Ok(())
    }

    /// the metrics of the run; `wall_time_s` (s) is the time spent on it.
    pub fn finish(self, wall_time_s: f64) -> Result<Simulation> {
        let metrics =
            Metrics::of_window(&self.window, self.params, self.model.omega_top, wall_time_s);
        if !(metrics.rate_of_penetration.is_finite() && metrics.von_mises_max.is_finite()) {
            return Err(DrillError::NonFinite {
                step: self.steps,
                time: self.steps as f64 * self.dt,
                what: "metrics".into(),
            });
        }
        Ok(Simulation {
            metrics,
            history: self.hist,
        })
    }
}
