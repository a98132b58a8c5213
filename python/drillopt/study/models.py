"""The models a study runs at a design point, by tag, and the configuration of each.

A study runs several models of the same drill string at each point (SPEC section 6: an answer
must not depend on the model order):

deterministic runs (mean model, no uncertainty)
    ``"full"``     the full-order finite-element model (241 DOFs), the reference;
    ``"reduced"``  the configured reduced model (its error against ``"full"`` is the point's
                   mean-model certificate, ``rom_error``).

Monte Carlo runs (the stochastic model of Section 3)
    ``"reduced"``      the configured reduced model with every dispersion: the fast screening
                       model, and the paper's model of the robust problem;
    ``"reduced-bit"``  the same model with the structural dispersions set to zero (only the
                       bit-rock law random): measures whether the structural dispersions matter
                       at a point;
    ``"full"``         the full-order model with the random bit-rock law (the nonparametric
                       structural germs act on reduced matrices only, so it has none): the
                       converged model where the structural dispersions are negligible;
    ``"reduced:A+T"``  the configured basis with A axial and T torsional elastic modes, every
                       dispersion: the basis-doubling ladder, used where the structural
                       dispersions are not negligible.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from drillopt.config import Config

__all__ = [
    "DET_MODELS",
    "STRUCTURAL",
    "ModelSpec",
    "deterministic_model",
    "ladder",
    "monte_carlo_model",
]

#: The structural dispersions (the nonparametric germs of M, C, K; Eq. 27-28).
STRUCTURAL: tuple[str, ...] = ("uncertainty.mass", "uncertainty.damping", "uncertainty.stiffness")
#: Deterministic models run at every point.
DET_MODELS: tuple[str, ...] = ("full", "reduced")

_LADDER = re.compile(r"^reduced:(\d+)\+(\d+)$")


@dataclass(frozen=True)
class ModelSpec:
    """A model tag with its full configuration and a description for reports."""

    tag: str
    config: Config
    description: str

    @property
    def fingerprint(self) -> str:
        """Identity of the model's engine sections (what its results depend on)."""
        return self.config.fingerprint(
            ("string", "bit_rock", "damping", "model", "integration", "fatigue", "uncertainty")
        )


def _describe_model(cfg: Config) -> str:
    m = cfg.model
    if m.kind == "full":
        return "full-order model"
    return f"reduced model ({m.basis}, {m.axial_modes} axial + {m.torsional_modes} torsional modes)"


def _no_structural(cfg: Config) -> Config:
    return cfg.replace(**dict.fromkeys(STRUCTURAL, 0.0))


def deterministic_model(config: Config, tag: str) -> ModelSpec:
    """The deterministic run ``tag`` (one of :data:`DET_MODELS`) of ``config``."""
    if tag == "full":
        cfg = config.replace(**{"model.kind": "full"})
    elif tag == "reduced":
        cfg = config
    else:
        raise ValueError(f"unknown deterministic model {tag!r}; allowed: {', '.join(DET_MODELS)}")
    return ModelSpec(tag, cfg, _describe_model(cfg))


def monte_carlo_model(config: Config, tag: str) -> ModelSpec:
    """The Monte Carlo model ``tag`` of ``config`` (see the module docstring)."""
    if tag == "reduced":
        cfg = config
        text = _describe_model(cfg) + ", every dispersion"
    elif tag == "reduced-bit":
        cfg = _no_structural(config)
        text = _describe_model(cfg) + ", random bit-rock law only"
    elif tag == "full":
        cfg = _no_structural(config.replace(**{"model.kind": "full"}))
        text = "full-order model, random bit-rock law"
    elif (m := _LADDER.match(tag)) is not None:
        cfg = config.replace(
            **{"model.axial_modes": int(m.group(1)), "model.torsional_modes": int(m.group(2))}
        )
        text = _describe_model(cfg) + ", every dispersion"
    else:
        raise ValueError(
            f"unknown Monte Carlo model {tag!r}; allowed: reduced, reduced-bit, full, reduced:A+T"
        )
    return ModelSpec(tag, cfg, text)


def ladder(config: Config) -> list[str]:
    """The basis-doubling ladder above the configured reduced model: tags of the bases with
    twice, four times, ... the elastic modes, up to every mode of the discretisation."""
    a, t = config.model.axial_modes, config.model.torsional_modes
    top = config.string.elements
    tags: list[str] = []
    while a < top or t < top:
        a, t = min(max(2 * a, 1), top), min(max(2 * t, 1), top)
        tags.append(f"reduced:{a}+{t}")
    return tags
