"""The decision of each design point of a study, derived from what the store holds.

Everything here is a pure function of the configuration and of the stored results, so a study
that is resumed, grown or rerun reaches the same decisions as a fresh one with the same
settings. :class:`Decider` says, for the current data, what each point still needs (the
``requests``: realizations to compute) and, once nothing is missing, what was decided.

The rule (docs/verification.md, "Three certificates"):

1. every point is **screened** with the configured reduced model and every dispersion, with
   ``study.samples`` realizations, more in doubling rounds up to ``study.max_samples`` while
   undecided;
2. a screening decision is **final** when each constraint's quantile interval clears its limit
   by more than the reduced model's error there (:func:`fidelity.screening_verdict`);
3. with ``study.escalate = "all"``, every point that is not final is **escalated**, all
   together (with ``"optimum"``: such a point that could still be the optimum, its screened
   ``J`` upper bound reaching the ``J`` lower bound of the best point decided feasible, one at a
   time, the highest ``J`` first): the structural dispersions are
   probed there (the same model with the bit-rock law only, the same germs ``G_b``); if they are
   negligible the point is decided by the full-order model with the random bit-rock law, else
   by the basis-doubling ladder's first order that agrees with the next one; the deciding model
   gets its own doubling rounds while undecided. A point that is not final but cannot be the
   optimum keeps its screening decision, marked as near a limit.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from drillopt.robust import FEASIBLE, UNDECIDED, is_decided, sample_schedule, summarize

from . import fidelity
from .models import ladder

__all__ = ["Decider", "PointDecision", "Request", "Strategy"]

#: The screening model's tag, the structural probe's and the full-order model's.
SCREEN, PROBE, FULL = "reduced", "reduced-bit", "full"


#: Chooses the next points to escalate from the current decisions (an empty list: no more).
Strategy = Callable[[Mapping[Any, "PointDecision"], list[Any]], list[Any]]


@dataclass(frozen=True)
class Request:
    """Realizations ``0 .. n`` of ``model`` wanted at ``key``."""

    key: tuple[float, float]
    model: str
    n: int


@dataclass
class PointDecision:
    """What was decided at one point (robust problem)."""

    screen_n: int = 0
    screen: dict[str, Any] | None = None
    final: bool = False
    reason: str = ""
    escalated: bool = False
    probe: dict[str, Any] | None = None  # structural_effect(...)
    probe_n: int = 0
    ladder: list[dict[str, Any]] = field(default_factory=list)
    model: str = SCREEN
    n: int = 0
    summary: dict[str, Any] | None = None
    complete: bool = False  # nothing more to compute for this point
    futile: bool = False  # growth stopped: max_samples is predicted not to decide it


class Decider:
    """Derives every point's robust decision from the stored realizations.

    ``available(key, model)`` is the number of realizations ``0 .. n`` stored, ``take(key,
    model, n)`` returns ``(metrics, ok)`` of the first ``n``, ``errors(key)`` the point's
    mean-model errors (:func:`fidelity.rom_error`).
    """

    def __init__(
        self,
        config: Any,
        *,
        available: Callable[[tuple[float, float], str], int],
        take: Callable[[tuple[float, float], str, int], tuple[Mapping, Any]],
        errors: Callable[[tuple[float, float]], Mapping[str, float]],
        escalate: str,
        futility: bool = False,
        grow_unsettled: bool = True,
    ):
        st = config.study
        self.futility = futility
        self.grow_unsettled = grow_unsettled
        self.limits = config.limits
        self.sizes = sample_schedule(int(st.samples), int(st.max_samples))
        if escalate not in ("none", "optimum", "all"):
            raise ValueError(f"escalate: one of 'none', 'optimum', 'all', got {escalate!r}")
        self.escalate = escalate
        self.ladder_tags = ladder(config)
        self._available = available
        self._take = take
        self._errors = errors
        self._cache: dict[tuple[Any, str, int], dict[str, Any]] = {}

    # -- summaries of stored data ----------------------------------------------------------

    def summary(self, key, model: str, n: int) -> dict[str, Any]:
        """The robust summary of the first ``n`` realizations of ``model`` at ``key``."""
        k = (key, model, n)
        if k not in self._cache:
            metrics, ok = self._take(key, model, n)
            self._cache[k] = summarize(metrics, ok, self.limits)
        return self._cache[k]

    def _grow(self, key, model: str, sizes: list[int]) -> tuple[int, dict | None, Request | None]:
        """The first size of ``sizes`` at which ``model`` is decided at ``key`` (or the last
        size, or with ``futility`` the first size from which the last is predicted not to
        decide it, :func:`futile`): ``(n, summary, None)`` when its realizations are stored,
        ``(n, None, request)`` when they must be computed first."""
        for n in sizes:
            if self._available(key, model) < n:
                return n, None, Request(key, model, n)
            s = self.summary(key, model, n)
            if is_decided(s["feasible"]) or n == sizes[-1]:
                return n, s, None
            if self.futility and futile(s, sizes[-1]):
                return n, s, None
        raise AssertionError("unreachable")  # pragma: no cover

    def stopped_futile(self, d: PointDecision) -> bool:
        """Whether the decision ``d`` stopped growing for futility (before the last size)."""
        return bool(
            self.futility
            and d.summary is not None
            and not is_decided(d.summary["feasible"])
            and d.n < self.sizes[-1]
            and (d.escalated or self.grow_unsettled or d.final)
        )

    # -- the rule --------------------------------------------------------------------------

    def decide(self, keys: list[tuple[float, float]], strategy: Strategy | None = None):
        """``(decisions, requests)``: each point's current decision, and the realizations
        still needed (empty when every decision is complete). ``strategy(decisions, keys)``
        names the next points to escalate, their realizations then computed together
        (default: :meth:`unsettled` with ``escalate = "all"``, :meth:`optimum_candidate` with
        ``"optimum"``)."""
        dec: dict[Any, PointDecision] = {k: PointDecision() for k in keys}
        requests: list[Request] = []
        # 1. screening at the first size, everywhere
        for k in keys:
            n = self.sizes[0]
            d = dec[k]
            d.screen_n = n
            if self._available(k, SCREEN) < n:
                requests.append(Request(k, SCREEN, n))
                continue
            d.screen = self.summary(k, SCREEN, n)
            d.final, d.reason = fidelity.screening_verdict(d.screen, self._errors(k), self.limits)
        if requests:
            return dec, requests
        # 2. escalation, in the rounds the strategy chooses (the points of a round together)
        escalated: list[Any] = []
        default = self.unsettled if self.escalate == "all" else self.optimum_candidate
        strat = strategy or default
        while True:
            pending = [r for k in escalated for r in self._escalation(k, dec[k])]
            # a strategy that waits by itself for the outcomes it depends on (``concurrent``)
            # names new points while others are still computing: fewer, fuller rounds
            if pending and not getattr(strat, "concurrent", False):
                return dec, pending
            new = [] if self.escalate == "none" else [
                k for k in strat(dec, keys) if not dec[k].escalated
            ]  # fmt: skip
            if not new:
                if pending:
                    return dec, pending
                break
            for k in new:
                dec[k].escalated = True
                escalated.append(k)
        # 3. the points decided by the screening model: its own doubling rounds (without
        #    ``grow_unsettled``, only for the points whose first round is final)
        for k in keys:
            d = dec[k]
            if d.escalated:
                continue
            sizes = self.sizes if (self.grow_unsettled or d.final) else self.sizes[:1]
            n, s, req = self._grow(k, SCREEN, sizes)
            if req is not None:
                requests.append(req)
                continue
            d.screen_n, d.screen = n, s
            d.final, d.reason = fidelity.screening_verdict(s, self._errors(k), self.limits)
            d.model, d.n, d.summary, d.complete = SCREEN, n, s, True
            d.futile = self.stopped_futile(d)
        return dec, requests

    @staticmethod
    def unsettled(dec: Mapping[Any, PointDecision], keys: list[Any]) -> list[Any]:
        """The study's default strategy: every point whose screening decision is not final
        (they do not depend on each other's outcome), the highest screened J first."""
        order = {k: i for i, k in enumerate(keys)}
        candidates = [k for k in keys if not dec[k].final and not dec[k].escalated]
        return sorted(candidates, key=lambda c: (-dec[c].screen["J"]["value"], order[c]))

    @staticmethod
    def optimum_candidate(dec: Mapping[Any, PointDecision], keys: list[Any]) -> list[Any]:
        """The cheaper strategy: the point with the highest screened J among those that are
        not final and could still be the optimum (J upper bound >= the J lower bound of the
        best point decided feasible so far); one at a time, since each outcome moves that
        bound."""
        best = Decider._best_final_j_low(dec)
        candidates = [
            k
            for k in keys
            if not dec[k].final and not dec[k].escalated and not (dec[k].screen["J"]["high"] < best)
        ]
        if not candidates:
            return []
        order = {k: i for i, k in enumerate(keys)}
        return [max(candidates, key=lambda c: (dec[c].screen["J"]["value"], -order[c]))]

    @staticmethod
    def _best_final_j_low(dec: Mapping[Any, PointDecision]) -> float:
        """The largest J lower bound among the points decided feasible so far: final screening
        decisions and complete escalated ones."""
        best = -math.inf
        for d in dec.values():
            s = d.summary if (d.escalated and d.complete) else (d.screen if d.final else None)
            if s is not None and s["feasible"] == FEASIBLE:
                best = max(best, s["J"]["low"])
        return best

    def _escalation(self, k, d: PointDecision) -> list[Request]:
        """Advance the escalation of point ``k``; the requests it still needs."""
        if d.complete:
            return []
        n0 = d.screen_n
        if d.probe is None:
            if self._available(k, PROBE) < n0:
                return [Request(k, PROBE, n0)]
            d.probe_n = n0
            d.probe = fidelity.structural_effect(d.screen, self.summary(k, PROBE, n0))
        if d.probe["negligible"]:
            model = FULL
        else:
            model = self._ladder(k, d, n0)
            if model is None:
                return [Request(k, self.ladder_tags[len(d.ladder)], n0)]
        n, s, req = self._grow(k, model, self.sizes)
        if req is not None:
            return [req]
        d.model, d.n, d.summary, d.complete = model, n, s, True
        d.futile = self.stopped_futile(d)
        return []

    def _ladder(self, k, d: PointDecision, n0: int) -> str | None:
        """The first order of the basis-doubling ladder that agrees with the next one (the
        confidence intervals of its quantiles and J overlap), or None while a rung is
        missing."""
        prev_tag, prev = SCREEN, d.screen
        d.ladder = []
        for tag in self.ladder_tags:
            if self._available(k, tag) < n0:
                return None
            s = self.summary(k, tag, n0)
            c = fidelity.compare(prev, s)
            d.ladder.append({"from": prev_tag, "to": tag, **c})
            if c["overlap"]:
                return tag  # the finer of the first two successive orders that agree
            prev_tag, prev = tag, s
        return self.ladder_tags[-1] if self.ladder_tags else SCREEN


def futile(summary: Mapping[str, Any], n_max: int) -> bool:
    """Whether ``n_max`` realizations are predicted not to decide an undecided point: every
    quantile interval that straddles its limit would still straddle it once narrowed by
    ``sqrt(n / n_max)`` about its estimate (a quantile interval's width shrinks as ``1/sqrt(n)``;
    the estimate is taken to stay where it is)."""
    n = int(summary["samples"])
    if n >= n_max:
        return False
    r = math.sqrt(n / n_max)
    for q in summary["quantiles"].values():
        if q["status"] != UNDECIDED:
            continue
        v, lo, hi, lim = q["value"], q["low"], q["high"], q["limit"]
        if not all(math.isfinite(x) for x in (v, lo, hi)):
            return False
        if not (v - r * (v - lo) <= lim <= v + r * (hi - v)):
            return False  # this constraint could clear its limit at n_max
    return True


def point_status(d: PointDecision) -> int:
    """The robust status of a decided point (UNDECIDED while it is incomplete)."""
    return d.summary["feasible"] if d.summary is not None else UNDECIDED
