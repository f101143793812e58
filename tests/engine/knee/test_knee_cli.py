"""``arthroplan knee evaluate | sensitivity | optimise`` with a KneeLoads file: the JSON shapes of engine/knee/README.md.

Runs on the bundled DM knee (``load_dm_model()``: data/dm_knee.json), not on ../shared.
"""

import json

import pytest

from engine.cli import main
from engine.knee.synthetic_loads import synthetic_sit_to_stand

BAND_KEYS = {"I_LD", "I_LB", "alpha_VV_deg"}
DOFS = {"anterior", "superior", "lateral", "abduction", "internal", "flexion"}


@pytest.fixture(scope="module")
def loads_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("knee") / "loads.json"
    synthetic_sit_to_stand(n_frames=9).to_json(path)
    return path


def test_evaluate_json(loads_file, tmp_path):
    out = tmp_path / "ev.json"
    assert main(["knee", "evaluate", "--loads", str(loads_file), "--placement", "femoral.anterior=1,tibial.abduction=-2",
                 "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["converged"] is True and data["co_simulation_iterations"] is None
    assert data["placement"]["femoral"]["anterior"] == 1.0 and data["placement"]["tibial"]["abduction"] == -2.0
    assert len(data["frames"]) == 9
    frame = data["frames"][0]
    for key in ("time_s", "knee_flexion_deg", "I_LD", "I_LB", "alpha_VV_deg", "medial_force_N", "lateral_force_N",
                "patellofemoral_force_N", "secondary"):
        assert key in frame
    assert {"knee_add_deg", "knee_rot_deg", "knee_tx_mm", "knee_ty_mm", "knee_tz_mm"} <= set(frame["secondary"])
    assert set(data["bands"]) == {"low", "mid", "high"} and set(data["bands"]["low"]) == BAND_KEYS


def test_sensitivity_json(loads_file, tmp_path):
    out = tmp_path / "sens.json"
    status = main(["knee", "sensitivity", "--loads", str(loads_file), "--json", str(out)])
    data = json.loads(out.read_text())
    # issue 22: a perturbation that leaves an index undefined (on this 9-frame synthetic rise five of
    # them slacken one side's Table 5.1 ligaments in a frame: I_LB undefined) is not "converged"
    assert status == (0 if data["converged"] else 1)
    assert data["baseline"]["converged"] is True
    assert set(data["baseline"]["bands"]) == {"low", "mid", "high"}
    assert len(data["effects"]) == 24 * 3
    steps = {(e["component"], e["dof"], e["step"]) for e in data["effects"]}
    assert len(steps) == 24 and {d for _, d, _ in steps} == DOFS
    assert {s for _, d, s in steps if d == "anterior"} == {1.0, -1.0}
    assert {s for _, d, s in steps if d == "internal"} == {3.0, -3.0}
    assert all({"band", "d_I_LD", "d_I_LB", "d_alpha_VV_deg"} <= set(e) for e in data["effects"])


def test_optimise_json(loads_file, tmp_path):
    out = tmp_path / "opt.json"
    status = main(["knee", "optimise", "--loads", str(loads_file), "--preset", "4", "--max-iterations", "2",
                   "--json", str(out)])
    data = json.loads(out.read_text())
    assert status == (0 if data["converged"] else 1)
    assert set(data["displacement"]) == {"femoral", "tibial"} and set(data["displacement"]["femoral"]) == DOFS
    assert all(abs(v) <= 2.0 + 1e-9 for d in data["displacement"].values() for k, v in d.items()
               if k in ("anterior", "superior", "lateral"))
    assert data["cost_after"] <= data["cost_before"]
    for key in ("bands_before", "bands_after", "evaluations", "solve_time_s"):
        assert key in data
    assert data["weights"] == [4.0, 4.0, 1.0]


@pytest.mark.parametrize("argv", [
    ["--placement", "femoral.up=1"],
    ["--placement", "femoral.anterior=x"],
    ["--loads", "/nonexistent/loads.json"],
])
def test_invalid_input_exits_2(loads_file, tmp_path, argv):
    args = ["knee", "evaluate", "--json", str(tmp_path / "x.json")]
    if "--loads" not in argv:
        args += ["--loads", str(loads_file)]
    assert main(args + argv) == 2


def test_co_simulated_optimise_refuses_a_start_other_than_the_reference(tmp_path):
    """The re-co-simulated optimisation starts from the reference placement: another --placement is a usage
    error (exit 2), found after the co-simulation (``Placement.is_reference`` is a property; calling it
    raised TypeError before)."""
    argv = ["knee", "optimise", "--height", "1.68", "--mass", "66.7", "--age", "88", "--preset", "1",
            "--placement", "femoral.anterior=1", "--max-iterations", "1", "--json", str(tmp_path / "opt.json")]
    assert main(argv) == 2
