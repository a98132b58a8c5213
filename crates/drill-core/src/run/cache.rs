//! the process-wide cache of models: a [`DynamicModel`] (its modes) and the linear parts of
//! its mean-model step (the step map in block form, the tridiagonal factors, the start) are
//! built once per operating point and reused by every run and Monte Carlo that needs them
//! (a Monte Carlo call reads the model only; its realizations build their own random steps).
//!
//! an entry is keyed by what it depends on: the sections `string`, `bit_rock`, `damping` and
//! `model` of the parameters, the top speed, the weight on bit, the time step and the kernel
//! (the bits of every key value, so equal keys give the same bits). at most [`CAPACITY`]
//! entries are kept, the least recently used dropped first; the cache is shared by all threads
//! (a lock held only to look up and insert: two threads asking at once for a new entry may
//! both build it, and the first one stored is kept).

use std::sync::{Arc, Mutex, OnceLock};

use super::setup::{dense_system, output_rows, tri_system, Run, Start};
use crate::bitrock::BitRock;
use crate::error::Result;
use crate::kernels::{self, Kernel, Task};
use crate::modal::{DynamicModel, Structure};
use crate::newmark::{DenseSystem, OutputRows, SpectralStepper, TriSystem};
use crate::params::Params;
use crate::response::Record;
use crate::uncertainty::Germs;

/// the entries kept.
pub const CAPACITY: usize = 32;

/// the linear part of the mean-model step of a model, with the start of a run.
#[derive(Debug)]
pub enum MeanStep {
    /// a reduced model: its system, the spectral stepper at the start (`None` when its step
    /// map is not safely diagonalisable: the dense step then), and the start.
    Reduced {
        sys: DenseSystem,
        spectral: Option<SpectralStepper>,
        start: Start,
    },
    /// the full-order model: its tridiagonal system and the start.
    Full { sys: TriSystem, start: Start },
}

/// a cached model and, built when first needed, its mean step.
#[derive(Debug)]
pub struct Entry {
    pub model: DynamicModel,
    pub rows: OutputRows,
    mean: OnceLock<std::result::Result<MeanStep, crate::DrillError>>,
}

impl Entry {
    /// the mean step of the model with the law of `params` and its time step (the same for
    /// every run of this entry: they are part of its key), built with `kernel` the first time.
    pub fn mean(&self, params: &Params, kernel: Kernel) -> Result<&MeanStep> {
        self.mean
            .get_or_init(|| kernels::dispatch(kernel, Build(params, self)))
            .as_ref()
            .map_err(Clone::clone)
    }
}

/// the mean step of an entry as a [`Task`]: its setup compiled for the kernel.
struct Build<'b>(&'b Params, &'b Entry);

impl Task for Build<'_> {
    type Output = Result<MeanStep>;

    #[inline(always)]
    fn run(self, kernel: Kernel) -> Result<MeanStep> {
        mean_step(self.0, &self.1.model, &self.1.rows, kernel)
    }
}

#[inline(always)]
fn mean_step(
    params: &Params,
    model: &DynamicModel,
    rows: &OutputRows,
    kernel: Kernel,
) -> Result<MeanStep> {
    let dt = params.integration.time_step;
    let germs = Germs::default();
    let law = BitRock::new(&params.bit_rock, None);
    match &model.structure {
        Structure::Modal { omega, rigid, .. } => {
            let sys = dense_system(model, omega, *rigid, &germs, dt)?;
            let start = Start::new(model, &sys, &law);
            // the schedule is the run's; the coefficients do not depend on it.
            let run = Run::new(params, model, rows, Record::Nothing, None);
            let spectral = SpectralStepper::new(&sys, &run.drive(), &start.state, kernel).ok();
            Ok(MeanStep::Reduced {
                sys,
                spectral,
                start,
            })
        }
        Structure::Full { .. } => {
            let sys = tri_system(model, &germs, dt)?;
            let start = Start::new(model, &sys, &law);
            Ok(MeanStep::Full { sys, start })
        }
    }
}

type Slots = Vec<(String, Arc<Entry>)>;

fn slots() -> &'static Mutex<Slots> {
    static SLOTS: OnceLock<Mutex<Slots>> = OnceLock::new();
    SLOTS.get_or_init(|| Mutex::new(Vec::with_capacity(CAPACITY)))
}

/// a section as part of a key (serde_json writes every `f64` so that it reads back to the
/// same bits).
fn json<T: serde::Serialize>(section: &T) -> String {
    serde_json::to_string(section).expect("parameters serialise")
}

/// the key of a model of `params` at `rpm`, `wob` run by `kernel`.
fn key(params: &Params, rpm: f64, wob: f64, kernel: Kernel) -> String {
    format!(
        "{}|{}|{}|{}|{:x}|{:x}|{:x}|{}",
        json(&params.string),
        json(&params.bit_rock),
        json(&params.damping),
        json(&params.model),
        rpm.to_bits(),
        wob.to_bits(),
        params.integration.time_step.to_bits(),
        kernel.name()
    )
}

/// the cached model of `params` at `rpm` (rev/min) and `f_c = wob` (N) for runs with
/// `kernel`, built if absent (the parameters are validated first, as by
/// [`DynamicModel::new`]).
pub fn entry(params: &Params, rpm: f64, wob: f64, kernel: Kernel) -> Result<Arc<Entry>> {
    params.validate()?;
    let k = key(params, rpm, wob, kernel);
    {
        let mut s = slots().lock().unwrap_or_else(|e| e.into_inner());
        if let Some(i) = s.iter().position(|(key, _)| *key == k) {
            let hit = s.remove(i);
            let e = hit.1.clone();
            s.push(hit);
            return Ok(e);
        }
    }
    let model = DynamicModel::new(params, rpm, wob)?;
    let rows = output_rows(&model);
    let e = Arc::new(Entry {
        model,
        rows,
        mean: OnceLock::new(),
    });
    let mut s = slots().lock().unwrap_or_else(|e| e.into_inner());
    if let Some((_, other)) = s.iter().find(|(key, _)| *key == k) {
        return Ok(other.clone());
    }
    if s.len() >= CAPACITY {
        s.remove(0);
    }
    s.push((k, e.clone()));
    Ok(e)
}

/// empties the cache (the entries in use stay alive with their users).
pub fn clear() {
    slots().lock().unwrap_or_else(|e| e.into_inner()).clear();
}

/// the number of entries in the cache.
pub fn len() -> usize {
    slots().lock().unwrap_or_else(|e| e.into_inner()).len()
}
