"""The ``knee_placement`` job (thesis eq. 5.16, Table 5.3, §5.7): the co-simulated sit-to-stand at the
reference placement, then the engine's ``optimise_recosimulated``: L-BFGS-B over the 12 placement
DoFs on those loads, the sit-to-stand re-co-simulated at the optimum (Fig. 5.5's loop,
``cosimulation.recosimulator``), optimised again on the new loads, until the placement moves less
than 0.05 mm / 0.05° or ``max_recosimulations`` is reached. ``cost_after`` / ``bands_after`` are
the final placement's on loads co-simulated there; ``fixed_load_cost_after`` is the first round's
optimum on the reference placement's loads (what this job reported before re-co-simulation).

On a knee_evaluation's stored loads (``loads_job_id``) the first round uses them; the co-simulation a
re-co-simulation starts from is re-run once here on the evaluation's stored prediction
(``recosimulation_base``; the prediction too when the evaluation kept none).
Each round's gradients (12 forward-difference solves of the movement's frames, as the engine's serial
optimiser solves them) are fanned out as sub-tasks over every live worker (``worker.runners.knee.fanout``; the parent works on them too); the current point of each
iteration and the re-co-simulations are solved by the parent. Progress names the round and the
iteration and never goes back; cancellation is observed at every solve of the parent, at every
poll of a batch (which then cancels the batch's sub-tasks) and between a re-co-simulation's passes."""

from __future__ import annotations

import math
import time

from backend.jobs.kinds.knee_placement import (
    INDEX_PLOTS,
    KneePlacementParameters,
    KneePlacementResult,
    PlacementFanOut,
)
from worker.runners.context import JobCancelled, JobContext

#: progress: co-simulation (or, on stored loads, its loop re-run), then the rounds up to
SPANS = ((0.02, 0.3), 0.98)
#: share of a later round's progress slot taken by its re-co-simulation
RECOSIMULATION_SHARE = 0.3


def run(params: KneePlacementParameters, ctx: JobContext) -> KneePlacementResult:
    from engine.knee.cosimulation import RECOSIMULATION_MAX_ITERATIONS, recosimulator
    from engine.knee.optimise import optimise_recosimulated
    from worker.runners.knee.fanout import evaluate_placements
    from worker.runners.knee.jobs import (CO_SIMULATION_WORDS, CancelPoll, ObservedCase, add_knee_scene,
                                          index_plots_png, prepare_case, provenance, recosimulation_base)

    prepared = prepare_case(params, ctx, SPANS[0])
    base, base_words = recosimulation_base(ctx, prepared, SPANS[0], params.loads_job_id)
    low, high = SPANS[0][1], SPANS[1]
    max_rounds = params.max_recosimulations
    slots = max_rounds + 1  # progress: the first optimisation, then one re-co-simulation + optimisation each
    # knee solves per iteration: one gradient (12) and the current point to start with, then the mean of
    # the iterations done (a line search may need several gradients in one iteration)
    state = {"round": 0, "iteration": 0, "cost": None, "fraction": low, "next_position": 0, "solves": 0,
             "batch_start": 0, "per_iteration": 13.0, "done_iterations": [], "pass": 0, "final": False}
    fan_out = {"subtasks": 0, "batches": 0, "workers": set(), "retried": 0, "wall_time_s": 0.0}
    recosimulation_wall_s = {"total": 0.0}

    def round_words() -> str:
        n = state["round"]
        return "" if n == 0 else f" on the loads re-simulated in round {n} of at most {max_rounds}"

    def where() -> str:
        text = f"placement optimisation{round_words()}, iteration {state['iteration'] + 1} of at most " \
               f"{params.max_iterations}"
        return text if state["cost"] is None else f"{text} (cost so far {state['cost']:.4g})"

    def progress(message: str, force: bool = False) -> None:
        # each round has a slot; within a later one its re-co-simulation comes first. The iterations
        # are not all needed (L-BFGS-B may stop early, the placement may settle). Within one, the
        # share done is 1 - exp(-solves / solves per iteration): 63 % after the expected number of
        # solves, then still moving while a line search takes more, never past the iteration; the
        # fraction never goes back
        start = 0.0 if state["round"] == 0 else RECOSIMULATION_SHARE
        if state["pass"]:
            within = RECOSIMULATION_SHARE * (1.0 - math.exp(-state["pass"] / 4.0))
        else:
            within_iteration = 1.0 - math.exp(-state["solves"] / state["per_iteration"])
            share = min((state["iteration"] + within_iteration) / params.max_iterations, 1.0)
            within = start + (1.0 - start) * share
        slot = min(state["round"], slots - 1)
        state["fraction"] = max(state["fraction"], low + (high - low) * (slot + within) / slots)
        ctx.progress(state["fraction"], message, force=force)

    def on_solve() -> None:
        state["solves"] += 1
        if state["pass"] == 0:
            progress(f"{where()}: solving the knee at the current placement")

    def on_iteration(iteration: int, max_iterations: int, cost: float) -> None:
        state["done_iterations"].append(max(state["solves"], 1))
        state["per_iteration"] = sum(state["done_iterations"]) / len(state["done_iterations"])
        state["iteration"], state["cost"], state["solves"] = iteration, cost, 0
        progress(f"Placement search{round_words()}: step {iteration} of at most {max_iterations} done, "
                 f"weighted distance from the targets {cost:.3g}", force=True)

    def recosimulation_words() -> str:
        if state["final"]:
            return "Re-simulating the sit-to-stand at the final placement, to price it on its own loads"
        return f"Re-simulating the sit-to-stand at the placement found, round {state['round']} of at most {max_rounds}"

    def on_recosimulation(n: int, final: bool) -> None:
        state["final"] = final
        if not final:
            state.update(round=n, iteration=0, cost=None, solves=0)
        state["pass"] = 1e-9  # the slot's re-co-simulation part
        progress(recosimulation_words(), force=True)

    def on_pass(stage: str, iteration: int, value: float) -> None:
        state["pass"] = iteration
        moved = "" if math.isnan(value) else f" (the contact point still moved {value:.2g} mm)"
        try:
            progress(f"{recosimulation_words()}: pass {iteration} of at most {RECOSIMULATION_MAX_ITERATIONS}{moved}")
        except JobCancelled:
            should_cancel.cancelled = True  # co_simulate stops at its next pass

    case = ObservedCase(**{f: getattr(prepared.case, f) for f in ("loads", "implant", "ligaments", "dm", "options")},
                        on_solve=on_solve)
    should_cancel = CancelPoll(ctx)
    # the case's ligaments: the calibrated ones when the stored loads came with a calibration
    inner = recosimulator(base, prepared.body, prepared.condition, age_years=prepared.age_years, implant=case.implant,
                          ligaments=case.ligaments, dm=case.dm, on_progress=on_pass, should_cancel=should_cancel)

    def recosimulate(placement):
        started = time.perf_counter()
        loads, unknowns, status = inner(placement)
        state["pass"] = 0
        if status == "cancelled" or should_cancel.cancelled:
            raise JobCancelled(str(ctx.job_id))
        recosimulation_wall_s["total"] += time.perf_counter() - started
        return loads, unknowns, status

    def batch_evaluator(round_case):
        def evaluate_batch(placements, initial):
            state["batch_start"] = state["solves"]

            def report(done: int, total: int) -> None:
                state["solves"] = state["batch_start"] + done
                progress(f"{where()}: {done} of {total} nearby placements solved")

            results, summary = evaluate_placements(ctx, round_case, initial, params.ligaments, list(placements),
                                                   report, first_position=state["next_position"])
            state["next_position"] += len(placements)
            fan_out["subtasks"] += summary.subtasks
            fan_out["batches"] += 1
            fan_out["workers"].update(summary.workers)
            fan_out["retried"] += summary.retried
            fan_out["wall_time_s"] += summary.wall_time_s
            return [r.as_series(round_case.loads.time_s) for r in results]

        return evaluate_batch

    weights = params.weight_vector()
    targets = (params.targets.I_LD, params.targets.I_LB, params.targets.alpha_VV_deg)
    best = optimise_recosimulated(case, recosimulate, weights, targets, bounds_mm=params.bounds_mm,
                                  bounds_deg=params.bounds_deg, max_iterations=params.max_iterations,
                                  max_rounds=max_rounds, initial=prepared.initial_unknowns, on_iteration=on_iteration,
                                  batch_evaluator=batch_evaluator, on_recosimulation=on_recosimulation)
    frames_before, frames_after = best.before.to_json()["frames"], best.after.to_json()["frames"]
    ctx.add_artifact(INDEX_PLOTS, "image/png", index_plots_png(frames_before, frames_after, params.targets))
    add_knee_scene(ctx, prepared.case, best.after, prepared.implant_geometry)
    record = best.recosimulation
    return KneePlacementResult.model_validate(best.to_json() | {
        "converged": best.converged and prepared.co_simulation.converged,
        "optimiser_status": placement_status(best, max_rounds, CO_SIMULATION_WORDS),
        "fixed_load_cost_after": record["rounds"][0]["cost_fixed_loads"],
        "recosimulation": record | {"max_recosimulations": max_rounds,
                                    "wall_time_s": recosimulation_wall_s["total"],
                                    "base": base_words},
        "weights": dict(zip(("w_LD", "w_LB", "w_VV"), weights)),
        "targets": params.targets.model_dump(),
        "bounds_mm": params.bounds_mm, "bounds_deg": params.bounds_deg,
        "frames_before": frames_before, "frames_after": frames_after,
        "fan_out": PlacementFanOut.model_validate(fan_out | {"workers": sorted(fan_out["workers"])}),
    } | dict(provenance(prepared)))


def placement_status(best, max_rounds: int, co_simulation_words: dict) -> str:
    """Why the re-co-simulated optimisation is or is not ``converged``, in plain words (the
    ``calibration.status_words`` convention: the optimiser's outcome first, then what else failed)."""
    from worker.runners.knee.calibration import status_words

    if best.converged:
        return "converged"
    record = best.recosimulation
    reasons = []
    by_words: dict[str, list[int]] = {}
    for n, message in best.unconverged_rounds():
        words = status_words(False, True, message, "an index was undefined or a knee solve did not converge")
        by_words.setdefault(words, []).append(n)
    reasons += [f"{words} (round {', '.join(map(str, rounds))})" for words, rounds in by_words.items()]
    if not record["settled"]:
        times = "1 re-simulation" if max_rounds == 1 else f"{max_rounds} re-simulations"
        reasons.append(f"the placement was still moving after {times} of the sit-to-stand "
                       f"(tolerance {record['tolerance']} mm or deg)")
    failed = [s for s in record["co_simulation_statuses"] if s != "converged"]
    if failed:
        reasons.append(f"{len(failed)} of {len(record['co_simulation_statuses'])} re-simulations of the sit-to-stand "
                       f"did not settle ({'; '.join(sorted({co_simulation_words.get(s, s) for s in failed}))})")
    if not best.trial_solves_converged or not best.after.solver_converged:
        reasons.append("some knee solves did not converge")
    if not best.after.indices_defined:
        reasons.append("an index is undefined at the placement found (a compartment unloaded or one side's "
                       "ligaments slack)")
    return "; ".join(reasons) or "stopped before converging"
