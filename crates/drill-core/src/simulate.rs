//! one realization: time integration from the rigid-motion start, metrics on the window at
//! every step, decimated histories.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use crate::bitrock::BitRock;
use crate::error::{DrillError, Result};
use crate::integrate::{
    BitSolver, DenseSystem, LinearSystem, NewmarkStepper, OutputRows, Stepper, TriSystem,
};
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
        let solver = BitSolver::new(
            sys,
            &model.obs,
            law,
            dt,
            ip.newton_tolerance,
            ip.newton_max_iterations,
        );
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

#[inline(always)]
fn integrate_loop<S: Stepper>(
    run: &Run,
    stepper: &mut S,
    solver: &BitSolver,
    s0: &Start,
) -> Result<Simulation> {
    let Run {
        params,
        model,
        rows,
        record,
        cancel,
        clock,
    } = *run;
    let ip = &params.integration;
    let dt = ip.time_step;
    let steps = whole_steps(ip.duration, dt).expect("validated");
    let i0 = whole_steps(ip.window_start, dt).expect("validated");
    let i1 = whole_steps(ip.window_end, dt)
        .expect("validated")
        .min(steps);
    let every = ((ip.history_interval / dt).round() as usize).max(1);
    let n = s0.q.len();

    let s = &params.string;
    let r0 = 0.5 * s.pipe_outer_diameter;
    let e_mod = s.young_modulus;
    let g_mod = e_mod / (2.0 * (1.0 + s.poisson_ratio));
    let kf = params.fatigue.stress_concentration;
    // out = [bit_u · q, u' (dynamic), θ']
    let stress =
        |out: [f64; 3]| von_mises(model.static_strain + out[1], out[2], r0, e_mod, g_mod, kf);

    let mut y = s0.y;
    let mut f = [s0.forces[0], s0.forces[1]];
    // `y_{n-1}, .., y_{n-4}` at the start of step `n`, and the first Newton step of step `n`
    // from its guess.
    let mut past = [y; 4];
    let mut first = solver.prepare(y);
    let out0 = [
        rows.bit_u.dot(&s0.q),
        rows.strain.dot(&s0.q),
        rows.twist.dot(&s0.q),
    ];
    let mut q = vec![0.0; n];

    let mut hist = History::default();
    let push = |h: &mut History, t: f64, out: [f64; 3], y: [f64; 2], f: [f64; 2]| {
        h.time.push(t);
        h.bit_speed.push(y[1]);
        if record == Record::All {
            h.bit_displacement
                .push(model.static_bit_displacement + out[0]);
            h.rate_of_penetration.push(y[0]);
            h.weight_on_bit.push(f[0]);
            h.torque_on_bit.push(f[1]);
            h.von_mises_stress.push(stress(out));
        }
    };
    if record != Record::Nothing {
        push(&mut hist, 0.0, out0, y, f);
    }

    let window = i1 - i0 + 1;
    let mut sigma = Vec::with_capacity(window);
    let (mut wmin, mut wmax) = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut sum_f, mut bounce, mut stick) = (0.0, 0usize, 0usize);
    let (mut u_t0, mut u_t1) = (0.0, 0.0);
    let mut norm_prev: Option<f64> = None;
    let mut norm_integral = 0.0;
    let mut iters_max = 0usize;
    let mut sample = |i: usize, out: [f64; 3], y: [f64; 2], ff: f64, sigma: &mut Vec<f64>| {
        sigma.push(stress(out));
        wmin = wmin.min(y[1]);
        wmax = wmax.max(y[1]);
        sum_f += ff;
        if y[0] < 0.0 || ff > 0.0 {
            bounce += 1;
        }
        if y[1].abs() < 0.1 {
            stick += 1;
        }
        if i == i0 {
            u_t0 = out[0];
        }
        if i == i1 {
            u_t1 = out[0];
        }
    };
    if i0 == 0 {
        sample(0, out0, y, f[0], &mut sigma);
    }

    let mut phase = 0usize;
    for step in 1..=steps {
        let t = step as f64 * dt;
        // `phase = step % every`, kept by a counter (no integer division in the loop).
        phase += 1;
        if phase == every {
            phase = 0;
        }
        let next = step + 1;
        let observe_next =
            (next >= i0 && next <= i1) || (phase + 1 == every && record == Record::All);
        let y_lin = stepper.predict(t, observe_next);
        // Newton starts from a guess made one step ahead: the cubic through
        // `y_{n-1}, .., y_{n-4}` extrapolated to `t_{n+1}` (an O(Δt⁴) guess, so one iteration
        // converges in almost every step). it does not depend on this step's solve, so the law,
        // its jacobian and the Newton matrix there are computed while this step runs, and once
        // `y_lin` is known a step costs one evaluation of the law.
        let this = first;
        let next_guess = std::array::from_fn(|k| {
            10.0 * past[0][k] - 20.0 * past[1][k] + 15.0 * past[2][k] - 4.0 * past[3][k]
        });
        first = solver.prepare(next_guess);
        let (yn, fnew, it) =
            solver
                .solve_from(y_lin, &this)
                .map_err(|message| DrillError::NonConvergence {
                    step,
                    time: t,
                    message,
                })?;
        iters_max = iters_max.max(it);
        past = [yn, past[0], past[1], past[2]];
        y = yn;
        f = [fnew.force, fnew.torque];
        let checkpoint = phase == 0;
        let in_window = step >= i0 && step <= i1;
        let want_q = checkpoint && in_window;
        stepper.correct(t, f[0], f[1], if want_q { Some(&mut q[..]) } else { None });
        let out = stepper.outputs();
        if in_window {
            sample(step, out, y, f[0], &mut sigma);
        }
        if checkpoint {
            if !(y[0].is_finite() && y[1].is_finite() && stepper.is_finite()) {
                return Err(DrillError::NonFinite {
                    step,
                    time: t,
                    what: "state".into(),
                });
            }
            if want_q {
                let nrm = displacement_norm(model, &q, t);
                if let Some(p) = norm_prev {
                    norm_integral += 0.5 * (p + nrm) * every as f64 * dt;
                }
                norm_prev = Some(nrm);
            }
            if record != Record::Nothing {
                push(&mut hist, t, out, y, f);
            }
        }
        if step % 1024 == 0 {
            if let Some(c) = cancel {
                if c.load(Ordering::Relaxed) {
                    return Err(DrillError::Cancelled);
                }
            }
        }
    }

    let span = (i1 - i0) as f64 * dt;
    let drilled = u_t1 - u_t0;
    let revolutions = model.omega_top * span / (2.0 * std::f64::consts::PI);
    let fp = &params.fatigue;
    let (amp, mean, cycles, damage_window) = fatigue(&sigma, fp, revolutions);
    let damage = if drilled > 0.0 {
        damage_window * fp.reference_penetration / drilled
    } else {
        f64::INFINITY
    };
    let smax = sigma.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let count = sigma.len() as f64;
    let metrics = Metrics {
        rate_of_penetration: drilled / span,
        stick_slip_factor: (wmax - wmin) / (wmax + wmin),
        von_mises_max: smax,
        stress_amplitude: amp,
        stress_mean: mean,
        fatigue_cycles: cycles,
        fatigue_damage: damage,
        bit_speed_min: wmin,
        bit_speed_max: wmax,
        weight_on_bit_mean: -sum_f / count,
        bounce_fraction: bounce as f64 / count,
        stick_fraction: stick as f64 / count,
        drilled_length: drilled,
        displacement_norm_integral: norm_integral,
        newton_iterations_max: iters_max as f64,
        wall_time_s: clock.elapsed().as_secs_f64(),
    };
    if !(metrics.rate_of_penetration.is_finite() && metrics.von_mises_max.is_finite()) {
        return Err(DrillError::NonFinite {
            step: steps,
            time: steps as f64 * dt,
            what: "metrics".into(),
        });
    }
    Ok(Simulation {
        metrics,
        history: hist,
    })
}
