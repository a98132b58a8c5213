//! one realization: time integration from the rigid-motion start, metrics on the window at
//! every step, decimated histories.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use crate::bitrock::BitRock;
use crate::error::{DrillError, Result};
use crate::integrate::{BitSolver, DenseSystem, LinearSystem, TriSystem};
use crate::metrics::{fatigue, von_mises, Metrics};
use crate::model::{DynamicModel, Structure};
use crate::params::{whole_steps, Basis, Params};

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

/// integrates one realization of `model` with `germs`.
pub fn run(
    params: &Params,
    model: &DynamicModel,
    germs: &Germs,
    record: Record,
    cancel: Option<&AtomicBool>,
) -> Result<Simulation> {
    let dt = params.integration.time_step;
    let law = BitRock::new(&params.bit_rock, germs.bit_rock);
    match &model.structure {
        Structure::Modal { omega, rigid, .. } => {
            let (m, c, k) = reduced_matrices(omega, *rigid, model.alpha, model.beta, germs);
            let sys = DenseSystem::new(
                &m,
                &c,
                &k,
                &model.load,
                model.obs.top_theta.as_ref(),
                &model.obs,
                dt,
            )?;
            integrate(params, model, &sys, law, record, cancel)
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
            integrate(params, model, &sys, law, record, cancel)
        }
    }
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

fn integrate<L: LinearSystem>(
    params: &Params,
    model: &DynamicModel,
    sys: &L,
    law: BitRock,
    record: Record,
    cancel: Option<&AtomicBool>,
) -> Result<Simulation> {
    let start = Instant::now();
    let ip = &params.integration;
    let dt = ip.time_step;
    let steps = whole_steps(ip.duration, dt).expect("validated");
    let i0 = whole_steps(ip.window_start, dt).expect("validated");
    let i1 = whole_steps(ip.window_end, dt)
        .expect("validated")
        .min(steps);
    let every = ((ip.history_interval / dt).round() as usize).max(1);
    let n = sys.dim();
    let obs = &model.obs;
    let solver = BitSolver::new(
        sys,
        obs,
        law,
        dt,
        ip.newton_tolerance,
        ip.newton_max_iterations,
    );
    let g = sys.bit_columns().clone();

    let s = &params.string;
    let r0 = 0.5 * s.pipe_outer_diameter;
    let e_mod = s.young_modulus;
    let g_mod = e_mod / (2.0 * (1.0 + s.poisson_ratio));
    let kf = params.fatigue.stress_concentration;
    let le = model.element_length;
    // u' and θ' of the stress element as rows: (row(node b) - row(node a)) / l_e.
    let diff = |r: &[crate::model::Row; 2]| {
        let mut d = r[1].to_dense(n);
        for (&i, v) in r[0].idx.iter().zip(&r[0].val) {
            d[i] -= v;
        }
        d.iter_mut().for_each(|x| *x /= le);
        crate::model::Row::dense(d)
    };
    let (strain_row, twist_row) = (diff(&obs.stress_u), diff(&obs.stress_theta));
    let stress = |q: &[f64]| {
        let strain = model.static_strain + strain_row.dot(q);
        let twist = twist_row.dot(q);
        von_mises(strain, twist, r0, e_mod, g_mod, kf)
    };

    let mut q = vec![0.0; n];
    let mut v = model.initial_velocity.clone();
    let mut y = [
        obs.bit_u.dot(&v),
        obs.bit_theta.dot(&v) + model.speed_offset,
    ];
    let mut f = solver.law.eval(y[0], y[1]);
    let mut a = sys.initial_acceleration(&q, &v, [f.force, f.torque], obs);
    // x = [q̃ | ṽ]
    let (mut x, mut al) = (vec![0.0; 2 * n], vec![0.0; n]);
    let target = |t: f64| model.omega_top * t;

    let mut hist = History::default();
    let push = |h: &mut History, t: f64, q: &[f64], y: [f64; 2], ff: f64, ft: f64| {
        h.time.push(t);
        h.bit_speed.push(y[1]);
        if record == Record::All {
            h.bit_displacement
                .push(model.static_bit_displacement + obs.bit_u.dot(q));
            h.rate_of_penetration.push(y[0]);
            h.weight_on_bit.push(ff);
            h.torque_on_bit.push(ft);
            h.von_mises_stress.push(stress(q));
        }
    };
    if record != Record::Nothing {
        push(&mut hist, 0.0, &q, y, f.force, f.torque);
    }

    let window = i1 - i0 + 1;
    let mut sigma = Vec::with_capacity(window);
    let (mut wmin, mut wmax) = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut sum_f, mut bounce, mut stick) = (0.0, 0usize, 0usize);
    let (mut u_t0, mut u_t1) = (0.0, 0.0);
    let mut norm_prev: Option<f64> = None;
    let mut norm_integral = 0.0;
    let mut iters_max = 0usize;
    let hdt = 0.5 * dt;
    let qdt = 0.25 * dt * dt;
    let mut sample = |i: usize, q: &[f64], y: [f64; 2], ff: f64, sigma: &mut Vec<f64>| {
        sigma.push(stress(q));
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
            u_t0 = obs.bit_u.dot(q);
        }
        if i == i1 {
            u_t1 = obs.bit_u.dot(q);
        }
    };
    if i0 == 0 {
        sample(0, &q, y, f.force, &mut sigma);
    }

    for step in 1..=steps {
        let t = step as f64 * dt;
        {
            let (qp, vp) = x.split_at_mut(n);
            for ((((qp, vp), q), v), a) in qp.iter_mut().zip(vp.iter_mut()).zip(&q).zip(&v).zip(&a)
            {
                *qp = q + dt * v + qdt * a;
                *vp = v + hdt * a;
            }
        }
        sys.linear_acceleration(&x, target(t), &mut al);
        let (qp, vp) = x.split_at(n);
        let y_lin = [
            obs.bit_u.dot(vp) + hdt * obs.bit_u.dot(&al),
            obs.bit_theta.dot(vp) + hdt * obs.bit_theta.dot(&al) + model.speed_offset,
        ];
        // guess: the linear prediction with the previous bit forces.
        let h = &solver.hw;
        let guess = [
            y_lin[0] + h[0][0] * f.force + h[0][1] * f.torque,
            y_lin[1] + h[1][0] * f.force + h[1][1] * f.torque,
        ];
        let (yn, fnew, it) =
            solver
                .solve(y_lin, guess)
                .map_err(|message| DrillError::NonConvergence {
                    step,
                    time: t,
                    message,
                })?;
        iters_max = iters_max.max(it);
        y = yn;
        f = fnew;
        for (((((a, q), v), al), (g0, g1)), (qp, vp)) in a
            .iter_mut()
            .zip(q.iter_mut())
            .zip(v.iter_mut())
            .zip(&al)
            .zip(g[0].iter().zip(&g[1]))
            .zip(qp.iter().zip(vp))
        {
            *a = al + g0 * f.force + g1 * f.torque;
            *q = qp + qdt * *a;
            *v = vp + hdt * *a;
        }
        if step >= i0 && step <= i1 {
            sample(step, &q, y, f.force, &mut sigma);
        }
        if step % every == 0 {
            if !(y[0].is_finite() && y[1].is_finite() && q.iter().all(|x| x.is_finite())) {
                return Err(DrillError::NonFinite {
                    step,
                    time: t,
                    what: "state".into(),
                });
            }
            if step >= i0 && step <= i1 {
                let nrm = displacement_norm(model, &q, t);
                if let Some(p) = norm_prev {
                    norm_integral += 0.5 * (p + nrm) * every as f64 * dt;
                }
                norm_prev = Some(nrm);
            }
            if record != Record::Nothing {
                push(&mut hist, t, &q, y, f.force, f.torque);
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
        wall_time_s: start.elapsed().as_secs_f64(),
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
