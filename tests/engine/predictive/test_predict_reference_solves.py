"""Golden values: the reference solves give the numbers recorded before the problems were made data.

``reference_solves.json`` was written by this file (``PYTHONPATH=. .venv/bin/python
tests/engine/predictive/test_predict_reference_solves.py --write``) with the code of commit 74bbac8,
before ``problems.ProblemSpec``; the problem as data must build the same NLP, so IPOPT takes the
same iterations to the same optimum. Rewritten deliberately for issue 23 (model version 3: the
hamstrings' passive curves recalibrated in deep hip flexion, the stoop's hamstring range, the guess
library solved again): the old and new figures are in docs/validation.md, "Predictive problems". Re-recorded
2026-12-25 with the same NLP (every other number bit for bit the same) when the peak hip force came to be
taken over every node, both sides of a phase join (``Solution.peak_hip_contact_force_bw``): five peaks moved,
old -> new in the same section. One case per branch of the problem code: both activities,
the library and the cold guess, a locked joint, each pain term, the patient's pelvic tilts, the
chair friction cone and the expanded (body as a parameter) solver.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from engine.predictive import CONDITIONS, PatientBody, SolverSettings, solve_sit_to_stand, solve_stoop
from engine.predictive.pelvis import PelvicTilts

pytestmark = pytest.mark.slow

GOLDEN = Path(__file__).with_name("reference_solves.json")
#: IPOPT stops at a relative optimality of 1e-6; the same NLP gives the same optimum well inside it
OBJECTIVE_REL_TOLERANCE = 1e-6
ANGLE_TOLERANCE_DEG = 1e-3
FORCE_TOLERANCE_BW = 1e-4
TIME_TOLERANCE_S = 1e-5
#: every 5th mesh node of the joint angles is kept
NODE_STRIDE = 5

CASES = {
    "sit_to_stand": lambda: solve_sit_to_stand(),
    "stoop": lambda: solve_stoop(),
    "sit_to_stand.lumbar-fusion": lambda: solve_sit_to_stand(condition=CONDITIONS["lumbar-fusion"]),
    "stoop.lumbar-fusion": lambda: solve_stoop(condition=CONDITIONS["lumbar-fusion"]),
    "sit_to_stand.hip-pain.cold": lambda: solve_sit_to_stand(condition=CONDITIONS["hip-pain"], warm_start=False),
    "stoop.knee-pain": lambda: solve_stoop(condition=CONDITIONS["knee-pain"]),
    "sit_to_stand.tilts": lambda: solve_sit_to_stand(pelvic_tilts=PelvicTilts(2.0, -15.0)),
    "sit_to_stand.friction": lambda: solve_sit_to_stand(chair_friction_coefficient=0.5),
    "sit_to_stand.expanded.cold": lambda: solve_sit_to_stand(PatientBody(1.62, 58.0, "female"), warm_start=False,
                                                             settings=SolverSettings(expand=True)),
}


def numbers(solution) -> dict:
    """The recorded numbers of one solve (deg, s, body weights)."""
    summary = solution.summary()
    return {
        "converged": solution.converged,
        "ipopt_status": solution.ipopt_status,
        "initial_guess": solution.guess_source,
        "iterations": solution.iterations,
        "objective": solution.objective,
        "phase_durations_s": [ph.duration_s for ph in solution.phases],
        "duration_s": summary["duration_s"],
        "lift_off_s": summary["lift_off_s"],
        "peak_hip_contact_force_bw": summary["peak_hip_contact_force_bw"],
        "peak_hip_flexion_deg": summary["peak_hip_flexion_deg"],
        "joint_angles_deg": {joint: [float(v) for v in angles[::NODE_STRIDE]]
                             for joint, angles in solution.joint_angles_deg.items()},
    }


@pytest.fixture(scope="module")
def golden():
    return json.loads(GOLDEN.read_text())


@pytest.mark.parametrize("case", list(CASES))
def test_the_reference_solve_is_unchanged(golden, case):
    old, new = golden[case], numbers(CASES[case]())
    assert new["converged"] and old["converged"]
    assert (new["ipopt_status"], new["initial_guess"], new["iterations"]) == (
        old["ipopt_status"], old["initial_guess"], old["iterations"])
    assert new["objective"] == pytest.approx(old["objective"], rel=OBJECTIVE_REL_TOLERANCE)
    assert new["phase_durations_s"] == pytest.approx(old["phase_durations_s"], abs=TIME_TOLERANCE_S)
    assert new["duration_s"] == pytest.approx(old["duration_s"], abs=TIME_TOLERANCE_S)
    if old["lift_off_s"] is None:
        assert new["lift_off_s"] is None
    else:
        assert new["lift_off_s"] == pytest.approx(old["lift_off_s"], abs=TIME_TOLERANCE_S)
    assert new["peak_hip_contact_force_bw"] == pytest.approx(old["peak_hip_contact_force_bw"], abs=FORCE_TOLERANCE_BW)
    assert new["peak_hip_flexion_deg"] == pytest.approx(old["peak_hip_flexion_deg"], abs=ANGLE_TOLERANCE_DEG)
    for joint, angles in old["joint_angles_deg"].items():
        np.testing.assert_allclose(new["joint_angles_deg"][joint], angles, atol=ANGLE_TOLERANCE_DEG, err_msg=joint)


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit("usage: PYTHONPATH=. python tests/engine/predictive/test_predict_reference_solves.py --write")
    recorded = {}
    for name, run in CASES.items():
        recorded[name] = numbers(run())
        print(name, recorded[name]["iterations"], recorded[name]["objective"], recorded[name]["initial_guess"],
              flush=True)
    GOLDEN.write_text(json.dumps(recorded, indent=1, sort_keys=True) + "\n")
