//! the Monte Carlo runner (Section 3.3): realizations in parallel with rayon, each on its own
//! random stream, so that the results do not depend on the number of threads.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use rayon::prelude::*;

use super::batch::run_batch_with;
use super::{run_with, Record, RunOptions, Simulation};
use crate::error::{DrillError, Result};
use crate::kernels::Kernel;
use crate::modal::Structure;
use crate::params::Params;
use crate::response::Metrics;
use crate::uncertainty::{draw_germs, Germs};

/// one realization's metrics and, when kept, its decimated `(time, bit speed)`.
type Outcome = (
    std::result::Result<Metrics, DrillError>,
    Option<(Vec<f64>, Vec<f64>)>,
);

#[derive(Debug, Clone)]
pub struct McOptions {
    /// index of the first realization (realization `j` uses stream `j`).
    pub first: usize,
    pub count: usize,
    pub seed: u64,
    /// worker threads; `None`: rayon's default (the number of cores).
    pub threads: Option<usize>,
    /// keep the decimated bit speed of the first `keep_bit_speed` realizations.
    pub keep_bit_speed: usize,
    /// integrate realizations in batches ([`super::run_batch`]; the results are the same
    /// bits either way, only the time differs).
    pub batch: bool,
    /// the widest batch (`None`: [`super::batch::widest`]; 4 for batches of four only).
    pub lanes: Option<usize>,
    /// the kernel of every realization; `None`: [`crate::kernels::active`] at the start.
    pub kernel: Option<Kernel>,
    /// take the displacement norm (`displacement_norm_integral`, for `conv(n_s)`); without it
    /// that metric is NaN and every other one has the same bits (at 30 + 60 modes the norm is
    /// about a fifth of a realization).
    pub displacement_norm: bool,
}

impl McOptions {
    /// realizations `first .. first + count` of `seed`, on `threads` threads, no histories,
    /// with the displacement norm.
    pub fn new(first: usize, count: usize, seed: u64, threads: Option<usize>) -> Self {
        Self {
            first,
            count,
            seed,
            threads,
            keep_bit_speed: 0,
            batch: true,
            lanes: None,
            kernel: None,
            displacement_norm: true,
        }
    }
}

#[derive(Debug, Clone)]
pub struct McOutput {
    /// one entry per realization, in order.
    pub results: Vec<std::result::Result<Metrics, DrillError>>,
    pub time: Vec<f64>,
    pub bit_speed: Vec<Vec<f64>>,
}

/// runs realizations `first .. first + count` at `rpm` (rev/min) and `f_c = wob` (N).
/// `progress` counts finished realizations; setting `cancel` stops every worker within
/// about a thousand time steps and returns `DrillError::Cancelled`.
pub fn run_monte_carlo(
    params: &Params,
    rpm: f64,
    wob: f64,
    opts: &McOptions,
    progress: &AtomicUsize,
    cancel: &AtomicBool,
) -> Result<McOutput> {
    let options = RunOptions {
        kernel: opts.kernel,
        displacement_norm: opts.displacement_norm,
        ..RunOptions::default()
    };
    let kernel = options.kernel()?;
    let options = RunOptions {
        kernel: Some(kernel),
        ..options
    };
    if opts.threads == Some(0) {
        return Err(DrillError::invalid(
            "threads",
            "must be >= 1 (or None for all cores), got 0",
        ));
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads.unwrap_or(0))
        .build()
        .map_err(|e| DrillError::Numerical(format!("thread pool: {e}")))?;
    // the model of the operating point, built once per process ([`super::cache`]: the same
    // bits as a fresh one).
    let entry = pool.install(|| super::cache::entry(params, rpm, wob, kernel))?;
    let model = &entry.model;
    let (n, rigid) = match &model.structure {
        Structure::Modal { omega, rigid, .. } => (omega.len(), *rigid),
        Structure::Full { .. } => {
            let u = &params.uncertainty;
            for (field, d) in [
                ("uncertainty.mass", u.mass),
                ("uncertainty.damping", u.damping),
                ("uncertainty.stiffness", u.stiffness),
            ] {
                if d != 0.0 {
                    return Err(DrillError::invalid(
                        field,
                        format!(
                            "must be 0 with model.kind = \"full\": the nonparametric structural \
                             uncertainties act on a reduced model, got {d}"
                        ),
                    ));
                }
            }
            (model.n, 0)
        }
    };
    // realizations `first + i` for `i` in `b B .. (b + 1) B`, integrated together (the same
    // bits as one by one), `B` the widest batch of the kernel for this model, narrower when
    // there would be fewer batches than threads. batches are fixed by the realization index
    // and the thread count, never by the thread that runs them, and each realization keeps
    // its own stream.
    let width = opts.lanes.unwrap_or_else(|| {
        let widest = super::batch::widest(kernel, model);
        super::batch::width_for(widest, opts.count, pool.current_num_threads())
    });
    let width = width.max(1);
    let batch = |b: usize| -> Vec<Outcome> {
        let range = b * width..((b + 1) * width).min(opts.count);
        let len = range.len();
        if cancel.load(Ordering::Relaxed) {
            return (0..len)
                .map(|_| (Err(DrillError::Cancelled), None))
                .collect();
        }
        let keep: Vec<bool> = range.clone().map(|i| i < opts.keep_bit_speed).collect();
        let records: Vec<Record> = keep
            .iter()
            .map(|&k| if k { Record::BitSpeed } else { Record::Nothing })
            .collect();
        let drawn: Vec<Result<Germs>> = range
            .map(|i| draw_germs(params, n, rigid, opts.seed, (opts.first + i) as u64))
            .collect();
        let out: Vec<Result<Simulation>> = if opts.batch && drawn.iter().all(|g| g.is_ok()) {
            let germs: Vec<Germs> = drawn.into_iter().map(|g| g.expect("checked")).collect();
            run_batch_with(
                params,
                model,
                &germs,
                &records,
                Some(cancel),
                options,
                Some(width),
            )
        } else {
            drawn
                .into_iter()
                .zip(&records)
                .map(|(g, &r)| {
                    g.and_then(|g| run_with(params, model, &g, r, Some(cancel), options))
                })
                .collect()
        };
        progress.fetch_add(len, Ordering::Relaxed);
        out.into_iter()
            .zip(keep)
            .map(|(o, k)| match o {
                Ok(sim) => {
                    let h = k.then_some((sim.history.time, sim.history.bit_speed));
                    (Ok(sim.metrics), h)
                }
                Err(e) => (Err(e), None),
            })
            .collect()
    };
    let batches = opts.count.div_ceil(width);
    let all: Vec<Outcome> = pool
        .install(|| (0..batches).into_par_iter().map(batch).collect::<Vec<_>>())
        .into_iter()
        .flatten()
        .collect();
    if cancel.load(Ordering::Relaxed) {
        return Err(DrillError::Cancelled);
    }
    let mut time = Vec::new();
    let mut bit_speed = Vec::new();
    let mut results = Vec::with_capacity(all.len());
    for (r, h) in all {
        if let Some((t, w)) = h {
            time = t;
            bit_speed.push(w);
        }
        results.push(r);
    }
    Ok(McOutput {
        results,
        time,
        bit_speed,
    })
}
