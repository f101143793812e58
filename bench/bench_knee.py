"""Knee engine benchmark: ``knee.evaluate``, ``knee.sensitivity``, ``knee.optimise``.

Load case: the co-simulated sit-to-stand of a JW-like patient (1.68 m, 66.7 kg, 88 years; computed
once, not timed), DM implant, ``dm`` ligaments (the CLI's defaults). ``knee.evaluate``: the 12-DoF
solve of every frame from DM's default pose plus the indices and band means (target
<= 1 s); ``knee.sensitivity``: the 24 perturbations + baseline (<= 10 s); ``knee.optimise``: eq.
5.16 with Table 5.3's preset 1, re-co-simulated at the optimum until the placement settles
(``optimise_recosimulated``, as the CLI runs it; <= 30 s). One thread. Also printed: frames,
convergence, the optimum.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import statistics
import time

from engine.knee.cosimulation import co_simulate, recosimulator
from engine.knee.dm_model import load_dm_model
from engine.knee.evaluate import KneeCase, evaluate_case
from engine.knee.implant import default_implant
from engine.knee.ligaments import load_ligaments
from engine.knee.optimise import PRESETS, optimise_recosimulated
from engine.knee.sensitivity import sensitivity
from engine.predictive import PatientBody


def _median_s(work, repeats: int) -> tuple[float, float]:
    """Median wall and CPU (this process) seconds of ``work``: on a shared machine the CPU time is the
    figure that says what an idle core would take."""
    wall, cpu = [], []
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        work()
        wall.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
    return statistics.median(wall), statistics.median(cpu)


def run() -> list[tuple[str, float, str]]:
    dm = load_dm_model()
    implant, ligaments = default_implant(), load_ligaments("dm", dm=dm)
    body = PatientBody(1.68, 66.7, "male")
    cosim = co_simulate(body, age_years=88.0, implant=implant, ligaments=ligaments, dm=dm)
    if cosim.loads is None:
        raise RuntimeError(f"co-simulation {cosim.status}: no loads to benchmark on")
    case = KneeCase(cosim.loads, implant, ligaments, dm)
    baseline = evaluate_case(case)
    print(f"load case: co-simulation {cosim.status} ({cosim.iterations} iterations), {case.loads.n_frames} frames, "
          f"{int(baseline.frames.converged.sum())} converged; bands {baseline.bands}")
    evaluate_s, evaluate_cpu_s = _median_s(lambda: evaluate_case(case), 5)
    sens = sensitivity(case)
    sensitivity_s, sensitivity_cpu_s = _median_s(lambda: sensitivity(case), 2)
    print(f"sensitivity converged: {sens.converged}")
    recosimulate = recosimulator(cosim, body, age_years=88.0, implant=implant, ligaments=ligaments, dm=dm)
    holder = {}
    optimise_s, optimise_cpu_s = _median_s(lambda: holder.update(best=optimise_recosimulated(
        case, recosimulate, PRESETS[1], initial=cosim.frames.unknowns)), 1)
    best = holder["best"]
    print(f"optimise preset 1 (re-co-simulated): converged {best.converged} ({best.optimiser_message}), cost "
          f"{best.cost_before:.4g} -> {best.cost_after:.4g}, {best.evaluations} evaluations, "
          f"displacement {best.placement.to_dict()}")
    return [
        ("knee.evaluate", evaluate_s, "s"),
        ("knee.evaluate.cpu", evaluate_cpu_s, "s"),
        ("knee.evaluate.frames", float(case.loads.n_frames), "frames"),
        ("knee.sensitivity", sensitivity_s, "s"),
        ("knee.sensitivity.cpu", sensitivity_cpu_s, "s"),
        ("knee.optimise", optimise_s, "s"),
        ("knee.optimise.cpu", optimise_cpu_s, "s"),
        ("knee.optimise.evaluations", float(best.evaluations), "evaluations"),
    ]
