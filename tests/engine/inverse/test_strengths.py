"""Muscle strengths read from the subject's OpenSim model and mapped onto the engine's muscles."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from engine.inverse import HipForcesSettings, hip_forces
from engine.inverse.osim import osim_xml_text, read_osim
from engine.inverse.strengths import GAIT2392_UNITS, model_strengths, read_max_isometric_forces
from engine.muscles import HIP_MUSCLES, MUSCLE_NAMES, leg

SHARED_MODELS = Path(__file__).resolve().parents[3].parent / "shared" / "data" / "opensim-models"
RAJAGOPAL = SHARED_MODELS / "Rajagopal" / "RajagopalLaiUhlrich2023.osim"


@pytest.fixture(scope="module")
def gait2392_forces(gait_dir):
    return read_max_isometric_forces(gait_dir / "subject01_simbody.osim")


def test_rajagopal_model_gives_back_the_engines_own_strengths():
    """The engine's unit table was lumped from this model: reading it must reproduce it."""
    if not RAJAGOPAL.is_file():
        pytest.fail(f"golden data missing: Rajagopal model not found at {RAJAGOPAL}")
    forces = read_max_isometric_forces(RAJAGOPAL)
    for side in ("r", "l"):
        strengths = model_strengths(forces, side)
        assert strengths is not None and strengths.family == "rajagopal"
        np.testing.assert_allclose(strengths.hip_N, [u.max_isometric_force_N for u in HIP_MUSCLES], rtol=1e-6)
        np.testing.assert_allclose(
            strengths.leg_N, [m.max_isometric_force_N for m in leg.leg_muscles()], rtol=1e-6
        )


def test_gait2392_bundles_are_summed_and_no_hip_muscle_is_dropped(gait2392_forces):
    strengths = model_strengths(gait2392_forces, "r")
    assert strengths is not None and strengths.family == "gait2392"
    f = dict(zip(MUSCLE_NAMES, strengths.hip_N))
    assert f["glmax"] == pytest.approx(sum(gait2392_forces[f"glut_max{k}_r"] for k in (1, 2, 3)))
    assert f["addlong"] == pytest.approx(
        gait2392_forces["add_long_r"] + gait2392_forces["add_brev_r"] + gait2392_forces["pect_r"]
    )
    assert f["psoas"] == pytest.approx(gait2392_forces["psoas_r"])
    mapped = {f"{n}_r" for names in GAIT2392_UNITS.values() for n in names}
    # every right-leg muscle of the model is mapped (only the trunk muscles are not)
    assert {n for n in gait2392_forces if n.endswith("_r")} - mapped == {"ercspn_r", "intobl_r", "extobl_r"}
    assert len(mapped) == len({n for names in GAIT2392_UNITS.values() for n in names})  # no muscle twice


def test_a_model_without_muscles_falls_back_to_generic_strengths(gait_dir, tmp_path):
    bare = tmp_path / "no_muscles.osim"
    bare.write_text(osim_xml_text(read_osim(gait_dir / "subject01_simbody.osim")))
    assert read_max_isometric_forces(bare) == {} and model_strengths({}, "r") is None
    result = hip_forces(gait_dir / "subject01_walk1_ik.mot", model_osim=bare)
    assert result.muscle_strengths == "generic"
    assert any("generic strengths used" in note for note in result.notes)


def test_unknown_strength_options_are_refused():
    with pytest.raises(ValueError, match="muscle_strengths must be one of"):
        HipForcesSettings(muscle_strengths="gait2392")
    with pytest.raises(ValueError, match="normaliser must be one of"):
        HipForcesSettings(normaliser="pcsa")


def test_the_recorded_unit_set_takes_each_glmax_bundle_on_its_own(gait2392_forces):
    """``RECORDED_UNIT_SET`` (glmax as its three bundles): Rajagopal's glmax1/2/3 and gait2392's
    glut_max1/2/3 each to its own unit; the other units as in the thesis set."""
    from engine.muscles import RECORDED_UNIT_SET, hip_units, unit_names

    names = unit_names(RECORDED_UNIT_SET)
    g = model_strengths(gait2392_forces, "r", RECORDED_UNIT_SET)
    assert g is not None and g.family == "gait2392" and len(g.hip_N) == len(names) == 23
    f = dict(zip(names, g.hip_N))
    for k in (1, 2, 3):
        assert f[f"glmax{k}"] == pytest.approx(gait2392_forces[f"glut_max{k}_r"])
    thesis = dict(zip(MUSCLE_NAMES, model_strengths(gait2392_forces, "r").hip_N))
    assert all(f[n] == thesis[n] for n in names if n in thesis)
    if RAJAGOPAL.is_file():
        r = model_strengths(read_max_isometric_forces(RAJAGOPAL), "l", RECORDED_UNIT_SET)
        assert r is not None and r.family == "rajagopal"
        np.testing.assert_allclose(r.hip_N, [u.max_isometric_force_N for u in hip_units(RECORDED_UNIT_SET)], rtol=1e-6)
