"""Predictive simulation benchmark: cold and warm solve times for every condition and both
activities, beside the thesis's 4.5 h (GPOPS-II, MATLAB, i7 3.6 GHz) and the OpenSim Moco peer.

Every solve is for BENCH_BODY, a patient other than the library's reference body (the library
holds each condition solved at 1.75 m / 75 kg, so a warm solve at that body would only re-solve a
stored case). Cold = the stored initial-guess library ignored (a straight joint-space guess);
"cold incl. build" also rebuilds the NLP and the IPOPT solver (what a new patient's first solve
pays). Warm = initial guess from the library (``worker/engine/predictive/guesses``): the
what-if case. Times are wall-clock seconds on one core (BLAS pinned to one thread), medians of
REPEATS runs.

The peer (../shared/peers/moco-sit-to-stand, README): a torque-driven 6-DoF planar sit-to-stand
with a chair in Moco, ``run_sts.py --chair --implicit --w-acc 1e-3 --mesh 50``, run once by
subprocess with the Python that has ``opensim`` (bench/requirements-bench.txt). The ratio
``peer_moco`` is our muscle-driven healthy sit-to-stand, cold including the build, over the peer's
solve wall time; ``peer_moco_solve_only`` leaves our build (cached per process) out.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import json
import math
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from worker.engine.predictive import CONDITIONS, PatientBody, problems, solve_sit_to_stand, solve_stoop

THESIS_SECONDS = 4.5 * 3600.0
REPEATS = 3
BENCH_BODY = PatientBody(height_m=1.68, mass_kg=70.0)
PEER_DIR = Path(__file__).resolve().parents[1].parent / "shared" / "peers" / "moco-sit-to-stand"
PEER_ARGS = ["--chair", "--implicit", "--w-acc", "1e-3", "--mesh", "50", "--tag", "peer"]
STS_CONDITIONS = ("healthy", "low-chair", "high-chair", "lumbar-fusion", "hip-pain", "knee-pain", "weakness")
STOOP_CONDITIONS = ("healthy", "lumbar-fusion", "hip-pain", "knee-pain", "weakness")


def _median_solve(solve, condition, warm: bool, rebuild: bool) -> tuple[float, int, bool]:
    times, iterations, converged = [], [], True
    for _ in range(REPEATS):
        if rebuild:
            problems._build.cache_clear()
        started = time.perf_counter()
        solution = solve(BENCH_BODY, condition, warm_start=warm)
        times.append(time.perf_counter() - started)
        iterations.append(solution.iterations)
        converged &= solution.converged
    return statistics.median(times), int(statistics.median(iterations)), converged


def _peer() -> dict | None:
    script = PEER_DIR / "run_sts.py"
    if not script.exists():
        print(f"peer not found at {PEER_DIR}")
        return None
    # opensim ships its own CasADi: importing it into this process (which has loaded PyPI casadi)
    # fails with undefined symbols, so even the check runs in a subprocess
    probe = subprocess.run([sys.executable, "-c", "import opensim"], capture_output=True, text=True, check=False)
    if probe.returncode != 0:
        print("peer skipped: opensim not importable (pip install -r bench/requirements-bench.txt):",
              probe.stderr.strip().splitlines()[-1:] or "")
        return None
    with tempfile.TemporaryDirectory() as scratch:
        started = time.perf_counter()
        done = subprocess.run([sys.executable, str(script), *PEER_ARGS, "--out", scratch], cwd=scratch,
                              capture_output=True, text=True, timeout=1800, check=False)
        elapsed = time.perf_counter() - started
        result_file = Path(scratch) / "peer.json"
        if done.returncode != 0 or not result_file.exists():
            print("peer failed:", done.stderr[-2000:])
            return None
        result = json.loads(result_file.read_text())
        result["process_s"] = elapsed
        return result


def run() -> list[tuple[str, float, str]]:
    figures: list[tuple[str, float, str]] = []
    rows = []
    for activity, solve, names in (("sit_to_stand", solve_sit_to_stand, STS_CONDITIONS),
                                   ("stoop", solve_stoop, STOOP_CONDITIONS)):
        for name in names:
            condition = CONDITIONS[name]
            built, _built_it, built_ok = _median_solve(solve, condition, warm=False, rebuild=True) \
                if name == "healthy" else (float("nan"), -1, True)
            cold, cold_it, cold_ok = _median_solve(solve, condition, warm=False, rebuild=False)
            warm, warm_it, warm_ok = _median_solve(solve, condition, warm=True, rebuild=False)
            key = f"predict.{activity}.{name}"
            if name == "healthy":
                figures.append((f"{key}.cold_with_build", built, "s"))
            figures += [(f"{key}.cold", cold, "s"), (f"{key}.cold_iterations", cold_it, "iter"),
                        (f"{key}.warm", warm, "s"), (f"{key}.warm_iterations", warm_it, "iter")]
            rows.append((activity, name, built, cold, cold_it, warm, warm_it, built_ok and cold_ok and warm_ok))

    print(f"\n{'activity':13s} {'condition':14s} {'cold+build s':>12s} {'cold s':>8s} {'iter':>5s} "
          f"{'warm s':>8s} {'iter':>5s} {'converged':>9s} {'vs thesis 4.5 h':>16s}")
    for activity, name, built, cold, cold_it, warm, warm_it, ok in rows:
        built_text = f"{built:12.2f}" if math.isfinite(built) else " " * 12
        print(f"{activity:13s} {name:14s} {built_text} {cold:8.2f} {cold_it:5d} {warm:8.2f} {warm_it:5d} "
              f"{ok!s:>9s} {THESIS_SECONDS / max(cold, 1e-9):13.0f} x")

    ours = next(r[2] for r in rows if r[0] == "sit_to_stand" and r[1] == "healthy")
    ours_solve = next(r[3] for r in rows if r[0] == "sit_to_stand" and r[1] == "healthy")
    peer = _peer()
    if peer is not None:
        figures += [("predict.sit_to_stand.peer_moco_wall", peer["wall_s"], "s"),
                    ("predict.sit_to_stand.peer_moco_iterations", peer["iterations"], "iter"),
                    ("predict.sit_to_stand.peer_moco", ours / peer["wall_s"], "ratio"),
                    ("predict.sit_to_stand.peer_moco_solve_only", ours_solve / peer["wall_s"], "ratio")]
        print(f"\npeer Moco torque-driven 6-DoF + chair (50 intervals): {peer['wall_s']:.1f} s solve, "
              f"{peer['iterations']} iterations, success={peer['success']}; ours (21 muscles + MTGs, "
              f"2 phases) cold incl. build {ours:.2f} s -> ratio {ours / peer['wall_s']:.3f}; "
              f"solve only (NLP already built) {ours_solve:.2f} s -> {ours_solve / peer['wall_s']:.3f}")
    return figures


if __name__ == "__main__":
    for name, value, unit in run():
        print(f"BENCH {name} {value:.4g} {unit}")
