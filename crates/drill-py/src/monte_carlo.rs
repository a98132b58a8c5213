//! the Monte Carlo (core: `drill_core::run::montecarlo`): the run on a worker thread, the GIL
//! released; the calling thread reports progress and watches for Ctrl-C.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc::{self, RecvTimeoutError};
use std::time::Duration;

use drill_core::{McOptions, McOutput, Metrics};
use numpy::{IntoPyArray, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

use crate::errors::to_py;
use crate::params::parse;

/// runs `work` on a worker thread with the GIL released; meanwhile, every 50 ms, checks for
/// Ctrl-C and calls `progress(done)` when `done` changed. a Python error there sets `cancel`
/// and is returned once the worker stops. the calling thread wakes as soon as the worker is
/// done (not at the next 50 ms tick).
fn with_progress<T: Send>(
    py: Python<'_>,
    progress: Option<&Py<PyAny>>,
    done: &AtomicUsize,
    cancel: &AtomicBool,
    work: impl FnOnce() -> T + Send,
) -> PyResult<T> {
    let (out, py_err) = py.detach(|| {
        std::thread::scope(|s| {
            let (tx, rx) = mpsc::channel();
            s.spawn(move || {
                // the receiver lives until the scope ends.
                let _ = tx.send(work());
            });
            let mut py_err: Option<PyErr> = None;
            let mut reported = usize::MAX;
            loop {
                match rx.recv_timeout(Duration::from_millis(50)) {
                    Ok(out) => break (out, py_err),
                    Err(RecvTimeoutError::Disconnected) => panic!("monte carlo worker panicked"),
                    Err(RecvTimeoutError::Timeout) => {}
                }
                if py_err.is_some() {
                    continue;
                }
                let r = Python::attach(|py| -> PyResult<()> {
                    py.check_signals()?;
                    let n = done.load(Ordering::Relaxed);
                    if let Some(cb) = progress {
                        if n != reported {
                            cb.call1(py, (n,))?;
                            reported = n;
                        }
                    }
                    Ok(())
                });
                if let Err(e) = r {
                    cancel.store(true, Ordering::Relaxed);
                    py_err = Some(e);
                }
            }
        })
    });
    match py_err {
        Some(e) => Err(e),
        None => Ok(out),
    }
}

/// the dict of `monte_carlo` (see its docstring).
fn output_dict<'py>(py: Python<'py>, out: McOutput, first: usize) -> PyResult<Bound<'py, PyDict>> {
    let metrics = PyDict::new(py);
    for (k, name) in Metrics::names().iter().enumerate() {
        let col: Vec<f64> = out
            .results
            .iter()
            .map(|r| r.as_ref().map_or(f64::NAN, |m| m.pairs()[k].1))
            .collect();
        metrics.set_item(*name, col.into_pyarray(py))?;
    }
    let failed = PyList::empty(py);
    let mut ok = Vec::with_capacity(out.results.len());
    for (i, r) in out.results.iter().enumerate() {
        ok.push(r.is_ok());
        if let Err(e) = r {
            failed.append(PyTuple::new(
                py,
                [
                    (first + i).into_pyobject(py)?.into_any(),
                    e.to_string().into_pyobject(py)?.into_any(),
                ],
            )?)?;
        }
    }
    let d = PyDict::new(py);
    d.set_item("metrics", metrics)?;
    d.set_item("ok", ok.into_pyarray(py))?;
    d.set_item("failed", failed)?;
    d.set_item("time", out.time.into_pyarray(py))?;
    let (rows, cols) = (
        out.bit_speed.len(),
        out.bit_speed.first().map_or(0, Vec::len),
    );
    let flat: Vec<f64> = out.bit_speed.into_iter().flatten().collect();
    let bs: Bound<'py, PyArray2<f64>> = if rows == 0 {
        PyArray2::zeros(py, [0, 0], false)
    } else {
        flat.into_pyarray(py).reshape([rows, cols])?
    };
    d.set_item("bit_speed", bs)?;
    Ok(d)
}

/// monte_carlo(params_json: str, rpm: float, wob: float, first: int, count: int, seed: int, threads: int | None = None, progress: Callable[[int], None] | None = None, keep_bit_speed: int = 0, displacement_norm: bool = True) -> dict[str, object]
///
/// Realizations ``first .. first + count`` of the stochastic model (rayon, GIL released).
///
/// Returns ``{"metrics": {key: float64 array (count,)}, "ok": bool array (count,),
/// "failed": [(index, message), ...], "time": array (nt,), "bit_speed": array (k, nt)}``
/// where ``bit_speed`` holds the decimated bit speed of the first ``keep_bit_speed``
/// realizations of the chunk. ``progress(done)`` is called from the calling thread about
/// every 0.1 s. Ctrl-C cancels within a second and raises KeyboardInterrupt. With
/// ``displacement_norm=False`` the metric ``displacement_norm_integral`` (for conv(n_s)) is
/// NaN and not computed; every other metric has the same bits.
#[pyfunction]
#[pyo3(signature = (params_json, rpm, wob, first, count, seed, threads=None, progress=None, keep_bit_speed=0, displacement_norm=true))]
// the Python signature, kept for compatibility.
#[allow(clippy::too_many_arguments)]
pub fn monte_carlo<'py>(
    py: Python<'py>,
    params_json: &str,
    rpm: f64,
    wob: f64,
    first: usize,
    count: usize,
    seed: u64,
    threads: Option<usize>,
    progress: Option<Py<PyAny>>,
    keep_bit_speed: usize,
    displacement_norm: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let params = parse(params_json)?;
    let opts = McOptions {
        keep_bit_speed,
        displacement_norm,
        ..McOptions::new(first, count, seed, threads)
    };
    let (done, cancel) = (AtomicUsize::new(0), AtomicBool::new(false));
    let out = with_progress(py, progress.as_ref(), &done, &cancel, || {
        drill_core::run_monte_carlo(&params, rpm, wob, &opts, &done, &cancel)
    })?
    .map_err(to_py)?;
    if let Some(cb) = &progress {
        cb.call1(py, (count,))?;
    }
    output_dict(py, out, first)
}
