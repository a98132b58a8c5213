//! one realization: time integration from the rigid-motion start, metrics on the window at
//! every step, decimated histories.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use crate::bitrock::{BitForces, BitRock};
use crate::error::{DrillError, Result};
use crate::integrate::{
    prepare_of, trial_of, BitSolver, DenseSystem, LinearSystem, NewmarkStepper, OutputRows,
    Stepper, TriSystem,
};
use crate::lanes::F64x4;
use crate::metrics::{fatigue, von_mises, Metrics};
use crate::model::{DynamicModel, Row, Structure};
use crate::params::{whole_steps, Basis, Params};
use crate::spectral::SpectralStepper;

/// which time histories to keep.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Record {
    Nothing,
    BitSpeed,
    All,
}

/// decimated time histories (every `integration.history_interval`), SI units.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct History {
    /// s
    pub time: Vec<f64>,
    /// total bit displacement `u_S + ū` (m)
    pub bit_displacement: Vec<f64>,
    /// `u̇_bit` (m/s)
    pub rate_of_penetration: Vec<f64>,
    /// `ω_bit` (rad/s)
    pub bit_speed: Vec<f64>,
    /// `f_bit` (N, negative in compression)
    pub weight_on_bit: Vec<f64>,
    /// `t_bit` (N m)
    pub torque_on_bit: Vec<f64>,
    /// von Mises stress at the monitored point (Pa)
    pub von_mises_stress: Vec<f64>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Simulation {
    pub metrics: Metrics,
    pub history: History,
}

/// realizations of the germs of one run (`None`: the mean model for that operator).
#[derive(Debug, Clone, Default)]
pub struct Germs {
    pub mass: Option<Vec<f64>>,
    pub damping: Option<Vec<f64>>,
    pub stiffness: Option<Vec<f64>>,
    pub bit_rock: Option<[[f64; 2]; 2]>,
}

/// the deterministic run at `rpm` (rev/min) and reaction `f_c = wob` (N).
pub fn simulate(params: &Params, rpm: f64, wob: f64, record: Record) -> Result<Simulation> {
    let model = DynamicModel::new(params, rpm, wob)?;
    run(params, &model, &Germs::default(), record, None)
}

/// the reduced matrices `M_r = L_Mᵀ G_M L_M`, `C_r = L_Cᵀ G_C L_C`, `K_r = L_Kᵀ G_K L_K`
/// (Eq. 27-28) with `L_M = I`, `L_C = diag(sqrt(α + β ω²))`, `L_K = [0 | diag(ω)]`.
pub fn reduced_matrices(
    omega: &[f64],
    rigid: usize,
    alpha: f64,
    beta: f64,
    germs: &Germs,
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let n = omega.len();
    let mut m = vec![0.0; n * n];
    let mut c = vec![0.0; n * n];
    let mut k = vec![0.0; n * n];
    let lc: Vec<f64> = omega
        .iter()
        .map(|w| (alpha + beta * w * w).sqrt())
        .collect();
    for i in 0..n {
        for j in 0..n {
            let id = if i == j { 1.0 } else { 0.0 };
            m[i * n + j] = germs.mass.as_ref().map_or(id, |g| g[i * n + j]);
            c[i * n + j] = lc[i] * lc[j] * germs.damping.as_ref().map_or(id, |g| g[i * n + j]);
            if i >= rigid && j >= rigid {
                let p = n - rigid;
                let gk = germs
                    .stiffness
                    .as_ref()
                    .map_or(id, |g| g[(i - rigid) * p + (j - rigid)]);
                k[i * n + j] = omega[i] * omega[j] * gk;
            }
        }
    }
    (m, c, k)
}

/// how the linear part of a reduced model's step is computed: both give the same
/// recurrence (to round-off).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum StepForm {
    /// the eigenbasis of the step map ([`crate::spectral`], `O(n)` per step), or the dense
    /// step when the map is not safely diagonalisable.
    #[default]
    Auto,
    /// the dense `2 n²` product in modal coordinates.
    Dense,
}

/// integrates one realization of `model` with `germs`.
pub fn run(
    params: &Params,
    model: &DynamicModel,
    germs: &Germs,
    record: Record,
    cancel: Option<&AtomicBool>,
) -> Result<Simulation> {
    run_with(params, model, germs, record, cancel, StepForm::Auto)
}

/// the observed rows: bit DOFs, and `u'`, `θ'` of the stress element as
/// `(row(lower node) - row(upper node)) / l_e` (sparse in the full-order model).
fn output_rows(model: &DynamicModel) -> OutputRows {
    let obs = &model.obs;
    let le = model.element_length;
    let diff = |r: &[Row; 2]| {
        let mut idx: Vec<usize> = r[0].idx.iter().chain(&r[1].idx).copied().collect();
        idx.sort_unstable();
        idx.dedup();
        let val = idx
            .iter()
            .map(|&i| {
                let at = |row: &Row| {
                    row.idx
                        .iter()
                        .zip(&row.val)
                        .filter(|(&j, _)| j == i)
                        .map(|(_, v)| v)
                        .sum::<f64>()
                };
                (at(&r[1]) - at(&r[0])) / le
            })
            .collect();
        Row { idx, val }
    };
    OutputRows {
        bit_u: obs.bit_u.clone(),
        bit_theta: obs.bit_theta.clone(),
        strain: diff(&obs.stress_u),
        twist: diff(&obs.stress_theta),
    }
}

/// the rigid-motion start (SPEC 3): `q = 0`, `v` the rigid motion, the bit forces of that
/// motion and the consistent acceleration.
struct Start {
    q: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    y: [f64; 2],
    forces: [f64; 2],
}

fn start<L: LinearSystem>(model: &DynamicModel, sys: &L, law: &BitRock) -> Start {
    let obs = &model.obs;
    let q = vec![0.0; sys.dim()];
    let v = model.initial_velocity.clone();
    let y = [
        obs.bit_u.dot(&v),
        obs.bit_theta.dot(&v) + model.speed_offset,
    ];
    let f = law.eval(y[0], y[1]);
    let a = sys.initial_acceleration(&q, &v, [f.force, f.torque], obs);
    Start {
        q,
        v,
        a,
        y,
        forces: [f.force, f.torque],
    }
}

/// [`run`] with a choice of step form (reduced models only; the full-order model has one).
pub fn run_with(
    params: &Params,
    model: &DynamicModel,
    germs: &Germs,
    record: Record,
    cancel: Option<&AtomicBool>,
    form: StepForm,
) -> Result<Simulation> {
    let clock = Instant::now();
    let ip = &params.integration;
    let dt = ip.time_step;
    let law = BitRock::new(&params.bit_rock, germs.bit_rock);
    let rows = output_rows(model);
    let run = Run {
        params,
        model,
        rows: &rows,
        record,
        cancel,
        clock,
    };
    match &model.structure {
        Structure::Modal { omega, rigid, .. } => {
            let sys = dense_system(model, omega, *rigid, germs, dt)?;
            let spectral = |s0: &Start| match form {
                StepForm::Auto => spectral_stepper(model, &sys, &rows, s0, dt).ok(),
                StepForm::Dense => None,
            };
            run.system(&sys, law, spectral)
        }
        Structure::Full { axial, torsional } => {
            if germs.mass.is_some() || germs.damping.is_some() || germs.stiffness.is_some() {
                return Err(DrillError::invalid(
                    "model.kind",
                    "structural uncertainties need a reduced model",
                ));
            }
            let top = model.obs.top_theta.as_ref().map(|r| r.idx[0]);
            let sys = TriSystem::new(
                [
                    (&axial.mass, &axial.damping, &axial.stiffness),
                    (&torsional.mass, &torsional.damping, &torsional.stiffness),
                ],
                &model.load,
                top,
                &model.obs,
                dt,
            )?;
            run.system(&sys, law, |_| None)
        }
    }
}

/// what a run needs besides its linear system.
#[derive(Clone, Copy)]
struct Run<'a> {
    params: &'a Params,
    model: &'a DynamicModel,
    rows: &'a OutputRows,
    record: Record,
    cancel: Option<&'a AtomicBool>,
    clock: Instant,
}

impl Run<'_> {
    /// integrates with `sys`: by the spectral stepper when `spectral` builds one from the
    /// start state, by the Newmark step of `sys` otherwise.
    fn system<L: LinearSystem>(
        &self,
        sys: &L,
        law: BitRock,
        spectral: impl FnOnce(&Start) -> Option<SpectralStepper>,
    ) -> Result<Simulation> {
        let (params, model) = (self.params, self.model);
        let ip = &params.integration;
        let dt = ip.time_step;
        let solver = bit_solver(params, model, sys, law);
        let s0 = start(model, sys, &law);
        if let Some(mut st) = spectral(&s0) {
            return integrate(self, &mut st, &solver, &s0);
        }
        let mut st = NewmarkStepper::new(
            sys,
            self.rows,
            model.speed_offset,
            model.omega_top,
            dt,
            s0.q.clone(),
            s0.v.clone(),
            s0.a.clone(),
        );
        integrate(self, &mut st, &solver, &s0)
    }
}

/// the bit solve of a run of `model` with the linear system `sys` and the law `law`.
fn bit_solver<L: LinearSystem>(
    params: &Params,
    model: &DynamicModel,
    sys: &L,
    law: BitRock,
) -> BitSolver {
    let ip = &params.integration;
    BitSolver::new(
        sys,
        &model.obs,
        law,
        ip.time_step,
        ip.newton_tolerance,
        ip.newton_max_iterations,
    )
}

/// whether a run of the reduced `model` with `germs` takes the spectral step (rather than
/// falling back to the dense one); `false` for the full-order model.
pub fn uses_spectral_step(params: &Params, model: &DynamicModel, germs: &Germs) -> Result<bool> {
    let Structure::Modal { omega, rigid, .. } = &model.structure else {
        return Ok(false);
    };
    let dt = params.integration.time_step;
    let law = BitRock::new(&params.bit_rock, germs.bit_rock);
    let sys = dense_system(model, omega, *rigid, germs, dt)?;
    let s0 = start(model, &sys, &law);
    Ok(spectral_stepper(model, &sys, &output_rows(model), &s0, dt).is_ok())
}

/// the step operators of the reduced model with `germs` (Eq. 27-28).
fn dense_system(
    model: &DynamicModel,
    omega: &[f64],
    rigid: usize,
    germs: &Germs,
    dt: f64,
) -> Result<DenseSystem> {
    let (m, c, k) = reduced_matrices(omega, rigid, model.alpha, model.beta, germs);
    let top = model.obs.top_theta.as_ref();
    DenseSystem::new(&m, &c, &k, &model.load, top, &model.obs, dt)
}

/// the spectral form of `sys` started from `s0` (an error when its step map is not safely
/// diagonalisable).
fn spectral_stepper(
    model: &DynamicModel,
    sys: &DenseSystem,
    rows: &OutputRows,
    s0: &Start,
    dt: f64,
) -> Result<SpectralStepper> {
    SpectralStepper::new(
        sys,
        rows,
        model.obs.top_theta.as_ref(),
        model.speed_offset,
        model.omega_top,
        dt,
        &s0.q,
        &s0.v,
        &s0.a,
    )
}

/// `‖ū - Ω t 1_θ‖²`: the displacement from the prestressed state without the imposed
/// rigid rotation.
fn displacement_norm(model: &DynamicModel, q: &[f64], t: f64) -> f64 {
    let rot = model.omega_top * t;
    match &model.structure {
        Structure::Modal {
            gram,
            theta_sum,
            theta_count,
            ..
        } => {
            let n = q.len();
            let mut s = 0.0;
            for i in 0..n {
                let row = &gram[i * n..(i + 1) * n];
                s += q[i] * crate::linalg::dot(row, q);
            }
            s - 2.0 * rot * crate::linalg::dot(theta_sum, q) + rot * rot * theta_count
        }
        Structure::Full { axial, .. } => {
            let na = axial.mass.len();
            let sub = if model.basis == Basis::FreeFree {
                rot
            } else {
                0.0
            };
            q[..na].iter().map(|x| x * x).sum::<f64>()
                + q[na..].iter().map(|x| (x - sub).powi(2)).sum::<f64>()
        }
    }
}

/// the time loop, compiled for AVX2 when the CPU has it (chosen at run time; AVX-512 measured
/// no faster here). the scalar arithmetic is the same in both versions (no fused multiply-add,
/// fixed summation order); the spectral block loop uses FMA with AVX2, so results agree across
/// CPUs to round-off and are bit-identical on one machine.
fn integrate<S: Stepper>(
    run: &Run,
    stepper: &mut S,
    solver: &BitSolver,
    s0: &Start,
) -> Result<Simulation> {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            return unsafe { integrate_avx2(run, stepper, solver, s0) };
        }
    }
    integrate_loop(run, stepper, solver, s0)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn integrate_avx2<S: Stepper>(
    run: &Run,
    stepper: &mut S,
    solver: &BitSolver,
    s0: &Start,
) -> Result<Simulation> {
    integrate_loop(run, stepper, solver, s0)
}

/// the step-to-step state of one realization besides its stepper: the bit velocities and
/// forces, the history of the Newton guesses, and the metrics and histories accumulated on
/// the way.
struct Tracker<'a> {
    params: &'a Params,
    model: &'a DynamicModel,
    record: Record,
    dt: f64,
    steps: usize,
    i0: usize,
    i1: usize,
    every: usize,
    /// `[r_0, E, G, K_f]` of the von Mises stress.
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
    sigma: Vec<f64>,
    wmin: f64,
    wmax: f64,
    sum_f: f64,
    bounce: usize,
    stick: usize,
    u_t0: f64,
    u_t1: f64,
    norm_prev: Option<f64>,
    norm_integral: f64,
    iters_max: usize,
}

impl<'a> Tracker<'a> {
    fn new(run: &Run<'a>, s0: &Start) -> Self {
        let (params, model, rows) = (run.params, run.model, run.rows);
        let ip = &params.integration;
        let dt = ip.time_step;
        let steps = whole_steps(ip.duration, dt).expect("validated");
        let i0 = whole_steps(ip.window_start, dt).expect("validated");
        let i1 = whole_steps(ip.window_end, dt)
            .expect("validated")
            .min(steps);
        let s = &params.string;
        let e_mod = s.young_modulus;
        let mut tk = Self {
            params,
            model,
            record: run.record,
            dt,
            steps,
            i0,
            i1,
            every: ((ip.history_interval / dt).round() as usize).max(1),
            stress: [
                0.5 * s.pipe_outer_diameter,
                e_mod,
                e_mod / (2.0 * (1.0 + s.poisson_ratio)),
                params.fatigue.stress_concentration,
            ],
            phase: 0,
            y: s0.y,
            f: s0.forces,
            past: [s0.y; 4],
            q: vec![0.0; s0.q.len()],
            hist: History::default(),
            sigma: Vec::with_capacity(i1 - i0 + 1),
            wmin: f64::INFINITY,
            wmax: f64::NEG_INFINITY,
            sum_f: 0.0,
            bounce: 0,
            stick: 0,
            u_t0: 0.0,
            u_t1: 0.0,
            norm_prev: None,
            norm_integral: 0.0,
            iters_max: 0,
        };
        let out0 = [
            rows.bit_u.dot(&s0.q),
            rows.strain.dot(&s0.q),
            rows.twist.dot(&s0.q),
        ];
        if tk.record != Record::Nothing {
            tk.push(0.0, out0);
        }
        if i0 == 0 {
            tk.sample(0, out0);
        }
        tk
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

    /// the metrics' samples at step `i` of the window.
    #[inline(always)]
    fn sample(&mut self, i: usize, out: [f64; 3]) {
        let (y, ff) = (self.y, self.f[0]);
        let sigma = self.stress(out);
        self.sigma.push(sigma);
        self.wmin = self.wmin.min(y[1]);
        self.wmax = self.wmax.max(y[1]);
        self.sum_f += ff;
        if y[0] < 0.0 || ff > 0.0 {
            self.bounce += 1;
        }
        if y[1].abs() < 0.1 {
            self.stick += 1;
        }
        if i == self.i0 {
            self.u_t0 = out[0];
        }
        if i == self.i1 {
            self.u_t1 = out[0];
        }
    }

    /// starts `step`; returns whether the stepper's outputs are needed after the next one.
    #[inline(always)]
    fn begin(&mut self, step: usize) -> bool {
        // `phase = step % every`, kept by a counter (no integer division in the loop).
        self.phase += 1;
        if self.phase == self.every {
            self.phase = 0;
        }
        let next = step + 1;
        (next >= self.i0 && next <= self.i1)
            || (self.phase + 1 == self.every && self.record == Record::All)
    }

    /// the Newton guess of the step after this one: the cubic through `y_{n-1}, .., y_{n-4}`
    /// extrapolated to `t_{n+1}` (an O(Δt⁴) guess, so one iteration converges in almost
    /// every step). it does not depend on this step's solve, so the law, its jacobian and the
    /// Newton matrix there are computed while this step runs.
    #[inline(always)]
    fn next_guess(&self) -> [f64; 2] {
        let p = &self.past;
        let cubic = |k: usize| 10.0 * p[0][k] - 20.0 * p[1][k] + 15.0 * p[2][k] - 4.0 * p[3][k];
        [cubic(0), cubic(1)]
    }

    /// records the bit solve of this step.
    #[inline(always)]
    fn solved(&mut self, y: [f64; 2], f: &BitForces, iterations: usize) {
        self.iters_max = self.iters_max.max(iterations);
        self.past = [y, self.past[0], self.past[1], self.past[2]];
        self.y = y;
        self.f = [f.force, f.torque];
    }

    /// whether `step` needs `q_{n+1}` (the displacement norm, on the window's checkpoints).
    #[inline(always)]
    fn wants_q(&self, step: usize) -> bool {
        self.phase == 0 && step >= self.i0 && step <= self.i1
    }

    /// ends `step` at time `t` with the stepper's outputs (and `q` when [`Tracker::wants_q`]).
    #[inline(always)]
    fn end(
        &mut self,
        step: usize,
        t: f64,
        out: [f64; 3],
        finite: impl FnOnce() -> bool,
    ) -> Result<()> {
        let in_window = step >= self.i0 && step <= self.i1;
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
                let nrm = displacement_norm(self.model, &self.q, t);
                if let Some(p) = self.norm_prev {
                    self.norm_integral += 0.5 * (p + nrm) * self.every as f64 * self.dt;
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
    fn finish(self, wall_time_s: f64) -> Result<Simulation> {
        let (params, model, dt) = (self.params, self.model, self.dt);
        let span = (self.i1 - self.i0) as f64 * dt;
        let drilled = self.u_t1 - self.u_t0;
        let revolutions = model.omega_top * span / (2.0 * std::f64::consts::PI);
        let fp = &params.fatigue;
        let sigma = &self.sigma;
        let (amp, mean, cycles, damage_window) = fatigue(sigma, fp, revolutions);
        let damage = if drilled > 0.0 {
            damage_window * fp.reference_penetration / drilled
        } else {
            f64::INFINITY
        };
        let smax = sigma.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let count = sigma.len() as f64;
        let metrics = Metrics {
            rate_of_penetration: drilled / span,
            stick_slip_factor: (self.wmax - self.wmin) / (self.wmax + self.wmin),
            von_mises_max: smax,
            stress_amplitude: amp,
            stress_mean: mean,
            fatigue_cycles: cycles,
            fatigue_damage: damage,
            bit_speed_min: self.wmin,
            bit_speed_max: self.wmax,
            weight_on_bit_mean: -self.sum_f / count,
            bounce_fraction: self.bounce as f64 / count,
            stick_fraction: self.stick as f64 / count,
            drilled_length: drilled,
            displacement_norm_integral: self.norm_integral,
            newton_iterations_max: self.iters_max as f64,
            wall_time_s,
        };
        if !(metrics.rate_of_penetration.is_finite() && metrics.von_mises_max.is_finite()) {
            return Err(DrillError::NonFinite {
                step: self.steps,
                time: self.steps as f64 * dt,
                what: "metrics".into(),
            });
        }
        Ok(Simulation {
            metrics,
            history: self.hist,
        })
    }
}

/// the slot of the current step and the other one.
#[inline(always)]
fn slots<T>(pair: &mut [T; 2], step: usize) -> (&T, &mut T) {
    let [a, b] = pair;
    if step % 2 == 1 {
        (a, b)
    } else {
        (b, a)
    }
}

/// whether the run should stop, checked every 1024 steps.
#[inline(always)]
fn cancelled(step: usize, cancel: Option<&AtomicBool>) -> bool {
    step % 1024 == 0 && cancel.is_some_and(|c| c.load(Ordering::Relaxed))
}

/// the time loop of one realization.
#[inline(always)]
fn integrate_loop<S: Stepper>(
    run: &Run,
    stepper: &mut S,
    solver: &BitSolver,
    s0: &Start,
) -> Result<Simulation> {
    let mut tk = Tracker::new(run, s0);
    let (steps, dt) = (tk.steps, tk.dt);
    // the first Newton steps of the current step (prepared during the previous one) and of
    // the next one, alternately in the two slots.
    let mut firsts = [solver.prepare(s0.y); 2];
    for step in 1..=steps {
        let t = step as f64 * dt;
        let observe_next = tk.begin(step);
        stepper.advance(t, observe_next);
        let y_lin = stepper.y_lin(t);
        let (this, next) = slots(&mut firsts, step);
        *next = solver.prepare(tk.next_guess());
        let (y, f, it) =
            solver
                .solve_from(y_lin, this)
                .map_err(|message| DrillError::NonConvergence {
                    step,
                    time: t,
                    message,
                })?;
        tk.solved(y, &f, it);
        let q = tk.wants_q(step).then_some(&mut tk.q[..]);
        stepper.correct(t, f.force, f.torque, q);
        tk.end(step, t, stepper.outputs(), || stepper.is_finite())?;
        if cancelled(step, run.cancel) {
            return Err(DrillError::Cancelled);
        }
    }
    tk.finish(run.clock.elapsed().as_secs_f64())
}

/// realizations integrated together by [`run_batch`]: each step's bit solve runs lane by lane
/// in vector registers. the law's divisions and square roots make a step one long chain of
/// dependent operations; four independent chains side by side keep the core busy.
pub const BATCH: usize = 4;

/// one realization of a batch.
struct Lane<'a> {
    run: Run<'a>,
    stepper: SpectralStepper,
    solver: BitSolver,
    s0: Start,
}

/// integrates the realizations of `model` with each of `germs` (recording `records`), four
/// at a time in the lanes of one loop when the CPU has AVX2 and every one of them takes the
/// spectral step; one after the other otherwise. either way each realization gives the same
/// bits as [`run`] (the lane arithmetic is the scalar arithmetic, lane by lane), and a
/// realization that fails does not stop the others.
pub fn run_batch(
    params: &Params,
    model: &DynamicModel,
    germs: &[Germs],
    records: &[Record],
    cancel: Option<&AtomicBool>,
) -> Vec<Result<Simulation>> {
    assert_eq!(germs.len(), records.len(), "one record per realization");
    let one_by_one = || {
        germs
            .iter()
            .zip(records)
            .map(|(g, &r)| run(params, model, g, r, cancel))
            .collect()
    };
    #[cfg(target_arch = "x86_64")]
    {
        let uniform_law = germs.iter().all(|g| g.bit_rock.is_some())
            || germs.iter().all(|g| g.bit_rock.is_none());
        if germs.len() != BATCH || !uniform_law || !std::arch::is_x86_feature_detected!("avx2") {
            return one_by_one();
        }
        let Structure::Modal { omega, rigid, .. } = &model.structure else {
            return one_by_one();
        };
        let clock = Instant::now();
        let ip = &params.integration;
        let dt = ip.time_step;
        let rows = output_rows(model);
        let base = Run {
            params,
            model,
            rows: &rows,
            record: Record::Nothing,
            cancel,
            clock,
        };
        let lane = |g: &Germs, record: Record| -> Option<Lane> {
            let law = BitRock::new(&params.bit_rock, g.bit_rock);
            let sys = dense_system(model, omega, *rigid, g, dt).ok()?;
            let s0 = start(model, &sys, &law);
            let stepper = spectral_stepper(model, &sys, &rows, &s0, dt).ok()?;
            let solver = bit_solver(params, model, &sys, law);
            Some(Lane {
                run: Run { record, ..base },
                stepper,
                solver,
                s0,
            })
        };
        let lanes: Option<Vec<Lane>> = germs
            .iter()
            .zip(records)
            .map(|(g, &r)| lane(g, r))
            .collect();
        let Some(lanes) = lanes else {
            return one_by_one();
        };
        let Ok(mut lanes) = <[Lane; BATCH]>::try_from(lanes) else {
            unreachable!("BATCH lanes")
        };
        // SAFETY: the CPU has AVX2 (checked above).
        unsafe { integrate_batch_avx2(&mut lanes) }.into()
    }
    #[cfg(not(target_arch = "x86_64"))]
    one_by_one()
}

/// the time loop of [`integrate_loop`] for [`BATCH`] realizations: the steppers and the
/// bookkeeping realization by realization, the first Newton step and its trial lane by lane.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn integrate_batch_avx2(lanes: &mut [Lane; BATCH]) -> [Result<Simulation>; BATCH] {
    let run = lanes[0].run;
    let law = lanes[0].solver.law;
    let pack = F64x4;
    let germ = law.germ.map(|_| {
        let g = |i: usize, j: usize| {
            pack(std::array::from_fn(|l| {
                lanes[l].solver.law.germ.expect("uniform")[i][j]
            }))
        };
        [[g(0, 0), g(0, 1)], [g(1, 0), g(1, 1)]]
    });
    let hw = {
        let h = |i: usize, j: usize| pack(std::array::from_fn(|l| lanes[l].solver.hw[i][j]));
        [[h(0, 0), h(0, 1)], [h(1, 0), h(1, 1)]]
    };
    let mut tks: [Tracker; BATCH] =
        std::array::from_fn(|l| Tracker::new(&lanes[l].run, &lanes[l].s0));
    let guesses = |tks: &[Tracker; BATCH], next: bool| {
        let (mut g0, mut g1) = ([0.0; BATCH], [0.0; BATCH]);
        for l in 0..BATCH {
            let g = if next { tks[l].next_guess() } else { tks[l].y };
            g0[l] = g[0];
            g1[l] = g[1];
        }
        [F64x4(g0), F64x4(g1)]
    };
    let mut firsts = [prepare_of(&law, germ, &hw, guesses(&tks, false)); 2];
    // `None` while the realization runs.
    let mut done: [Option<Result<Simulation>>; BATCH] = Default::default();
    let (steps, dt) = (tks[0].steps, tks[0].dt);
    // the order of `integrate_loop`, the steppers and the bookkeeping lane by lane.
    for step in 1..=steps {
        let t = step as f64 * dt;
        let (mut y0, mut y1) = ([0.0; BATCH], [0.0; BATCH]);
        for l in 0..BATCH {
            if done[l].is_none() {
                let observe_next = tks[l].begin(step);
                lanes[l].stepper.advance(t, observe_next);
                [y0[l], y1[l]] = lanes[l].stepper.y_lin(t);
            }
        }
        let y_lin = [F64x4(y0), F64x4(y1)];
        let (this, next) = slots(&mut firsts, step);
        *next = prepare_of(&law, germ, &hw, guesses(&tks, true));
        let trial = trial_of(&law, germ, &hw, y_lin, this);
        let mut running = false;
        for l in 0..BATCH {
            if done[l].is_some() {
                continue;
            }
            let (lane, tk) = (&mut lanes[l], &mut tks[l]);
            let ended = match lane.solver.accept([y0[l], y1[l]], this, &trial, l) {
                Ok((y, f, it)) => {
                    tk.solved(y, &f, it);
                    let q = tk.wants_q(step).then_some(&mut tk.q[..]);
                    lane.stepper.correct(t, f.force, f.torque, q);
                    let st = &lane.stepper;
                    tk.end(step, t, st.outputs(), || st.is_finite())
                }
                Err(message) => Err(DrillError::NonConvergence {
                    step,
                    time: t,
                    message,
                }),
            };
            match ended {
                Ok(()) => running = true,
                Err(e) => done[l] = Some(Err(e)),
            }
        }
        if !running {
            break;
        }
        if cancelled(step, run.cancel) {
            for d in done.iter_mut().filter(|d| d.is_none()) {
                *d = Some(Err(DrillError::Cancelled));
            }
            break;
        }
    }
    // each realization's share of the batch's time.
    let wall = run.clock.elapsed().as_secs_f64() / BATCH as f64;
    let mut tks = tks.map(Some);
    std::array::from_fn(|l| {
        done[l]
            .take()
            .unwrap_or_else(|| tks[l].take().expect("one finish per lane").finish(wall))
    })
}
