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
from pathlib import Path
from typing import Any

from drillopt.config import Config
from drillopt.plot import study as study_plots
from drillopt.study import CONSTRAINT_NAMES, PAPER_DETERMINISTIC, PAPER_ROBUST

__all__ = ["KNOWN_CAUSES", "compare_with_paper", "write_report"]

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
  amplitude, and the fatigue damage goes with the cube of the amplitude (SPEC section 7): a
  run with another basis or number of modes (see the configuration above) moves the damage
  constraint, and with it the feasible set. The project's default (clamped-top basis,
  6 + 12 elastic modes) is within 1 % of the full-order model at 100 RPM / 100 kN; at the
  highest weights on bit, where the torsional response becomes irregular, the stress
  amplitude (an extreme value over the window) differs by several percent and up to 60 % at
  80 RPM / 110 kN, and even the full-order model moves by 3-7 % when the time step is halved
  there (docs/verification.md). The damage at those points is less certain than its
  confidence interval says.
- **Fatigue cycle count.** The paper does not say what the number of cycles *n* of the Miner
  sum is. The SPEC counts hysteresis up-crossings of the mean stress (band +-0.1 sigma_a) by
  default; revolutions or rainflow counting give other damages. Damage is proportional to *n*.
- **Monte Carlo error.** J = E[R] and the 90 % quantiles are estimated from a finite number of
  realizations; the quantile confidence intervals above show how much they can move. A point
  whose interval straddles a limit is reported as undecided and never chosen; the paper
  reports no intervals and so makes a hard decision at every point.
- **Unstated details.** The paper does not give its random seed, its number of realizations
  for the optimisation, nor how it treats the bit-rock law near zero velocities; the SPEC
  fixes these (sections 3-4), and the grid is coarse (10 RPM, 5 kN), so a small shift of a
  constraint curve moves the optimum by a whole grid step.
"""


def _load(source: Any) -> tuple[Any, dict[str, Any]]:
    if hasattr(source, "dataset") and hasattr(source, "summary"):
        return source.dataset(), source.summary()
    path = Path(os.fspath(source))
    ds = study_plots.as_dataset(path)
    summary = json.loads((path / "summary.json").read_text(encoding="utf-8"))
    return ds, summary


def _f(x: Any, fmt: str = ".4g") -> str:
    if x is None:
        return "-"
    x = float(x)
    if math.isnan(x):
        return "-"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return format(x, fmt)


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
    lines = [
        "| setting | value |",
        "| --- | --- |",
        f"| model | {m.kind}, {m.basis} basis, {m.axial_modes} axial + {m.torsional_modes} "
        "torsional elastic modes |",
        f"| integration | dt = {i.time_step:g} s, T = {i.duration:g} s, window "
        f"({i.window_start:g}, {i.window_end:g}) s |",
        f"| fatigue cycles | {fat.cycles} (hysteresis {fat.hysteresis:g}) |",
        f"| dispersions | delta_M = {u.mass:g}, delta_C = {u.damping:g}, delta_K = "
        f"{u.stiffness:g}, delta_G = {u.bit_rock:g} |",
        f"| limits | sigma <= {lim.stress_max:g} MPa, d <= {lim.damage_max:g}, ss <= "
        f"{lim.stick_slip_max:g}; P_risk = {lim.risk:g}, CI confidence {lim.confidence:g} |",
        f"| grid | rpm {', '.join(f'{x:g}' for x in st.rpm)}; wob "
        f"{', '.join(f'{x:g}' for x in st.wob)} kN; refine = {st.refine} |",
        f"| Monte Carlo | {summary['samples']} realizations per point, seed {summary['seed']}, "
        + ("common random numbers" if st.common_random_numbers else "seed + point index")
        + (" (deterministic only)" if summary.get("deterministic_only") else "")
        + " |",
        f"| drillopt | {summary['version']}, config fingerprint `{summary['fingerprint'][:16]}` |",
    ]
    return lines


def _ci(q: dict[str, Any] | None) -> str:
    if not q:
        return "-"
    return f"{_f(q['value'], '.3g')} [{_f(q['low'], '.3g')}, {_f(q['high'], '.3g')}]"


def _points_table(summary: dict[str, Any], robust: bool) -> list[str]:
    head = "| rpm | wob [kN] | lvl | J_det [m/s] | sigma [MPa] | d | ss | det |"
    sep = "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | :---: |"
    if robust:
        head += " J = E[R] [CI] | sigma_q [CI] | D_q [CI] | S_q [CI] | robust | failed |"
        sep += " ---: | ---: | ---: | ---: | :---: | ---: |"
    lines = [head, sep]
    for p in summary["points"]:
        d = p.get("deterministic") or {}
        row = (
            f"| {p['rpm']:g} | {p['wob']:g} | {p['level']} | {_f(p['J_deterministic'])} | "
            f"{_f(d.get('von_mises_max'), '.4g')} | {_f(d.get('fatigue_damage'), '.3g')} | "
            f"{_f(d.get('stick_slip_factor'), '.3f')} | "
            f"{_status_word(p['feasible_deterministic'])} |"
        )
        if robust:
            q = p.get("quantiles") or {}
            jci = p.get("J_robust_ci") or [None, None]
            row += (
                f" {_f(p['J_robust'])} [{_f(jci[0])}, {_f(jci[1])}] | "
                f"{_ci(q.get('von_mises_max'))} | {_ci(q.get('fatigue_damage'))} | "
                f"{_ci(q.get('stick_slip_factor'))} | {_status_word(p['feasible_robust'])} | "
                f"{p['n_failed']} |"
            )
        lines.append(row)
    return lines


def write_report(result: Any, out_dir: str | os.PathLike[str]) -> Path:
    """Write ``out_dir/report.md`` and its figures (``out_dir/figures``); returns the path."""
    ds, summary = _load(result)
    cfg = (
        result.config
        if hasattr(result, "config")
        else Config.from_toml_str(str(ds.attrs["config_toml"]))
    )
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figs = study_plots.plot_study(ds, out / "figures")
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
        "| problem | ours: rpm | wob [kN] | J [m/s] | J [m/h] | paper: rpm | wob [kN] | J [m/s] |"
    )
    L.append("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    problems = [("deterministic", summary["deterministic"], PAPER_DETERMINISTIC)]
    if robust:
        problems.append(("robust", summary["robust"], PAPER_ROBUST))
    for name, ours, paper in problems:
        if ours is None:
            cells = "none (no feasible point) | - | - | -"
        else:
            cells = (
                f"{ours['rpm']:g} | {ours['wob']:g} | {_f(ours['J'])} | "
                f"{_f(ours['J'] * 3600 if ours['J'] is not None else None, '.2f')}"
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
            L.append(f"![{cap}]({rel(key)})")
            L.append("")
            L.append(f"*{cap}.*")
            L.append("")
    L.append("## Design points")
    L.append("")
    L.append(
        "Status: feasible / infeasible / undecided. Robust columns: the (1 - risk) quantiles "
        "with their distribution-free confidence intervals ('inf': no bound at this sample "
        "size). Failed realizations are dropped from the estimates and counted."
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
    path = out / "report.md"
    tmp = path.with_name(".report.md.tmp")
    tmp.write_text("\n".join(L).rstrip() + "\n", encoding="utf-8")
    os.replace(tmp, path)
    return path
