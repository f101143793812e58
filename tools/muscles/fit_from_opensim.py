"""OFFLINE: sample the Rajagopal-Lai-Uhlrich 2023 OpenSim model and fit the hip muscle tables.

Not imported by the engine at run time (only this script needs ``opensim==4.6``). Run from the
repository root:

    .venv/bin/python engine/muscles/fit_from_opensim.py sample   # needs opensim, ~2 min
    .venv/bin/python engine/muscles/fit_from_opensim.py fit      # numpy + scipy

(run as a file, not with -m: importing the package needs the files this script writes).

``sample`` writes ``opensim_samples.npz``: for every right-leg OpenSim muscle used by the 21
units, at Latin-hypercube (train / test) and sagittal-grid joint configurations, the musculotendon
length (m), OpenSim's moment arms (m, ``computeMomentArm`` = -dL/dq) about hip flexion, adduction,
rotation and knee flexion, and the unit vector of the force the muscle applies on the leg where its
path leaves the pelvis, in the femur_r frame. ``fit`` lumps the OpenSim bundles into the units of
each unit set (``UNIT_SETS``: the thesis's 21 units, ``UNIT_MAP``, and the recorded-motion set with
the gluteus maximus as its three bundles; see the package docstring), fits polynomials in the joint
angles (lengths jointly with their gradients, so moment arms = -dL/dq are fitted too; degree chosen
on a validation split) and writes, per set, ``hip_muscle_fit<suffix>.npz`` and
``hip_muscles<suffix>.json`` (parameters + fit report), and README.md for both, all in
``engine/muscles/`` (package data: pyproject ships ``*.npz`` / ``*.json`` of each package). A unit
present in both sets is fitted from the same samples by the same rule, so its coefficients are
identical in both.

Model: Rajagopal A. et al. (2016) IEEE TBME 63(10):2068-2079, with the Lai et al. (2017) and
Uhlrich et al. (2022) modifications (``../shared/data/opensim-models/Rajagopal/README.txt``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
#: the engine package whose data files this script writes
DATA_DIR = REPO / "engine" / "muscles"
SAMPLES_FILE = DATA_DIR / "opensim_samples.npz"
FIT_FILE = DATA_DIR / "hip_muscle_fit.npz"
PARAMETERS_FILE = DATA_DIR / "hip_muscles.json"
DEFAULT_MODEL = REPO.parent / "shared" / "data" / "opensim-models" / "Rajagopal" / "RajagopalLaiUhlrich2023.osim"

#: the 21 units (thesis Sec. 3.3.3 order) -> OpenSim right-leg muscles lumped into each
UNIT_MAP: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("addmagIsch", ("addmagIsch_r", "addmagDist_r")),
    ("addmagMid", ("addmagMid_r",)),
    ("addmagProx", ("addmagProx_r",)),
    ("bflh", ("bflh_r",)),
    ("glmax", ("glmax1_r", "glmax2_r", "glmax3_r")),
    ("glmed1", ("glmed1_r",)),
    ("glmed2", ("glmed2_r",)),
    ("glmed3", ("glmed3_r",)),
    ("glmin1", ("glmin1_r",)),
    ("glmin2", ("glmin2_r",)),
    ("glmin3", ("glmin3_r",)),
    ("grac", ("grac_r",)),
    ("iliacus", ("iliacus_r",)),
    ("piri", ("piri_r",)),
    ("psoas", ("psoas_r",)),
    ("recfem", ("recfem_r",)),
    ("sart", ("sart_r",)),
    ("tfl", ("tfl_r",)),
    ("semimem", ("semimem_r",)),
    ("semiten", ("semiten_r",)),
    ("addlong", ("addlong_r", "addbrev_r")),
)
#: the recorded-motion set: UNIT_MAP with the gluteus maximus as OpenSim's three bundles (23 units;
#: docs/validation.md, "Against OpenSim 4.6": the lumped glmax must pull glmax1, an abductor, with
#: glmax2/3)
GLMAX_BUNDLES_UNIT_MAP: tuple[tuple[str, tuple[str, ...]], ...] = tuple(
    entry
    for unit, names in UNIT_MAP
    for entry in (((n.removesuffix("_r"), (n,)) for n in names) if unit == "glmax" else ((unit, names),))
)
#: unit set name -> (its unit map, the suffix of its file names); engine.muscles.geometry.UNIT_SETS
UNIT_SETS: dict[str, tuple[tuple[tuple[str, tuple[str, ...]], ...], str]] = {
    "thesis": (UNIT_MAP, ""),
    "glmax_bundles": (GLMAX_BUNDLES_UNIT_MAP, "_glmax_bundles"),
}
OPENSIM_MUSCLES = tuple(name for _, names in UNIT_MAP for name in names)
#: engine coordinate order and the OpenSim coordinates (all same sign: knee_angle_r + = flexion)
COORDINATES = ("hip_flexion_r", "hip_adduction_r", "hip_rotation_r", "knee_angle_r")
#: sampled range (deg) per coordinate; the fitted polynomials are valid inside it
RANGE_DEG = ((-30.0, 120.0), (-30.0, 30.0), (-40.0, 40.0), (0.0, 120.0))
LEG_BODIES = ("femur_r", "patella_r", "tibia_r", "talus_r", "calcn_r", "toes_r")
N_TRAIN, N_TEST = 3000, 800
SAGITTAL_GRID = (31, 13)  # hip flexion x knee flexion points at adduction = rotation = 0
DEGREES = (3, 4, 5, 6, 7, 8)
#: knee-crossing units need 4-variable polynomials: capping their degree keeps the shared monomial
#: basis at 291 instead of 495 terms (run-time cost) for <= 0.7 mm more moment-arm error (tfl)
MAX_DEGREE_WITH_KNEE = 6


# --------------------------------------------------------------------------------------------
# sampling (opensim)
# --------------------------------------------------------------------------------------------


def _configurations(seed: int = 1996) -> dict[str, np.ndarray]:
    """Joint configurations (rad), columns = COORDINATES: LHS train / test and a sagittal grid."""
    from scipy.stats import qmc

    low = np.radians([r[0] for r in RANGE_DEG])
    high = np.radians([r[1] for r in RANGE_DEG])
    train = qmc.scale(qmc.LatinHypercube(d=4, seed=seed).random(N_TRAIN), low, high)
    test = qmc.scale(qmc.LatinHypercube(d=4, seed=seed + 1).random(N_TEST), low, high)
    flex, knee = np.meshgrid(
        np.linspace(low[0], high[0], SAGITTAL_GRID[0]),
        np.linspace(low[3], high[3], SAGITTAL_GRID[1]),
        indexing="ij",
    )
    grid = np.column_stack([flex.ravel(), np.zeros(flex.size), np.zeros(flex.size), knee.ravel()])
    # a sagittal test set between the grid nodes
    flex_t, knee_t = np.meshgrid(
        np.linspace(low[0], high[0], 2 * SAGITTAL_GRID[0] - 1)[1::2],
        np.linspace(low[3], high[3], 2 * SAGITTAL_GRID[1] - 1)[1::2],
        indexing="ij",
    )
    grid_test = np.column_stack(
        [flex_t.ravel(), np.zeros(flex_t.size), np.zeros(flex_t.size), knee_t.ravel()]
    )
    return {"train": np.vstack([train, grid]), "test": test, "sagittal_test": grid_test}


def _sample(model_path: Path) -> None:
    import opensim as osim

    osim.Logger.setLevelString("error")
    model = osim.Model(str(model_path))
    state = model.initSystem()
    coords = [model.getCoordinateSet().get(c) for c in COORDINATES]
    muscles = [model.getMuscles().get(n) for n in OPENSIM_MUSCLES]
    femur = model.getBodySet().get("femur_r")
    ground = model.getGround()
    out: dict[str, np.ndarray] = {}
    for set_name, q_all in _configurations().items():
        n, m = len(q_all), len(muscles)
        length = np.empty((n, m))
        moment_arm = np.zeros((n, m, 4))
        direction = np.empty((n, m, 3))
        q_read = np.empty_like(q_all)
        for k, q in enumerate(q_all):
            for coord, value in zip(coords, q):
                coord.setValue(state, float(value), False)
            model.assemble(state)
            model.realizePosition(state)
            q_read[k] = [c.getValue(state) for c in coords]
            for i, muscle in enumerate(muscles):
                length[k, i] = muscle.getLength(state)
                for j, coord in enumerate(coords):
                    moment_arm[k, i, j] = muscle.computeMomentArm(state, coord)
                direction[k, i] = _force_direction_on_leg(muscle, state, ground, femur)
        # the assembler meets the knee coupling constraints to its accuracy (~1e-5 rad drift of
        # the prescribed coordinates): the configuration actually sampled is the one stored
        print(f"{set_name}: max assembly drift (rad) {np.abs(q_read - q_all).max():.2e}", file=sys.stderr)
        out[f"q_{set_name}_rad"] = q_read
        out[f"length_{set_name}_m"] = length.astype(np.float32)
        out[f"moment_arm_{set_name}_m"] = moment_arm.astype(np.float32)
        out[f"direction_{set_name}_femur"] = direction.astype(np.float32)
        print(f"sampled {set_name}: {n} configurations", file=sys.stderr)
    out["opensim_muscles"] = np.array(OPENSIM_MUSCLES)
    out["coordinates"] = np.array(COORDINATES)
    out["parameters"] = np.array(
        [
            [
                mu.getMaxIsometricForce(),
                mu.getOptimalFiberLength(),
                mu.getTendonSlackLength(),
                mu.getPennationAngleAtOptimalFiberLength(),
            ]
            for mu in muscles
        ]
    )
    out["model_mass_kg"] = np.array(model.getTotalMass(state))
    DATA_DIR.mkdir(exist_ok=True)
    np.savez_compressed(SAMPLES_FILE, **out)


def _force_direction_on_leg(muscle, state, ground, femur) -> np.ndarray:
    """Unit vector (femur frame) of the muscle's pull on the leg where its path leaves the pelvis.

    The current path includes wrap tangent points, each attached to its wrap object's body; the
    pull acts at the first leg-side point towards the last pelvis-side point before it (all that
    happens further along the leg is internal to the leg's free body of thesis eq. 3.16).
    """
    import opensim as osim

    path = muscle.getGeometryPath().getCurrentPath(state)
    points = [path.get(i) for i in range(path.getSize())]
    bodies = [p.getParentFrame().findBaseFrame().getName() for p in points]
    first_leg = next(i for i, b in enumerate(bodies) if b in LEG_BODIES)
    if first_leg == 0 or bodies[first_leg - 1] != "pelvis":
        raise RuntimeError(f"{muscle.getName()}: path does not run pelvis -> leg: {bodies}")
    leg_point = points[first_leg].getLocationInGround(state)
    pelvis_point = points[first_leg - 1].getLocationInGround(state)
    pull = osim.Vec3(*(pelvis_point[i] - leg_point[i] for i in range(3)))
    pull_femur = ground.expressVectorInAnotherFrame(state, pull, femur)
    vector = np.array([pull_femur[i] for i in range(3)])
    return vector / np.linalg.norm(vector)


# --------------------------------------------------------------------------------------------
# fitting (numpy only)
# --------------------------------------------------------------------------------------------

CENTRE_RAD = np.radians([0.5 * (lo + hi) for lo, hi in RANGE_DEG])
HALF_RANGE_RAD = np.radians([0.5 * (hi - lo) for lo, hi in RANGE_DEG])


def exponents(degree: int, n_vars: int) -> np.ndarray:
    """All monomial exponent rows (n_terms, 4) of total degree <= degree in the first n_vars."""
    rows = [e for e in np.ndindex(*(degree + 1,) * n_vars) if sum(e) <= degree]
    rows.sort(key=lambda e: (sum(e), e))
    full = np.zeros((len(rows), 4), dtype=np.int64)
    full[:, :n_vars] = rows
    return full


def design(q_rad: np.ndarray, exps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Monomial values (n, t) and their derivatives w.r.t. the angles in rad (n, t, 4)."""
    x = (q_rad - CENTRE_RAD) / HALF_RANGE_RAD
    max_e = int(exps.max()) + 1
    powers = x[:, :, None] ** np.arange(max_e)[None, None, :]  # (n, 4, e)
    factors = np.stack([powers[:, j, exps[:, j]] for j in range(4)], axis=1)  # (n, 4, t)
    value = np.prod(factors, axis=1)
    grad = np.empty(value.shape + (4,))
    for j in range(4):
        e = exps[:, j]
        d_factor = np.where(e > 0, e * powers[:, j, np.maximum(e - 1, 0)], 0.0)
        others = np.prod(np.delete(factors, j, axis=1), axis=1)
        grad[:, :, j] = d_factor * others / HALF_RANGE_RAD[j]
    return value, grad


@dataclass(frozen=True)
class UnitSamples:
    """Samples of one lumped unit (force-weighted over its OpenSim bundles)."""

    length_m: np.ndarray  # (n,)
    moment_arm_m: np.ndarray  # (n, 4)
    direction_femur: np.ndarray  # (n, 3) unit


def unit_samples(samples: dict, set_name: str, unit_index: int, unit_map=UNIT_MAP) -> UnitSamples:
    names = list(samples["opensim_muscles"])
    members = [names.index(n) for n in unit_map[unit_index][1]]
    forces = samples["parameters"][members, 0]
    w = forces / forces.sum()
    length = samples[f"length_{set_name}_m"][:, members].astype(float) @ w
    arm = np.einsum("nmj,m->nj", samples[f"moment_arm_{set_name}_m"][:, members].astype(float), w)
    pull = np.einsum("nmj,m->nj", samples[f"direction_{set_name}_femur"][:, members].astype(float), w)
    return UnitSamples(length, arm, pull / np.linalg.norm(pull, axis=1, keepdims=True))


def _fit_length(q: np.ndarray, s: UnitSamples, exps: np.ndarray, knee: bool) -> np.ndarray:
    """Least squares on L(q) and on -dL/dq = moment arms jointly (both in m)."""
    value, grad = design(q, exps)
    n_coords = 4 if knee else 3
    a = np.vstack([value] + [-grad[:, :, j] for j in range(n_coords)])
    b = np.concatenate([s.length_m] + [s.moment_arm_m[:, j] for j in range(n_coords)])
    return np.linalg.lstsq(a, b, rcond=None)[0]


def _fit_direction(q: np.ndarray, s: UnitSamples, exps: np.ndarray) -> np.ndarray:
    value, _ = design(q, exps)
    return np.linalg.lstsq(value, s.direction_femur, rcond=None)[0]  # (t, 3)


def _errors(
    q: np.ndarray, s: UnitSamples, exps: np.ndarray, c_len: np.ndarray, c_dir: np.ndarray, knee: bool
) -> dict:
    value, grad = design(q, exps)
    length_err = value @ c_len - s.length_m
    arm_err = -np.einsum("ntj,t->nj", grad, c_len) - s.moment_arm_m
    if not knee:
        arm_err = arm_err[:, :3]
    d = value @ c_dir
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    angle = np.degrees(np.arccos(np.clip(np.sum(d * s.direction_femur, axis=1), -1.0, 1.0)))
    return {
        "length_rms_mm": float(1e3 * np.sqrt(np.mean(length_err**2))),
        "length_max_mm": float(1e3 * np.abs(length_err).max()),
        "moment_arm_rms_mm": float(1e3 * np.sqrt(np.mean(arm_err**2))),
        "moment_arm_max_mm": float(1e3 * np.abs(arm_err).max()),
        "direction_rms_deg": float(np.sqrt(np.mean(angle**2))),
        "direction_max_deg": float(angle.max()),
    }


#: a degree is good enough once its validation error is below these (physically negligible) levels
TOLERANCE_MOMENT_ARM_RMS_MM = 0.5
TOLERANCE_DIRECTION_RMS_DEG = 0.5


def _choose_degree(scores: dict[int, dict], key: str, tolerance: float) -> int:
    """Lowest degree meeting ``tolerance`` on the validation split, else the lowest within 10 % of
    the best (wrapping surfaces make some paths only piecewise smooth: more terms stop helping)."""
    good = [d for d in scores if scores[d][key] <= tolerance]
    if good:
        return min(good)
    best = min(scores[d][key] for d in scores)
    return min(d for d in scores if scores[d][key] <= 1.1 * best)


def _crosses_knee(samples: dict, unit_index: int, unit_map=UNIT_MAP) -> bool:
    s = unit_samples(samples, "train", unit_index, unit_map)
    return bool(np.abs(s.moment_arm_m[:, 3]).max() > 1e-4)


def _subset(s: UnitSamples, mask: np.ndarray) -> UnitSamples:
    return UnitSamples(s.length_m[mask], s.moment_arm_m[mask], s.direction_femur[mask])


def fit_file(unit_set: str) -> Path:
    return DATA_DIR / f"hip_muscle_fit{UNIT_SETS[unit_set][1]}.npz"


def parameters_file(unit_set: str) -> Path:
    return DATA_DIR / f"hip_muscles{UNIT_SETS[unit_set][1]}.json"


def _fit(samples_path: Path = SAMPLES_FILE) -> None:
    samples = dict(np.load(samples_path))
    for unit_set in UNIT_SETS:
        _fit_set(samples, unit_set)
    write_readme()


def _fit_set(samples: dict, unit_set: str) -> None:
    unit_map = UNIT_SETS[unit_set][0]
    q_train = samples["q_train_rad"]
    rng = np.random.default_rng(0)
    validation = rng.random(len(q_train)) < 0.2
    n_units = len(unit_map)
    max_degree = max(DEGREES)
    all_exps = exponents(max_degree, 4)
    index = {tuple(e): i for i, e in enumerate(all_exps)}
    used = np.zeros(len(all_exps), dtype=bool)
    c_length = np.zeros((len(all_exps), n_units))
    c_direction = np.zeros((len(all_exps), n_units, 3))
    report = []
    for u, (unit, members) in enumerate(unit_map):
        knee = _crosses_knee(samples, u, unit_map)
        s = unit_samples(samples, "train", u, unit_map)
        n_vars = 4 if knee else 3

        fit_part, val_part = _subset(s, ~validation), _subset(s, validation)
        scores = {}
        for degree in [d for d in DEGREES if not knee or d <= MAX_DEGREE_WITH_KNEE]:
            exps = exponents(degree, n_vars)
            c_len = _fit_length(q_train[~validation], fit_part, exps, knee)
            c_dir = _fit_direction(q_train[~validation], fit_part, exps)
            scores[degree] = _errors(q_train[validation], val_part, exps, c_len, c_dir, knee)
        degree_len = _choose_degree(scores, "moment_arm_rms_mm", TOLERANCE_MOMENT_ARM_RMS_MM)
        degree_dir = _choose_degree(scores, "direction_rms_deg", TOLERANCE_DIRECTION_RMS_DEG)
        exps_len, exps_dir = exponents(degree_len, n_vars), exponents(degree_dir, n_vars)
        c_len = _fit_length(q_train, s, exps_len, knee)
        c_dir = _fit_direction(q_train, s, exps_dir)
        rows_len = [index[tuple(e)] for e in exps_len]
        rows_dir = [index[tuple(e)] for e in exps_dir]
        c_length[rows_len, u] = c_len
        c_direction[rows_dir, u, :] = c_dir
        used[rows_len] = True
        used[rows_dir] = True
        entry = {
            "unit": unit,
            "opensim_muscles": list(members),
            "crosses_knee": knee,
            "length_degree": degree_len,
            "direction_degree": degree_dir,
            "validation_by_degree": {str(d): scores[d] for d in scores},
        }
        for set_name in ("train", "test", "sagittal_test"):
            t = unit_samples(samples, set_name, u, unit_map)
            q = samples[f"q_{set_name}_rad"]
            full_len = np.zeros(len(all_exps))
            full_len[rows_len] = c_len
            full_dir = np.zeros((len(all_exps), 3))
            full_dir[rows_dir] = c_dir
            entry[set_name] = _errors(q, t, all_exps, full_len, full_dir, knee)
        report.append(entry)
        print(
            f"{unit_set} {unit:11s} deg L{degree_len} D{degree_dir}  test: L rms {entry['test']['length_rms_mm']:.3f} mm "
            f"MA rms {entry['test']['moment_arm_rms_mm']:.3f} max {entry['test']['moment_arm_max_mm']:.2f} mm "
            f"dir rms {entry['test']['direction_rms_deg']:.2f} max {entry['test']['direction_max_deg']:.1f} deg",
            file=sys.stderr,
        )
    # drop monomials no unit uses (a union of total-degree sets stays downward closed, which the
    # run-time monomial recursion needs), so run-time evaluation is as small as possible
    np.savez_compressed(
        fit_file(unit_set),
        exponents=all_exps[used],
        length_coefficients_m=c_length[used],
        direction_coefficients=c_direction[used],
        centre_rad=CENTRE_RAD,
        half_range_rad=HALF_RANGE_RAD,
        units=np.array([u for u, _ in unit_map]),
    )
    _write_parameters(samples, report, unit_set)


def _write_parameters(samples: dict, report: list[dict], unit_set: str) -> None:
    names = list(samples["opensim_muscles"])
    units = []
    for (unit, members), entry in zip(UNIT_SETS[unit_set][0], report):
        rows = samples["parameters"][[names.index(n) for n in members]]
        w = rows[:, 0] / rows[:, 0].sum()
        units.append(
            {
                "name": unit,
                "opensim_names": list(members),
                "max_isometric_force_N": float(rows[:, 0].sum()),
                "optimal_fiber_length_m": float(w @ rows[:, 1]),
                "tendon_slack_length_m": float(w @ rows[:, 2]),
                "pennation_at_optimal_rad": float(w @ rows[:, 3]),
                "crosses_knee": entry["crosses_knee"],
            }
        )
    document = {
        "source": "RajagopalLaiUhlrich2023.osim (Rajagopal et al. 2016; Lai et al. 2017; Uhlrich et al. 2022)",
        "model_mass_kg": float(samples["model_mass_kg"]),
        "model_height_m": 1.70,
        "coordinates": list(COORDINATES),
        "range_deg": [list(r) for r in RANGE_DEG],
        "units": units,
        "fit_report": report,
    }
    parameters_file(unit_set).write_text(json.dumps(document, indent=1) + "\n")


README_FILE = DATA_DIR / "README.md"


def _unit_rows(document: dict, names: set[str] | None = None) -> list[str]:
    rows = [
        "| unit | OpenSim muscles | F_max N | l_opt m | l_ts m | pennation deg | knee | degree L/dir |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for u, e in zip(document["units"], document["fit_report"]):
        if names is None or u["name"] in names:
            rows.append(
                f"| {u['name']} | {', '.join(u['opensim_names'])} | {u['max_isometric_force_N']:.1f} | "
                f"{u['optimal_fiber_length_m']:.4f} | {u['tendon_slack_length_m']:.4f} | "
                f"{math.degrees(u['pennation_at_optimal_rad']):.1f} | {'yes' if u['crosses_knee'] else 'no'} | "
                f"{e['length_degree']}/{e['direction_degree']} |"
            )
    return rows


def _error_rows(document: dict, set_name: str, names: set[str] | None = None) -> list[str]:
    rows = [
        "| unit | length RMS mm | length max mm | moment arm RMS mm | moment arm max mm | direction RMS deg | direction max deg |",
        "|---|---|---|---|---|---|---|",
    ]
    for e in document["fit_report"]:
        if names is None or e["unit"] in names:
            r = e[set_name]
            rows.append(
                f"| {e['unit']} | {r['length_rms_mm']:.3f} | {r['length_max_mm']:.2f} | {r['moment_arm_rms_mm']:.3f} | "
                f"{r['moment_arm_max_mm']:.2f} | {r['direction_rms_deg']:.2f} | {r['direction_max_deg']:.1f} |"
            )
    return rows


def write_readme(parameters_path: Path = PARAMETERS_FILE) -> None:
    """Regenerate README.md (mapping, parameters, fit accuracy) from the unit sets' JSON files."""
    document = json.loads(parameters_path.read_text())
    lines = [
        "# Hip muscle-tendon units (generated by `tools/muscles/fit_from_opensim.py`; do not edit by hand)",
        "",
        (
            f"Source: {document['source']}; right leg; model subject {document['model_height_m']} m, "
            f"{document['model_mass_kg']:.3f} kg. Mapping rules and scaling: see `__init__.py`."
        ),
        (
            f"Fitted box (deg): hip flexion {document['range_deg'][0]}, adduction {document['range_deg'][1]}, "
            f"internal rotation {document['range_deg'][2]}, knee flexion {document['range_deg'][3]}."
        ),
        "",
        "Unit set `thesis` (the 21 units of thesis Sec. 3.3.3; `hip_muscles.json`, `hip_muscle_fit.npz`):",
        "",
    ]
    lines += _unit_rows(document)
    for set_name, title in (
        ("test", f"{N_TEST} held-out Latin-hypercube samples (4-D box)"),
        ("sagittal_test", "sagittal test grid (adduction = rotation = 0)"),
    ):
        lines += [
            "",
            f"Fit error against OpenSim on the {title}; moment arms over the coordinates each unit crosses:",
            "",
        ]
        lines += _error_rows(document, set_name)
    lines += [
        "",
        "The largest maximum errors (glmax, tfl, psoas, iliacus) sit where OpenSim's wrap surfaces engage",
        "or release, making the sampled path only piecewise smooth; a polynomial smooths the kink.",
    ]
    thesis = {u["name"] for u in document["units"]}
    for unit_set, (_, suffix) in UNIT_SETS.items():
        if not suffix:
            continue
        other = json.loads(parameters_file(unit_set).read_text())
        new = {u["name"] for u in other["units"]} - thesis
        lines += [
            "",
            f"Unit set `{unit_set}` (`hip_muscles{suffix}.json`, `hip_muscle_fit{suffix}.npz`, "
            f"{len(other['units'])} units): the thesis set with these units in place of "
            + ", ".join(sorted(thesis - {u["name"] for u in other["units"]}))
            + "; the other units' parameters and fits are the thesis set's.",
            "",
        ]
        lines += _unit_rows(other, new)
        lines += ["", f"Fit error of these units on the {N_TEST} held-out samples:", ""]
        lines += _error_rows(other, "test", new)
        lines += ["", "and on the sagittal test grid:", ""]
        lines += _error_rows(other, "sagittal_test", new)
        lines += [
            "",
            "A single bundle keeps the jumps of its path over the wrap surfaces that the lumped glmax averages",
            "out (the largest errors lie at 25-40 deg internal or external rotation); in sit-to-stand postures",
            "the errors are far smaller (`engine/muscles/__init__.py`).",
        ]
    lines.append("")
    README_FILE.write_text("\n".join(lines))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("stage", choices=("sample", "fit", "all"))
    parser.add_argument("--model", type=Path, default=DEFAULT_MODEL)
    args = parser.parse_args(argv)
    if args.stage in ("sample", "all"):
        _sample(args.model)
    if args.stage in ("fit", "all"):
        _fit()
    return 0


if __name__ == "__main__":
    sys.exit(main())
