"""Typed settings of one ``hip_forces`` run (what is computed, not which files it reads).

Every choice is a ``Literal`` field; ``HipForcesSettings`` refuses a value outside it when built,
naming the field, so callers (CLI, job runner, tests) validate nothing by hand. Defaults are the
thesis's method (*Predictive Dynamic Simulation of Human Movement Following Hip and Knee
Replacement*, PhD thesis: cost of eq. 3.13) with the whole-leg balance and the model's own
strengths and paths (the pipeline's module docstring says why).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Literal, get_args, get_origin, get_type_hints

from .filtering import DEFAULT_CUTOFF_HZ
from .grf import GrfEstimationSettings

#: the hip analysed; a left hip is mirrored into the right-hip frame (docs/conventions.md)
Side = Literal["right", "left"]
#: "leg": hip (3) + knee + ankle moments with the 23 hip units (engine.muscles.RECORDED_UNIT_SET) and 15 knee/ankle muscles;
#: "hip": thesis eq. 3.14, the three hip moments with the 23 hip units
Balance = Literal["leg", "hip"]
#: "model": the given .osim's own F_max when its muscles cover every unit; "generic": Rajagopal × mass^(2/3)
StrengthSource = Literal["model", "generic"]
#: "model": the .osim's own via-point paths when they cover every unit unwrapped; "fit": the Rajagopal fit
GeometrySource = Literal["model", "fit"]
#: cost normaliser: "isometric" = F_max (thesis eq. 3.13); "active" = F_max·f_l·f_v·cos α (OpenSim's physiology)
Normaliser = Literal["isometric", "active"]


@dataclass(frozen=True)
class HipForcesSettings:
    """How one motion is turned into hip contact forces.

    ``cutoff_hz``: zero-lag low-pass of the coordinates (Hz); ``exponent``: p of Σ (f/F)^p
    (3 = thesis eq. 3.13, 2 = OpenSim); ``grf``: the ground (and seat) reaction estimate,
    used when no measured loads are given."""

    side: Side = "right"
    cutoff_hz: float = DEFAULT_CUTOFF_HZ
    balance: Balance = "leg"
    muscle_strengths: StrengthSource = "model"
    muscle_geometry: GeometrySource = "model"
    normaliser: Normaliser = "isometric"
    exponent: float = 3.0
    grf: GrfEstimationSettings = field(default_factory=GrfEstimationSettings)
    #: with measured loads: find seat-off from the data and estimate an uninstrumented seat's
    #: reaction before it (``seat.py``); no effect on a trial without a seated phase
    seat_from_plates: bool = True

    def __post_init__(self) -> None:
        for name, allowed in choices().items():
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name} must be one of {allowed}, got {getattr(self, name)!r}")
        if not self.exponent > 1.0:
            raise ValueError(f"exponent must be > 1, got {self.exponent}")
        if not self.cutoff_hz > 0.0:
            raise ValueError(f"cutoff_hz must be > 0, got {self.cutoff_hz}")

    @property
    def side_code(self) -> str:
        """"r" or "l", the suffix of the model's coordinate and body names."""
        return self.side[0]


def choices() -> dict[str, tuple[str, ...]]:
    """The allowed values of every ``Literal`` field of :class:`HipForcesSettings`, by name."""
    hints = get_type_hints(HipForcesSettings)
    return {f.name: get_args(hints[f.name]) for f in fields(HipForcesSettings) if get_origin(hints[f.name]) is Literal}


__all__ = ["Balance", "GeometrySource", "HipForcesSettings", "Normaliser", "Side", "StrengthSource", "choices"]
