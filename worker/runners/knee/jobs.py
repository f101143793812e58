"""What the three knee runners share: the patient's co-simulated sit-to-stand as a ``KneeCase``
(thesis Fig. 5.5, progress and cancellation through ``co_simulate``'s callbacks) and a case that
reports every 12-DoF solve it makes (progress and cancellation inside the engine's optimiser).

*Predictive Dynamic Simulation of Human Movement Following Hip and Knee Replacement*, PhD thesis,
§5.4.3 (co-simulation) and §5.7–5.8 (sensitivity, optimisation).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from backend.jobs.kinds.knee_evaluation import (
    CoSimulationSummary,
    ImplantProvenance,
    KneeCalibrationSummary,
    KneeCaseFields,
    KneePlacement,
    KneeResultProvenance,
    age_from_birth_year,
)
from backend.jobs.kinds.knee_placement import KneeTargets
from backend.schemas.knee_scene import KneeScene
from engine.condition_names import conditions_for_profile
from engine.knee.evaluate import KneeCase, KneeEvaluation
from engine.knee.placement import Placement
from worker.runners.context import JobCancelled, JobContext, JobFailed

if TYPE_CHECKING:  # the engine's types, for annotations only
    from engine.knee.cosimulation import CoSimulationResult
    from engine.predictive import PatientBody
    from engine.predictive.conditions import Condition

#: the co-simulation's outcome in words (progress messages)
CO_SIMULATION_WORDS = {"converged": "converged", "sek-not-converged": "the contact was still moving at the pass limit",
                       "frames-not-converged": "some knee positions could not be solved",
                       "prediction-failed": "the sit-to-stand could not be predicted"}

#: how often the solvers' callbacks may touch the database to look for a cancellation, s
CANCEL_POLL_S = 0.5
#: a knee job without an implant, or with a spec without uploaded geometry, uses the engine's DM fit
DEFAULT_IMPLANT_LABEL = "Grand Challenge DM (default)"


@dataclass(frozen=True)
class ObservedCase(KneeCase):
    """A ``KneeCase`` that calls ``on_solve()`` before each 12-DoF solve (the engine builds one
    model per evaluated placement): where a runner reports progress and raises ``JobCancelled``."""

    on_solve: Callable[[], None] = field(default=lambda: None, compare=False, repr=False)

    def model(self, placement: Placement | None = None):
        self.on_solve()
        return super().model(placement)


@dataclass(frozen=True)
class PreparedCase:
    case: KneeCase
    #: the last co-simulation pass's 12-DoF solution (warm start of the same loads and model)
    initial_unknowns: np.ndarray | None
    co_simulation: CoSimulationSummary
    ligaments: str
    implant: str = DEFAULT_IMPLANT_LABEL
    #: which geometry (record id, default or uploaded, file hashes)
    implant_geometry: ImplantProvenance | None = None
    #: the result's ``calibration`` block when the ligaments were calibrated to measured knee forces
    #: (``worker.runners.knee.calibration``), else None
    calibration: KneeCalibrationSummary | None = None
    #: what a re-co-simulation at another placement needs (``cosimulation.recosimulator``): the
    #: ``CoSimulationResult`` (None for a stored case: ``recosimulation_base`` re-runs its loop), the
    #: ``PatientBody``, the ``Condition`` (age folded in by ``co_simulate``) and the age, years
    co_simulation_result: CoSimulationResult | None = None
    body: PatientBody | None = None
    condition: Condition | None = None
    age_years: float | None = None


@dataclass(frozen=True)
class JobImplant:
    """The engine ``Implant`` of a knee job and what its result says about it."""

    implant: object
    label: str
    provenance: ImplantProvenance


def job_implant(knee_implant_id, organisation_id) -> JobImplant:
    """The knee implant spec's uploaded spheres (``Implant.from_json_dict``), or DM's for no spec or
    a spec without uploaded geometry; ``JobFailed`` when the spec was deleted after submission."""
    from backend.db.models import KneeImplant
    from backend.db.session import session_scope
    from engine.knee.implant import Implant, default_implant

    default = ImplantProvenance(knee_implant_id=knee_implant_id, geometry_source="default",
                                geometry_name=DEFAULT_IMPLANT_LABEL, files_sha256=None)
    if knee_implant_id is None:
        return JobImplant(default_implant(), DEFAULT_IMPLANT_LABEL, default)
    with session_scope() as session:
        row = session.get(KneeImplant, knee_implant_id)
        if row is None or row.organisation_id != organisation_id:
            raise JobFailed(f"knee implant spec {knee_implant_id} no longer exists; the knee was not solved")
        if row.geometry_source != "uploaded":
            return JobImplant(default_implant(), DEFAULT_IMPLANT_LABEL, default)
        files = {c: getattr(row, f"{c}_upload") for c in ("femoral", "tibial", "patellar")}
        label = f"uploaded: {row.name} ({', '.join(u.filename for u in files.values())})"
        provenance = ImplantProvenance(knee_implant_id=knee_implant_id, geometry_source="uploaded",
                                       geometry_name=label, files_sha256={c: u.sha256 for c, u in files.items()})
        geometry = row.geometry
    return JobImplant(Implant.from_json_dict(geometry), label, provenance)


def implant_of_stored(stored: dict):
    """The engine ``Implant`` a ``KneeLoadCase`` was co-simulated with (its ``implant`` JSON)."""
    from engine.knee.implant import Implant

    return Implant.from_json_dict(stored)


def placement_of(params: KneePlacement) -> Placement:
    return Placement(**params.engine_dict())


class CancelPoll:
    """``should_cancel()`` for solver callbacks, asking the database at most every CANCEL_POLL_S."""

    def __init__(self, ctx: JobContext) -> None:
        self.ctx, self.last_poll, self.cancelled = ctx, 0.0, False

    def __call__(self) -> bool:
        now = time.monotonic()
        if not self.cancelled and now - self.last_poll >= CANCEL_POLL_S:
            self.last_poll = now
            self.cancelled = self.ctx.cancelled()
        return self.cancelled


class PatientInputs(NamedTuple):
    """Who the co-simulation is for: the engine's ``PatientBody``, the age (years; None: not
    known, no strength loss) and the combined ``Condition``."""

    body: PatientBody
    age_years: float | None
    condition: Condition


def patient_inputs(params: KneeCaseFields, ctx: JobContext) -> PatientInputs:
    """The co-simulation's body, age and condition: the parameters, else the patient's profile
    (conditions, chair height)."""
    from engine.predictive import PatientBody
    from engine.predictive.conditions import CONDITIONS, HEALTHY, combine
    from worker.runners.predictive_simulation import reference_seat_height_m

    patient = ctx.patient() or {}
    body = PatientBody(height_m=params.height_m or patient["height_m"], mass_kg=params.mass_kg or patient["mass_kg"],
                       sex=patient.get("sex"))
    age = params.age_years
    if age is None and patient.get("birth_year"):
        age = age_from_birth_year(patient["birth_year"])
    names = conditions_for_profile(patient) if params.conditions is None else params.conditions
    condition = combine(*(CONDITIONS[n] for n in names)) if names else HEALTHY
    chair_m = params.chair_height_m if params.chair_height_m is not None else patient.get("chair_height_m")
    if chair_m is not None:
        condition = condition.with_(chair_height_scale=chair_m / reference_seat_height_m(body))
    return PatientInputs(body, age, condition)


def prepare_case(params: KneeCaseFields, ctx: JobContext, span: tuple[float, float] = (0.02, 0.4),
                 placement: Placement | None = None) -> PreparedCase:
    """Co-simulate the patient's sit-to-stand (body, age and conditions from the parameters or
    the profile) with the knee at ``placement``; ``JobFailed`` when it gives no loads (a loop that did
    not settle is reported in the summary, and every result built on it says it did not converge).
    With ``loads_job_id`` the stored case (``stored_case``; no ``co_simulation_result``)."""
    from engine.knee.dm_model import load_dm_model
    from engine.knee.ligaments import load_ligaments

    body, age, condition = patient_inputs(params, ctx)
    low, high = span
    chosen = job_implant(params.knee_implant_id, ctx.organisation_id)
    if getattr(params, "loads_job_id", None) is not None:
        return replace(stored_case(params.loads_job_id, params.ligaments, chosen), body=body, condition=condition,
                       age_years=age)
    ctx.progress(low, f"Simulating the sit-to-stand with the knee ({condition.name}, age {age})", force=True)
    dm = load_dm_model()
    implant = chosen.implant
    ligaments = load_ligaments(params.ligaments, dm=dm)
    result = observed_co_simulation(ctx, span, body, condition, age, implant, ligaments, dm, placement=placement)
    ctx.progress(high, f"Knee loads found ({CO_SIMULATION_WORDS.get(result.status, result.status)}, {result.iterations} passes)", force=True)
    return PreparedCase(KneeCase(result.loads, implant, ligaments, dm), result.frames.unknowns,
                        co_simulation_summary(result, body, age, condition), params.ligaments, chosen.label,
                        chosen.provenance, co_simulation_result=result, body=body, condition=condition, age_years=age)


def observed_co_simulation(ctx: JobContext, span: tuple[float, float], body, condition, age, implant, ligaments, dm,
                           placement: Placement | None = None, initial: np.ndarray | None = None,
                           solution=None):
    """``co_simulate`` (Fig. 5.5) with progress within ``span`` and cancellation (``CancelPoll``);
    ``JobCancelled`` when cancelled, ``JobFailed`` when it gives no loads. ``solution``: the
    prediction to reuse (``co_simulate``'s; None: predicted here)."""
    from engine.knee.cosimulation import co_simulate

    low, high = span

    def on_progress(stage: str, iteration: int, value: float) -> None:
        if stage == "predict":
            fraction = low + (high - low) * 0.7 * (1 - math.exp(-iteration / 40))
            message = f"Predicting the sit-to-stand (solver step {iteration})"
        else:
            fraction = low + (high - low) * min(0.7 + 0.1 * iteration, 0.98)
            message = f"Fitting the knee's contact to the motion, pass {iteration}" + (
                "" if math.isnan(value) else f" (the contact point still moved {value:.2g} mm)")
        ctx.report(fraction, message)

    should_cancel = CancelPoll(ctx)
    result = co_simulate(body, condition, age_years=age, implant=implant, ligaments=ligaments, placement=placement,
                         dm=dm, on_progress=on_progress, should_cancel=should_cancel, initial=initial,
                         solution=solution)
    if result.status == "cancelled" or should_cancel.cancelled:
        raise JobCancelled(str(ctx.job_id))
    if result.loads is None or result.frames is None:
        raise JobFailed(f"The co-simulated sit-to-stand gave no knee loads ({result.status} after {result.iterations} "
                        "iterations); no knee result is reported")
    return result


def co_simulation_summary(result, body, age, condition) -> CoSimulationSummary:
    """A knee result's ``co_simulation`` block."""
    last = result.history[-1].sek_change if result.history else None
    return CoSimulationSummary(
        status=result.status, converged=result.converged, iterations=result.iterations,
        last_sek_change_mm=None if last is None else max(last.tibiofemoral_mm, last.patellofemoral_mm),
        solve_time_s=result.solve_time_s, body_mass_kg=body.mass_kg, age_years=age, condition=condition.name,
        peak_total_force_bw=float(np.max(result.total_force_bw())))


def recosimulation_base(ctx: JobContext, prepared: PreparedCase, span: tuple[float, float],
                        loads_job_id=None) -> tuple[CoSimulationResult, str]:
    """The co-simulation a re-co-simulation starts from (``cosimulation.recosimulator``: its prediction,
    SEK joint, flexion-balance scale and 12-DoF frames), and where it came from in words. A fresh
    case has it. For a stored case (a knee_evaluation's loads, job ``loads_job_id``) Fig. 5.5's loop
    is re-run here once, for the same body, condition, age, implant and ligaments (calibrated ones
    included), its first 12-DoF pass warm-started from the stored solution, on the evaluation's
    stored prediction when it was kept for this body, condition and age (``stored_prediction``;
    else the prediction is re-run too: the same motion, the predictive solve is deterministic); the
    stored loads stay those of the first optimisation round (the evaluation's, so the placement's
    "before" is the plan's). ``JobFailed`` when the patient's body, age or conditions differ from
    those the stored loads were made for."""
    if prepared.co_simulation_result is not None:
        return prepared.co_simulation_result, "this job's co-simulation"
    stored = prepared.co_simulation
    for key, now in (("body_mass_kg", prepared.body.mass_kg), ("age_years", prepared.age_years),
                     ("condition", prepared.condition.name)):
        if getattr(stored, key) != now:
            raise JobFailed(f"The patient's {key.replace('_', ' ')} is {now} now, the stored knee loads were made for "
                            f"{getattr(stored, key)}: evaluate the knee again before optimising its placement")
    solution = None if loads_job_id is None else stored_prediction(loads_job_id, prepared)
    if solution is None:
        ctx.progress(span[0], "Simulating the sit-to-stand again (its prediction is not stored with the knee loads), "
                              "to re-simulate it at the placements found", force=True)
    else:
        ctx.progress(span[0], "Fitting the knee's contact to the stored sit-to-stand again, to re-simulate it at "
                              "the placements found", force=True)
    case = prepared.case
    result = observed_co_simulation(ctx, span, prepared.body, prepared.condition, prepared.age_years, case.implant,
                                    case.ligaments, case.dm, initial=prepared.initial_unknowns, solution=solution)
    return result, ("stored loads, prediction re-run" if solution is None
                    else "stored loads and prediction, knee loop re-run")


def _prediction_mac(content: bytes) -> bytes:
    """HMAC-SHA256 of a stored prediction under the service's secret key (``ARTHROPLAN_SECRET_KEY``)."""
    import hashlib
    import hmac

    from backend.core.config import get_settings

    return hmac.new(get_settings().secret_key.encode(), content, hashlib.sha256).digest()


def prediction_bytes(solution) -> bytes:
    """A co-simulation's prediction (the engine's ``Solution``) as ``KneeLoadCase.prediction`` keeps it:
    pickled (every array to the bit), compressed and signed (``_prediction_mac`` first, 32 bytes), so
    that only what this service's workers wrote is ever unpickled: a row changed by anyone without the
    secret key is refused (``prediction_of_bytes``) and the prediction is made again."""
    import pickle
    import zlib

    content = zlib.compress(pickle.dumps(solution, protocol=pickle.HIGHEST_PROTOCOL), 6)
    return _prediction_mac(content) + content


def prediction_of_bytes(content: bytes):
    """``prediction_bytes`` read back; ValueError when its signature does not match (not unpickled)."""
    import hmac
    import pickle
    import zlib

    mac, body = content[:32], content[32:]
    if not hmac.compare_digest(mac, _prediction_mac(body)):
        raise ValueError("the stored prediction's signature does not match: not read")
    return pickle.loads(zlib.decompress(body))  # noqa: S301 - signed by this service's worker (prediction_bytes)


def prediction_fits(solution, prepared: PreparedCase) -> bool:
    """Whether ``solution`` is the prediction ``co_simulate`` would make for ``prepared``'s patient
    (body; condition with the age's strength folded in, as ``co_simulate`` folds it; the seat's
    friction; this engine version): then reusing it changes nothing."""
    from engine import __version__ as engine_version
    from engine.knee.cosimulation import CHAIR_FRICTION_COEFFICIENT, aged_condition

    return (solution.converged and solution.body == prepared.body
            and solution.condition == aged_condition(prepared.condition, prepared.age_years)
            and solution.chair_friction_coefficient == CHAIR_FRICTION_COEFFICIENT
            and solution.code_version == engine_version)


def stored_prediction(job_id, prepared: PreparedCase):
    """The prediction a knee_evaluation job kept with its loads, if it fits ``prepared``'s patient
    (``prediction_fits``); None when none was kept (an older row) or it does not fit."""
    import logging

    from sqlalchemy import select

    from backend.db.models import KneeLoadCase
    from backend.db.session import session_scope

    with session_scope() as session:
        content = session.scalars(select(KneeLoadCase.prediction).where(KneeLoadCase.job_id == job_id)
                                  .order_by(KneeLoadCase.created_at)).first()
    if content is None:
        return None
    try:
        solution = prediction_of_bytes(content)
    except Exception:  # noqa: BLE001 - e.g. a row pickled by another engine version's classes: predict again
        logging.getLogger(__name__).exception("the stored prediction of knee job %s could not be read", job_id)
        return None
    return solution if prediction_fits(solution, prepared) else None


def stored_case(job_id, ligaments: str, chosen: JobImplant) -> PreparedCase:
    """The case a knee_evaluation job stored (its loads, its co-simulation's last 12-DoF solution,
    its ligaments calibrated as it calibrated them)."""
    from sqlalchemy import select

    from backend.db.models import Job, KneeLoadCase
    from backend.db.session import session_scope
    from engine.knee.dm_model import load_dm_model
    from engine.knee.ligaments import load_ligaments
    from engine.knee.loads import KneeLoads

    with session_scope() as session:
        row = session.scalars(select(KneeLoadCase).where(KneeLoadCase.job_id == job_id)
                              .order_by(KneeLoadCase.created_at)).first()
        job = session.get(Job, job_id)
        if row is None or job is None or not job.result:
            raise JobFailed(f"the loads of knee_evaluation job {job_id} are no longer stored")
        loads, initial = row.loads, row.initial_unknowns["values"]
        co_simulation = CoSimulationSummary.model_validate(job.result["co_simulation"])
        stored_calibration = job.result.get("calibration")
    calibration = None if stored_calibration is None else KneeCalibrationSummary.model_validate(stored_calibration)
    dm = load_dm_model()
    case = KneeCase(KneeLoads.from_dict(loads), chosen.implant, load_ligaments(ligaments, dm=dm), dm)
    if calibration is not None:  # a calibrated job's loads come with its calibrated ligaments
        case = replace(case, ligaments=calibrated_ligaments(case.ligaments, calibration))
    warm = np.asarray(initial, dtype=float) if len(initial) else None  # none recorded: solved cold
    return PreparedCase(case, warm, co_simulation, ligaments, chosen.label, chosen.provenance,
                        calibration=calibration)


def calibrated_ligaments(ligaments, calibration: KneeCalibrationSummary):
    """``ligaments`` (the nominal set) with a result's ``calibration`` block's slack-length factors
    (``worker.runners.knee.calibration`` writes the block)."""
    factors = {b.bundle: b.slack_length_factor for b in calibration.bundles}
    return ligaments.with_slack_scale([factors.get(b, 1.0) for b in ligaments.bundle])


def store_case(ctx: JobContext, prepared: PreparedCase, initial_unknowns) -> None:
    """Keep a job's loads (``KneeLoadCase``) so later knee steps reuse them by the job's id, with the
    prediction they were co-simulated on (a placement's re-co-simulations start from it)."""
    from sqlalchemy import delete

    from backend.db.models import KneeLoadCase
    from backend.db.session import session_scope

    with session_scope() as session:
        session.execute(delete(KneeLoadCase).where(KneeLoadCase.job_id == ctx.job_id))  # a run after a lost worker
        result = prepared.co_simulation_result
        prediction = None if result is None or result.prediction is None else prediction_bytes(result.prediction)
        session.add(KneeLoadCase(job_id=ctx.job_id, organisation_id=ctx.organisation_id,
                                 loads=prepared.case.loads.to_dict(), ligaments=prepared.ligaments,
                                 implant=prepared.case.implant.to_json_dict(),
                                 initial_unknowns={"values": np.asarray(initial_unknowns).tolist()},
                                 prediction=prediction))


def evaluation_json(evaluation: KneeEvaluation, prepared: PreparedCase) -> dict:
    """The engine's evaluation JSON, ``converged`` only if its co-simulation converged too."""
    data = evaluation.to_json()
    data.pop("co_simulation_iterations", None)
    data["converged"] = data["converged"] and prepared.co_simulation.converged
    return data


def provenance(prepared: PreparedCase) -> KneeResultProvenance:
    """The fields every knee result carries about its loads and knee (``dict(provenance(...))``
    gives them to a knee result model)."""
    return KneeResultProvenance(co_simulation=prepared.co_simulation, implant=prepared.implant,
                                implant_geometry=prepared.implant_geometry, ligaments=prepared.ligaments,
                                calibration=prepared.calibration)


def index_plots_png(frames_before: list[dict], frames_after: list[dict], targets: KneeTargets) -> bytes:
    """Thesis Fig. 5.20 for the report: I_LD, I_LB, α_VV against knee flexion, original vs
    optimised placement (converged frames), the targets dashed, the flexion bands shaded."""
    import io

    import matplotlib

    from engine.knee.constants import BAND_EDGES_DEG

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = (("I_LD", "I_LD (no unit, medial +)"), ("I_LB", "I_LB (no unit, medial tighter +)"),
              ("alpha_VV_deg", "α_VV (°, varus +)"))
    low_edge, high_edge = BAND_EDGES_DEG
    figure, axes = plt.subplots(1, 3, figsize=(11, 3.4), constrained_layout=True)
    for ax, (name, label) in zip(axes, panels):
        for (lo, hi), colour in (((0, low_edge), "#2166ac"), ((low_edge, high_edge), "#5aae61"),
                                 ((high_edge, 130), "#e69138")):
            ax.axvspan(lo, hi, color=colour, alpha=0.08, lw=0)
        for frames, style, legend in ((frames_before, "-", "original placement"),
                                      (frames_after, "-", "optimised placement")):
            used = [f for f in frames if f["converged"]]
            ax.plot([f["knee_flexion_deg"] for f in used], [f[name] for f in used], style, lw=1.4, label=legend)
        ax.axhline(getattr(targets, name), color="k", ls="--", lw=0.9, label="target")
        ax.set_xlabel("knee flexion (°)")
        ax.set_ylabel(label)
        ax.set_xlim(0, max([f["knee_flexion_deg"] for f in frames_before] + [60]) + 5)
    axes[0].legend(fontsize=8)
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=150)
    plt.close(figure)
    return buffer.getvalue()


def add_knee_scene(ctx: JobContext, case: KneeCase, evaluation: KneeEvaluation,
                   implant_geometry: ImplantProvenance | None = None) -> None:
    """Keep the 3D scene of ``evaluation`` (meshes, spheres, ligament lines per frame: the knee
    plan's 3D view) as the job's ``knee-scene.json`` artifact: DM's meshes, or the uploaded
    implant's own (``implant_geometry``: the job's), checked against the
    spec's ``KneeScene`` before it is stored."""
    from engine.knee.scene import SCENE_FILE, knee_scene_json

    model = KneeCase.model(case, evaluation.placement)  # the plain build: no progress callback of an ObservedCase
    meshes = uploaded_meshes(implant_geometry)
    scene = knee_scene_json(evaluation.frames, model, case.implant, meshes, placement=evaluation.placement)
    KneeScene.model_validate_json(scene)
    ctx.add_artifact(SCENE_FILE, "application/json", scene)


def uploaded_meshes(implant_geometry: ImplantProvenance | None):
    """The uploaded implant's three meshes for its scene (None: the default geometry, DM's meshes)."""
    if implant_geometry is None or implant_geometry.geometry_source != "uploaded":
        return None
    from backend.db.models import KneeImplant
    from backend.db.session import session_scope
    from engine.knee.scene import meshes_from_stl

    with session_scope() as session:
        row = session.get(KneeImplant, implant_geometry.knee_implant_id)
        if row is None:
            return None  # deleted since the solve: the scene keeps DM's meshes, its spheres are the uploaded ones
        contents = {c: getattr(row, f"{c}_upload").content for c in ("femoral", "tibial", "patellar")}
        metres_per_unit = 1e-3 if row.stl_units == "mm" else 1.0
    return meshes_from_stl(contents, metres_per_unit)
