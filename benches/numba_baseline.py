"""An independent numba implementation of the engine's algorithm: the benchmark baseline and a
cross-check of the engine.

    python benches/numba_baseline.py                 # cross-check, then the timing table
    python benches/numba_baseline.py --quick         # fewer repeats and realizations
    python benches/numba_baseline.py --json out.json # also write every number
    python benches/numba_baseline.py --check-only    # the cross-check alone (exit 1 on failure)
    python benches/numba_baseline.py --timing-only

The model of SPEC 1-4 is built in NumPy (``numba_model.py``: finite elements, prestressed state,
geometric stiffness, modes by ``scipy.linalg.eigh``, the reduced model in the clamped-top and
free-free bases or the full-order model, SE+ germs drawn with NumPy) and integrated by a
``numba.njit`` loop (``numba_kernel.py``: Newmark average acceleration, the plain dense
``2 n^2`` step of a reduced model or the tridiagonal step of the full-order model, Newton on
the two bit velocities, the SPEC 5 metrics at every step of the window).

Cross-check: deterministic runs at 100 RPM / 100 kN, default and paper presets and the
full-order model in both bases, every metric within 1e-6 relative of ``drillopt.simulate``
(the cycle count equal); the SPEC 7 check values (frequencies, static bit displacement, and the
full-order metrics within 1 %); and one-to-one random realizations with a random mass matrix
only, whose germs are exactly ``drillopt.se_plus`` (the engine's mass substream).

Timing, one thread, in one run: numba per realization (germs + operators + loop, after the JIT
warm-up, median of repeats) and the engine's ``drillopt.monte_carlo`` per realization with
``threads=1`` and ``threads=2`` (median of repeats of ``--samples`` realizations), for the
paper's 13-mode model, the default 19-mode model, a 30 + 60-mode model (all with random matrices
and random bit-rock law) and the full-order model (random bit-rock law only). The machine is
shared and noisy: medians are reported, and the numbers are never asserted.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import statistics
import sys
import time
from pathlib import Path
from typing import Any

# one thread for NumPy's BLAS (set before NumPy is imported) and for numba
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import cases  # noqa: E402
import numba  # noqa: E402
import numba_kernel as nk  # noqa: E402
import numba_model as nm  # noqa: E402
import numpy as np  # noqa: E402

import drillopt  # noqa: E402
import drillopt._core  # noqa: E402  (the engine: loaded lazily by the package)
from drillopt import Config  # noqa: E402

RPM, WOB_KN = 100.0, 100.0
REL_TOL = 1e-6
SPEC7_TOL = 0.01
# metrics compared with the engine (newton_iterations_max depends on the Newton path, and
# wall_time_s on the machine)
COMPARED = tuple(k for k in nk.M_KEYS if k != "newton_iterations_max")

# SPEC 7 (full-order model, 100 RPM, 100 kN)
SPEC7_FREQS = {
    "free_free_torsional": [0.838, 1.845, 2.926, 4.029, 5.132, 6.215, 7.225],
    "free_free_axial": [0.0, 1.417, 3.018, 4.726, 6.471],
    "clamped_top_torsional": [0.398, 1.326, 2.381, 3.476, 4.581, 5.678, 6.735],
}
SPEC7_STATIC_BIT_U = 0.4572
SPEC7_METRICS = {
    "rate_of_penetration": 3.236e-3,
    "stick_slip_factor": 0.921,
    "von_mises_max": 187.1,
    "stress_amplitude": 57.4,
    "stress_mean": 129.7,
    "bit_speed_min": 0.954,
    "bit_speed_max": 23.11,
    "fatigue_cycles": 15.0,
    "fatigue_damage": 0.206,
    "weight_on_bit_mean": 99.98e3,  # N, positive in compression (SPEC: mean f_bit -99.98 kN)
}


# ---------------------------------------------------------------------------------------------
# one realization


@dataclasses.dataclass
class Prepared:
    """The arguments of :func:`numba_kernel.integrate` for one realization."""

    args: dict[str, Any]
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray


def _sparse_rows(rows: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    k = max(1, max(int(np.count_nonzero(r)) for r in rows))
    idx = np.zeros((len(rows), k), dtype=np.int64)
    val = np.zeros((len(rows), k))
    lens = np.zeros(len(rows), dtype=np.int64)
    for i, r in enumerate(rows):
        nz = np.flatnonzero(r)
        idx[i, : nz.size] = nz
        val[i, : nz.size] = r[nz]
        lens[i] = nz.size
    return idx, val, lens


def _law(p: dict[str, Any], germ: np.ndarray | None) -> np.ndarray:
    b = p["bit_rock"]
    g = np.eye(2) if germ is None else germ
    return np.array(
        [
            b["a1"],
            b["a2"],
            b["a3"],
            b["a4"],
            b["a5"],
            b["regularization"] ** 2,
            0.0 if germ is None else 1.0,
            g[0, 0],
            g[0, 1],
            g[1, 1],
        ]
    )


def _windows(p: dict[str, Any]) -> tuple[int, int, int, int]:
    ip = p["integration"]
    dt = ip["time_step"]

    def whole(x: float) -> int:
        k = round(x / dt)
        if abs(k * dt - x) > 1e-9 * max(abs(x), dt):
            raise ValueError(f"{x} s is not a whole number of time steps of {dt} s")
        return k

    steps = whole(ip["duration"])
    i0 = whole(ip["window_start"])
    i1 = min(whole(ip["window_end"]), steps)
    every = max(round(ip["history_interval"] / dt), 1)
    return steps, i0, i1, every


def prepare(model: nm.Model, p: dict[str, Any], germs: nm.Germs) -> Prepared:
    """Step operators, rigid-motion start and consistent initial acceleration (SPEC 3)."""
    ip = p["integration"]
    dt = ip["time_step"]
    n = model.n
    hdt, bq = 0.5 * dt, nm.NEWMARK_BETA * dt * dt
    law = _law(p, germs.bit_rock)
    q0 = np.zeros(n)
    v0 = model.v0.copy()
    y0 = model.bit_u @ v0
    y1 = model.bit_theta @ v0 + model.speed_offset
    f0 = nk.bit_law(y0, y1, law)
    p_t = np.vstack([model.bit_u, model.bit_theta])  # P (2 x n)
    dummy2 = np.zeros((1, 1))
    if model.kind == "reduced":
        m, c, k = nm.reduced_matrices(model, germs)
        st = nm.dense_step(model, m, c, k, dt)
        r0 = model.load - c @ v0 - k @ q0 + p_t.T @ np.array(f0[:2])
        a0 = st.a0_operator @ r0
        g = st.g
        dense = dict(at_matrix=st.at_matrix, af=st.af, at=st.at)
        tri, top, ztop = np.zeros((8, n)), -1, 1.0
        gram = model.gram
    else:
        if any(x is not None for x in (germs.mass, germs.damping, germs.stiffness)):
            raise ValueError("structural germs need a reduced model")
        (ma, ca, ka), (mt, ct, kt) = model.fields

        def blocks(x: np.ndarray, y: np.ndarray) -> np.ndarray:
            out = np.zeros((n, n))
            out[: x.shape[0], : x.shape[0]] = x
            out[x.shape[0] :, x.shape[0] :] = y
            return out

        m_, c_, k_ = blocks(ma, mt), blocks(ca, ct), blocks(ka, kt)
        s = m_ + hdt * c_ + bq * k_
        sd, se = nm.tridiagonal(s)
        # S = L D L^T: D_0 = d_0, l_i = e_i / D_i, D_{i+1} = d_{i+1} - l_i e_i
        dd = np.empty(n)
        ll = np.zeros(n)
        dd[0] = sd[0]
        for i in range(n - 1):
            ll[i] = se[i] / dd[i]
            dd[i + 1] = sd[i + 1] - ll[i] * se[i]
        cd, co = nm.tridiagonal(c_)
        kd, ko = nm.tridiagonal(k_)
        if model.top is not None:
            top = int(np.flatnonzero(model.top)[0])
            z = np.linalg.solve(s, model.top)
            ztop = float(z[top])
        else:
            top, z, ztop = -1, np.zeros(n), 1.0
        pad = np.append  # off-diagonals padded to length n
        tri = np.vstack([cd, pad(co, 0.0), kd, pad(ko, 0.0), ll, 1.0 / dd, model.load, z]).astype(
            np.float64
        )
        # H P^T: the bit columns, projected on b g = 0 when the top is constrained
        g = np.linalg.solve(s, p_t.T).T
        if top >= 0:
            g = g - np.outer(g[:, top] / ztop, z)
        h_m, _ = nm.bordered_inverse(m_, model.top)
        r0 = model.load - c_ @ v0 - k_ @ q0 + p_t.T @ np.array(f0[:2])
        a0 = h_m @ r0
        dense = dict(at_matrix=dummy2, af=np.zeros(1), at=np.zeros(1))
        gram = np.ones((1, n))
    hw = hdt * (p_t @ g.T)
    idx, val, lens = _sparse_rows([model.bit_u, model.bit_theta, model.strain, model.twist])
    s = p["string"]
    e_mod = s["young_modulus"]
    steps, i0, i1, every = _windows(p)
    args = dict(
        full=model.kind == "full",
        dt=dt,
        steps=steps,
        i0=i0,
        i1=i1,
        every=every,
        **dense,
        tri=np.ascontiguousarray(tri),
        top=top,
        ztop=ztop,
        g=np.ascontiguousarray(g),
        hw=np.ascontiguousarray(hw),
        rows_idx=idx,
        rows_val=val,
        rows_len=lens,
        speed_offset=model.speed_offset,
        omega_top=model.omega_top,
        law=law,
        tol=float(ip["newton_tolerance"]),
        max_iter=int(ip["newton_max_iterations"]),
        static_strain=model.static_strain,
        stress=np.array(
            [
                0.5 * s["pipe_outer_diameter"],
                e_mod,
                e_mod / (2.0 * (1.0 + s["poisson_ratio"])),
                p["fatigue"]["stress_concentration"],
            ]
        ),
        gram=np.ascontiguousarray(gram),
        theta_sum=np.ascontiguousarray(model.theta_sum, dtype=np.float64),
        theta_count=float(model.theta_count),
    )
    return Prepared(args=args, q=q0, v=v0, a=a0)


_STATUS = {nk.NO_CONVERGENCE: "Newton did not converge", nk.NON_FINITE: "non-finite state"}


def integrate(
    model: nm.Model, p: dict[str, Any], germs: nm.Germs, prep: Prepared | None = None
) -> dict[str, float]:
    """One realization (prepared by :func:`prepare` unless ``prep`` is given): its metrics in
    the engine's public units (stresses in MPa). ``prep``'s state is consumed."""
    if prep is None:
        prep = prepare(model, p, germs)
    a = prep.args
    sigma = np.empty(a["i1"] - a["i0"] + 1)
    out = np.zeros(nk.N_OUT)
    status = nk.integrate(
        a["full"],
        a["dt"],
        a["steps"],
        a["i0"],
        a["i1"],
        a["every"],
        a["at_matrix"],
        a["af"],
        a["at"],
        a["tri"],
        a["top"],
        a["ztop"],
        a["g"],
        a["hw"],
        a["rows_idx"],
        a["rows_val"],
        a["rows_len"],
        a["speed_offset"],
        a["omega_top"],
        prep.q,
        prep.v,
        prep.a,
        a["law"],
        a["tol"],
        a["max_iter"],
        a["static_strain"],
        a["stress"],
        a["gram"],
        a["theta_sum"],
        a["theta_count"],
        sigma,
        out,
    )
    if status != nk.OK:
        step = int(out[15])
        raise drillopt.ConvergenceError(
            f"numba loop: {_STATUS[status]} at step {step} (t = {step * a['dt']:g} s)"
        )
    f = p["fatigue"]
    if f["cycles"] not in ("crossings", "revolutions"):
        raise NotImplementedError(f"fatigue.cycles = {f['cycles']!r}: only crossings, revolutions")
    span = (a["i1"] - a["i0"]) * a["dt"]
    revolutions = model.omega_top * span / (2.0 * math.pi)
    amp, mean, n_cyc, d_window = nk.fatigue(
        sigma,
        f["ultimate_strength"] * 1e-6,
        f["wohler_exponent"],
        f["wohler_coefficient"],
        f["hysteresis"],
        revolutions,
        f["cycles"] == "revolutions",
    )
    drilled = out[12]
    res = dict(zip(nk.M_KEYS, (float(x) for x in out[: len(nk.M_KEYS)]), strict=True))
    res["stress_amplitude"] = amp
    res["stress_mean"] = mean
    res["fatigue_cycles"] = n_cyc
    res["fatigue_damage"] = (
        d_window * f["reference_penetration"] / drilled if drilled > 0.0 else math.inf
    )
    for k in ("von_mises_max", "stress_amplitude", "stress_mean"):
        res[k] *= 1e-6
    res["newton_iterations_total"] = float(out[16])
    return res


def warm_up() -> dict[str, Any]:
    """Compile the numba functions before anything is timed: short runs (0.05 s) of the dense
    and the tridiagonal step, with the mean and the random law. ``cache=True`` keeps the
    machine code in ``benches/__pycache__``, so a second run of the script loads it instead of
    compiling; either way the timed calls never compile. Returns the seconds and whether the
    code was compiled or loaded from the cache."""
    t0 = time.perf_counter()
    p = (
        Config.default()
        .replace(
            **{
                "integration.duration": 0.05,
                "integration.window_start": 0.0,
                "integration.window_end": 0.05,
            }
        )
        .engine_dict()
    )
    for kind in ("reduced", "full"):
        q = dict(p, model=dict(p["model"], kind=kind))
        model = nm.build_model(q, RPM, WOB_KN * 1e3)
        germs = nm.Germs(bit_rock=np.array([[1.001, 0.002], [0.002, 0.999]]))
        integrate(model, q, germs)
        integrate(model, q, nm.Germs())
    seconds = time.perf_counter() - t0
    funcs = (nk.integrate, nk.fatigue, nk.bit_law)
    hits = sum(sum(f.stats.cache_hits.values()) for f in funcs)
    misses = sum(sum(f.stats.cache_misses.values()) for f in funcs)
    return {
        "seconds": seconds,
        "cache_hits": hits,
        "cache_misses": misses,
        "compiled": misses > 0 or hits == 0,
    }


# ---------------------------------------------------------------------------------------------
# cross-check


def _rel(a: float, b: float) -> float:
    if a == b:
        return 0.0
    if not (math.isfinite(a) and math.isfinite(b)):
        return math.inf
    return abs(a - b) / abs(b) if b != 0.0 else math.inf


def compare(ours: dict[str, float], ref: dict[str, float]) -> dict[str, Any]:
    rel = {k: _rel(ours[k], ref[k]) for k in COMPARED}
    ok = all(v <= REL_TOL for v in rel.values()) and ours["fatigue_cycles"] == ref["fatigue_cycles"]
    return {"ok": ok, "rel": rel, "numba": ours, "engine": ref}


def _cases_deterministic() -> list[tuple[str, Config]]:
    d = Config.default()
    return [
        ("default (clamped-top 6+12+1)", d),
        ("paper (free-free 4+7+2)", Config.paper()),
        ("full order, clamped-top", d.replace(**{"model.kind": "full"})),
        ("full order, free-free", d.replace(**{"model.kind": "full", "model.basis": "free-free"})),
    ]


def cross_check(seed: int, verbose: bool = True) -> dict[str, Any]:
    out: dict[str, Any] = {"deterministic": {}, "spec7": {}, "random_mass": {}}
    wob_n = WOB_KN * 1e3
    say = print if verbose else (lambda *a, **k: None)
    all_ok = True

    # SPEC 7: frequencies and the static bit displacement (the NumPy model alone)
    p0 = Config.default().engine_dict()
    fr = nm.frequencies_hz(p0, wob_n)
    eng_fr = drillopt._core.modes(Config.default().engine_json(), wob_n)
    spec7: dict[str, Any] = {}
    for key, want in SPEC7_FREQS.items():
        # SPEC 7 lists the rigid axial mode (0 Hz) but not the rigid torsional one
        first = 1 if key == "free_free_torsional" else 0
        got = fr[key][first : first + len(want)]
        eng = np.asarray(eng_fr[key])[first : first + len(want)]
        spec7[key] = {
            "numba_model": got.tolist(),
            "max_rel_vs_spec": float(
                max(abs(g - w) / w for g, w in zip(got, want, strict=True) if w > 0)
            ),
            "max_rel_vs_engine": float(
                max(_rel(float(g), float(e)) for g, e in zip(got, eng, strict=True) if e > 0)
            ),
        }
        spec7[key]["ok"] = spec7[key]["max_rel_vs_spec"] <= SPEC7_TOL
        all_ok &= spec7[key]["ok"]
    fe = nm.finite_elements(p0, wob_n)
    u_bit = float(fe.static_displacement[-1])
    eng_us = float(
        np.asarray(drillopt._core.static_displacement(Config.default().engine_json(), wob_n))[-1, 0]
    )
    spec7["static_bit_displacement"] = {
        "numba_model": u_bit,
        "rel_vs_spec": abs(u_bit - SPEC7_STATIC_BIT_U) / SPEC7_STATIC_BIT_U,
        "rel_vs_engine": _rel(u_bit, eng_us),
    }
    spec7["static_bit_displacement"]["ok"] = (
        spec7["static_bit_displacement"]["rel_vs_spec"] <= SPEC7_TOL
    )
    all_ok &= spec7["static_bit_displacement"]["ok"]
    out["spec7"] = spec7
    say("SPEC 7, the NumPy model (frequencies in Hz, first modes):")
    for key, v in spec7.items():
        if key == "static_bit_displacement":
            say(
                f"  u_S at the bit = {v['numba_model']:.6f} m: {v['rel_vs_spec']:.2e} from SPEC, "
                f"{v['rel_vs_engine']:.1e} from the engine"
            )
        else:
            vals = ", ".join(f"{x:.3f}" for x in v["numba_model"])
            say(
                f"  {key}: {vals}: max {v['max_rel_vs_spec']:.2e} from SPEC, "
                f"{v['max_rel_vs_engine']:.1e} from the engine"
            )

    # deterministic runs against drillopt.simulate
    say(
        f"\ndeterministic runs at {RPM:g} RPM / {WOB_KN:g} kN, numba vs drillopt.simulate "
        f"(relative differences, tolerance {REL_TOL:g}):"
    )
    for name, cfg in _cases_deterministic():
        p = cfg.engine_dict()
        model = nm.build_model(p, RPM, wob_n)
        t0 = time.perf_counter()
        ours = integrate(model, p, nm.Germs())
        t_numba = time.perf_counter() - t0
        t0 = time.perf_counter()
        ref = drillopt.simulate(RPM, WOB_KN, cfg).metrics
        t_engine = time.perf_counter() - t0
        c = compare(ours, ref)
        c["seconds"] = {"numba": t_numba, "engine": t_engine}
        if cfg.model.kind == "full":
            c["spec7_rel"] = {k: _rel(ours[k], v) for k, v in SPEC7_METRICS.items()}
            c["spec7_ok"] = all(v <= SPEC7_TOL for v in c["spec7_rel"].values())
            all_ok &= c["spec7_ok"]
        out["deterministic"][name] = c
        all_ok &= c["ok"]
        worst = max(c["rel"], key=c["rel"].get)
        say(
            f"  {name}: {'OK' if c['ok'] else 'FAIL'}, worst {worst} {c['rel'][worst]:.2e}, "
            f"cycles {ours['fatigue_cycles']:g}/{ref['fatigue_cycles']:g}, "
            f"Newton max {ours['newton_iterations_max']:g}/{ref['newton_iterations_max']:g} "
            f"({t_numba:.2f} s / {t_engine:.2f} s)"
        )
        if "spec7_rel" in c:
            w7 = max(c["spec7_rel"], key=c["spec7_rel"].get)
            say(
                f"    vs SPEC 7: {'OK' if c['spec7_ok'] else 'FAIL'} "
                f"(worst {w7} {c['spec7_rel'][w7]:.2e}, tolerance {SPEC7_TOL:g})"
            )
    names = list(out["deterministic"])
    say("\n  " + f"{'metric':<28}" + "".join(f"{n.split(' (')[0][:22]:>24}" for n in names))
    for k in COMPARED:
        say(
            "  "
            + f"{k:<28}"
            + "".join(f"{out['deterministic'][n]['rel'][k]:>24.2e}" for n in names)
        )

    # random mass matrix only: the engine's germ of realization j is drillopt.se_plus(...)[j]
    # (both draw it from substream 0 of stream j of the seed), so these compare one to one.
    k = 8
    say(
        f"\nrandom mass matrix only (other dispersions 0), realizations 0..{k - 1} one to one, "
        "germs G_M from drillopt.se_plus:"
    )
    d = Config.default()
    random_cases = [
        ("default (clamped-top 6+12+1)", d, 0.003),
        ("paper (free-free 4+7+2)", Config.paper(), 0.01),
        ("free-free 6+12+2", d.replace(**{"model.basis": "free-free"}), 0.001),
    ]
    for name, cfg, delta in random_cases:
        c = cfg.replace(
            **{
                "uncertainty.mass": delta,
                "uncertainty.damping": 0.0,
                "uncertainty.stiffness": 0.0,
                "uncertainty.bit_rock": 0.0,
            }
        )
        p = c.engine_dict()
        model = nm.build_model(p, RPM, wob_n)
        mc = drillopt.monte_carlo(RPM, WOB_KN, samples=k, seed=seed, config=c, threads=1)
        germs = np.asarray(drillopt.se_plus(model.n, delta, k, seed))
        rows = []
        for j in range(k):
            ours = integrate(model, p, nm.Germs(mass=germs[j]))
            ref = {key: float(mc.metrics[key][j]) for key in COMPARED}
            rows.append(compare(ours, ref))
        worst = {key: max(r["rel"][key] for r in rows) for key in COMPARED}
        ok = all(r["ok"] for r in rows)
        all_ok &= ok
        rop = mc.metrics["rate_of_penetration"]
        out["random_mass"][name] = {
            "ok": ok,
            "max_rel": worst,
            "delta_M": delta,
            "samples": k,
            "engine_R": rop.tolist(),
            "engine_bit_speed_min": mc.metrics["bit_speed_min"].tolist(),
        }
        wk = max(worst, key=worst.get)
        say(
            f"  {name}, delta_M = {delta:g}: {'OK' if ok else 'FAIL'}, worst {wk} "
            f"{worst[wk]:.2e}; R over the realizations {1e3 * rop.min():.3f}.."
            f"{1e3 * rop.max():.3f} mm/s, bit speed min "
            f"{mc.metrics['bit_speed_min'].min():.2f} rad/s"
        )
    out["ok"] = bool(all_ok)
    say(f"\ncross-check: {'PASSED' if all_ok else 'FAILED'}")
    return out


# ---------------------------------------------------------------------------------------------
# timing


def _timing_cases() -> list[tuple[str, Config]]:
    return [(label, cases.config(key)) for key, (label, _, _) in cases.CASES.items()]


def _numba_realizations(model: nm.Model, p: dict, rng: np.random.Generator, count: int):
    """Seconds per realization of ``count`` realizations (germs + operators + loop), and the
    seconds of the setup (germs + operators) alone."""
    total = setup = 0.0
    for _ in range(count):
        t0 = time.perf_counter()
        germs = nm.draw_germs(model, p["uncertainty"], rng)
        prep = prepare(model, p, germs)
        t1 = time.perf_counter()
        integrate(model, p, germs, prep)
        t2 = time.perf_counter()
        total += t2 - t0
        setup += t1 - t0
    return total / count, setup / count


def _engine_realizations(cfg: Config, samples: int, threads: int, seed: int):
    """Seconds per realization of one ``drillopt.monte_carlo`` call, and its failures."""
    t0 = time.perf_counter()
    mc = drillopt.monte_carlo(RPM, WOB_KN, samples=samples, seed=seed, config=cfg, threads=threads)
    return (time.perf_counter() - t0) / samples, len(mc.failures)


def _summary(times: list[float]) -> dict[str, Any]:
    ms = [1e3 * t for t in times]
    med = statistics.median(ms)
    return {"ms": med, "ms_min": min(ms), "ms_all": ms, "per_s": 1e3 / med}


def time_case(cfg: Config, repeats: int, numba_count: int, samples: int, seed: int) -> dict:
    """Interleaved repeats (numba, engine 1 thread, engine 2 threads), so that the three see
    the same load of the shared machine; medians over the repeats."""
    p = cfg.engine_dict()
    model = nm.build_model(p, RPM, WOB_KN * 1e3)
    rng = np.random.default_rng(seed)
    # untimed: the engine's first call (thread pool, pages) and one numba realization
    _engine_realizations(cfg, min(samples, 4), 1, seed)
    _numba_realizations(model, p, rng, 1)
    tn, ts, t1, t2, failed = [], [], [], [], 0
    for _ in range(repeats):
        a, b = _numba_realizations(model, p, rng, numba_count)
        tn.append(a)
        ts.append(b)
        x, f1 = _engine_realizations(cfg, samples, 1, seed)
        y, f2 = _engine_realizations(cfg, samples, 2, seed)
        t1.append(x)
        t2.append(y)
        failed += f1 + f2
    num = _summary(tn)
    num.update(setup_ms=1e3 * statistics.median(ts), realizations_per_repeat=numba_count)
    e1, e2 = _summary(t1), _summary(t2)
    for e in (e1, e2):
        e["samples"] = samples
    return {
        "n": model.n,
        "repeats": repeats,
        "numba": num,
        "engine_1": e1,
        "engine_2": e2,
        "engine_failed": failed,
        "ratio_1": num["ms"] / e1["ms"],
        "ratio_2": num["ms"] / e2["ms"],
        "ratio_1_paired_median": statistics.median(a / b for a, b in zip(tn, t1, strict=True)),
    }


def timing(quick: bool, seed: int, samples: int | None, verbose: bool = True) -> dict[str, Any]:
    say = print if verbose else (lambda *a, **k: None)
    repeats = 5 if quick else 7
    rows: dict[str, Any] = {}
    for name, cfg in _timing_cases():
        full = cfg.model.kind == "full"
        k = samples or ((4 if quick else 8) if full else (16 if quick else 32))
        count = 1 if full else (2 if quick else 4)
        load = os.getloadavg()[0]
        say(
            f"  {name}: {repeats} repeats of {count} numba and {k} engine realizations "
            f"(load average {load:.1f}) ...",
            flush=True,
        )
        rows[name] = time_case(cfg, repeats, count, k, seed)
        rows[name]["load_average_before"] = load
    return rows


def print_table(rows: dict[str, Any]) -> None:
    head = (
        f"{'case':<40}{'numba ms':>10}{'engine ms':>11}{'engine ms':>11}"
        f"{'real./s':>9}{'real./s':>9}{'numba/':>8}{'numba/':>8}"
    )
    sub = (
        f"{'':<40}{'1 thread':>10}{'1 thread':>11}{'2 threads':>11}"
        f"{'1 thr':>9}{'2 thr':>9}{'eng 1':>8}{'eng 2':>8}"
    )
    print(head)
    print(sub)
    for name, r in rows.items():
        print(
            f"{name:<40}{r['numba']['ms']:>10.1f}{r['engine_1']['ms']:>11.2f}"
            f"{r['engine_2']['ms']:>11.2f}{r['engine_1']['per_s']:>9.1f}"
            f"{r['engine_2']['per_s']:>9.1f}{r['ratio_1']:>8.2f}{r['ratio_2']:>8.2f}"
        )


# ---------------------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats and realizations")
    ap.add_argument("--json", type=Path, metavar="FILE", help="write every number to FILE")
    ap.add_argument("--seed", type=int, default=2010, help="seed of the germs (2010)")
    ap.add_argument("--samples", type=int, help="engine realizations per repeat (32; full: 8)")
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--check-only", action="store_true", help="the cross-check alone")
    g.add_argument("--timing-only", action="store_true", help="the timing alone")
    args = ap.parse_args(argv)

    env = {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "drillopt": getattr(drillopt, "__version__", "?"),
        "engine": getattr(drillopt._core, "__version__", "?"),
        "cpus": os.cpu_count(),
        "machine": platform.machine(),
        "command": " ".join([Path(sys.executable).name, *sys.argv]),
    }
    print(
        f"numba {env['numba']}, numpy {env['numpy']}, drillopt {env['drillopt']}, "
        f"{env['cpus']} CPUs"
    )
    jit = warm_up()
    how = "compiled" if jit["compiled"] else "loaded from benches/__pycache__"
    print(f"JIT warm-up, short runs of both step forms ({how}): {jit['seconds']:.2f} s\n")
    result: dict[str, Any] = {"environment": env, "jit_warm_up": jit}
    rc = 0
    if not args.timing_only:
        result["cross_check"] = cross_check(args.seed)
        rc = 0 if result["cross_check"]["ok"] else 1
    if not args.check_only:
        print(
            f"\ntiming at {RPM:g} RPM / {WOB_KN:g} kN, 100 s realizations, medians "
            "(shared machine: expect +-10 % between runs)"
        )
        rows = timing(args.quick, args.seed, args.samples)
        result["timing"] = rows
        print()
        print_table(rows)
        print(
            "\nnumba: NumPy germs + operators + numba loop per realization, 1 thread; engine: "
            "drillopt.monte_carlo wall time / realizations. Medians over interleaved repeats; "
            "the 2-thread column only means something when the machine is otherwise idle."
        )
    if args.json:
        args.json.write_text(json.dumps(result, indent=2, default=float))
        print(f"\nwrote {args.json}")
    return rc


if __name__ == "__main__":
    sys.exit(main())
