//! what a run is made of, built from the model: the observed rows, the linear system of
//! the step (with the random matrices of Eq. 27-28 for a reduced model), the rigid-motion
//! start and the bit solver.

use std::sync::atomic::AtomicBool;
use std::time::Instant;

use super::Record;
use crate::bitrock::{BitRock, BitSolver};
use crate::error::{DrillError, Result};
use crate::modal::{DynamicModel, Row, Structure};
use crate::newmark::near_form::MapForm;
use crate::newmark::{
    coupling, DenseSystem, Drive, LinearSystem, OutputRows, Schedule, SpectralStepper, State,
    TriSystem,
};
use crate::params::validate::whole_steps;
use crate::params::Params;
use crate::uncertainty::{reduced_matrices, Germs};

/// what a run needs besides its linear system.
#[derive(Clone, Copy)]
pub struct Run<'a> {
    pub params: &'a Params,
    pub model: &'a DynamicModel,
    pub rows: &'a OutputRows,
    pub record: Record,
    pub cancel: Option<&'a AtomicBool>,
    /// when the run started (its wall time).
    pub clock: Instant,
    /// `Δt` (s) and the number of steps.
    pub dt: f64,
    pub steps: usize,
    pub schedule: Schedule,
}

impl<'a> Run<'a> {
    /// a run of `model` with the integration settings of `params`.
    pub fn new(
        params: &'a Params,
        model: &'a DynamicModel,
        rows: &'a OutputRows,
        record: Record,
        cancel: Option<&'a AtomicBool>,
    ) -> Self {
        let ip = &params.integration;
        let dt = ip.time_step;
        let steps = whole_steps(ip.duration, dt).expect("validated");
        let first = whole_steps(ip.window_start, dt).expect("validated");
        let last = whole_steps(ip.window_end, dt)
            .expect("validated")
            .min(steps);
        Self {
            params,
            model,
            rows,
            record,
            cancel,
            clock: Instant::now(),
            dt,
            steps,
            schedule: Schedule {
                first,
                last,
                every: ((ip.history_interval / dt).round() as usize).max(1),
                history: record == Record::All,
                norm: true,
            },
        }
    }

    /// this run without the displacement norm (`on = false`): its
    /// `displacement_norm_integral` is NaN, every other metric has the same bits.
    pub fn with_displacement_norm(mut self, on: bool) -> Self {
        self.schedule.norm = on;
        self
    }

    /// what the steppers need of the model.
    pub fn drive(&self) -> Drive<'a> {
        Drive {
            rows: self.rows,
            constraint: self.model.obs.top_theta.as_ref(),
            omega_top: self.model.omega_top,
            speed_offset: self.model.speed_offset,
            dt: self.dt,
            schedule: self.schedule,
            norm: match &self.model.structure {
                Structure::Modal { norm, .. } => Some(norm),
                Structure::Full { .. } => None,
            },
        }
    }
}

/// the observed rows: bit DOFs, and `u'`, `θ'` of the stress element as
/// `(row(lower node) - row(upper node)) / l_e` (sparse in the full-order model).
pub(crate) fn output_rows(model: &DynamicModel) -> OutputRows {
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

/// the rigid-motion start (SPEC 3): `q = 0`, `v` the rigid motion, the bit velocities and
/// forces of that motion and the consistent acceleration.
#[derive(Debug, Clone)]
pub struct Start {
    pub state: State,
    pub y: [f64; 2],
    pub forces: [f64; 2],
}

impl Start {
    pub(crate) fn new<L: LinearSystem>(model: &DynamicModel, sys: &L, law: &BitRock) -> Start {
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
            state: State { q, v, a },
            y,
            forces: [f.force, f.torque],
        }
    }
}

/// the bit solve of a run of `model` with the linear system `sys` and the law `law`.
pub(crate) fn bit_solver<L: LinearSystem>(
    params: &Params,
    model: &DynamicModel,
    sys: &L,
    law: BitRock,
) -> BitSolver {
    let hw = coupling(sys, &model.obs, params.integration.time_step);
    BitSolver::new(law, hw, &params.integration)
}

/// the step operators of the reduced model with `germs` (the random matrices of Eq. 27-28).
#[inline(always)]
pub(crate) fn dense_system(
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

/// the block form of the mean step map of the reduced `model` for the runs of `drive`, built
/// by the first run that needs it and kept in the model: the reference from which each
/// realization of the random model finds its own ([`SpectralStepper::near`]). `None` when the
/// mean map has no safe block form, or `drive` has another time step than the first run's.
pub(crate) fn mean_map<'m>(
    model: &'m DynamicModel,
    omega: &[f64],
    rigid: usize,
    drive: &Drive,
) -> Option<&'m MapForm> {
    let (dt, form) = model.mean_map.get_or_init(|| {
        let form = dense_system(model, omega, rigid, &Germs::default(), drive.dt)
            .and_then(|sys| SpectralStepper::map_form(&sys, drive));
        (drive.dt.to_bits(), form.ok())
    });
    if *dt == drive.dt.to_bits() {
        form.as_ref()
    } else {
        None
    }
}

/// the step operators of the full-order model (structural germs need a reduced model).
pub(crate) fn tri_system(model: &DynamicModel, germs: &Germs, dt: f64) -> Result<TriSystem> {
    let Structure::Full { axial, torsional } = &model.structure else {
        unreachable!("a full-order model")
    };
    if germs.structural() {
        return Err(DrillError::invalid(
            "model.kind",
            "structural uncertainties need a reduced model",
        ));
    }
    let top = model.obs.top_theta.as_ref().map(|r: &Row| r.idx[0]);
    TriSystem::new(
        [
            (&axial.mass, &axial.damping, &axial.stiffness),
            (&torsional.mass, &torsional.damping, &torsional.stiffness),
        ],
        &model.load,
        top,
        &model.obs,
        dt,
    )
}
