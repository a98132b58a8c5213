//! python bindings of drill-core: parameters come in as JSON (the engine's serde schema),
//! results go out as dicts of owned numpy arrays; every long call releases the GIL.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Duration;

use drill_core::metrics::Metrics;
use drill_core::{DrillError, Params};

fn internal(message: String) -> PyErr {
    PyRuntimeError::new_err(message)
}
use numpy::{IntoPyArray, PyArray2, PyArrayMethods};
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

/// an instance of the exception class `name` of `drillopt.errors` (the one hierarchy, pure
/// python), or a RuntimeError if that module cannot be imported.
fn exception(py: Python<'_>, name: &str, message: String) -> PyErr {
    match py
        .import("drillopt.errors")
        .and_then(|m| m.getattr(name))
        .and_then(|cls| cls.call1((message.clone(),)))
    {
        Ok(obj) => PyErr::from_value(obj),
        Err(_) => internal(message),
    }
}

/// maps every engine error onto the python hierarchy.
fn to_py(py: Python<'_>, e: DrillError) -> PyErr {
    let msg = e.to_string();
    match e {
        DrillError::InvalidParameter { .. } => exception(py, "InvalidParameterError", msg),
        DrillError::NonConvergence { .. } | DrillError::NonFinite { .. } => {
            exception(py, "ConvergenceError", msg)
        }
        DrillError::Numerical(_) => exception(py, "NumericalError", msg),
        DrillError::Cancelled => PyKeyboardInterrupt::new_err("cancelled"),
    }
}

/// parses and validates the engine parameters; errors name the field (`section.key`).
fn parse(py: Python<'_>, params_json: &str) -> PyResult<Params> {
    let de = &mut serde_json::Deserializer::from_str(params_json);
    let params: Params = serde_path_to_error::deserialize(de).map_err(|e| {
        let field = e.path().to_string();
        exception(
            py,
            "InvalidParameterError",
            format!("{field}: {}", e.inner()),
        )
    })?;
    params.validate().map_err(|e| to_py(py, e))?;
    Ok(params)
}

fn metrics_dict<'py>(py: Python<'py>, m: &Metrics) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (k, v) in m.pairs() {
        d.set_item(k, v)?;
    }
    Ok(d)
}

/// The engine parameters of the paper (Appendix D, 4 + 7 + 2 modes) as a JSON object.
#[pyfunction]
fn default_parameters() -> String {
    serde_json::to_string(&Params::default()).expect("serialisable")
}

/// Parse and validate engine parameters; raise InvalidParameterError naming the field.
#[pyfunction]
fn validate(py: Python<'_>, params_json: &str) -> PyResult<()> {
    parse(py, params_json).map(|_| ())
}

/// One deterministic run at `rpm` (rev/min) and `wob` (N): `(metrics, history)`, SI units.
#[pyfunction]
fn simulate<'py>(
    py: Python<'py>,
    params_json: &str,
    rpm: f64,
    wob: f64,
) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>)> {
    let params = parse(py, params_json)?;
    let sim = py
        .detach(|| drill_core::simulate(&params, rpm, wob, drill_core::Record::All))
        .map_err(|e| to_py(py, e))?;
    let h = sim.history;
    let hist = PyDict::new(py);
    hist.set_item("time", h.time.into_pyarray(py))?;
    hist.set_item("bit_displacement", h.bit_displacement.into_pyarray(py))?;
    hist.set_item(
        "rate_of_penetration",
        h.rate_of_penetration.into_pyarray(py),
    )?;
    hist.set_item("bit_speed", h.bit_speed.into_pyarray(py))?;
    hist.set_item("weight_on_bit", h.weight_on_bit.into_pyarray(py))?;
    hist.set_item("torque_on_bit", h.torque_on_bit.into_pyarray(py))?;
    hist.set_item("von_mises_stress", h.von_mises_stress.into_pyarray(py))?;
    Ok((metrics_dict(py, &sim.metrics)?, hist))
}

/// Realizations `first .. first + count` of the stochastic model (rayon, GIL released).
#[pyfunction]
#[pyo3(signature = (params_json, rpm, wob, first, count, seed, threads=None, progress=None, keep_bit_speed=0))]
#[allow(clippy::too_many_arguments)]
fn monte_carlo<'py>(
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
) -> PyResult<Bound<'py, PyDict>> {
    let params = parse(py, params_json)?;
    if threads == Some(0) {
        return Err(exception(
            py,
            "InvalidParameterError",
            "threads: must be >= 1 (or None for all cores), got 0".into(),
        ));
    }
    let opts = drill_core::McOptions {
        keep_bit_speed,
        ..drill_core::McOptions::new(first, count, seed, threads)
    };
    let done = AtomicUsize::new(0);
    let cancel = AtomicBool::new(false);
    // the run goes on a worker thread; this thread reports progress and watches for Ctrl-C.
    let (out, py_err) = py.detach(|| {
        std::thread::scope(|s| {
            let worker =
                s.spawn(|| drill_core::run_monte_carlo(&params, rpm, wob, &opts, &done, &cancel));
            let mut py_err: Option<PyErr> = None;
            let mut reported = usize::MAX;
            while !worker.is_finished() {
                std::thread::sleep(Duration::from_millis(50));
                if py_err.is_some() {
                    continue;
                }
                let r = Python::attach(|py| -> PyResult<()> {
                    py.check_signals()?;
                    let n = done.load(Ordering::Relaxed);
                    if let Some(cb) = &progress {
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
            (worker.join().expect("monte carlo worker panicked"), py_err)
        })
    });
    if let Some(e) = py_err {
        return Err(e);
    }
    let out = out.map_err(|e| to_py(py, e))?;
    if let Some(cb) = &progress {
        cb.call1(py, (count,))?;
    }
    let metrics = PyDict::new(py);
    let failed = PyList::empty(py);
    let mut ok = Vec::with_capacity(count);
    for (k, name) in Metrics::names().iter().enumerate() {
        let col: Vec<f64> = out
            .results
            .iter()
            .map(|r| r.as_ref().map_or(f64::NAN, |m| m.pairs()[k].1))
            .collect();
        metrics.set_item(*name, col.into_pyarray(py))?;
    }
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
    let bs = if out.bit_speed.is_empty() {
        numpy::PyArray2::<f64>::zeros(py, [0, 0], false)
    } else {
        PyArray2::from_vec2(py, &out.bit_speed).map_err(|e| internal(e.to_string()))?
    };
    d.set_item("bit_speed", bs)?;
    Ok(d)
}

/// `size` samples (size, dim, dim) of the SE+ germ of Soize (Appendix A).
#[pyfunction]
fn se_plus<'py>(
    py: Python<'py>,
    dim: usize,
    dispersion: f64,
    size: usize,
    seed: u64,
) -> PyResult<Bound<'py, numpy::PyArray3<f64>>> {
    let flat = py
        .detach(|| drill_core::germ::se_plus(dim, dispersion, size, seed))
        .map_err(|e| to_py(py, e))?;
    flat.into_pyarray(py).reshape([size, dim, dim])
}

/// Natural frequencies (Hz) of the prestressed string at `wob` (N), rigid modes first.
#[pyfunction]
fn modes<'py>(py: Python<'py>, params_json: &str, wob: f64) -> PyResult<Bound<'py, PyDict>> {
    let params = parse(py, params_json)?;
    let f = py
        .detach(|| drill_core::model::frequencies(&params, wob))
        .map_err(|e| to_py(py, e))?;
    let hz = |v: Vec<f64>| -> Vec<f64> {
        v.into_iter()
            .map(|w| w / (2.0 * std::f64::consts::PI))
            .collect()
    };
    let d = PyDict::new(py);
    d.set_item("free_free_axial", hz(f.free_free_axial).into_pyarray(py))?;
    d.set_item(
        "free_free_torsional",
        hz(f.free_free_torsional).into_pyarray(py),
    )?;
    d.set_item(
        "clamped_top_torsional",
        hz(f.clamped_top_torsional).into_pyarray(py),
    )?;
    Ok(d)
}

/// The prestressed state u_S (Eq. 22) as an array (nodes, 2) of (u in m, theta in rad).
#[pyfunction]
fn static_displacement<'py>(
    py: Python<'py>,
    params_json: &str,
    wob: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let params = parse(py, params_json)?;
    let fe = drill_core::fem::FeModel::new(&params, wob).map_err(|e| to_py(py, e))?;
    let rows: Vec<Vec<f64>> = fe
        .static_displacement
        .iter()
        .map(|&u| vec![u, 0.0])
        .collect();
    PyArray2::from_vec2(py, &rows).map_err(|e| internal(e.to_string()))
}

/// Rainflow cycles (ASTM E1049-85) of a series: arrays `(ranges, means, counts)`.
#[pyfunction]
fn rainflow_cycles<'py>(py: Python<'py>, series: Vec<f64>) -> PyResult<Bound<'py, PyTuple>> {
    let cycles = drill_core::metrics::rainflow(&series);
    let ranges: Vec<f64> = cycles.iter().map(|c| c.range).collect();
    let means: Vec<f64> = cycles.iter().map(|c| c.mean).collect();
    let counts: Vec<f64> = cycles.iter().map(|c| c.count).collect();
    PyTuple::new(
        py,
        [
            ranges.into_pyarray(py).into_any(),
            means.into_pyarray(py).into_any(),
            counts.into_pyarray(py).into_any(),
        ],
    )
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    // the error classes are those of drillopt.errors (pure python), re-exported here.
    let errors = py.import("drillopt.errors")?;
    for name in [
        "DrillError",
        "InvalidParameterError",
        "ConvergenceError",
        "NumericalError",
    ] {
        m.add(name, errors.getattr(name)?)?;
    }
    m.add_function(wrap_pyfunction!(default_parameters, m)?)?;
    m.add_function(wrap_pyfunction!(validate, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(monte_carlo, m)?)?;
    m.add_function(wrap_pyfunction!(se_plus, m)?)?;
    m.add_function(wrap_pyfunction!(modes, m)?)?;
    m.add_function(wrap_pyfunction!(static_displacement, m)?)?;
    m.add_function(wrap_pyfunction!(rainflow_cycles, m)?)?;
    Ok(())
}
