"""The envelope's text: the table ``drillopt envelope`` prints and its report section
(``report.md`` and the figures of the envelope's directory)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from .text import fmt, timings_line

__all__ = ["consistency", "envelope_section", "format_envelope", "write_envelope_report"]

#: Figures of the envelope report (file names in ``figures/``).
FIGURES = {
    "map": "figE1_envelope_ratio_map.png",
    "probability": "figE2_probability_of_feasibility.png",
    "J": "figE3_J_along_envelope.png",
}


def _f(x: Any, spec: str = ".4g") -> str:
    return fmt(x, spec)


def _env(result: Any) -> dict[str, Any]:
    if hasattr(result, "to_json"):
        return result.to_json()
    return json.loads((Path(os.fspath(result)) / "envelope.json").read_text(encoding="utf-8"))


def format_envelope(result: Any) -> str:
    """The rows of both envelopes and the best speeds, as a plain-text table."""
    env = _env(result)
    rob = {r["rpm"]: r for r in env.get("robust") or []}
    det = {r["rpm"]: r for r in env.get("deterministic") or []}
    head = (
        f"{'rpm':>6} | {'robust wob_max':>14} {'band [kN]':>17} {'J [m/s]':>10} | "
        f"{'det wob_max':>11} {'band [kN]':>17} {'J_det [m/s]':>11}"
    )
    lines = [
        f"operating envelope: {len(rob) or len(det)} speeds, {env['points']} points "
        f"({env['robust_points']} with a Monte Carlo), {len(env.get('escalated') or [])} "
        "decided by a converged model",
        "",
        head,
        "-" * len(head),
    ]
    for rpm in sorted(set(rob) | set(det)):
        r, d = rob.get(rpm, {}), det.get(rpm, {})

        def band(row):
            if not row:
                return "-"
            return f"[{_f(row.get('wob_low'), '.2f')}, {_f(row.get('wob_high'), '.2f')}]"

        lines.append(
            f"{rpm:6g} | {_f(r.get('wob_max'), '.2f'):>14} {band(r):>17} "
            f"{_f(r.get('J')):>10} | {_f(d.get('wob_max'), '.2f'):>11} {band(d):>17} "
            f"{_f(d.get('J')):>11}"
        )
    lines.append("")
    for key in ("best_robust", "best_deterministic"):
        b = env.get(key)
        name = key.replace("_", " ")
        if b is None:
            lines.append(f"{name}: none (no feasible point)")
        else:
            lines.append(
                f"{name}: {b['rpm']:g} RPM at {_f(b['wob'], '.2f')} kN, J = {_f(b['J'])} m/s "
                f"(a point decided feasible: {_f(b.get('wob_low'), '.2f')} kN, J = "
                f"{_f(b.get('J_low'))} m/s)"
            )
    lines += _notes(env)
    if env.get("timings_s"):
        lines.append(timings_line(env["timings_s"]))
    return "\n".join(lines)


def _notes(env: dict[str, Any]) -> list[str]:
    """Sentences on the points stopped for futility and the feasible points above a frontier."""
    out = []
    if env.get("stopped_futile"):
        out.append(
            f"{env['stopped_futile']} point(s) stopped sampling before {env['max_samples']} "
            "realizations: that many were predicted not to decide them (envelope.futility); "
            "they stay undecided and widen their band."
        )
    for problem in ("robust", "deterministic"):
        isl = [(r["rpm"], w) for r in env.get(problem) or [] for w in r.get("feasible_above", [])]
        if isl:
            out.append(
                f"{problem}: feasible again above the frontier (not monotone in the weight on "
                "bit; not part of the envelope): "
                + ", ".join(f"{r:g} RPM / {_f(w, '.2f')} kN" for r, w in isl)
            )
    return out


def consistency(env: dict[str, Any], summary: dict[str, Any]) -> dict[str, Any]:
    """The envelope against a study's robust decisions (its summary.json): every point the
    study decides feasible must lie at or below its speed's ``wob_high``, every point it decides
    infeasible at or above its speed's ``wob_low``. Returns ``{"checked", "violations"}``
    (points of speeds the envelope does not have are skipped)."""
    rows = {r["rpm"]: r for r in env.get("robust") or []}
    checked, bad = 0, []
    for p in summary.get("points", []):
        row = rows.get(p["rpm"])
        if row is None or p.get("feasible_robust") not in (True, False):
            continue
        checked += 1
        lo, hi = row.get("wob_low"), row.get("wob_high")
        if p["feasible_robust"] is True and hi is not None and p["wob"] > hi + 1e-9:
            bad.append({"rpm": p["rpm"], "wob": p["wob"], "study": "feasible", "wob_high": hi})
        if p["feasible_robust"] is False and lo is not None and p["wob"] < lo - 1e-9:
            bad.append({"rpm": p["rpm"], "wob": p["wob"], "study": "infeasible", "wob_low": lo})
    return {"checked": checked, "violations": bad}


def envelope_section(env: dict[str, Any], figs: dict[str, str] | None = None) -> list[str]:
    """Markdown: the envelope's method, table and figures."""
    figs = figs or {}
    br, bd = env.get("best_robust"), env.get("best_deterministic")
    L = [
        "## Operating envelope",
        "",
        f"For each top speed, the largest weight on bit that keeps the chance constraints "
        f"(robust) or the constraints of the deciding deterministic model "
        f"({env.get('deterministic_model')}). Grid: {len(env['grid']['rpm'])} speeds x "
        f"{len(env['grid']['wob'])} weights on bit; every point starts with "
        f"{env['samples']} realizations and gets more (doubling, up to {env['max_samples']}) "
        "only while a quantile interval straddles a limit"
        + (" and that many are predicted to decide it" if env.get("futility") else "")
        + "; at each speed the points between "
        "the last one decided feasible and the first decided infeasible whose screening "
        "decision is within the reduced model's error of a limit are decided by a converged "
        f"model; {env['refine']} (deterministic) and {env.get('refine_robust', env['refine'])} "
        "(robust"
        + (
            ", at the speeds whose envelope J reaches the best point decided feasible"
            if env.get("refine_robust_speeds") == "best"
            else ""
        )
        + ") bisection levels along the weight on bit locate the frontier between grid "
        "points. `wob_low`..`wob_high`: the band where the frontier lies at the "
        "confidence of the decisions; `wob_max`: where the largest quantile-to-limit ratio "
        "crosses 1 (interpolated); J at `wob_max`.",
        "",
    ]
    if br:
        L.append(
            f"**Best speed (robust): {br['rpm']:g} RPM**, envelope at {_f(br['wob'], '.2f')} kN "
            f"with J = {_f(br['J'])} m/s; the largest weight on bit decided feasible there is "
            f"{_f(br.get('wob_low'), '.2f')} kN (J = {_f(br.get('J_low'))} m/s)."
        )
    if bd:
        L.append(
            f"**Best speed (deterministic): {bd['rpm']:g} RPM** at {_f(bd['wob'], '.2f')} kN, "
            f"J = {_f(bd['J'])} m/s."
        )
    L += [
        "",
        "| rpm | robust wob_max [kN] | band [kN] | J [m/s] | deterministic wob_max [kN] | "
        "band [kN] | J_det [m/s] |",
        "| ---: | ---: | :---: | ---: | ---: | :---: | ---: |",
    ]
    rob = {r["rpm"]: r for r in env.get("robust") or []}
    det = {r["rpm"]: r for r in env.get("deterministic") or []}
    for rpm in sorted(set(rob) | set(det)):
        r, d = rob.get(rpm, {}), det.get(rpm, {})
        L.append(
            f"| {rpm:g} | {_f(r.get('wob_max'), '.2f')} | [{_f(r.get('wob_low'), '.2f')}, "
            f"{_f(r.get('wob_high'), '.2f')}] | {_f(r.get('J'))} | {_f(d.get('wob_max'), '.2f')}"
            f" | [{_f(d.get('wob_low'), '.2f')}, {_f(d.get('wob_high'), '.2f')}] | "
            f"{_f(d.get('J'))} |"
        )
    L.append("")
    notes = _notes(env)
    if notes:
        L += [f"- {n}" for n in notes] + [""]
    for key, cap in (
        ("map", "The envelope over the map of the quantile-to-limit ratio"),
        ("probability", "Probability of feasibility"),
        ("J", "J along the envelope"),
    ):
        if key in figs:
            L += [f"![{cap}]({figs[key]})", "", f"*{cap}.*", ""]
    t = env.get("timings_s") or {}
    if t:
        L += ["| stage | wall time [s] |", "| --- | ---: |"]
        L += [f"| {k} | {v:.1f} |" for k, v in t.items()]
        L.append("")
    return L


def write_envelope_report(
    result: Any,
    out_dir: str | os.PathLike[str] | None = None,
    study: str | os.PathLike[str] | None = None,
) -> Path:
    """Write ``report.md`` and the figures of an envelope (a result or its directory); with
    ``study`` (a study's directory), a section on the consistency of the two."""
    if out_dir is None:
        out_dir = result.study.out if hasattr(result, "study") else result
    out = Path(out_dir)
    env = _env(result)
    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    stamp = fig_dir / ".stamp.json"
    mark = {k: env.get(k) for k in ("robust", "deterministic", "points", "realizations")}
    try:
        fresh = json.loads(stamp.read_text()) == json.loads(json.dumps(mark)) and all(
            (fig_dir / f).exists() for f in FIGURES.values()
        )
    except (OSError, ValueError):
        fresh = False
    if not fresh:
        from drillopt.plot import envelope as plot
        from drillopt.plot.study import render

        from .arrays import load_arrays

        # envelope.nc without xarray where it can, the figures drawn side by side
        ds = load_arrays(out / "envelope.nc")
        risk = float(ds.attrs.get("risk", 0.1))
        jobs = {
            "map": lambda: plot.plot_envelope_map(ds, env),
            "probability": lambda: plot.plot_feasibility_probability(ds, env, risk=risk),
            "J": lambda: plot.plot_envelope_J(env),
        }
        render(jobs, {k: fig_dir / FIGURES[k] for k in jobs})
        stamp.write_text(json.dumps(mark))
    rel = {k: f"figures/{v}" for k, v in FIGURES.items()}
    text = ["# drillopt operating envelope", "", *envelope_section(env, rel)]
    if study is not None:
        summary = json.loads((Path(study) / "summary.json").read_text(encoding="utf-8"))
        c = consistency(env, summary)
        text += ["## Consistency with the study", ""]
        if c["violations"]:
            text.append(
                f"Of the {c['checked']} decided points of the study in `{study}` at the "
                f"envelope's speeds, {len(c['violations'])} contradict the envelope: "
                + "; ".join(
                    f"{v['rpm']:g} RPM / {v['wob']:g} kN decided {v['study']}"
                    for v in c["violations"]
                )
                + "."
            )
        else:
            text.append(
                f"Every one of the {c['checked']} decided points of the study in `{study}` at "
                "the envelope's speeds agrees with it: the feasible ones lie at or below their "
                "speed's `wob_high`, the infeasible ones at or above its `wob_low`."
            )
    path = out / "report.md"
    tmp = path.with_name(".report.md.tmp")
    tmp.write_text("\n".join(text).rstrip() + "\n", encoding="utf-8")
    os.replace(tmp, path)
    return path
