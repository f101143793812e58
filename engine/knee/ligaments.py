"""Knee ligaments: straight-line, tension-only springs (eqs. 5.1–5.2) and the two ligament sets.

*Predictive Dynamic Simulation of Human Movement Following Hip and Knee Replacement*, PhD thesis,
§5.4.1: f = k (ε − ε_L) for ε > 2ε_L, k ε² / (4 ε_L) for 0 ≤ ε ≤ 2ε_L, 0 for ε < 0, with
ε = (l − l0)/l0 (eq. 5.2) and ε_L = 0.03 (eq. 5.1). k is in N per unit strain. This is OpenSim's
``Blankevoort1991Ligament`` with ``transition_strain`` = 2 ε_L = 0.06 and zero damping (its
transition strain is the end of the toe region, where the quadratic meets the line; checked against
OpenSim 4.6 in ``tests/engine/knee/test_ligaments.py``).

Sets (``load_ligaments``): ``dm`` — DM.osim's 149 strands as stored (origin = first path point,
insertion = last; wrap surfaces ignored: straight lines; ITB_r, whose path starts on the pelvis,
keeps its femur-to-tibia segment, the rest of its path coming off its slack length). ``thesis`` —
Table 5.1's 20 bundles with Table 5.1's stiffness and slack lengths that give each bundle its DM
strands' mean strain at DM's default pose (the default, ``slack="dm_reference"``; Table 5.1's printed
slack lengths with ``slack="table"``); each bundle's
origin and insertion are the means of the DM strands grouped into it (the thesis estimated them from
landmarks; DM gives a real knee's):

============  ====================================================  =========
bundle        DM strands (split rule)                               side
============  ====================================================  =========
aPCL          PCLal1–10 (anterolateral PCL)                         central
pPCL          PCLpm1–10 (posteromedial PCL)                         central
aLCL / pLCL   LCL1–10: the 5 with the most anterior / most          lateral
              posterior femoral attachment (x)
aMCL / iMCL   MCLs1–20 (superficial MCL): the 10 with the most      medial
              anterior / the 10 most posterior femoral attachments
pMCL          pMC1–10 (posteromedial capsule: the posterior         medial
              oblique fibres of the MCL complex)
CAPm          MCLd1–10 (deep MCL, the medial capsular ligament)     medial
CAPl          PFL1–10 (popliteofibular: the popliteal lateral       lateral
              capsule)
CAPa          pCAP2, 6, 8 (posterior capsule, lateral on both       lateral
              bones: the arcuate region)
CAPo          pCAP1, 3, 4, 5, 7 (the medial posterior capsule and   central
              the two strands crossing the midline: the oblique
              popliteal ligament's course)
p/m/dMPFL     mPFL1–15: thirds by patellar attachment height (y),   medial
              highest = proximal
p/m/dLPFL     lPFL1–15: thirds by patellar attachment height        lateral
l/i/mPL       PT1–30 (patellar tendon): thirds by tibial attachment central
              z, most lateral (largest z) = lPL
============  ====================================================  =========

For CAPl, CAPa and CAPo, where the anatomy leaves a choice, the candidate DM strands whose
straight-line length at DM's default pose is nearest Table 5.1's slack length were taken; CAPm
follows the anatomy (the deep MCL is the medial capsular ligament) although DM's deep MCL is longer
than Table 5.1's CAPm slack length (docs/validation.md).

``jw_calibrated`` — ``dm`` with one slack-length factor per bundle
fitted by eq. 5.10 to the measured medial/lateral contact forces of the Knee Grand Challenge's patient
JW in three gait cycles (``gait_validation``; ``data/ligaments_jw_calibrated.json``). The default set is
``constants.DEFAULT_LIGAMENT_SET``; a patient's own measured forces calibrate their plan starting from it.

Left out of ``thesis``: ITB_r (the iliotibial band, a pelvis-to-tibia path; Table 5.1 has no
bundle for it). In ``dm`` every strand keeps its DM stiffness and slack length; its ``bundle`` is the
Table 5.1 bundle it maps to ("ITB" for the band, lateral) and its side follows the table.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .constants import CALIBRATED_LIGAMENT_SETS, DEFAULT_LIGAMENT_SET, LIGAMENT_SETS

#: calibrated ligament sets shipped with the engine: name -> file in engine/knee/data (its base set and
#: slack-length factor per bundle, ``gait_validation.write_calibrated_ligaments``)
CALIBRATED_SETS = {name: Path(__file__).resolve().parent / "data" / f"ligaments_{name}.json"
                   for name in CALIBRATED_LIGAMENT_SETS}
__all__ = ["CALIBRATED_SETS", "DEFAULT_LIGAMENT_SET", "LIGAMENT_SETS", "LigamentSet", "load_ligaments"]

EPS_L = 0.03  # ε_L of eq. 5.1 (OpenSim's transition_strain is 2 ε_L)

#: Table 5.1: bundle -> (stiffness N per unit strain, slack length mm).
TABLE_5_1 = {
    "aPCL": (2600.0, 44.2),
    "pPCL": (1900.0, 40.56),
    "aLCL": (2000.0, 63.7),
    "pLCL": (2000.0, 65.2),
    "CAPa": (1350.0, 72.8),
    "CAPl": (2000.0, 46.8),
    "CAPo": (1500.0, 78.0),
    "CAPm": (2000.0, 46.8),
    "aMCL": (2500.0, 100.1),
    "iMCL": (3000.0, 106.6),
    "pMCL": (2500.0, 57.2),
    "pMPFL": (140.0, 48.2),
    "mMPFL": (140.0, 50.7),
    "dMPFL": (140.0, 48.3),
    "pLPFL": (140.0, 47.4),
    "mLPFL": (140.0, 48.8),
    "dLPFL": (140.0, 47.3),
    "lPL": (58000.0, 98.6),
    "iPL": (58000.0, 95.8),
    "mPL": (58000.0, 97.8),
}
BUNDLE_SIDE = {
    "aPCL": "central",
    "pPCL": "central",
    "aLCL": "lateral",
    "pLCL": "lateral",
    "CAPa": "lateral",
    "CAPl": "lateral",
    "CAPo": "central",
    "CAPm": "medial",
    "aMCL": "medial",
    "iMCL": "medial",
    "pMCL": "medial",
    "pMPFL": "medial",
    "mMPFL": "medial",
    "dMPFL": "medial",
    "pLPFL": "lateral",
    "mLPFL": "lateral",
    "dLPFL": "lateral",
    "lPL": "central",
    "iPL": "central",
    "mPL": "central",
    "ITB": "lateral",
}


def ligament_force_N(length_m, slack_length_m, stiffness_N, eps_l: float = EPS_L) -> np.ndarray:
    """Tension of straight-line ligaments, N (eqs. 5.1–5.2), broadcast over the inputs; C1 in length."""
    strain = (np.asarray(length_m, dtype=float) - slack_length_m) / slack_length_m
    return np.asarray(stiffness_N, dtype=float) * _strain_shape(strain, eps_l)


def ligament_stiffness_N_per_m(length_m, slack_length_m, stiffness_N, eps_l: float = EPS_L):
    """d force / d length, N/m: k/l0 (ε/(2ε_L) in the toe region, 1 beyond, 0 when slack)."""
    strain = (np.asarray(length_m, dtype=float) - slack_length_m) / slack_length_m
    slope = np.where(strain > 2 * eps_l, 1.0, np.where(strain > 0, strain / (2 * eps_l), 0.0))
    return np.asarray(stiffness_N, dtype=float) * slope / np.asarray(slack_length_m, dtype=float)


def _strain_shape(strain: np.ndarray, eps_l: float) -> np.ndarray:
    """f/k of eq. 5.1 as a function of strain."""
    toe = np.clip(strain, 0.0, 2 * eps_l)
    return np.where(strain > 2 * eps_l, strain - eps_l, toe**2 / (4 * eps_l))


@dataclass(frozen=True)
class LigamentSet:
    """n ligaments: names, bundle, side, attachments (body + point (n,3) m), k N/strain, slack m."""

    name: str
    names: tuple[str, ...]
    bundle: tuple[str, ...]
    side: tuple[str, ...]
    origin_body: tuple[str, ...]
    origin_m: np.ndarray
    insertion_body: tuple[str, ...]
    insertion_m: np.ndarray
    stiffness_N: np.ndarray
    slack_length_m: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.names)
        for field in ("bundle", "side", "origin_body", "insertion_body"):
            if len(getattr(self, field)) != n:
                raise ValueError(f"LigamentSet.{field} has {len(getattr(self, field))} entries, expected {n}")
        for field, shape in (
            ("origin_m", (n, 3)),
            ("insertion_m", (n, 3)),
            ("stiffness_N", (n,)),
            ("slack_length_m", (n,)),
        ):
            value = np.array(getattr(self, field), dtype=float)
            if value.shape != shape or not np.all(np.isfinite(value)):
                raise ValueError(f"LigamentSet.{field} must be finite with shape {shape}")
            value.setflags(write=False)
            object.__setattr__(self, field, value)
        if np.any(self.slack_length_m <= 0) or np.any(self.stiffness_N < 0):
            raise ValueError("LigamentSet: slack lengths must be positive and stiffness non-negative")
        bad = set(self.side) - {"medial", "lateral", "central"}
        if bad:
            raise ValueError(f"LigamentSet.side has unknown values {sorted(bad)}")

    def __len__(self) -> int:
        return len(self.names)

    def forces_N(self, length_m, eps_l: float = EPS_L) -> np.ndarray:
        """Tension of each ligament (..., n) at lengths (..., n), N."""
        return ligament_force_N(length_m, self.slack_length_m, self.stiffness_N, eps_l)

    def with_slack_scale(self, factors) -> LigamentSet:
        """A copy with slack lengths multiplied by ``factors`` (scalar or (n,)) — for calibration."""
        factors = np.broadcast_to(np.asarray(factors, dtype=float), self.slack_length_m.shape)
        if np.any(factors <= 0):
            raise ValueError("slack-length factors must be positive")
        return replace(self, slack_length_m=self.slack_length_m * factors)


def load_ligaments(which: str = "thesis", dm=None, slack: str = "dm_reference") -> LigamentSet:
    """``"thesis"`` (Table 5.1's 20 bundles, DM attachments), ``"dm"`` (DM's 149 strands) or a calibrated
    set of ``CALIBRATED_SETS`` (``"jw_calibrated"``: ``dm`` calibrated on measured gait forces).

    ``slack`` (thesis set only): ``"dm_reference"`` (the default) = each bundle's slack
    length set so that, at DM's default pose, its strain is the mean strain of its DM strands
    (straight lines), as OpenSim JAM sets slack lengths from reference strains; ``"table"`` = Table
    5.1's slack lengths as printed. Table 5.1's lengths belong to the thesis's landmark geometry: on
    DM's attachments several bundles start far from their slack length, and the lateral compartment
    lifts off in standing (medial share 1.00); re-referenced, the set carries both compartments
    (standing medial share 0.57–0.61; docs/validation.md "Knee 12-DoF").
    """
    from .dm_model import load_dm_model

    dm = load_dm_model() if dm is None else dm
    if which in CALIBRATED_SETS:
        return _calibrated(which, dm)
    groups = strand_bundles(dm.ligaments)
    if which == "dm":
        strands = dm.ligaments
        bundles = tuple(groups[s.name] for s in strands)
        spans = [_knee_span(dm, s) for s in strands]
        return LigamentSet(
            name="dm",
            names=tuple(s.name for s in strands),
            bundle=bundles,
            side=tuple(BUNDLE_SIDE[b] for b in bundles),
            origin_body=tuple(a.body for a, _, _ in spans),
            origin_m=np.array([a.location_m for a, _, _ in spans]),
            insertion_body=tuple(b.body for _, b, _ in spans),
            insertion_m=np.array([b.location_m for _, b, _ in spans]),
            stiffness_N=np.array([s.linear_stiffness_N for s in strands]),
            slack_length_m=np.array([s.slack_length_m - fixed for s, (_, _, fixed) in zip(strands, spans)]),
        )
    if which != "thesis":
        raise ValueError(f"unknown ligament set {which!r} (expected one of {', '.join(LIGAMENT_SETS)})")
    by_name = {s.name: s for s in dm.ligaments}
    origin_body, origin, insertion_body, insertion = [], [], [], []
    for bundle in TABLE_5_1:
        members = [by_name[n] for n, b in groups.items() if b == bundle]
        if not members:
            raise ValueError(f"DM has no strands for bundle {bundle}")
        bodies = {(m.points[0].body, m.points[-1].body) for m in members}
        if len(bodies) != 1:
            raise ValueError(f"bundle {bundle}: its DM strands join different bodies {sorted(bodies)}")
        ((o_body, i_body),) = bodies
        origin_body.append(o_body)
        insertion_body.append(i_body)
        origin.append(np.mean([m.points[0].location_m for m in members], axis=0))
        insertion.append(np.mean([m.points[-1].location_m for m in members], axis=0))
    names = tuple(TABLE_5_1)
    if slack == "table":
        slack_length_m = np.array([TABLE_5_1[b][1] / 1000.0 for b in names])
    elif slack == "dm_reference":
        strain = {}
        for s in dm.ligaments:
            a, b, fixed = _knee_span(dm, s)
            length = fixed + reference_length_m(dm, a.body, a.location_m, b.body, b.location_m)
            strain[s.name] = length / s.slack_length_m - 1.0
        slack_length_m = np.array(
            [
                reference_length_m(dm, origin_body[i], origin[i], insertion_body[i], insertion[i])
                / (1.0 + np.mean([strain[n] for n, b in groups.items() if b == bundle]))
                for i, bundle in enumerate(names)
            ]
        )
    else:
        raise ValueError(f"unknown slack option {slack!r} (expected 'table' or 'dm_reference')")
    return LigamentSet(
        name="thesis" if slack == "dm_reference" else "thesis/table",
        names=names,
        bundle=names,
        side=tuple(BUNDLE_SIDE[b] for b in names),
        origin_body=tuple(origin_body),
        origin_m=np.array(origin),
        insertion_body=tuple(insertion_body),
        insertion_m=np.array(insertion),
        stiffness_N=np.array([TABLE_5_1[b][0] for b in names]),
        slack_length_m=slack_length_m,
    )


def _knee_span(dm, strand):
    """The segment of a strand's path that crosses a knee joint, and the length of the rest, m.

    Two-point strands are their own span. A longer path (ITB_r: pelvis, femur, tibia, tibia) keeps
    the one segment joining two different knee bodies; the others are fixed in one body or cross
    the hip at DM's default hip angles, so their length is constant and comes off the slack length.
    """
    points = strand.points
    knee_bodies = {"femur_r", "tibia_r", "patella_r"}
    crossing = [
        i
        for i in range(len(points) - 1)
        if points[i].body != points[i + 1].body and {points[i].body, points[i + 1].body} <= knee_bodies
    ]
    if len(crossing) != 1:
        raise ValueError(
            f"ligament {strand.name}: expected one segment across a knee joint, got {len(crossing)}"
        )
    i = crossing[0]
    fixed = sum(
        reference_length_m(
            dm, points[j].body, points[j].location_m, points[j + 1].body, points[j + 1].location_m
        )
        for j in range(len(points) - 1)
        if j != i
    )
    return points[i], points[i + 1], fixed


def reference_length_m(dm, origin_body, origin_m, insertion_body, insertion_m) -> float:
    """Straight-line length between two attachments at DM's default joint coordinates, m."""
    return float(
        np.linalg.norm(dm.to_femur(origin_body, origin_m) - dm.to_femur(insertion_body, insertion_m))
    )


def strand_bundles(strands) -> dict[str, str]:
    """DM strand name -> Table 5.1 bundle (or "ITB"), by the module docstring's rules."""
    by_group: dict[str, list] = {}
    for s in strands:
        by_group.setdefault(s.name.rstrip("0123456789").removesuffix("_r"), []).append(s)
    expected = {"PCLal", "PCLpm", "LCL", "pCAP", "PFL", "MCLs", "MCLd", "pMC", "mPFL", "lPFL", "PT", "ITB"}
    if set(by_group) != expected:
        raise ValueError(f"DM ligament groups {sorted(by_group)} differ from the expected {sorted(expected)}")
    out: dict[str, str] = {}

    def assign(members, bundles, key):
        ordered = sorted(members, key=key)
        for part, bundle in zip(np.array_split(np.arange(len(ordered)), len(bundles)), bundles):
            for i in part:
                out[ordered[i].name] = bundle

    def femoral_x(s):
        return s.points[0].location_m[0]

    def patellar_height(s):
        return -s.points[-1].location_m[1]  # highest first

    assign(by_group["PCLal"], ["aPCL"], femoral_x)
    assign(by_group["PCLpm"], ["pPCL"], femoral_x)
    assign(by_group["LCL"], ["pLCL", "aLCL"], femoral_x)
    assign(by_group["MCLs"], ["iMCL", "aMCL"], femoral_x)
    assign(by_group["pMC"], ["pMCL"], femoral_x)
    assign(by_group["MCLd"], ["CAPm"], femoral_x)
    assign(by_group["PFL"], ["CAPl"], femoral_x)
    assign(by_group["mPFL"], ["pMPFL", "mMPFL", "dMPFL"], patellar_height)
    assign(by_group["lPFL"], ["pLPFL", "mLPFL", "dLPFL"], patellar_height)
    assign(by_group["PT"], ["lPL", "iPL", "mPL"], lambda s: -s.points[-1].location_m[2])
    assign(by_group["ITB"], ["ITB"], femoral_x)
    for s in by_group["pCAP"]:  # lateral on both bones: arcuate; the rest: oblique popliteal course
        both_lateral = s.points[0].location_m[2] > 0 and s.points[-1].location_m[2] > 0
        out[s.name] = "CAPa" if both_lateral else "CAPo"
    return out


def _calibrated(name: str, dm) -> LigamentSet:
    """A shipped calibrated set: its base set with the slack-length factors per bundle that eq. 5.10 fitted."""
    data = json.loads(CALIBRATED_SETS[name].read_text())
    if data["base"] in CALIBRATED_SETS:
        raise ValueError(f"{name}: its base {data['base']!r} must be a nominal set")
    base = load_ligaments(data["base"], dm=dm)
    factors = data["slack_factors"]
    unknown = set(factors) - set(base.bundle)
    if unknown:
        raise ValueError(f"{name}: bundles {sorted(unknown)} are not in the {data['base']} set")
    return replace(base.with_slack_scale([factors.get(b, 1.0) for b in base.bundle]), name=name)
