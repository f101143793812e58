"""The ``knee_sensitivity`` job (thesis Fig. 5.19): the co-simulated sit-to-stand at the base
placement, its baseline 12-DoF solve, then the 24 one-at-a-time perturbations as sub-tasks spread
over every live worker (``worker.runners.knee.fanout``), each warm-started from the baseline."""

from __future__ import annotations

from backend.jobs.kinds.knee_sensitivity import (
    KneeSensitivityParameters,
    KneeSensitivityResult,
    SensitivityBaseline,
    SensitivityEffect,
)
from worker.runners.context import JobContext

#: progress: co-simulation, baseline, the perturbations
SPANS = ((0.02, 0.35), 0.4, (0.4, 0.98))


def run(params: KneeSensitivityParameters, ctx: JobContext) -> KneeSensitivityResult:
    import time

    from engine.knee import indices
    from engine.knee.evaluate import evaluate_case
    from engine.knee.sensitivity import band_deltas, perturbations
    from worker.runners.knee.fanout import evaluate_placements
    from worker.runners.knee.jobs import placement_of, prepare_case, provenance

    started = time.perf_counter()
    base = placement_of(params.placement)
    prepared = prepare_case(params, ctx, SPANS[0], placement=base)
    ctx.progress(SPANS[1], "Solving the knee at the reference placement", force=True)
    baseline = evaluate_case(prepared.case, base, initial=prepared.initial_unknowns)
    items = perturbations(base)
    low, high = SPANS[2]

    def report(done: int, total: int) -> None:
        ctx.progress(low + (high - low) * done / total, f"Small moves of the components: {done} of {total} solved")

    results, fan_out = evaluate_placements(ctx, prepared.case, baseline.frames.unknowns, params.ligaments,
                                           [p for *_, p in items], report)
    effects = []
    for (component, dof, step, _), result in zip(items, results):
        deltas = band_deltas(baseline, result.as_evaluation(baseline))
        effects += [SensitivityEffect(component=component, dof=dof, step=step, band=band,
                                      d_I_LD=deltas[band]["d_I_LD"], d_I_LB=deltas[band]["d_I_LB"],
                                      d_alpha_VV_deg=deltas[band]["d_alpha_VV_deg"],
                                      n_frames=deltas[band]["n_frames"], converged=result.converged,
                                      solver_converged=result.solver_converged(baseline.movement),
                                      undefined_frames=result.undefined_frames(baseline.movement))
                    for band in indices.BANDS]
    bands = {b: {k: baseline.bands[b][k] for k in indices.INDEX_NAMES} for b in indices.BANDS}
    return KneeSensitivityResult(
        converged=prepared.co_simulation.converged and baseline.converged and all(r.converged for r in results),
        solve_time_s=time.perf_counter() - started,
        baseline=SensitivityBaseline.model_validate({"bands": bands, "converged": baseline.converged}),
        effects=effects,
        placement=base.to_dict(),
        fan_out=fan_out,
        **dict(provenance(prepared)),
    )
