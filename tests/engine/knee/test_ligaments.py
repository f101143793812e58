"""Ligaments: eqs. 5.1-5.2 analytically, against OpenSim 4.6's Blankevoort1991Ligament, and the two sets."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from engine.knee import validation_statements as stated
from engine.knee.dm_model import load_dm_model
from engine.knee.ligaments import (
    CALIBRATED_SETS,
    LIGAMENT_SETS,
    TABLE_5_1,
    ligament_force_N,
    ligament_stiffness_N_per_m,
    load_ligaments,
    reference_length_m,
    strand_bundles,
)

GOLDEN = Path(__file__).parent / "data" / "blankevoort_golden.json"


@pytest.fixture(scope="module")
def dm():
    """The bundled DM knee (data/dm_knee.json), which the engine builds its ligament sets from."""
    return load_dm_model()


def test_force_law_analytic_values_and_continuity():
    k, l0, eps_l = 1000.0, 0.05, 0.03
    strain = np.array([-0.1, 0.0, 0.03, 0.06, 0.1])
    force = ligament_force_N(l0 * (1 + strain), l0, k)
    np.testing.assert_allclose(force, [0.0, 0.0, k * 0.03**2 / (4 * eps_l), k * eps_l, k * 0.07], atol=1e-12)
    # value and slope are continuous at both ends of the toe region
    for corner in (0.0, 2 * eps_l):
        lengths = l0 * (1 + corner + np.array([-1e-9, 1e-9]))
        f = ligament_force_N(lengths, l0, k)
        assert abs(f[1] - f[0]) < 1e-5  # a step would show as k x a jump in strain; 2e-9 k here
        slopes = ligament_stiffness_N_per_m(lengths, l0, k)
        assert abs(slopes[1] - slopes[0]) < 1e-3 * k / l0
    # the slope is the derivative
    lengths = l0 * (1 + np.linspace(-0.05, 0.2, 101))
    h = 1e-9
    fd = (ligament_force_N(lengths + h, l0, k) - ligament_force_N(lengths - h, l0, k)) / (2 * h)
    np.testing.assert_allclose(ligament_stiffness_N_per_m(lengths, l0, k), fd, rtol=1e-5, atol=1e-2)


def test_force_law_matches_opensim_blankevoort():
    """OpenSim 4.6, transition_strain 0.06 = 2 eps_L, damping 0: -0.05..0.2 strain, four ligaments."""
    golden = json.loads(GOLDEN.read_text())
    assert golden["transition_strain"] == pytest.approx(0.06) and golden["damping_coefficient"] == 0.0
    assert len(golden["cases"]) == 4
    for case in golden["cases"]:
        strain = np.array(case["strain"])
        ours = ligament_force_N(
            case["slack_length_m"] * (1 + strain), case["slack_length_m"], case["stiffness_N"]
        )
        np.testing.assert_allclose(ours, case["force_N"], rtol=1e-9, atol=1e-9)


def test_dm_set_is_the_149_strands(dm):
    lig = load_ligaments("dm", dm)
    assert len(lig) == 149
    by_name = {s.name: s for s in dm.ligaments}
    i = lig.names.index("PCLal3")
    assert lig.stiffness_N[i] == 570.0 and lig.slack_length_m[i] == by_name["PCLal3"].slack_length_m
    np.testing.assert_array_equal(lig.origin_m[i], by_name["PCLal3"].points[0].location_m)
    # ITB_r: its femur-to-tibia segment; the fixed rest of the path comes off the slack length
    i = lig.names.index("ITB_r")
    assert (lig.origin_body[i], lig.insertion_body[i]) == ("femur_r", "tibia_r")
    assert 0.3 < lig.slack_length_m[i] < by_name["ITB_r"].slack_length_m
    assert set(lig.origin_body) | set(lig.insertion_body) == {"femur_r", "tibia_r", "patella_r"}
    sides = Counter(zip(lig.bundle, lig.side))
    assert (
        sides[("aMCL", "medial")] == 10
        and sides[("lPL", "central")] == 10
        and sides[("aLCL", "lateral")] == 5
    )


def test_thesis_set_is_table_5_1_with_dm_attachments(dm):
    lig = load_ligaments("thesis", dm, slack="table")  # Table 5.1's printed slack lengths
    assert lig.names == tuple(TABLE_5_1) and len(lig) == 20
    for i, name in enumerate(lig.names):
        assert lig.stiffness_N[i] == TABLE_5_1[name][0]
        assert lig.slack_length_m[i] * 1000 == pytest.approx(TABLE_5_1[name][1])
    groups = strand_bundles(dm.ligaments)
    assert set(groups.values()) == set(TABLE_5_1) | {"ITB"}  # every bundle has DM strands
    members = [s for s in dm.ligaments if groups[s.name] == "pPCL"]
    i = lig.names.index("pPCL")
    np.testing.assert_allclose(lig.origin_m[i], np.mean([s.points[0].location_m for s in members], axis=0))
    sides = dict(zip(lig.names, lig.side))
    assert {n for n, s in sides.items() if s == "medial"} == {
        "aMCL",
        "iMCL",
        "pMCL",
        "CAPm",
        "pMPFL",
        "mMPFL",
        "dMPFL",
    }
    assert {n for n, s in sides.items() if s == "lateral"} == {
        "aLCL",
        "pLCL",
        "CAPl",
        "CAPa",
        "pLPFL",
        "mLPFL",
        "dLPFL",
    }
    # anatomy of the attachments (right knee, z lateral): MCL medial, LCL lateral, MPFL on the patella
    assert lig.origin_m[lig.names.index("aMCL"), 2] < 0 < lig.origin_m[lig.names.index("aLCL"), 2]
    assert lig.insertion_body[lig.names.index("dMPFL")] == "patella_r"
    assert lig.origin_body[lig.names.index("mPL")] == "patella_r"


def test_dm_reference_slack_keeps_each_bundles_dm_strain(dm):
    lig = load_ligaments("thesis", dm)  # the default since issue 22: slack="dm_reference"
    assert lig.name == "thesis" and load_ligaments("thesis", dm, slack="table").name == "thesis/table"
    groups = strand_bundles(dm.ligaments)
    for bundle in ("lPL", "aLCL", "CAPm"):
        i = lig.names.index(bundle)
        length = reference_length_m(
            dm, lig.origin_body[i], lig.origin_m[i], lig.insertion_body[i], lig.insertion_m[i]
        )
        strains = [
            reference_length_m(
                dm, s.points[0].body, s.points[0].location_m, s.points[-1].body, s.points[-1].location_m
            )
            / s.slack_length_m
            - 1
            for s in dm.ligaments
            if groups[s.name] == bundle
        ]
        assert length / lig.slack_length_m[i] - 1 == pytest.approx(np.mean(strains), abs=1e-12)
    assert lig.stiffness_N[lig.names.index("lPL")] == 58000.0


def test_slack_scale_and_unknown_set(dm):
    lig = load_ligaments("thesis", dm)
    scaled = lig.with_slack_scale(np.full(20, 1.1))
    np.testing.assert_allclose(scaled.slack_length_m, lig.slack_length_m * 1.1)
    np.testing.assert_array_equal(scaled.origin_m, lig.origin_m)
    with pytest.raises(ValueError):
        lig.with_slack_scale(-1.0)
    with pytest.raises(ValueError, match="unknown ligament set"):
        load_ligaments("acl", dm)
    forces = lig.forces_N(np.tile(lig.slack_length_m * 1.1, (4, 1)))
    assert forces.shape == (4, 20) and np.all(forces > 0)


def test_jw_calibrated_is_dm_with_its_shipped_slack_factors(dm):
    """``jw_calibrated``: DM's strands, each bundle's slack length times the factor eq. 5.10 fitted on JW's
    gait (the shipped file); nothing else changes. Every name of ``LIGAMENT_SETS`` loads."""
    shipped = json.loads(CALIBRATED_SETS["jw_calibrated"].read_text())
    nominal, calibrated = load_ligaments("dm", dm), load_ligaments("jw_calibrated", dm)
    assert shipped["base"] == "dm" and calibrated.name == "jw_calibrated"
    assert calibrated.names == nominal.names and calibrated.bundle == nominal.bundle
    np.testing.assert_array_equal(calibrated.stiffness_N, nominal.stiffness_N)
    np.testing.assert_array_equal(calibrated.origin_m, nominal.origin_m)
    factors = np.array([shipped["slack_factors"][b] for b in nominal.bundle])
    np.testing.assert_allclose(calibrated.slack_length_m, nominal.slack_length_m * factors, rtol=1e-15)
    assert np.any(factors != 1.0) and np.all(np.abs(factors - 1.0) <= 0.1)
    assert {load_ligaments(name, dm).name for name in LIGAMENT_SETS} == set(LIGAMENT_SETS)


def _side_stiffness(lig):
    """(Σk N/strain, Σk/l0 N/mm) of the tibiofemoral Table 5.1 ligaments on each side."""
    tibiofemoral = np.array([{a, b} == {"femur_r", "tibia_r"} for a, b in zip(lig.origin_body, lig.insertion_body)])
    listed = np.array([b in TABLE_5_1 for b in lig.bundle])
    out = {}
    for side in ("medial", "lateral"):
        m = tibiofemoral & listed & (np.array(lig.side) == side)
        out[side] = (float(lig.stiffness_N[m].sum()), float((lig.stiffness_N[m] / lig.slack_length_m[m]).sum() / 1e3))
    return out


def test_per_millimetre_the_lateral_ligaments_are_the_stiffer_on_dms_attachments(dm):
    """The measured property behind §5.7's reversed directions (docs/validation.md): the thesis
    explains them by "the medial ligaments being stiffer". In N per unit strain Table 5.1's medial
    bundles are (10,000 vs 7,350), but a component's shift changes lengths in millimetres, and per
    millimetre (Σ k / l0) the lateral bundles are the stiffer on DM's attachments with the
    re-referenced slack lengths (135.6 vs 127.3 N/mm; shorter lateral bundles), as DM's own strands
    are (120.6 vs 103.7 N/mm); only with Table 5.1's printed slack lengths is the medial side stiffer."""
    thesis, printed, strands = (_side_stiffness(load_ligaments("thesis", dm)),
                                _side_stiffness(load_ligaments("thesis", dm, slack="table")),
                                _side_stiffness(load_ligaments("dm", dm)))
    assert thesis["medial"][0] == 10000.0 and thesis["lateral"][0] == 7350.0
    assert thesis["lateral"][1] == pytest.approx(135.6, abs=0.1) and thesis["medial"][1] == pytest.approx(127.3, abs=0.1)
    assert strands["lateral"][1] > strands["medial"][1]
    assert printed["medial"][1] > printed["lateral"][1]
    # what the page and the PDF state (engine.knee.validation_statements), to the digit they print
    assert thesis["lateral"][1] == pytest.approx(stated.LATERAL_STIFFNESS_N_PER_MM, abs=0.5)
    assert thesis["medial"][1] == pytest.approx(stated.MEDIAL_STIFFNESS_N_PER_MM, abs=0.5)
