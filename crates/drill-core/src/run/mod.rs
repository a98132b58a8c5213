//! runs of the model: one realization ([`simulate`], [`run`]), the deterministic runs at
//! several speeds together ([`simulate_speeds`]), a batch of realizations integrated
//! together ([`run_batch`]) and the Monte Carlo ([`montecarlo`]), all through the
//! one time loop of [`time_loop`].
//!
//! a run starts from the rigid motion (SPEC 3), takes the spectral step of a reduced model
//! when its step map is safely diagonalisable (the dense step otherwise) or the tridiagonal
//! step of the full-order model, and computes its metrics on the window at every step.

pub mod batch;
pub mod cache;
pub mod montecarlo;
pub(crate) mod setup;
pub mod speeds;
pub(crate) mod time_loop;

use std::sync::atomic::AtomicBool;

pub use batch::{run_batch, widest, width_for, BATCH, L1_BUDGET};
pub use montecarlo::{run_monte_carlo, McOptions, McOutput};
pub(crate) use setup::{Run, Start};
pub use speeds::simulate_speeds;

use crate::bitrock::BitRock;
use crate::error::Result;
use crate::kernels::{self, Kernel, Task};
use crate::modal::{DynamicModel, Structure};
use crate::newmark::near_form::{block_diagonalise_near, MapForm};
use crate::newmark::{
    Batch, DenseSystem, Drive, LinearSystem, NewmarkStepper, SpectralBatch, SpectralStepper,
    Steppers, TriBatch,
};
use crate::params::Params;
pub use crate::response::{History, Record, Simulation};
use crate::uncertainty::Germs;
use setup::{bit_solver, dense_system, mean_map, output_rows, tri_system};
use time_loop::{Lane, TimeLoop};

/// the deterministic run at `rpm` (rev/min) and reaction `f_c = wob` (N): its model and mean
/// step from the process-wide [`cache`] (built on the first call at this point).
pub fn simulate(params: &Params, rpm: f64, wob: f64, record: Record) -> Result<Simulation> {
    let kernel = kernels::active()?;
    let entry = cache::entry(params, rpm, wob, kernel)?;
    let mean = entry.mean(params, kernel)?;
    kernels::dispatch(
        kernel,
        Mean {
            params,
            entry: &entry,
            mean,
            record,
        },
    )
}

/// the run of a cached model's mean step, as a [`Task`].
struct Mean<'m> {
    params: &'m Params,
    entry: &'m cache::Entry,
    mean: &'m cache::MeanStep,
    record: Record,
}

impl Task for Mean<'_> {
    type Output = Result<Simulation>;

    #[inline(always)]
    fn run(self, kernel: Kernel) -> Self::Output {
        let Self {
            params,
            entry,
            mean,
            record,
        } = self;
        let model = &entry.model;
        let law = BitRock::new(&params.bit_rock, None);
        let run = Run::new(params, model, &entry.rows, record, None);
        let drive = run.drive();
        match mean {
            cache::MeanStep::Reduced {
                sys,
                spectral,
                start,
            } => {
                let solver = bit_solver(params, model, sys, law);
                let s0 = start.clone();
                if let Some(tpl) = spectral {
                    let stepper = tpl.for_run(drive.schedule, kernel);
                    let mut batch = SpectralBatch::<f64, 1>::new([stepper]);
                    return alone(kernel, Lane { run, solver, s0 }, &mut batch);
                }
                let n = s0.state.q.len();
                let stepper = NewmarkStepper::new(sys, &drive, s0.state.clone());
                alone(
                    kernel,
                    Lane { run, solver, s0 },
                    &mut Steppers::new([stepper], n),
                )
            }
            cache::MeanStep::Full { sys, start } => {
                let solver = bit_solver(params, model, sys, law);
                let s0 = start.clone();
                let mut batch = TriBatch::<f64, 1>::new(sys, [&drive], [&model.load], [&s0.state]);
                alone(kernel, Lane { run, solver, s0 }, &mut batch)
            }
        }
    }
}

/// how the linear part of a reduced model's step is computed: both give the same
/// recurrence (to round-off).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum StepForm {
    /// the eigenbasis of the step map ([`crate::newmark::spectral`], `O(n)` per step), or the
    /// dense step when the map is not safely diagonalisable.
    #[default]
    Auto,
    /// the step in the model's coordinates: the dense `2 n²` product of a reduced model, the
    /// tridiagonal solves of the full-order model one DOF at a time (without the lane form of
    /// [`crate::newmark::TriBatch`]; the same bits).
    Dense,
}

/// the choices of a run that do not change its result beyond round-off, and one that leaves
/// out a metric.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunOptions {
    pub form: StepForm,
    /// the kernel; `None`: [`kernels::active`].
    pub kernel: Option<Kernel>,
    /// whether to take the displacement norm (default); without it
    /// `displacement_norm_integral` is NaN (it serves `conv(n_s)` only; every other metric
    /// keeps its bits). at 30 + 60 modes the norm is about a fifth of a realization.
    pub displacement_norm: bool,
}

impl Default for RunOptions {
    /// the default form, the active kernel, with the displacement norm (as
    /// [`McOptions`](crate::run::montecarlo::McOptions)).
    fn default() -> Self {
        RunOptions {
            form: StepForm::default(),
            kernel: None,
            displacement_norm: true,
        }
    }
}

impl RunOptions {
    /// the kernel of a run started now.
    pub(crate) fn kernel(&self) -> Result<Kernel> {
        self.kernel.map_or_else(kernels::active, Ok)
    }
}

/// integrates one realization of `model` with `germs`; setting `cancel` stops it within
/// about a thousand steps.
pub fn run(
    params: &Params,
    model: &DynamicModel,
    germs: &Germs,
    record: Record,
    cancel: Option<&AtomicBool>,
) -> Result<Simulation> {
    run_with(params, model, germs, record, cancel, RunOptions::default())
}

/// [`run`] with a choice of step form and of kernel.
pub fn run_with(
    params: &Params,
    model: &DynamicModel,
    germs: &Germs,
    record: Record,
    cancel: Option<&AtomicBool>,
    options: RunOptions,
) -> Result<Simulation> {
    let kernel = options.kernel()?;
    kernels::dispatch(
        kernel,
        Single {
            params,
            model,
            germs,
            record,
            cancel,
            form: options.form,
            norm: options.displacement_norm,
        },
    )
}

/// [`run_with`] as a [`Task`]: the setup of the run (its step map and block form) is compiled
/// for the kernel too.
struct Single<'s> {
    params: &'s Params,
    model: &'s DynamicModel,
    germs: &'s Germs,
    record: Record,
    cancel: Option<&'s AtomicBool>,
    form: StepForm,
    norm: bool,
}

impl Task for Single<'_> {
    type Output = Result<Simulation>;

    #[inline(always)]
    fn run(self, kernel: Kernel) -> Self::Output {
        let Self {
            params,
            model,
            germs,
            record,
            cancel,
            form,
            norm,
        } = self;
        let dt = params.integration.time_step;
        let law = BitRock::new(&params.bit_rock, germs.bit_rock);
        let rows = output_rows(model);
        let run = Run::new(params, model, &rows, record, cancel).with_displacement_norm(norm);
        let drive = run.drive();
        match &model.structure {
            Structure::Modal { omega, rigid, .. } => {
                let sys = dense_system(model, omega, *rigid, germs, dt)?;
                let solver = bit_solver(params, model, &sys, law);
                let s0 = Start::new(model, &sys, &law);
                if form == StepForm::Auto {
                    let near = mean_map(model, omega, *rigid, &drive);
                    if let Ok(stepper) =
                        SpectralStepper::near(&sys, &drive, &s0.state, kernel, near)
                    {
                        let mut batch = SpectralBatch::<f64, 1>::new([stepper]);
                        return alone(kernel, Lane { run, solver, s0 }, &mut batch);
                    }
                }
                let n = s0.state.q.len();
                let stepper = NewmarkStepper::new(&sys, &drive, s0.state.clone());
                alone(
                    kernel,
                    Lane { run, solver, s0 },
                    &mut Steppers::new([stepper], n),
                )
            }
            Structure::Full { .. } => {
                let sys = tri_system(model, germs, dt)?;
                let solver = bit_solver(params, model, &sys, law);
                let s0 = Start::new(model, &sys, &law);
                if form == StepForm::Dense {
                    let n = s0.state.q.len();
                    let stepper = NewmarkStepper::new(&sys, &drive, s0.state.clone());
                    return alone(
                        kernel,
                        Lane { run, solver, s0 },
                        &mut Steppers::new([stepper], n),
                    );
                }
                let mut batch = TriBatch::<f64, 1>::new(&sys, [&drive], [&model.load], [&s0.state]);
                alone(kernel, Lane { run, solver, s0 }, &mut batch)
            }
        }
    }
}

/// the time loop of one realization: a batch of one lane (inside the dispatch of its run).
#[inline(always)]
fn alone<B: Batch<f64, 1>>(kernel: Kernel, lane: Lane, batch: &mut B) -> Result<Simulation> {
    let lanes = [lane];
    let [result] = TimeLoop::<_, f64, 1>::new(&lanes, batch).run(kernel);
    result
}

/// whether a run of the reduced `model` with `germs` takes the spectral step (rather than
/// falling back to the dense one); `false` for the full-order model.
pub fn uses_spectral_step(params: &Params, model: &DynamicModel, germs: &Germs) -> Result<bool> {
    Ok(spectral_chunks(params, model, germs)?.is_some())
}

/// [`compact_chunks`] of a run that takes the spectral step, `None` otherwise.
fn spectral_chunks(
    params: &Params,
    model: &DynamicModel,
    germs: &Germs,
) -> Result<Option<(usize, usize)>> {
    let law = BitRock::new(&params.bit_rock, germs.bit_rock);
    step_setup(params, model, germs, |sys, drive, near| {
        let s0 = Start::new(model, sys, &law);
        SpectralStepper::near(sys, drive, &s0.state, Kernel::Portable, near)
            .ok()
            .map(|s| s.compact_chunks())
    })
}

/// whether the block form of the step map of a run of the reduced `model` with `germs` is found
/// from the mean model's ([`crate::newmark::near_form`]), rather than by the map's own dense
/// eigendecomposition; `false` for the full-order model.
pub fn uses_near_form(params: &Params, model: &DynamicModel, germs: &Germs) -> Result<bool> {
    step_setup(params, model, germs, |sys, drive, near| {
        near.is_some_and(|near| {
            let t = SpectralStepper::step_map(sys, drive);
            block_diagonalise_near(&t, 2 * sys.dim(), near).is_ok()
        })
    })
}

/// the chunks of the block loop of a run of the reduced `model` with `germs` that hold compact
/// pairs only ([`crate::kernels::blocks`]), and all its chunks; `(0, 0)` for the full-order
/// model or a run that takes the dense step.
pub fn compact_chunks(
    params: &Params,
    model: &DynamicModel,
    germs: &Germs,
) -> Result<(usize, usize)> {
    Ok(spectral_chunks(params, model, germs)?.unwrap_or((0, 0)))
}

/// `f` of the random system of a run of the reduced `model` with `germs`, its drive and the
/// mean model's block form; `T::default()` (`None`, `false`) for the full-order model.
fn step_setup<T: Default>(
    params: &Params,
    model: &DynamicModel,
    germs: &Germs,
    f: impl FnOnce(&DenseSystem, &Drive, Option<&MapForm>) -> T,
) -> Result<T> {
    let Structure::Modal { omega, rigid, .. } = &model.structure else {
        return Ok(T::default());
    };
    let sys = dense_system(model, omega, *rigid, germs, params.integration.time_step)?;
    let rows = output_rows(model);
    let run = Run::new(params, model, &rows, Record::Nothing, None);
    let drive = run.drive();
    Ok(f(&sys, &drive, mean_map(model, omega, *rigid, &drive)))
}
