"""The ``cup_optimisation`` job: optimal cup orientation over the patient's activities, the
per-activity optima (thesis Table 3.2), the pelvic-tilt study (Fig. 3.15) and the contour maps.

Thesis: *Predictive Dynamic Simulation of Human Movement Following Hip and Knee Replacement*, PhD thesis.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

from backend.db.session import session_scope
from backend.jobs.contract import CheckContext
from backend.jobs.kinds.cup_optimisation import (
    CupGrids,
    CupOptimisationParameters,
    CupOptimisationResult,
    CupOptimum,
    LimitingFrame,
    MobilityEffect,
    OptimaRow,
    PerActivityOptima,
    Recommendation,
    RobustZone,
    SpinopelvicMobility as SpinopelvicMobilityBlock,
    Thresholds,
    TiltSweep,
    prepare,
)
from backend.jobs.kinds.predictive_simulation import PredictiveSimulationParameters
from backend.jobs.motions import motion_from_frames
from worker.runners.context import JobCancelled, JobContext

if TYPE_CHECKING:
    from engine.hip.optimise import OptimisationResult

MEDIA_TYPES = {"png": "image/png", "svg": "image/svg+xml"}


def _grid(values) -> list[list[float | None]]:  # noqa: ANN001
    """A [anteversion][inclination] grid with NaN as None (JSON null)."""
    import numpy as np

    return [[float(v) if np.isfinite(v) else None for v in row] for row in values]


def _frame(limit) -> LimitingFrame | None:  # noqa: ANN001
    return LimitingFrame(activity=limit.activity, time_s=float(limit.time_s)) if limit is not None else None


def optimum_json(optimum, grid=None) -> CupOptimum | None:  # noqa: ANN001
    """An engine ``Optimum`` as the result's ``CupOptimum`` (units in the names); with the searched
    ``grid``, the edges it lies on."""
    if optimum is None:
        return None
    from engine.hip.recommendation import lewinnek_distance_deg, search_limits

    ra, ri = float(optimum.anteversion_deg), float(optimum.inclination_deg)
    return CupOptimum(lewinnek_distance_deg=lewinnek_distance_deg(ra, ri),
                      at_search_limit=[] if grid is None else search_limits(ra, ri, grid.anteversion_deg,
                                                                            grid.inclination_deg),
                      anteversion_deg=float(optimum.anteversion_deg), inclination_deg=float(optimum.inclination_deg),
                      aid_deg=float(optimum.aid_deg),
                      aed_deg=None if optimum.aed_deg is None else float(optimum.aed_deg),
                      objective_deg=float(optimum.objective_deg), in_lewinnek_zone=bool(optimum.in_lewinnek_zone),
                      limiting_frames={"aid": _frame(optimum.aid_limited_by), "aed": _frame(optimum.aed_limited_by)})


def _thresholds(thresholds_deg) -> Thresholds:  # noqa: ANN001
    return Thresholds(aid_deg=float(thresholds_deg[0]), aed_deg=float(thresholds_deg[1]))


def grids_json(result: OptimisationResult) -> CupGrids:
    """An engine ``OptimisationResult`` as the result's ``CupGrids``."""
    from engine.hip.grid import LEWINNEK_ANTEVERSION_DEG, LEWINNEK_INCLINATION_DEG

    def zone(centre_width: tuple[float, float]) -> list[float]:
        return [centre_width[0] - centre_width[1], centre_width[0] + centre_width[1]]

    return CupGrids(anteversion_deg=result.anteversion_deg.tolist(), inclination_deg=result.inclination_deg.tolist(),
                    min_aid_deg=_grid(result.min_aid_deg), min_aed_deg=_grid(result.min_aed_deg),
                    min_both_deg=_grid(result.min_both_deg),
                    optima={str(c): optimum_json(o, result.grid) for c, o in result.optima.items()},
                    activities=list(result.activities), thresholds=_thresholds(result.thresholds_deg),
                    pelvic_tilt_deg=float(result.pelvic_tilt_deg),
                    lewinnek_zone={"anteversion_deg": zone(LEWINNEK_ANTEVERSION_DEG),
                                   "inclination_deg": zone(LEWINNEK_INCLINATION_DEG)},
                    implant=result.implant.to_json(), robust=robust_json(result))


def robust_json(result: OptimisationResult) -> RobustZone | None:
    """The engine's robust safe zone as the result's ``RobustZone``."""
    robust = result.robust
    if robust is None:
        return None
    optimum = robust.optimum
    return RobustZone.model_validate({"placement": robust.placement.source, "anteversion_sd_deg": robust.placement.anteversion_sd_deg,
            "inclination_sd_deg": robust.placement.inclination_sd_deg, "probability": _grid(robust.probability),
            "optimum": None if optimum is None else {
                "anteversion_deg": optimum.anteversion_deg, "inclination_deg": optimum.inclination_deg,
                "probability": optimum.probability, "expected_margin_deg": optimum.expected_margin_deg,
                "aid_deg": optimum.aid_deg, "aed_deg": optimum.aed_deg, "in_lewinnek_zone": optimum.in_lewinnek_zone},
            "nominal_optima_probability": {
                str(c): (robust.probability_at(result.grid, o.anteversion_deg, o.inclination_deg) if o else None)
                for c, o in result.optima.items()}})


def recommendation_json(combined: CupGrids, criterion: int) -> Recommendation:
    """The plan's recommendation from the combined result (``grids_json``): the engine's reading
    (``engine.hip.recommendation``, on the blocks' JSON) of the criterion's optimum."""
    from engine.hip.recommendation import recommendation

    data = combined.model_dump(mode="json", include={"optima", "thresholds"})
    return Recommendation.model_validate(recommendation(data["optima"], data["thresholds"], criterion))


def sweep_json(sweep) -> TiltSweep:  # noqa: ANN001
    """An engine ``TiltSweepResult`` as the result's ``TiltSweep``."""
    standing = sweep.standing_tilts_deg
    return TiltSweep.model_validate({"offsets_deg": sweep.offsets_deg.tolist(), "base_pelvic_tilt_deg": float(sweep.base_pelvic_tilt_deg),
            "reference_pelvic_tilt_deg": sweep.reference_pelvic_tilt_deg,
            "standing_tilts_deg": None if standing is None else standing.tolist(),
            "optima": {str(c): [optimum_json(o, sweep.grid) for o in optima] for c, optima in sweep.optima.items()},
            "slopes": {str(c): {"anteversion_deg_per_deg": s.anteversion_deg_per_deg,
                                "inclination_deg_per_deg": s.inclination_deg_per_deg, "n_offsets": s.n_offsets}
                       for c, s in sweep.slopes.items()},
            "activities": list(sweep.activities), "thresholds": _thresholds(sweep.thresholds_deg),
            "grid": {"anteversion_deg": [float(sweep.grid.anteversion_deg[0]), float(sweep.grid.anteversion_deg[-1])],
                     "inclination_deg": [float(sweep.grid.inclination_deg[0]), float(sweep.grid.inclination_deg[-1])]}})


def optima_table(per_activity: dict[str, OptimisationResult], combined: OptimisationResult,
                 grid=None) -> list[OptimaRow]:  # noqa: ANN001
    """Rows like thesis Table 3.2: criterion × activity (and all activities combined)."""
    rows = []
    columns = [*per_activity.items(), *([("combined", combined)] if len(per_activity) > 1 else [])]
    for criterion in (1, 2, 3):
        for activity, result in columns:
            optimum = result.optima[criterion]
            found = optimum_json(optimum, grid)
            rows.append(OptimaRow(criterion=criterion, activity=activity, feasible=optimum is not None,
                                  **(dict(found) if found is not None else {})))
    return rows


def _predicted_sit_to_stands(params: CupOptimisationParameters,
                             ctx: JobContext) -> dict[str, PredictiveSimulationParameters]:
    """The plan's predicted sit-to-stands among the motions: {activity name: the prediction job's
    parameters}."""
    from backend.db.models import Job

    found = {}
    with session_scope() as session:
        for item in params.motions:
            job = session.get(Job, item.frames_job_id) if item.frames_job_id else None
            if job is not None and job.kind == "predictive_simulation" and job.organisation_id == ctx.organisation_id:
                job_params = PredictiveSimulationParameters.model_validate(job.parameters)
                if job_params.activity == "sit-to-stand" and job_params.use_pelvic_tilts:
                    found[item.name] = job_params
    return found


def predicted_motion(name: str, solution, body_weight_N: float | None):  # noqa: ANN001
    """A converged prediction's movement as the cup searches it, what its job hands on (``frames``
    and ``join_frames``): every node, each phase join's second value after its first."""
    from engine.frames import frames_lists, merge_frames

    every_node = merge_frames(solution.frames_columns(movement_only=True),
                              solution.join_frames_columns(movement_only=True))
    return motion_from_frames(name, frames_lists(every_node), body_weight_N)


def mobility_comparison(params: CupOptimisationParameters, ctx: JobContext, spinopelvic, motions, implant,  # noqa: ANN001
                        thresholds, grid, body_weight_N, optimum: CupOptimum | None) -> MobilityEffect | None:
    """For a stiff or hypermobile patient whose sit-to-stand the plan predicted: the same cup search
    with that sit-to-stand predicted again with a normally mobile pelvis (standing tilt kept, sitting
    tilt ``REFERENCE_MOBILITY_DEG`` below it), and how far the patient's mobility moved the
    criterion's optimum (``engine.hip.recommendation.mobility_effect``). None for a normally mobile
    patient, without a profile or without a predicted sit-to-stand (a stoop does not sit)."""
    from engine.hip import optimise
    from engine.hip.recommendation import mobility_effect
    from engine.spinopelvic import PELVIC_TILT_LIMIT_DEG, REFERENCE_MOBILITY_DEG
    from worker.runners.predictive_simulation import solve_prediction

    if spinopelvic is None or spinopelvic.mobility_class == "normal":
        return None
    predicted = _predicted_sit_to_stands(params, ctx)
    standing = spinopelvic.standing_pelvic_tilt_deg
    sitting = standing - REFERENCE_MOBILITY_DEG
    if not predicted or sitting < -PELVIC_TILT_LIMIT_DEG:
        return None
    patient = ctx.patient() or {}
    by_name = {m.name: m for m in motions}
    polled = {"at_s": 0.0, "cancelled": False}

    def should_cancel() -> bool:  # the solver asks every iteration: the database at most every 0.5 s
        if time.monotonic() - polled["at_s"] >= 0.5:
            polled.update(at_s=time.monotonic(), cancelled=ctx.cancelled())
        return polled["cancelled"]

    def not_made(why: str) -> MobilityEffect:
        return MobilityEffect(mobility_deg=spinopelvic.mobility_deg, mobility_class=spinopelvic.mobility_class,
                              reference_mobility_deg=REFERENCE_MOBILITY_DEG, reference_optimum=None,
                              change_anteversion_deg=None, change_inclination_deg=None,
                              words=f"The comparison with a normally mobile pelvis could not be made: {why}.")

    for name, job_params in predicted.items():
        ctx.progress(0.45, f"Predicting the {name} again with a normally mobile pelvis, for comparison", force=True)
        reference = job_params.model_copy(update={"standing_pelvic_tilt_deg": standing,
                                                  "sitting_pelvic_tilt_deg": sitting})
        try:
            solution = solve_prediction(reference, patient, should_cancel=should_cancel)
        except ValueError as exc:  # e.g. a sitting tilt that puts a joint outside the model's range
            return not_made(f"the {name} cannot be simulated with a sitting tilt of {sitting:.0f}° ({exc})")
        if ctx.cancelled():
            raise JobCancelled(str(ctx.job_id))
        if not solution.converged:
            return not_made(f"its {name} simulation did not converge")
        by_name[name] = predicted_motion(name, solution, body_weight_N)
    ctx.progress(0.55, "Searching the cup orientation for the normally mobile pelvis, for comparison", force=True)
    searched = optimise([by_name[m.name] for m in motions], implant, thresholds, params.pelvic_tilt_deg, grid,
                        body_weight_N)
    reference_optimum = optimum_json(searched.optima[params.criterion], grid)
    return MobilityEffect.model_validate(mobility_effect(
        None if optimum is None else optimum.model_dump(mode="json"),
        None if reference_optimum is None else reference_optimum.model_dump(mode="json"),
        spinopelvic.mobility_deg, spinopelvic.mobility_class, REFERENCE_MOBILITY_DEG))


def run(params: CupOptimisationParameters, ctx: JobContext) -> CupOptimisationResult:
    from engine.hip import CupGrid, optimise, plot_contours, plot_tilt_sweep, tilt_sweep
    from engine.spinopelvic import SpinopelvicMobility

    # the patient's tilts: the plan's predicted motions carry them (offset 0 of the tilt study)
    patient = ctx.patient()
    spinopelvic = None if patient is None else SpinopelvicMobility(patient["standing_pelvic_tilt_deg"],
                                                                   patient["sitting_pelvic_tilt_deg"])
    from engine.hip.robust import PLACEMENT_PRESETS

    with session_scope() as session:
        implant, motions, body_weight_N = prepare(params, CheckContext(session, ctx.organisation_id, ctx.patient_id))
    ctx.progress(0.1, f"{len(motions)} activities read ({sum(m.time_s.size for m in motions)} frames)", force=True)
    g = params.grid
    grid = CupGrid.from_ranges((g.anteversion_min_deg, g.anteversion_max_deg),
                               (g.inclination_min_deg, g.inclination_max_deg), g.step_deg)
    thresholds = (params.threshold_aid_deg, params.threshold_aed_deg)
    combined = optimise(motions, implant, thresholds, params.pelvic_tilt_deg, grid, body_weight_N,
                        placement=PLACEMENT_PRESETS[params.placement_error])
    per_activity = {m.name: optimise([m], implant, thresholds, params.pelvic_tilt_deg, grid, body_weight_N)
                    for m in motions} if len(motions) > 1 else {motions[0].name: combined}
    ctx.progress(0.4, "cup orientation found; studying the effect of pelvic tilt", force=True)
    sweep = tilt_sweep(motions, implant, params.tilt_offsets_deg, thresholds, params.pelvic_tilt_deg, grid,
                       body_weight_N, None if spinopelvic is None else spinopelvic.standing_pelvic_tilt_deg,
                       ) if params.tilt_offsets_deg else None
    combined_json = grids_json(combined)
    recommended = recommendation_json(combined_json, params.criterion)
    mobility = mobility_comparison(params, ctx, spinopelvic, motions, implant, thresholds, grid, body_weight_N,
                                   recommended.optimum)
    ctx.progress(0.7, "drawing the maps", force=True)
    for fmt, media_type in MEDIA_TYPES.items():
        ctx.add_artifact(f"contours.{fmt}", media_type, plot_contours(combined, fmt=fmt))
        if sweep is not None:
            ctx.add_artifact(f"tilt-sweep.{fmt}", media_type, plot_tilt_sweep(sweep, fmt=fmt))
    return CupOptimisationResult(
        recommendation=recommended,
        mobility_effect=mobility,
        optima_table=optima_table(per_activity, combined, grid),
        combined=combined_json,
        per_activity={name: PerActivityOptima(optima={str(c): optimum_json(o, grid) for c, o in r.optima.items()})
                      for name, r in per_activity.items()},
        tilt_sweep=sweep_json(sweep) if sweep is not None else None,
        body_weight_N=body_weight_N,
        spinopelvic=None if spinopelvic is None else SpinopelvicMobilityBlock.model_validate(spinopelvic.to_json()),
        frames={m.name: int(m.time_s.size) for m in motions},
        artifacts=sorted(ctx.artifacts),
    )
