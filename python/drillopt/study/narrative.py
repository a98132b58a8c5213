"""The report's paragraphs on the model order, the certificates and the time, written from
summary.json (pure Python: a stored study can be reported without the engine)."""

from __future__ import annotations

from typing import Any

from .text import fmt

__all__ = [
    "certificates_section",
    "screening_optimum",
    "timings_section",
]

_METRIC_WORDS = {
    "rate_of_penetration": "R",
    "stick_slip_factor": "ss",
    "von_mises_max": "max sigma",
    "stress_amplitude": "sigma_a",
    "fatigue_damage": "damage",
    "fatigue_cycles": "cycles",
}


def _f(x: Any, spec: str = ".3g") -> str:
    return fmt(x, spec)


def _pt(p: dict[str, Any]) -> str:
    return f"{p['rpm']:g} RPM / {p['wob']:g} kN"


def _word(v: Any) -> str:
    return {True: "feasible", False: "infeasible", "undecided": "undecided"}.get(v, "n/a")


def screening_optimum(summary: dict[str, Any]) -> dict[str, Any] | None:
    """The robust optimum the screening model alone would give (its decisions at its own
    sample sizes): the best point it calls feasible, or None."""
    best = None
    for p in summary["points"]:
        s = p.get("screening")
        if not s or s.get("feasible") is not True or s.get("J") is None:
            continue
        if best is None or s["J"] > best["J"]:
            best = {"rpm": p["rpm"], "wob": p["wob"], "J": s["J"]}
    return best


def _rom_paragraph(summary: dict[str, Any]) -> list[str]:
    pts = summary["points"]
    worst: dict[str, tuple[float, dict[str, Any]]] = {}
    for p in pts:
        for k, v in (p.get("rom_error") or {}).items():
            if v is not None and (k not in worst or abs(v) > abs(worst[k][0])):
                worst[k] = (v, p)
    if not worst:
        return ["No mean-model certificate (no pair of deterministic runs)."]
    parts = [
        f"{_METRIC_WORDS.get(k, k)} {100 * v:+.1f} % at {_pt(p)}" for k, (v, p) in worst.items()
    ]
    big = [p for p in pts if abs((p.get("rom_error") or {}).get("fatigue_damage") or 0) > 0.1]
    flips = summary.get("rom_flips") or []
    out = [
        "**1. Mean-model certificate.** At every point the reduced model's deterministic run is "
        "compared with the full-order model's (`rom_error` in summary.json, the figure below). "
        "Largest relative errors over the grid: " + "; ".join(parts) + ". "
        f"The damage error exceeds 10 % at {len(big)} of {len(pts)} points"
        + (": " + ", ".join(_pt(p) for p in big) if big else "")
        + " (the stress amplitude is an extreme value of an irregular response there, and the "
        "damage goes with its cube). ",
    ]
    det_model = summary.get("deterministic_model", "reduced")
    if flips:
        out.append(
            "The deterministic feasibility flips between the two models at "
            + ", ".join(f"{r:g} RPM / {w:g} kN" for r, w in flips)
            + f"; the deterministic problem is decided by the {det_model} model."
        )
    else:
        out.append(
            "The deterministic feasibility is the same with both models at every point; the "
            f"deterministic problem is decided by the {det_model} model."
        )
    return ["".join(out)]


def _certificate_paragraph(summary: dict[str, Any]) -> list[str]:
    cert = summary.get("certificate") or []
    pts = summary["points"]
    near = [p for p in pts if p.get("screening") and not p["screening"]["final"]
            and not p.get("escalated")]  # fmt: skip
    if summary.get("escalate", "none") == "none":
        return [
            '**2. Statistical certificate.** Escalation is off (`study.escalate = "none"`, the '
            "paper's numerics): every robust decision is the screening model's. "
            + (
                f"{len(near)} points are within the reduced model's error of a limit: "
                + ", ".join(_pt(p) for p in near)
                + "; their decisions depend on the model order."
                if near
                else ""
            )
        ]
    if not cert:
        return [
            "**2. Statistical certificate.** No point needed a converged model: every "
            "screening decision that could change the optimum clears its limits by more than "
            "the reduced model's error."
        ]
    flips = [c for c in cert if not c["agree"]]
    lines = [
        f"**2. Statistical certificate.** {len(cert)} points were decided by a converged model "
        "because their screening decision was not final (an interval straddling a limit, or "
        "within the reduced model's error of one)"
        + (
            " and they could still be the optimum. "
            if summary.get("escalate") == "optimum"
            else ". "
        )  # fmt: skip
        + "At each, the structural dispersions were measured: the screening model with the "
        "random bit-rock law only (the same germs G_b) against the one with every dispersion. "
    ]
    negl = [c for c in cert if c.get("structural") and c["structural"]["negligible"]]
    if negl:
        change = max(
            abs(v)
            for c in negl
            for v in c["structural"]["relative_change"].values()
            if v is not None
        )
        lines.append(
            f"They were negligible at {len(negl)} of them (J and every quantile inside each "
            f"other's confidence interval; largest relative change {100 * change:.1f} %), so "
            "the full-order model with the random bit-rock law decided there. "
        )
    for c in cert:
        s, d = c["screening"], c["decision"]
        q = d["quantiles"]["fatigue_damage"]
        qs = s["quantiles"]["fatigue_damage"]
        lines.append(
            f"At {_pt(c)}: screening ({s['samples']} realizations) {_word(s['feasible'])}, "
            f"damage quantile {_f(qs['value'])} [{_f(qs['low'])}, {_f(qs['high'])}]; "
            f"{d['model']} model ({d['samples']} realizations) {_word(d['feasible'])}, "
            f"{_f(q['value'])} [{_f(q['low'])}, {_f(q['high'])}]"
            + (" - the decision changes." if not c["agree"] else ".")
            + " "
        )
    ours, screen = summary.get("robust"), screening_optimum(summary)
    same = (ours is None and screen is None) or (
        ours is not None and screen is not None
        and (ours["rpm"], ours["wob"]) == (screen["rpm"], screen["wob"])
    )  # fmt: skip
    where = ", ".join(_pt(c) for c in flips)
    if same:
        lines.append(
            "**The robust answer does not depend on the model order**: the screening model "
            "alone gives the same optimum"
            + (f" (its decision differs only at {where})." if flips else ".")
        )
    else:
        so = "no optimum" if screen is None else f"{_pt(screen)} (J = {_f(screen['J'], '.4g')})"
        oo = "no optimum" if ours is None else f"{_pt(ours)} (J = {_f(ours['J'], '.4g')})"
        lines.append(
            f"**The robust answer depends on the model order**: the screening model alone "
            f"would give {so}; the converged model gives {oo}. The decision changes at {where}."
        )
    if near:
        lines.append(
            f" {len(near)} other points are within the reduced model's error of a limit but "
            "cannot be the optimum (their J is below the optimum's); they keep the screening "
            "decision, marked near a limit: " + ", ".join(_pt(p) for p in near) + "."
        )
    return ["".join(lines)]


def _adequacy_paragraph(summary: dict[str, Any]) -> list[str]:
    pts = summary["points"]
    n0 = summary.get("samples")
    mx = summary.get("max_samples") or 0
    grown = [p for p in pts if p.get("samples", 0) > (n0 or 0)]
    und = [p for p in pts if p.get("feasible_robust") == "undecided"]
    if not mx:
        text = (
            f"**3. Sample adequacy.** Adaptive rounds are off (`study.max_samples = 0`): every "
            f"point has {n0} realizations."
        )
    else:
        text = (
            f"**3. Sample adequacy.** Every point starts with {n0} realizations; a point whose "
            f"quantile interval straddles a limit gets more, in doubling rounds, up to {mx}. "
            + (
                f"{len(grown)} points needed more: "
                + ", ".join(f"{_pt(p)} ({p['samples']})" for p in grown)
                + ". "
                if grown
                else "No point needed more. "
            )
        )
    if und:
        text += (
            f"Still undecided ({'at the maximum' if mx else 'with these samples'}): "
            + ", ".join(f"{_pt(p)} ({p['samples']})" for p in und)
            + " - never chosen as the optimum."
        )
    elif summary.get("points"):
        text += "Every point is decided."
    return [text]


def certificates_section(summary: dict[str, Any]) -> list[str]:
    """Markdown paragraphs: the three certificates (mean model, statistical, sample size)."""
    if summary.get("deterministic_only"):
        return _rom_paragraph(summary)
    return [
        *_rom_paragraph(summary),
        "",
        *_certificate_paragraph(summary),
        "",
        *_adequacy_paragraph(summary),
    ]


def timings_section(summary: dict[str, Any]) -> list[str]:
    """Markdown: where the time went (wall time of each stage of the last run)."""
    t = summary.get("timings_s") or {}
    if not t:
        return []
    names = {
        "deterministic": "deterministic runs (full-order and reduced, in parallel)",
        "screening": "Monte Carlo of the screening model",
        "escalation": "Monte Carlo of the converged models (escalated points)",
        "decisions": "decisions (statistics of the stored realizations)",
        "journal": "journal appends",
        "outputs": "study.nc and summary.json",
        "total": "total",
    }
    lines = ["| stage | wall time [s] |", "| --- | ---: |"]
    for k in ("deterministic", "screening", "escalation", "decisions", "outputs", "total"):
        if k in t:
            lines.append(f"| {names[k]} | {t[k]:.1f} |")
    return lines
