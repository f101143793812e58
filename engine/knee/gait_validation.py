"""Like-for-like validation of the 12-DoF knee on JW's gait (Knee Grand Challenge; thesis §5.5–5.6).

The thesis's chapter-5 patient JW walked six overground cycles with an instrumented tibial tray
(``jw_gait``). Per cycle:

1. Muscle forces by static optimisation (``inverse.static_optimisation``, sum of squared
   activations, activations <= 1) of JW's 44 muscles on his own net joint loads (inverse dynamics
   from his force plates) with his model's moment arms, about the hip (flexion, adduction,
   rotation), knee flexion, ankle and subtalar coordinates. Strengths: DM.osim's maximal isometric
   forces of the same 44 muscles (the JAM model of the same Grand Challenge series; JW's own model
   ships without them). The knee's adduction and rotation moments are not put on the muscles:
   the 12-DoF knee balances them with its two contacts and its ligaments (its residual), after
   the muscles' own adduction/rotation moments (JW's moment arms × SO forces) are taken off the
   net load. This is how the medial/lateral split arises.
2. The 12-DoF knee (``equilibrium``) with knee flexion from the fluoroscopy/IK and, on the femur,
   ``KneeLoads.femur_force_N/_moment_Nm`` = what the thigh applies to the shank+foot (JW's
   inverse-dynamics loads of ``knee_tx/ty/tz`` and ``knee_flexion/adduction/rotation``) minus
   the share of every knee-crossing muscle that pulls on the shank or foot (hamstrings, gracilis,
   sartorius, tensor fasciae latae, the gastrocnemii: each SO force times its JW moment arms; for
   the translations these are the force's unit components). The four quadriceps act through the
   patella and the patellar tendon, which the 12-DoF knee models: their SO forces are applied
   along DM's lines, the rectus femoris's with its reaction on the femur at its (neutral-hip)
   pelvis origin, which equals subtracting its pull on the patella from the femur load (the pull
   lies along the line through both points, so force and moment are the same). Generalised forces
   become a moment vector through DM's ``knee_r`` axes at the frame's pose (JW's flexion and
   rotation coordinates have the opposite sign of DM's, ``jw_gait``); forces map onto femur_r as
   (tx, −ty, tz).
3. Ligaments: DM's 149 strands (``--ligaments dm``) or Table 5.1 (``thesis``), optionally
   calibrated by eq. 5.10 (``calibration.calibrate``: slack factors of every bundle within ±10 %) on the
   calibration cycles (og1–og3 by default) taken together, and then used unchanged on the others.

Scores per cycle (the Grand Challenge's, Kinney et al. 2013, J Biomech Eng 135:021012): RMS error
(N) and R² (squared Pearson correlation) of predicted against measured medial and lateral force
magnitudes; also the coefficient of determination 1 − SS_res/SS_tot. Secondary kinematics against
JW's fluoroscopy: A/P translation (knee_tx), I/E and A/A rotation, RMS of the difference and of the
mean-removed difference, with Pearson r (JW's knee_tz is locked in his IK: no M/L measurement).
"""

from __future__ import annotations

import dataclasses
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from engine.inverse.static_optimisation import solve_static_optimisation

from . import validation_statements
from .equilibrium import G_M_S2, KneeFrames, KneeModel, SolverOptions, solve_frames
from .jw_gait import CYCLES, JW_MASS_KG, JWCycle, read_cycle
from .loads import KNEE_MUSCLES, KneeLoads

#: coordinates whose net loads the muscles balance in the static optimisation
SO_COORDINATES = ("hip_flexion", "hip_adduction", "hip_rotation", "knee_flexion", "ankle_angle", "subtalar_angle")
#: the quadriceps act through the patella: applied by the 12-DoF knee along DM's lines
QUADRICEPS = ("recfem", "vasmed", "vasint", "vaslat")
#: least tension of each quadriceps in the 12-DoF knee, body weights: in swing the static optimisation
#: leaves the vasti at 0 N and the patella then finds a spurious equilibrium out of its groove (pf_flex
#: 90–135° at 10–60° knee flexion, residual stalled at 0.04); 0.01 BW (6.5 N) keeps it in the groove in every
#: frame of the six cycles (0.02 BW, the passive sweep's tone, ``sek``, changes the RMS errors by < 4 N)
QUADRICEPS_TONE_BW = 0.01
DEFAULT_CALIBRATION_CYCLES = ("og1", "og2", "og3")
#: the bundles eq. 5.10 calibrates: None = every bundle of the set (eq. 5.10's i = 1..n). Measured on
#: og1–og3 (docs/validation.md): all 21 of ``dm`` fit them better (cost 0.0467 after 10 iterations) than
#: the 11 tibiofemoral ones alone (0.0490, converged)
CALIBRATION_BUNDLES = None
#: every how many frames of the calibration cycles enter eq. 5.10's integral (cost of the fit)
CALIBRATION_STRIDE = 2
DM_OSIM = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "tka-grand-challenge-dm" / "DM.osim"
#: the goal on the validation cycles (better than every Grand Challenge winner, Kinney et al. 2013)
GOAL_RMS_N = 150.0
GOAL_R2_MEDIAL = 0.9
GOAL_R2_LATERAL = 0.8
#: the Knee Grand Challenge winners (Kinney et al. 2013): RMS ranges (N) and the best R²
GRAND_CHALLENGE = validation_statements.GRAND_CHALLENGE


def dm_strengths_N(muscles: tuple[str, ...], osim: Path = DM_OSIM) -> np.ndarray:
    """Maximal isometric forces (N) of ``muscles`` (names without ``_r``) from DM.osim."""
    if not Path(osim).is_file():
        raise FileNotFoundError(f"DM.osim not found at {osim} (../shared/data/tka-grand-challenge-dm)")
    forces = {}
    for element in ET.parse(osim).getroot().iter():
        name = element.get("name")
        if name and name.endswith("_r") and element.tag.endswith("Muscle"):
            value = element.find("max_isometric_force")
            if value is not None:
                forces[name[:-2]] = float(value.text)
    missing = [m for m in muscles if m not in forces]
    if missing:
        raise ValueError(f"DM.osim has no muscles {missing}")
    return np.array([forces[m] for m in muscles])


@dataclass(frozen=True)
class GaitLoads:
    """The 12-DoF knee's loads for one cycle and how they were found."""

    cycle: JWCycle
    loads: KneeLoads
    muscle_force_N: np.ndarray  # (n, 44) SO forces
    reserve_Nm: np.ndarray  # (n, k) SO reserve torques about SO_COORDINATES
    so_converged: np.ndarray  # (n,)
    exponent: float = 2.0
    so_coordinates: tuple[str, ...] = SO_COORDINATES


def static_optimisation(cycle: JWCycle, strengths_N: np.ndarray, exponent: float = 2.0,
                        coordinates: tuple[str, ...] = SO_COORDINATES):
    """Per-frame SO of the 44 muscles about ``coordinates`` (Σ activation^exponent, activation <= 1).
    ``SO_COORDINATES + ("knee_adduction",)`` puts the whole knee adduction moment on the muscles
    (JW's adduction moment arms), leaving none of it to the contacts and ligaments."""
    unknown = [c for c in coordinates if c not in cycle.net_load or c not in cycle.moment_arms]
    if unknown:
        raise ValueError(f"{cycle.name}: no net load or moment arms for {unknown}")
    arms = np.stack([cycle.moment_arms[c] for c in coordinates], axis=2)  # (n, 44, k)
    tau = np.stack([cycle.net_load[c] for c in coordinates], axis=1)
    return solve_static_optimisation(arms, strengths_N, tau, exponent=exponent)


def _moment_from_generalised(model: KneeModel, flexion_rad: np.ndarray, g_dm: np.ndarray) -> np.ndarray:
    """Moment vectors (n, 3) femur_r whose components on knee_r's (flex, add, rot) axes at each
    frame's pose (flexion, DM's default secondaries) are ``g_dm`` (n, 3)."""
    n = flexion_rad.size
    q = np.tile(model.initial_knee_q, (n, 1))
    q[:, model.flex_index] = flexion_rad
    _, _, axes = model.knee_joint.pose(q)
    names = model.knee_joint.coordinates
    order = [names.index(c) for c in ("knee_flex_r", "knee_add_r", "knee_rot_r")]
    by_coordinate = {i: axes[k] for k, (i, *_rest) in enumerate(model.knee_joint.rot_axes)}
    a = np.stack([by_coordinate[i] for i in order], axis=1)  # (n, 3 axes, 3)
    return np.linalg.solve(a, g_dm[..., None])[..., 0]


def gait_loads(cycle: JWCycle, model: KneeModel, strengths_N: np.ndarray, exponent: float = 2.0,
               so_coordinates: tuple[str, ...] = SO_COORDINATES) -> GaitLoads:
    """KneeLoads of one cycle (module docstring, steps 1–2)."""
    so_coordinates = tuple(so_coordinates)
    so = static_optimisation(cycle, strengths_N, exponent, so_coordinates)
    forces = np.maximum(so.muscle_forces_N, 0.0)
    muscles = list(cycle.muscles)
    shank_side = np.array([m not in QUADRICEPS for m in muscles])
    g = {}
    for c in ("knee_flexion", "knee_adduction", "knee_rotation", "knee_tx", "knee_ty", "knee_tz"):
        g[c] = cycle.net_load[c] - np.sum(cycle.moment_arms[c][:, shank_side] * forces[:, shank_side], axis=1)
    force = np.column_stack([g["knee_tx"], -g["knee_ty"], g["knee_tz"]])
    flexion_deg = cycle.knee_flexion_deg
    g_dm = np.column_stack([-g["knee_flexion"], g["knee_adduction"], -g["knee_rotation"]])
    moment = _moment_from_generalised(model, np.radians(flexion_deg), g_dm)
    tensions = np.zeros((cycle.n_frames, len(KNEE_MUSCLES)))
    tone_N = QUADRICEPS_TONE_BW * JW_MASS_KG * G_M_S2
    for i, name in enumerate(KNEE_MUSCLES):
        if name[:-2] in QUADRICEPS:
            tensions[:, i] = np.maximum(forces[:, muscles.index(name[:-2])], tone_N)
    loads = KneeLoads(cycle.time_s, flexion_deg, KNEE_MUSCLES, tensions, force, moment, JW_MASS_KG,
                      f"JW gait {cycle.name}: inverse dynamics from force plates, static optimisation of 44 muscles")
    return GaitLoads(cycle, loads, forces, so.reserve_torques_Nm, so.converged, float(exponent), so_coordinates)


def gait_model(dm, implant, ligaments, placement=None) -> KneeModel:
    """The 12-DoF knee with the rectus femoris's reaction on the femur (module docstring, step 2)."""
    model = KneeModel.build(dm, implant, ligaments, placement)
    muscles = dict(model.muscles)
    rectus = muscles["recfem_r"]
    if rectus.body_b != 1:  # FEMUR: the pelvis origin is placed in femur_r at the neutral hip
        raise ValueError("the rectus femoris's origin is not expressed in femur_r")
    muscles["recfem_r"] = dataclasses.replace(rectus, reaction_on_b=True)
    return dataclasses.replace(model, muscles=muscles)


def load_calibrated_ligaments(name: str = "jw_calibrated", dm=None):
    """A shipped calibrated ligament set (``ligaments.CALIBRATED_SETS``), as ``ligaments.load_ligaments(name)``."""
    from .dm_model import load_dm_model
    from .ligaments import CALIBRATED_SETS, load_ligaments

    if name not in CALIBRATED_SETS:
        raise ValueError(f"unknown calibrated ligament set {name!r}: one of {', '.join(CALIBRATED_SETS)}")
    return load_ligaments(name, dm=load_dm_model() if dm is None else dm)


def write_calibrated_ligaments(payload: dict, path: str | Path) -> Path:
    """The calibration in ``payload`` (``GaitValidation.to_json()``) as a shipped set's JSON
    (``load_calibrated_ligaments``)."""
    import json

    k = payload.get("calibration")
    if k is None:
        raise ValueError("this validation ran without a calibration")
    out = {
        "base": payload["ligaments"],
        "slack_factors": {b: round(float(f), 6) for b, f in zip(k["bundles"], k["factors"])},
        "provenance": {
            "method": "thesis eq. 5.10 (calibration.calibrate), L-BFGS-B, slack factors within ±10 %",
            "data": "Knee Grand Challenge subject JW, overground gait, measured medial/lateral contact forces "
                    "(../shared/data/grand-challenge-jw-knee-loads)",
            "calibration_cycles": list(k["cycles"]),
            "optimiser": {key: k[key] for key in ("converged", "message", "iterations", "evaluations",
                                                  "cost_before", "cost_after", "rms_before_N", "rms_after_N")},
            "validation_mean": payload["validation_mean"],
            "made_by": "arthroplan knee validate-gait --write-ligaments FILE",
        },
    }
    target = Path(path)
    target.write_text(json.dumps(out, indent=1) + "\n")
    return target


def concatenate(loads: list[KneeLoads], gap_s: float = 0.01) -> KneeLoads:
    """Several cycles' loads as one record (each shifted to start ``gap_s`` after the previous end),
    for a calibration over several cycles."""
    times, offset = [], 0.0
    for item in loads:
        t = item.time_s - item.time_s[0] + offset
        times.append(t)
        offset = t[-1] + gap_s
    return KneeLoads(np.concatenate(times), np.concatenate([x.knee_flexion_deg for x in loads]), loads[0].muscle_names,
                     np.concatenate([x.muscle_force_N for x in loads]), np.concatenate([x.femur_force_N for x in loads]),
                     np.concatenate([x.femur_moment_Nm for x in loads]), loads[0].body_mass_kg,
                     "; ".join(x.source for x in loads))


# --- scores -----------------------------------------------------------------------------------------
def rms(a, b) -> float:
    return float(np.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2)))


def pearson_r(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    if np.std(a) == 0 or np.std(b) == 0:
        return float("nan")
    return float(np.corrcoef(a, b)[0, 1])


def determination(predicted, measured) -> float:
    """1 − SS_res / SS_tot."""
    p, m = np.asarray(predicted, float), np.asarray(measured, float)
    return float(1.0 - np.sum((p - m) ** 2) / np.sum((m - m.mean()) ** 2))


#: phases of JW's cycles as fractions of the cycle from heel strike (Perry's; his toe-off is at ~62 %)
GAIT_PHASES = (("loading_response", 0.0, 0.12), ("mid_stance", 0.12, 0.31), ("terminal_stance", 0.31, 0.50),
               ("pre_swing", 0.50, 0.62), ("swing", 0.62, 1.0 + 1e-9))


def phase_residuals(predicted_N, measured_N) -> dict:
    """Where in the cycle a compartment's error lies: per ``GAIT_PHASES`` phase the mean and RMS of
    predicted − measured (N), the phase's share of the cycle's sum of squared residuals, and the R²
    (squared Pearson r) the cycle would reach were that phase predicted exactly; plus the cycle
    fraction of the first (< 31 %) and second (31–62 %) stance peak, measured and predicted."""
    p, m = np.asarray(predicted_N, float), np.asarray(measured_N, float)
    fraction = np.linspace(0.0, 1.0, p.size)
    residual = p - m
    total = float(np.sum(residual ** 2))
    out = {"r2": pearson_r(p, m) ** 2, "phases": {}}
    for name, start, end in GAIT_PHASES:
        inside = (fraction >= start) & (fraction < end)
        exact = np.where(inside, m, p)
        out["phases"][name] = {
            "mean_N": float(residual[inside].mean()), "rms_N": rms(p[inside], m[inside]),
            "share_of_ss_res": float(np.sum(residual[inside] ** 2) / total) if total > 0 else 0.0,
            "r2_if_exact": pearson_r(exact, m) ** 2,
        }
    for label, start, end in (("first_peak", 0.0, 0.31), ("second_peak", 0.31, 0.62)):
        inside = np.flatnonzero((fraction >= start) & (fraction < end))
        out[label] = {"measured_fraction": float(fraction[inside[np.argmax(m[inside])]]),
                      "predicted_fraction": float(fraction[inside[np.argmax(p[inside])]]),
                      "measured_N": float(m[inside].max()), "predicted_N": float(p[inside].max())}
    return out


#: (label, JW coordinate, DM secondary key, sign of DM relative to JW, scale JW -> interface unit)
SECONDARY = (
    ("ap_translation_mm", "knee_tx", "knee_tx_mm", 1.0, 1e3),
    ("ml_translation_mm", "knee_tz", "knee_tz_mm", 1.0, 1e3),
    ("ie_rotation_deg", "knee_rotation", "knee_rot_deg", -1.0, 1.0),
    ("aa_rotation_deg", "knee_adduction", "knee_add_deg", 1.0, 1.0),
)


def secondary_scores(cycle: JWCycle, frames: KneeFrames) -> dict:
    """Model against fluoroscopy: RMS (and RMS with each record's mean removed) and Pearson r, in JW's
    signs (I/E: + external; A/A: + adduction/varus; A/P: + tibia anterior); converged frames only."""
    use = frames.converged
    model = frames.secondary()
    out = {}
    for label, jw_name, dm_key, sign, scale in SECONDARY:
        measured = scale * cycle.kinematics[jw_name][use]
        predicted = sign * model[dm_key][use]
        if np.ptp(measured) == 0:
            out[label] = {"measured": False, "note": f"JW's {jw_name} is locked in his IK (constant)",
                          "predicted": predicted.round(3).tolist()}
            continue
        out[label] = {
            "measured": True,
            "rms": rms(predicted, measured),
            "rms_shape": rms(predicted - predicted.mean(), measured - measured.mean()),
            "r": pearson_r(predicted, measured),
            "predicted": predicted.round(3).tolist(),
            "fluoroscopy": measured.round(3).tolist(),
        }
    return out


@dataclass(frozen=True)
class CycleResult:
    cycle: str
    role: str  # "calibration" | "validation"
    gait: GaitLoads
    frames: KneeFrames

    @property
    def medial_N(self) -> np.ndarray:
        return np.linalg.norm(self.frames.medial_force_N, axis=1)

    @property
    def lateral_N(self) -> np.ndarray:
        return np.linalg.norm(self.frames.lateral_force_N, axis=1)

    @property
    def medial_axial_N(self) -> np.ndarray:
        """Compressive component (along the tibia's −y) of the medial contact force, N."""
        return -self.frames.medial_force_N[:, 1]

    @property
    def lateral_axial_N(self) -> np.ndarray:
        return -self.frames.lateral_force_N[:, 1]

    def scores(self, axial: bool = False) -> dict:
        """RMS, R² (squared Pearson r) and 1 − SS_res/SS_tot over the converged frames, of the force
        magnitudes (eq. 5.10) or, ``axial``, of the compressive components (what the eKnee's Fy is)."""
        use = self.frames.converged
        c = self.gait.cycle
        if axial:
            med, lat = self.medial_axial_N[use], self.lateral_axial_N[use]
            mm, ml = c.measured_medial_axial_N[use], c.measured_lateral_axial_N[use]
        else:
            med, lat = self.medial_N[use], self.lateral_N[use]
            mm, ml = c.measured_medial_N[use], c.measured_lateral_N[use]
        return {
            "rms_medial_N": rms(med, mm), "rms_lateral_N": rms(lat, ml),
            "r2_medial": pearson_r(med, mm) ** 2, "r2_lateral": pearson_r(lat, ml) ** 2,
            "determination_medial": determination(med, mm), "determination_lateral": determination(lat, ml),
        }

    def to_json(self) -> dict:
        c = self.gait.cycle
        out = {"cycle": self.cycle, "role": self.role, "n_frames": c.n_frames,
               "converged": self.frames.all_converged,
               "unconverged_frames": np.flatnonzero(~self.frames.converged).tolist(),
               "time_s": c.time_s.round(5).tolist(),
               "knee_flexion_deg": c.knee_flexion_deg.round(3).tolist(),
               "medial_N": self.medial_N.round(2).tolist(), "lateral_N": self.lateral_N.round(2).tolist(),
               "measured_medial_N": c.measured_medial_N.round(2).tolist(),
               "measured_lateral_N": c.measured_lateral_N.round(2).tolist()}
        out.update({k: round(v, 4) for k, v in self.scores().items()})
        out["axial"] = {"medial_N": self.medial_axial_N.round(2).tolist(), "lateral_N": self.lateral_axial_N.round(2).tolist(),
                        "measured_medial_N": c.measured_medial_axial_N.round(2).tolist(),
                        "measured_lateral_N": c.measured_lateral_axial_N.round(2).tolist(),
                        **{k: round(v, 4) for k, v in self.scores(axial=True).items()}}
        out["secondary"] = secondary_scores(c, self.frames)
        reserve = np.abs(self.gait.reserve_Nm).max(axis=1)
        out["static_optimisation"] = {
            "coordinates": list(self.gait.so_coordinates), "exponent": self.gait.exponent,
            "max_reserve_Nm": round(float(reserve.max()), 4),
            "frames_with_reserve_over_1Nm": int(np.sum(reserve > 1.0)),
            "all_converged": bool(np.all(self.gait.so_converged)),
        }
        unbalanced = self.frames.unbalanced_flexion_moment_Nm
        out["unbalanced_flexion_moment_rms_Nm"] = round(float(np.sqrt(np.mean(unbalanced[self.frames.converged] ** 2))), 3)
        return out


@dataclass(frozen=True)
class GaitValidation:
    ligament_set: str
    calibrate_on: tuple[str, ...]
    cycles: tuple[CycleResult, ...]
    calibration: object | None  # calibration.Calibration
    solve_time_s: float

    def validation_scores(self, axial: bool = False) -> dict:
        """Mean over the validation cycles (the calibration cycles if there are none)."""
        chosen = [c for c in self.cycles if c.role == "validation"] or list(self.cycles)
        scores = [c.scores(axial) for c in chosen]
        return {k: float(np.mean([s[k] for s in scores])) for k in scores[0]}

    def to_json(self) -> dict:
        v = self.validation_scores()
        goal = {"rms_N": GOAL_RMS_N, "r2_medial": GOAL_R2_MEDIAL, "r2_lateral": GOAL_R2_LATERAL}
        met = {"rms_medial": v["rms_medial_N"] <= GOAL_RMS_N, "rms_lateral": v["rms_lateral_N"] <= GOAL_RMS_N,
               "r2_medial": v["r2_medial"] >= GOAL_R2_MEDIAL, "r2_lateral": v["r2_lateral"] >= GOAL_R2_LATERAL}
        cal = None
        if self.calibration is not None:
            k = self.calibration
            cal = {"cycles": list(self.calibrate_on), "bundles": list(k.bundles),
                   "factors": [round(float(f), 5) for f in k.factors], "cost_before": k.cost_before,
                   "cost_after": k.cost_after, "rms_before_N": k.rms_before_N, "rms_after_N": k.rms_after_N,
                   "converged": k.converged, "message": k.message, "evaluations": k.evaluations,
                   "iterations": k.iterations}
        return {
            "ligaments": self.ligament_set,
            "calibrate_on": list(self.calibrate_on),
            "converged": all(c.frames.all_converged for c in self.cycles),
            "solve_time_s": round(self.solve_time_s, 2),
            "validation_mean": {k: round(x, 4) for k, x in v.items()},
            "validation_mean_axial": {k: round(x, 4) for k, x in self.validation_scores(axial=True).items()},
            "goal": goal, "goal_met": met, "grand_challenge_winners": GRAND_CHALLENGE,
            "calibration": cal,
            "cycles": [c.to_json() for c in self.cycles],
        }


def validate_gait(ligaments: str = "dm", calibrate_on=DEFAULT_CALIBRATION_CYCLES, cycles=CYCLES, *,
                  implant=None, dm=None, data=None, max_calibration_iterations: int = 20,
                  calibration_bundles=CALIBRATION_BUNDLES, calibration_stride: int = CALIBRATION_STRIDE,
                  so_exponent: float = 2.0, so_coordinates: tuple[str, ...] = SO_COORDINATES,
                  options: SolverOptions | None = None,
                  on_progress=None) -> GaitValidation:
    """Predict JW's medial/lateral contact forces in ``cycles``; calibrate the ligaments (eq. 5.10)
    on ``calibrate_on`` first when it is non-empty (those cycles then have role "calibration")."""
    from .calibration import calibrate
    from .dm_model import load_dm_model
    from .evaluate import KneeCase
    from .implant import default_implant
    from .ligaments import load_ligaments

    start = time.perf_counter()
    calibrate_on = tuple(calibrate_on or ())
    unknown = [c for c in (*calibrate_on, *cycles) if c not in CYCLES]
    if unknown:
        raise ValueError(f"unknown JW gait cycles {unknown}: choose from {', '.join(CYCLES)}")
    dm = load_dm_model() if dm is None else dm
    implant = default_implant() if implant is None else implant
    ligament_set = load_ligaments(ligaments, dm=dm) if isinstance(ligaments, str) else ligaments
    options = options or SolverOptions()
    names = tuple(dict.fromkeys((*calibrate_on, *cycles)))
    read = {n: read_cycle(n, data) for n in names}
    strengths = dm_strengths_N(read[names[0]].muscles)
    base_model = gait_model(dm, implant, ligament_set)
    gait = {n: gait_loads(read[n], base_model, strengths, so_exponent, so_coordinates) for n in names}
    calibration = None
    if calibrate_on:
        every = slice(None, None, calibration_stride)
        joined = concatenate([gait[n].loads.frames(every) for n in calibrate_on])
        medial = np.concatenate([read[n].measured_medial_N[every] for n in calibrate_on])
        lateral = np.concatenate([read[n].measured_lateral_N[every] for n in calibrate_on])
        case = KneeCase(joined, implant, ligament_set, dm, options)
        bundles = (tuple(dict.fromkeys(ligament_set.bundle)) if calibration_bundles is None
                   else tuple(b for b in calibration_bundles if b in ligament_set.bundle))
        calibration = calibrate(case, medial, lateral, bundles=bundles, max_iterations=max_calibration_iterations,
                                on_solve=on_progress, build_model=gait_model)
        ligament_set = calibration.ligaments
    model = gait_model(dm, implant, ligament_set)
    results = []
    for n in cycles:
        frames = solve_frames(gait[n].loads, model, options=options)
        results.append(CycleResult(n, "calibration" if n in calibrate_on else "validation", gait[n], frames))
    label = ligaments if isinstance(ligaments, str) else "custom"
    return GaitValidation(label, calibrate_on, tuple(results), calibration, time.perf_counter() - start)

