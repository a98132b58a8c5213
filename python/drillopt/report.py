"""A Markdown report of a study: configuration, table of points, the two optima beside the
paper's, the figures, and a paragraph on where and why the results differ from the paper.

    from drillopt.report import write_report
    write_report(result, "drillopt-out")      # -> drillopt-out/report.md (+ figures/)

``result`` is a :class:`~drillopt.study.StudyResult` or the path of a study directory (the
report is then rebuilt from ``study.nc`` and ``summary.json``).
"""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path
from typing import Any

from drillopt.config import Config
from drillopt.robust import CONSTRAINT_NAMES
from drillopt.study.narrative import certificates_section, timings_section
from drillopt.study.results import PAPER_DETERMINISTIC, PAPER_ROBUST
from drillopt.study.text import fmt

__all__ = ["KNOWN_CAUSES", "compare_with_paper", "summary_mark", "write_report"]

_LABEL = {
    "von_mises_max": "max von Mises stress",
    "fatigue_damage": "fatigue damage",
    "stick_slip_factor": "stick-slip factor",
}
_SYMBOL = {"von_mises_max": "sigma", "fatigue_damage": "d", "stick_slip_factor": "ss"}
_UNIT = {"von_mises_max": " MPa", "fatigue_damage": "", "stick_slip_factor": ""}

#: The fixed part of the "why they differ" section.
KNOWN_CAUSES = """\
Known causes of differences with the paper, independent of this run:

- **Model order.** The paper's figures come from a 13-mode reduced model (4 axial + 7
  torsional elastic modes + 2 rigid modes, free-free basis). That model is close to the
  full-order model on the rate of penetration and the stick-slip factor but not on the stress
  amplitude, and the fatigue damage goes with the cube of the amplitude (SPEC section 7). At
  the highest weights on bit the torsional response becomes irregular and no reduced model of
  tens of modes follows the full-order stress reliably (docs/verification.md). With the
  `default` preset the full-order model decides the deterministic problem and a converged
  model decides the robust points whose decision matters (the certificates above); the
  `paper` preset keeps the paper's 13-mode model everywhere.
- **Fatigue cycle count.** The paper does not say what the number of cycles *n* of the Miner
  sum is. The SPEC counts hysteresis up-crossings of the mean stress (band +-0.1 sigma_a) by
  default; revolutions or rainflow counting give other damages. Damage is proportional to *n*.
- **Monte Carlo error.** J = E[R] and the 90 % quantiles are estimated from a finite number of
  realizations; the quantile confidence intervals above show how much they can move. A point
  whose interval straddles a limit gets more realizations (up to `study.max_samples`) and is
  never chosen while undecided; the paper reports no intervals and so makes a hard decision at
  every point.
- **Unstated details.** The paper does not give its random seed, its number of realizations
  for the optimisation, nor how it treats the bit-rock law near zero velocities; the SPEC
  fixes these (sections 3-4), and the grid is coarse (10 RPM, 5 kN), so a small shift of a
  constraint curve moves the optimum by a whole grid step (`drillopt envelope` locates the
  frontier between grid points).
"""


def summary_mark(summary: dict[str, Any]) -> str:
    """A short hash of a summary without its timings: what a report and its figures were
    made from (a report of the same mark is not made again)."""
    import hashlib

    body = {k: v for k, v in summary.items() if k != "timings_s"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _f(x: Any, spec: str = ".4g") -> str:
    return fmt(x, spec)


def _pct(a: float, b: float) -> str:
    return f"{100.0 * (a - b) / b:+.1f} %"


def _status_word(v: Any) -> str:
    return {True: "feasible", False: "infeasible", "undecided": "undecided"}.get(v, "n/a")


def _find(summary: dict[str, Any], rpm: float, wob: float) -> dict[str, Any] | None:
    for p in summary["points"]:
        if abs(p["rpm"] - rpm) < 1e-9 and abs(p["wob"] - wob) < 1e-9:
            return p
    return None


def _constraint_values(p: dict[str, Any], robust: bool) -> dict[str, tuple[Any, Any, Any]]:
    """{constraint: (value, low, high)} (low/high None in the deterministic case)."""
    if robust:
        q = p.get("quantiles") or {}
        return {c: (q[c]["value"], q[c]["low"], q[c]["high"]) for c in q}
    d = p.get("deterministic") or {}
    return {c: (d.get(c), None, None) for c in CONSTRAINT_NAMES}


def _describe_constraints(p, robust, limits) -> tuple[str, str | None]:
    """A sentence listing each constraint against its limit, and the most critical one (the
    largest value / limit: the active constraint, violated if > 1)."""
    vals = _constraint_values(p, robust)
    parts, worst, worst_ratio = [], None, -math.inf
    for c in CONSTRAINT_NAMES:
        if c not in vals or vals[c][0] is None:
            continue
        v, lo, hi = vals[c]
        lim = limits[c]
        ratio = v / lim
        if ratio > worst_ratio:
            worst, worst_ratio = c, ratio
        ci = f" (CI {_f(lo, '.3g')}..{'inf' if hi is None else _f(hi, '.3g')})" if robust else ""
        parts.append(
            f"{_SYMBOL[c]} = {_f(v, '.3g')}{_UNIT[c]}{ci} against {_f(lim, '.3g')}{_UNIT[c]} "
            f"({100 * (ratio - 1):+.0f} %)"
        )
    return "; ".join(parts), worst


def compare_with_paper(summary: dict[str, Any], robust: bool) -> str:
    """The data-driven paragraph on where and why our optimum differs from the paper's."""
    paper = PAPER_ROBUST if robust else PAPER_DETERMINISTIC
    name = "robust" if robust else "deterministic"
    jkey = "J_robust" if robust else "J_deterministic"
    fkey = "feasible_robust" if robust else "feasible_deterministic"
    limits = summary["limits"]
    ours = summary["robust" if robust else "deterministic"]
    out = []
    pp = _find(summary, paper["rpm"], paper["wob"])
    what = f"{paper['rpm']:g} RPM / {paper['wob']:g} kN"
    if ours is None:
        out.append(
            f"No point of our {name} study satisfies all the constraints, so there is no {name} "
            f"optimum (the paper's is {what}, J = {paper['J']:.3g} m/s)."
        )
    elif abs(ours["rpm"] - paper["rpm"]) < 1e-9 and abs(ours["wob"] - paper["wob"]) < 1e-9:
        out.append(
            f"Our {name} optimum is the paper's point, {what}; our J there is "
            f"{_f(ours['J'])} m/s against the paper's {paper['J']:.3g} m/s "
            f"({_pct(ours['J'], paper['J'])})."
        )
    else:
        out.append(
            f"Our {name} optimum is {ours['rpm']:g} RPM / {ours['wob']:g} kN with J = "
            f"{_f(ours['J'])} m/s, the paper's is {what} with J = {paper['J']:.3g} m/s "
            f"({_pct(ours['J'], paper['J'])} in J)."
        )
    if pp is None:
        out.append(f"The paper's optimum {what} is not among our design points.")
    else:
        status = pp[fkey]
        text, worst = _describe_constraints(pp, robust, limits)
        j_here = pp[jkey]
        jtxt = (
            f"J = {_f(j_here)} m/s ({_pct(j_here, paper['J'])} against the paper's value)"
            if j_here is not None
            else "no J (the run failed)"
        )
        qual = "the (1 - risk) quantiles give " if robust else "the deterministic run gives "
        out.append(f"At the paper's optimum {what} our {jtxt}; {qual}{text}.")
        if worst is not None:
            if status is True:
                out.append(
                    f"The point is feasible in our results; its most critical constraint is the "
                    f"{_LABEL[worst]}."
                    + (
                        " We choose a point with a larger J, which the paper must have found "
                        "infeasible."
                        if ours is not None and ours["J"] is not None and ours["J"] > j_here
                        else ""
                    )
                )
            elif status is False:
                out.append(
                    f"The point is infeasible in our results: the {_LABEL[worst]} constraint is "
                    f"violated there (active constraint)."
                )
            elif status == "undecided":
                out.append(
                    f"The point is undecided in our results: the confidence interval of the "
                    f"{_LABEL[worst]} quantile straddles its limit, so more realizations are "
                    f"needed to keep or drop it; undecided points are never chosen."
                )
        if robust and pp.get("n_failed"):
            out.append(f"{pp['n_failed']} realizations failed at that point and were dropped.")
    if ours is not None:
        # which constraint excludes the better points
        better = [
            p
            for p in summary["points"]
            if p[jkey] is not None and ours["J"] is not None and p[jkey] > ours["J"]
        ]
        reasons: dict[str, int] = {}
        undecided = 0
        for p in better:
            if p[fkey] == "undecided":
                undecided += 1
                continue
            _, worst = _describe_constraints(p, robust, limits)
            if worst is not None:
                reasons[worst] = reasons.get(worst, 0) + 1
        if better:
            s = ", ".join(f"{_LABEL[c]} ({n})" for c, n in sorted(reasons.items()))
            msg = f"The {len(better)} points with a larger J than our optimum are excluded by: {s}"
            if undecided:
                verb = "is" if undecided == 1 else "are"
                msg += ("; " if s else "") + f"{undecided} of them {verb} undecided"
            out.append(msg + ".")
    return " ".join(out)


def _config_section(cfg: Config, summary: dict[str, Any]) -> list[str]:
    m, i, u, lim, st, fat = (
        cfg.model,
        cfg.integration,
        cfg.uncertainty,
        cfg.limits,
        cfg.study,
        cfg.fatigue,
    )
    mx = summary.get("max_samples") or 0
    return [
        "| setting | value |",
        "| --- | --- |",
        f"| screening model | {m.kind}, {m.basis} basis, {m.axial_modes} axial + "
        f"{m.torsional_modes} torsional elastic modes |",
        f"| deterministic problem | decided by the {st.deterministic_model} model |",
        "| robust problem | "
        + (
            f"screened by the reduced model, decisive points decided by a converged model "
            f'(`study.escalate = "{st.escalate}"`)'
            if st.escalate != "none"
            else "decided by the screening model everywhere (the paper's numerics)"
        )
        + " |",
        f"| integration | dt = {i.time_step:g} s, T = {i.duration:g} s, window "
        f"({i.window_start:g}, {i.window_end:g}) s |",
        f"| fatigue cycles | {fat.cycles} (hysteresis {fat.hysteresis:g}) |",
        f"| dispersions | delta_M = {u.mass:g}, delta_C = {u.damping:g}, delta_K = "
        f"{u.stiffness:g}, delta_G = {u.bit_rock:g} |",
        f"| limits | sigma <= {lim.stress_max:g} MPa, d <= {lim.damage_max:g}, ss <= "
        f"{lim.stick_slip_max:g}; P_risk = {lim.risk:g}, CI confidence {lim.confidence:g} |",
        f"| grid | rpm {', '.join(f'{x:g}' for x in st.rpm)}; wob "
        f"{', '.join(f'{x:g}' for x in st.wob)} kN; refine = {st.refine} |",
        f"| Monte Carlo | {summary['samples']} realizations per point"
        + (f", up to {mx} where undecided" if mx else "")
        + f", seed {summary['seed']}, "
        + ("common random numbers" if st.common_random_numbers else "seed + point index")
        + (" (deterministic only)" if summary.get("deterministic_only") else "")
        + " |",
        f"| drillopt | {summary['version']}, kernel {', '.join(summary.get('kernels') or [])}, "
        f"config fingerprint `{summary['fingerprint'][:16]}` |",
    ]


def _ci(q: dict[str, Any] | None) -> str:
    if not q:
        return "-"
    return f"{_f(q['value'], '.3g')} [{_f(q['low'], '.3g')}, {_f(q['high'], '.3g')}]"


def _model_cell(p: dict[str, Any]) -> str:
    if p.get("model") is None:
        return "-"
    if p.get("escalated"):
        return f"{p['model']} (escalated)"
    scr = p.get("screening") or {}
    return p["model"] + ("" if scr.get("final", True) else " (near a limit)")


def _points_table(summary: dict[str, Any], robust: bool) -> list[str]:
    head = "| rpm | wob [kN] | lvl | J_det [m/s] | sigma [MPa] | d | ss | det | d error |"
    sep = "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | :---: | ---: |"
    if robust:
        head += (
            " J = E[R] [CI] | sigma_q [CI] | D_q [CI] | S_q [CI] | robust | decided by | n |"
            " failed |"
        )
        sep += " ---: | ---: | ---: | ---: | :---: | :--- | ---: | ---: |"
    lines = [head, sep]
    for p in summary["points"]:
        d = p.get("deterministic") or {}
        err = (p.get("rom_error") or {}).get("fatigue_damage")
        row = (
            f"| {p['rpm']:g} | {p['wob']:g} | {p['level']} | {_f(p['J_deterministic'])} | "
            f"{_f(d.get('von_mises_max'), '.4g')} | {_f(d.get('fatigue_damage'), '.3g')} | "
            f"{_f(d.get('stick_slip_factor'), '.3f')} | "
            f"{_status_word(p['feasible_deterministic'])} | "
            f"{'-' if err is None else f'{100 * err:+.0f} %'} |"
        )
        if robust:
            q = p.get("quantiles") or {}
            jci = p.get("J_robust_ci") or [None, None]
            row += (
                f" {_f(p['J_robust'])} [{_f(jci[0])}, {_f(jci[1])}] | "
                f"{_ci(q.get('von_mises_max'))} | {_ci(q.get('fatigue_damage'))} | "
                f"{_ci(q.get('stick_slip_factor'))} | {_status_word(p['feasible_robust'])} | "
                f"{_model_cell(p)} | {p.get('samples', 0)} | {p['n_failed']} |"
            )
        lines.append(row)
    return lines


#: Figures of the certificates (file names in ``figures/``).
CERTIFICATE_FIGURES = {
    "rom_error": "figC1_mean_model_certificate.png",
    "certificate": "figC2_statistical_certificate.png",
}


def _figures(ds, summary: dict[str, Any], out: Path) -> dict[str, Path]:
    """Render the figures into ``out/figures`` unless they are those of this very summary
    (a stamp records the summary they were made from): reopening a finished study
    redraws nothing."""
    fig_dir = out / "figures"
    stamp = fig_dir / ".stamp.json"
    mark = {"summary": summary_mark(summary)}
    from drillopt.plot import study as study_plots

    names = dict(study_plots.FIGURES, **CERTIFICATE_FIGURES)
    robust = not summary.get("deterministic_only") and "J_robust" in ds
    wanted = [k for k in names if robust or not k.startswith(("fig1", "stress_r", "conv", "cert"))]
    try:
        fresh = json.loads(stamp.read_text()) == mark and all(
            (fig_dir / names[k]).exists() for k in wanted if k != "convergence"
        )
    except (OSError, ValueError):
        fresh = False
    if fresh:
        return {k: fig_dir / names[k] for k in wanted if (fig_dir / names[k]).exists()}
    from drillopt.plot import fidelity

    fig_dir.mkdir(parents=True, exist_ok=True)
    jobs = study_plots.figure_jobs(ds)
    jobs["rom_error"] = lambda: fidelity.plot_rom_error(ds)
    if robust and summary.get("certificate"):
        jobs["certificate"] = lambda: fidelity.plot_certificate(ds)
    figs = study_plots.render(jobs, {k: fig_dir / names[k] for k in jobs})
    stamp.write_text(json.dumps(mark))
    return figs


def write_report(result: Any, out_dir: str | os.PathLike[str] | None = None) -> Path:
    """Write ``out_dir/report.md`` and its figures (``out_dir/figures``); returns the path.

    ``result`` is a :class:`~drillopt.study.StudyResult` or the path of a study directory;
    ``out_dir`` defaults to the study's directory. Figures already made from the same stored
    results are not drawn again.
    """
    if out_dir is None:
        out_dir = result.out if hasattr(result, "out") else result
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary = _summary_of(result)
    ds = None if _report_fresh(out, summary) else _dataset_of(result)
    if ds is None:
        return out / "report.md"
    cfg = (
        result.config
        if hasattr(result, "config")
        else Config.from_toml_str(str(ds.attrs["config_toml"]))
    )
    figs = _figures(ds, summary, out)
    robust = not summary.get("deterministic_only") and "J_robust" in ds

    def rel(key: str) -> str:
        return figs[key].relative_to(out).as_posix()

    L: list[str] = []
    L.append("# drillopt study report")
    L.append("")
    L.append(
        "Deterministic (Eq. 49) and robust (Eq. 48) optimisation of the mean rate of "
        "penetration over (omega_RPM, f_c), after Ritto, Soize & Sampaio (2010), Sections 4-5."
    )
    L.append("")
    L.append("## Configuration")
    L.append("")
    L += _config_section(cfg, summary)
    L.append("")
    L.append("## Optima")
    L.append("")
    L.append(
        "| problem | ours: rpm | wob [kN] | J [m/s] | J [m/h] | decided by | paper: rpm "
        "| wob [kN] | J [m/s] |"
    )
    L.append("| --- | ---: | ---: | ---: | ---: | --- | ---: | ---: | ---: |")
    problems = [("deterministic", summary["deterministic"], PAPER_DETERMINISTIC)]
    if robust:
        problems.append(("robust", summary["robust"], PAPER_ROBUST))
    for name, ours, paper in problems:
        if ours is None:
            cells = "none (no feasible point) | - | - | - | -"
        else:
            cells = (
                f"{ours['rpm']:g} | {ours['wob']:g} | {_f(ours['J'])} | "
                f"{_f(ours['J'] * 3600 if ours['J'] is not None else None, '.2f')} | "
                f"{ours.get('model', '-')} model"
            )
        L.append(f"| {name} | {cells} | {paper['rpm']:g} | {paper['wob']:g} | {paper['J']:.3g} |")
    L.append("")
    und = summary.get("undecided") or []
    if robust and und:
        L.append(
            "Undecided points (a quantile confidence interval straddles a limit; never chosen): "
            + ", ".join(f"{r:g} RPM / {w:g} kN" for r, w in und)
            + "."
        )
        L.append("")
    L.append("## How much the answers depend on the model")
    L.append("")
    L += certificates_section(summary)
    L.append("")
    for key, cap in (
        ("rom_error", "Mean-model certificate: the reduced model's error at every point"),
        ("certificate", "Statistical certificate: screening vs deciding model at the "
         "escalated points"),
    ):  # fmt: skip
        if key in figs:
            L += [f"![{cap}]({rel(key)})", "", f"*{cap}.*", ""]
    L.append("## Where and why the results differ from the paper")
    L.append("")
    L.append("**Deterministic problem.** " + compare_with_paper(summary, robust=False))
    L.append("")
    if robust:
        L.append("**Robust problem.** " + compare_with_paper(summary, robust=True))
        L.append("")
    L.append(KNOWN_CAUSES)
    for n in summary.get("notes") or []:
        L.append(f"Note: {n}")
        L.append("")
    L.append("## Figures")
    L.append("")
    captions = [
        ("fig07", "Fig. 7: J_det versus omega_RPM for each f_c"),
        ("fig08", "Fig. 8: stick-slip factor (deterministic), limit dashed"),
        ("fig09", "Fig. 9: fatigue damage (deterministic), limit dashed"),
        ("stress_det", "Maximum von Mises stress (deterministic), limit dashed"),
        ("fig10", "Fig. 10: deterministic feasibility map, optimum circled"),
        ("fig13", "Fig. 13: J = E[R] with confidence intervals"),
        ("fig14", "Fig. 14: stick-slip quantile with confidence intervals"),
        ("fig15", "Fig. 15: damage quantile with confidence intervals"),
        ("stress_robust", "Von Mises stress quantile with confidence intervals"),
        ("fig16", "Fig. 16: robust feasibility map (? = undecided), optimum circled"),
        ("convergence", "Running estimates versus the number of realizations"),
    ]
    for key, cap in captions:
        if key in figs:
            L += [f"![{cap}]({rel(key)})", "", f"*{cap}.*", ""]
    L.append("## Design points")
    L.append("")
    L.append(
        "Status: feasible / infeasible / undecided. d error: the reduced model's damage error "
        "against the full-order model (mean model). Robust columns: the (1 - risk) quantiles "
        "of the deciding model with their distribution-free confidence intervals ('inf': no "
        "bound at this sample size), the model that decided and its realizations. Failed "
        "realizations are dropped from the estimates and counted."
    )
    L.append("")
    L += _points_table(summary, robust)
    L.append("")
    failed = [p for p in summary["points"] if p.get("n_failed")]
    if failed:
        L.append("### Failed realizations")
        L.append("")
        for p in failed:
            msgs = "; ".join(f"#{f[0]}: {f[2]}" for f in p["failures"][:5])
            more = f" (+{len(p['failures']) - 5} more)" if len(p["failures"]) > 5 else ""
            L.append(f"- {p['rpm']:g} RPM / {p['wob']:g} kN: {p['n_failed']} failed: {msgs}{more}")
        L.append("")
    det_err = [p for p in summary["points"] if p.get("deterministic_error")]
    for p in det_err:
        L.append(
            f"- deterministic run failed at {p['rpm']:g} RPM / {p['wob']:g} kN: "
            f"{p['deterministic_error']}"
        )
    t = timings_section(summary)
    if t:
        L += ["", "## Where the time went (last run)", "", *t]
    L += ["", f"<!-- drillopt report of summary {summary_mark(summary)} -->"]
    path = out / "report.md"
    tmp = path.with_name(".report.md.tmp")
    tmp.write_text("\n".join(L).rstrip() + "\n", encoding="utf-8")
    os.replace(tmp, path)
    return path


def _summary_of(result: Any) -> dict[str, Any]:
    if hasattr(result, "summary") and callable(result.summary):
        from drillopt.study.store import strict_json

        return strict_json(result.summary())
    return json.loads((Path(os.fspath(result)) / "summary.json").read_text(encoding="utf-8"))


def _dataset_of(result: Any):
    """The results to draw: a StudyResult's Dataset, or study.nc read without xarray (its
    import and CF decoding cost most of a second; xarray opens what that reader does not)."""
    if hasattr(result, "dataset") and callable(result.dataset):
        return result.dataset()
    from drillopt.study.arrays import load_arrays

    return load_arrays(Path(os.fspath(result)))


def _report_fresh(out: Path, summary: dict[str, Any]) -> bool:
    """Whether ``out/report.md`` already reports this very summary and every figure it shows
    exists (nothing to redo)."""
    path = out / "report.md"
    try:
        text = path.read_text(encoding="utf-8")
    except OSError:
        return False
    if f"<!-- drillopt report of summary {summary_mark(summary)} -->" not in text[-200:]:
        return False
    return all((out / f).is_file() for f in re.findall(r"\]\((figures/[^)]+)\)", text))
