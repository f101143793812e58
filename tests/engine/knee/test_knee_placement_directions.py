"""The directions that thesis §5.7 states for each placement DoF, as property tests.

Every statement of §5.7.1 (femoral component) and §5.7.2 (tibial component) about the sign of an
effect, or about an effect being insignificant, is one case below. The effect of a DoF is the
centred slope of its band means, e = (Δ(+step) − Δ(−step)) / 2, per band (low < 30°, mid 30–60°,
high > 60°), with the sensitivity study's steps (1 mm, 3°). "+" / "−": e has that sign and is not
"little"; "little": |e| <= LITTLE × the largest |e| of that index and band over the 12 DoFs (the
thesis's "insignificant" read against the other DoFs of its Fig. 5.19). LITTLE is fixed here, not
fitted to the results.

Load cases (DM implant): ``cosim`` — the co-simulated sit-to-stand of a JW-like patient (1.68 m,
66.7 kg, 88 years; ``cosimulation.co_simulate``, with the frontal-plane load of the default stance,
``frontal``, and the loop's flexion balance), ``dm`` ligaments; ``cosim-thesis`` — the same with
Table 5.1's ligament set (slack lengths re-referenced to DM's strains), co-simulated and evaluated
with it; ``synthetic`` — the documented synthetic rise (``synthetic_loads``, with a knee adduction
moment), ``dm`` ligaments. Effects are over the movement's frames (seat-off to the end of the rise). Claims the model does not reproduce are xfail(strict=True) per case with the
measured values and the reason.
Runs on the bundled DM knee (``load_dm_model()``: data/dm_knee.json), not on ../shared.
"""

import numpy as np
import pytest

from engine.knee.dm_model import load_dm_model
from engine.knee.evaluate import KneeCase
from engine.knee.implant import default_implant
from engine.knee.indices import BANDS
from engine.knee.ligaments import load_ligaments
from engine.knee.placement import COMPONENTS, DOFS
from engine.knee.sensitivity import effect_table, perturbations, sensitivity
from engine.knee.synthetic_loads import synthetic_sit_to_stand

LITTLE = 0.25
INDEX = {"I_LD": 0, "I_LB": 1, "alpha_VV": 2}
ALL = ("low", "mid", "high")
CASES = ("cosim", "cosim-thesis", "synthetic")

#: (id, component, dof, index, bands, expected) — the statement of §5.7 it encodes in the comment
CLAIMS = [
    # 5.7.1 "altering the translational placement of the FC has an insignificant effect on the varus/valgus angle"
    ("F-ant-VV", "femoral", "anterior", "alpha_VV", ALL, "little"),
    ("F-sup-VV", "femoral", "superior", "alpha_VV", ALL, "little"),
    ("F-lat-VV", "femoral", "lateral", "alpha_VV", ALL, "little"),
    # "no significant changes in the outcomes were observed for medial-lateral translations"
    ("F-lat-LD", "femoral", "lateral", "I_LD", ALL, "little"),
    ("F-lat-LB", "femoral", "lateral", "I_LB", ALL, "little"),
    # "A-P translation of the FC does not produce a significant impact ... when the knee is completely extended"
    ("F-ant-LD-low", "femoral", "anterior", "I_LD", ("low",), "little"),
    ("F-ant-LB-low", "femoral", "anterior", "I_LB", ("low",), "little"),
    # "in mid and high knee flexion, anterior translation of the FC decreases the values of I_LD and I_LB"
    ("F-ant-LD-midhigh", "femoral", "anterior", "I_LD", ("mid", "high"), "-"),
    ("F-ant-LB-midhigh", "femoral", "anterior", "I_LB", ("mid", "high"), "-"),
    # S-I: "opposite" pattern: significant in low flexion (superior: decrease, medial loses more), insignificant in high
    ("F-sup-LD-low", "femoral", "superior", "I_LD", ("low",), "-"),
    ("F-sup-LB-low", "femoral", "superior", "I_LB", ("low",), "-"),
    ("F-sup-LD-high", "femoral", "superior", "I_LD", ("high",), "little"),
    ("F-sup-LB-high", "femoral", "superior", "I_LB", ("high",), "little"),
    # abduction: "the medial side becomes looser while the lateral side becomes stiffer" (low and mid) ...
    ("F-abd-LB-lowmid", "femoral", "abduction", "I_LB", ("low", "mid"), "-"),
    # ... "the effect on ligament laxity in higher knee flexions is insignificant"
    ("F-abd-LB-high", "femoral", "abduction", "I_LB", ("high",), "little"),
    # "Rotating the FC about the x-axis (abduction) results in increased varus"
    ("F-abd-VV", "femoral", "abduction", "alpha_VV", ALL, "+"),
    # "a lower value of I_LD in low knee flexions ... and a higher value of I_LD in high knee flexions"
    ("F-abd-LD-low", "femoral", "abduction", "I_LD", ("low",), "-"),
    ("F-abd-LD-high", "femoral", "abduction", "I_LD", ("high",), "+"),
    # internal rotation: high flexion "medial side stiffer and the lateral side looser (higher I_LB)"
    ("F-int-LB-high", "femoral", "internal", "I_LB", ("high",), "+"),
    # "the effect on ligament laxity in lower knee flexions is not significant"
    ("F-int-LB-low", "femoral", "internal", "I_LB", ("low",), "little"),
    # "I-E rotation does not produce a substantial change in the varus-valgus angle"
    ("F-int-VV", "femoral", "internal", "alpha_VV", ALL, "little"),
    # "for high knee flexion angles ... the values of I_LD are higher"
    ("F-int-LD-high", "femoral", "internal", "I_LD", ("high",), "+"),
    # 5.7.2 "varying the TC placement in the A-P and L-M directions has an insignificant effect on the outcomes"
    ("T-ant-LD", "tibial", "anterior", "I_LD", ALL, "little"),
    ("T-ant-LB", "tibial", "anterior", "I_LB", ALL, "little"),
    ("T-lat-LD", "tibial", "lateral", "I_LD", ALL, "little"),
    ("T-lat-LB", "tibial", "lateral", "I_LB", ALL, "little"),
    # "none of the translational displacements of TC have a significant impact on the varus-valgus alignment"
    ("T-ant-VV", "tibial", "anterior", "alpha_VV", ALL, "little"),
    ("T-sup-VV", "tibial", "superior", "alpha_VV", ALL, "little"),
    ("T-lat-VV", "tibial", "lateral", "alpha_VV", ALL, "little"),
    # "When the TC is translated superiorly ... an increase in both I_LD and I_LB"
    ("T-sup-LD", "tibial", "superior", "I_LD", ALL, "+"),
    ("T-sup-LB", "tibial", "superior", "I_LB", ALL, "+"),
    # abduction: "the lateral side to become looser and the medial side to become stiffer" (full range)
    ("T-abd-LB", "tibial", "abduction", "I_LB", ALL, "+"),
    # "Rotating the TC about the x-axis (abduction) increases valgus" (low and mid flexion)
    ("T-abd-VV-lowmid", "tibial", "abduction", "alpha_VV", ("low", "mid"), "-"),
    # "we can observe higher medial load after abduction rotation of the TC"
    ("T-abd-LD", "tibial", "abduction", "I_LD", ALL, "+"),
    # internal rotation: "no significant change in the ligament balance"
    ("T-int-LB", "tibial", "internal", "I_LB", ALL, "little"),
    # "internal rotation of the TC leads to an increase in the valgus alignment ... at mid and high knee flexions"
    ("T-int-VV-midhigh", "tibial", "internal", "alpha_VV", ("mid", "high"), "-"),
    # "... evident from the decrease in I_LD for mid and high knee flexions"
    ("T-int-LD-midhigh", "tibial", "internal", "I_LD", ("mid", "high"), "-"),
    # "The sole significant impact of F-E rotation of TC is ... the ligament balance during mid-to-high
    # flexion. An increase in TC rotation in flexion causes greater looseness on the medial side"
    ("T-flex-LB-midhigh", "tibial", "flexion", "I_LB", ("mid", "high"), "-"),
    ("T-flex-LD", "tibial", "flexion", "I_LD", ALL, "little"),
    ("T-flex-VV", "tibial", "flexion", "alpha_VV", ALL, "little"),
]

#: claims the model does not reproduce (measured on each load case, issue 22: the movement's frames,
#: I_LB over Table 5.1's ligaments; see docs/validation.md "§5.7's stated directions")
DISAGREEMENTS: dict[str, dict[str, str]] = {
    'cosim': {
        'F-lat-LD': 'high: e=+0.065 (little <= 0.062); not explained by a property measured here',
        'F-ant-LD-midhigh': "mid: e=+0.023 (little <= 0.074); high: e=+0.078 (little <= 0.062); the thesis's reason is 'the medial ligaments being stiffer': per millimetre the lateral ones are the stiffer on DM's attachments (test_ligaments.py::test_per_millimetre_the_lateral_ligaments_are_the_stiffer_on_dms_attachments)",
        'F-ant-LB-midhigh': "mid: e=+0.018 (little <= 0.828); high: e=-0.004 (little <= 0.497); the thesis's reason is 'the medial ligaments being stiffer': per millimetre the lateral ones are the stiffer on DM's attachments (test_ligaments.py::test_per_millimetre_the_lateral_ligaments_are_the_stiffer_on_dms_attachments)",
        'F-sup-LD-low': "low: e=+0.200 (little <= 0.173); the thesis's reason is 'the medial ligaments being stiffer': per millimetre the lateral ones are the stiffer on DM's attachments (test_ligaments.py::test_per_millimetre_the_lateral_ligaments_are_the_stiffer_on_dms_attachments)",
        'F-sup-LB-low': "low: e=-0.494 (little <= 0.761); the thesis's reason is 'the medial ligaments being stiffer': per millimetre the lateral ones are the stiffer on DM's attachments (test_ligaments.py::test_per_millimetre_the_lateral_ligaments_are_the_stiffer_on_dms_attachments); sign as stated but below the a-priori 'not little' bar",
        'F-int-LB-low': "low: e=+1.487 (little <= 0.761); each condyle is one sphere (distal and posterior surfaces alike): the rotation moves the whole sphere, so it acts at every flexion angle, not only where Fig. 5.14's distal or posterior planes touch (test_knee_indices_placement.py::test_a_femoral_rotation_moves_each_condyle_sphere_as_a_whole)",
        'F-int-VV': "mid: e=+0.725 (little <= 0.357); high: e=+2.164 (little <= 0.541); eq. 5.15 taken literally picks up the femur's axial rotation relative to the tibia in flexion",
        'T-sup-LD': "low: e=-0.196 (little <= 0.173); mid: e=-0.001 (little <= 0.074); high: e=-0.030 (little <= 0.062); the thesis's reason is 'the medial ligaments being stiffer': per millimetre the lateral ones are the stiffer on DM's attachments (test_ligaments.py::test_per_millimetre_the_lateral_ligaments_are_the_stiffer_on_dms_attachments)",
        'T-sup-LB': "low: e=+0.488 (little <= 0.761); mid: e=+0.114 (little <= 0.828); high: e=+0.021 (little <= 0.497); the thesis's reason is 'the medial ligaments being stiffer': per millimetre the lateral ones are the stiffer on DM's attachments (test_ligaments.py::test_per_millimetre_the_lateral_ligaments_are_the_stiffer_on_dms_attachments); sign as stated but below the a-priori 'not little' bar",
        'T-int-LB': 'low: e=-0.824 (little <= 0.761); mid: e=-0.830 (little <= 0.828); not explained by a property measured here',
        'T-int-LD-midhigh': "mid: e=-0.055 (little <= 0.074); sign as stated but below the a-priori 'not little' bar",
        'T-flex-LB-midhigh': 'mid: e=+0.187 (little <= 0.828); high: e=+0.074 (little <= 0.497); not explained by a property measured here',
        'T-flex-LD': 'high: e=+0.070 (little <= 0.062); not explained by a property measured here',
        'T-flex-VV': "mid: e=-0.928 (little <= 0.357); high: e=-0.782 (little <= 0.541); eq. 5.15 taken literally picks up the femur's axial rotation relative to the tibia in flexion",
    },
    'cosim-thesis': {
        'F-lat-LD': 'mid: e=+0.053 (little <= 0.048); not explained by a property measured here',
        'F-lat-LB': "mid: e=+nan (little <= nan); high: e=+0.493 (little <= nan); I_LB undefined in mid flexion: Table 5.1's collaterals on DM's attachments are all slack from 28 to 83 deg (measured, docs/validation.md); I_LB undefined in high flexion at the steps of 7 of the 12 DoFs (femoral anterior, femoral abduction, femoral internal, tibial superior, tibial abduction, tibial internal, tibial flexion), so no 'little' bar: of the movement's high-flexion frames only the two nearest seat-off (96.8, 94.3 deg) have both sides' Table 5.1 collaterals taut, and those steps slacken one side there too (measured, docs/validation.md)",
        'F-ant-LD-midhigh': "mid: e=+0.004 (little <= 0.048); high: e=+0.066 (little <= 0.083); the thesis's reason is 'the medial ligaments being stiffer': per millimetre the lateral ones are the stiffer on DM's attachments (test_ligaments.py::test_per_millimetre_the_lateral_ligaments_are_the_stiffer_on_dms_attachments)",
        'F-ant-LB-midhigh': "mid: e=+nan (little <= nan); high: e=+nan (little <= nan); I_LB undefined in mid flexion: Table 5.1's collaterals on DM's attachments are all slack from 28 to 83 deg (measured, docs/validation.md); the thesis's reason is 'the medial ligaments being stiffer': per millimetre the lateral ones are the stiffer on DM's attachments (test_ligaments.py::test_per_millimetre_the_lateral_ligaments_are_the_stiffer_on_dms_attachments); I_LB undefined in high flexion at the steps of 7 of the 12 DoFs (femoral anterior, femoral abduction, femoral internal, tibial superior, tibial abduction, tibial internal, tibial flexion), so no 'little' bar: of the movement's high-flexion frames only the two nearest seat-off (96.8, 94.3 deg) have both sides' Table 5.1 collaterals taut, and those steps slacken one side there too (measured, docs/validation.md)",
        'F-sup-LD-low': "low: e=+0.271 (little <= 0.213); the thesis's reason is 'the medial ligaments being stiffer': per millimetre the lateral ones are the stiffer on DM's attachments (test_ligaments.py::test_per_millimetre_the_lateral_ligaments_are_the_stiffer_on_dms_attachments)",
        'F-sup-LB-high': "high: e=-0.809 (little <= nan); I_LB undefined in high flexion at the steps of 7 of the 12 DoFs (femoral anterior, femoral abduction, femoral internal, tibial superior, tibial abduction, tibial internal, tibial flexion), so no 'little' bar: of the movement's high-flexion frames only the two nearest seat-off (96.8, 94.3 deg) have both sides' Table 5.1 collaterals taut, and those steps slacken one side there too (measured, docs/validation.md)",
        'F-abd-LB-lowmid': "mid: e=+nan (little <= nan); I_LB undefined in mid flexion: Table 5.1's collaterals on DM's attachments are all slack from 28 to 83 deg (measured, docs/validation.md)",
        'F-abd-LB-high': "high: e=+nan (little <= nan); each condyle is one sphere (distal and posterior surfaces alike): the rotation moves the whole sphere, so it acts at every flexion angle, not only where Fig. 5.14's distal or posterior planes touch (test_knee_indices_placement.py::test_a_femoral_rotation_moves_each_condyle_sphere_as_a_whole); I_LB undefined in high flexion at the steps of 7 of the 12 DoFs (femoral anterior, femoral abduction, femoral internal, tibial superior, tibial abduction, tibial internal, tibial flexion), so no 'little' bar: of the movement's high-flexion frames only the two nearest seat-off (96.8, 94.3 deg) have both sides' Table 5.1 collaterals taut, and those steps slacken one side there too (measured, docs/validation.md)",
        'F-int-LB-high': "high: e=+nan (little <= nan); I_LB undefined in high flexion at the steps of 7 of the 12 DoFs (femoral anterior, femoral abduction, femoral internal, tibial superior, tibial abduction, tibial internal, tibial flexion), so no 'little' bar: of the movement's high-flexion frames only the two nearest seat-off (96.8, 94.3 deg) have both sides' Table 5.1 collaterals taut, and those steps slacken one side there too (measured, docs/validation.md)",
        'F-int-LB-low': "low: e=+0.953 (little <= 0.687); each condyle is one sphere (distal and posterior surfaces alike): the rotation moves the whole sphere, so it acts at every flexion angle, not only where Fig. 5.14's distal or posterior planes touch (test_knee_indices_placement.py::test_a_femoral_rotation_moves_each_condyle_sphere_as_a_whole)",
        'F-int-VV': "mid: e=+2.089 (little <= 0.522); high: e=+2.844 (little <= 0.711); eq. 5.15 taken literally picks up the femur's axial rotation relative to the tibia in flexion",
        'T-ant-LB': "mid: e=+nan (little <= nan); high: e=-0.627 (little <= nan); I_LB undefined in mid flexion: Table 5.1's collaterals on DM's attachments are all slack from 28 to 83 deg (measured, docs/validation.md); I_LB undefined in high flexion at the steps of 7 of the 12 DoFs (femoral anterior, femoral abduction, femoral internal, tibial superior, tibial abduction, tibial internal, tibial flexion), so no 'little' bar: of the movement's high-flexion frames only the two nearest seat-off (96.8, 94.3 deg) have both sides' Table 5.1 collaterals taut, and those steps slacken one side there too (measured, docs/validation.md)",
        'T-lat-LB': "mid: e=+nan (little <= nan); high: e=-0.357 (little <= nan); I_LB undefined in mid flexion: Table 5.1's collaterals on DM's attachments are all slack from 28 to 83 deg (measured, docs/validation.md); I_LB undefined in high flexion at the steps of 7 of the 12 DoFs (femoral anterior, femoral abduction, femoral internal, tibial superior, tibial abduction, tibial internal, tibial flexion), so no 'little' bar: of the movement's high-flexion frames only the two nearest seat-off (96.8, 94.3 deg) have both sides' Table 5.1 collaterals taut, and those steps slacken one side there too (measured, docs/validation.md)",
        'T-sup-LD': "low: e=-0.266 (little <= 0.213); mid: e=+0.026 (little <= 0.048); high: e=+0.007 (little <= 0.083); the thesis's reason is 'the medial ligaments being stiffer': per millimetre the lateral ones are the stiffer on DM's attachments (test_ligaments.py::test_per_millimetre_the_lateral_ligaments_are_the_stiffer_on_dms_attachments)",
        'T-sup-LB': "mid: e=+nan (little <= nan); high: e=+nan (little <= nan); I_LB undefined in mid flexion: Table 5.1's collaterals on DM's attachments are all slack from 28 to 83 deg (measured, docs/validation.md); the thesis's reason is 'the medial ligaments being stiffer': per millimetre the lateral ones are the stiffer on DM's attachments (test_ligaments.py::test_per_millimetre_the_lateral_ligaments_are_the_stiffer_on_dms_attachments); I_LB undefined in high flexion at the steps of 7 of the 12 DoFs (femoral anterior, femoral abduction, femoral internal, tibial superior, tibial abduction, tibial internal, tibial flexion), so no 'little' bar: of the movement's high-flexion frames only the two nearest seat-off (96.8, 94.3 deg) have both sides' Table 5.1 collaterals taut, and those steps slacken one side there too (measured, docs/validation.md)",
        'T-abd-LB': "mid: e=+nan (little <= nan); high: e=+nan (little <= nan); I_LB undefined in mid flexion: Table 5.1's collaterals on DM's attachments are all slack from 28 to 83 deg (measured, docs/validation.md); I_LB undefined in high flexion at the steps of 7 of the 12 DoFs (femoral anterior, femoral abduction, femoral internal, tibial superior, tibial abduction, tibial internal, tibial flexion), so no 'little' bar: of the movement's high-flexion frames only the two nearest seat-off (96.8, 94.3 deg) have both sides' Table 5.1 collaterals taut, and those steps slacken one side there too (measured, docs/validation.md)",
        'T-abd-LD': "high: e=+0.081 (little <= 0.083); sign as stated but below the a-priori 'not little' bar",
        'T-int-LB': "low: e=-0.711 (little <= 0.687); mid: e=+nan (little <= nan); high: e=+nan (little <= nan); I_LB undefined in mid flexion: Table 5.1's collaterals on DM's attachments are all slack from 28 to 83 deg (measured, docs/validation.md); I_LB undefined in high flexion at the steps of 7 of the 12 DoFs (femoral anterior, femoral abduction, femoral internal, tibial superior, tibial abduction, tibial internal, tibial flexion), so no 'little' bar: of the movement's high-flexion frames only the two nearest seat-off (96.8, 94.3 deg) have both sides' Table 5.1 collaterals taut, and those steps slacken one side there too (measured, docs/validation.md); low: just above the bar, not explained by a property measured here (as with dm)",
        'T-int-LD-midhigh': "mid: e=-0.013 (little <= 0.048); high: e=-0.043 (little <= 0.083); sign as stated but below the a-priori 'not little' bar",
        'T-flex-LB-midhigh': "mid: e=+nan (little <= nan); high: e=+nan (little <= nan); I_LB undefined in mid flexion: Table 5.1's collaterals on DM's attachments are all slack from 28 to 83 deg (measured, docs/validation.md); I_LB undefined in high flexion at the steps of 7 of the 12 DoFs (femoral anterior, femoral abduction, femoral internal, tibial superior, tibial abduction, tibial internal, tibial flexion), so no 'little' bar: of the movement's high-flexion frames only the two nearest seat-off (96.8, 94.3 deg) have both sides' Table 5.1 collaterals taut, and those steps slacken one side there too (measured, docs/validation.md)",
        'T-flex-VV': "mid: e=-0.777 (little <= 0.522); eq. 5.15 taken literally picks up the femur's axial rotation relative to the tibia in flexion",
    },
    'synthetic': {
        'F-sup-VV': "mid: e=+0.332 (little <= 0.322); eq. 5.15 taken literally picks up the femur's axial rotation relative to the tibia in flexion",
        'F-lat-LD': 'high: e=+0.070 (little <= 0.064); not explained by a property measured here',
        'F-ant-LD-midhigh': "mid: e=+0.019 (little <= 0.067); high: e=+0.080 (little <= 0.064); the thesis's reason is 'the medial ligaments being stiffer': per millimetre the lateral ones are the stiffer on DM's attachments (test_ligaments.py::test_per_millimetre_the_lateral_ligaments_are_the_stiffer_on_dms_attachments)",
        'F-ant-LB-midhigh': "mid: e=+0.469 (little <= 0.358); high: e=+0.142 (little <= 0.497); the thesis's reason is 'the medial ligaments being stiffer': per millimetre the lateral ones are the stiffer on DM's attachments (test_ligaments.py::test_per_millimetre_the_lateral_ligaments_are_the_stiffer_on_dms_attachments)",
        'F-sup-LD-low': "low: e=+0.247 (little <= 0.237); the thesis's reason is 'the medial ligaments being stiffer': per millimetre the lateral ones are the stiffer on DM's attachments (test_ligaments.py::test_per_millimetre_the_lateral_ligaments_are_the_stiffer_on_dms_attachments)",
        'F-sup-LB-low': "low: e=-0.040 (little <= 0.645); the thesis's reason is 'the medial ligaments being stiffer': per millimetre the lateral ones are the stiffer on DM's attachments (test_ligaments.py::test_per_millimetre_the_lateral_ligaments_are_the_stiffer_on_dms_attachments); sign as stated but below the a-priori 'not little' bar",
        'F-int-LB-low': "low: e=+0.864 (little <= 0.645); each condyle is one sphere (distal and posterior surfaces alike): the rotation moves the whole sphere, so it acts at every flexion angle, not only where Fig. 5.14's distal or posterior planes touch (test_knee_indices_placement.py::test_a_femoral_rotation_moves_each_condyle_sphere_as_a_whole)",
        'F-int-VV': "mid: e=+0.686 (little <= 0.322); high: e=+2.350 (little <= 0.587); eq. 5.15 taken literally picks up the femur's axial rotation relative to the tibia in flexion",
        'T-sup-VV': "mid: e=-0.379 (little <= 0.322); eq. 5.15 taken literally picks up the femur's axial rotation relative to the tibia in flexion",
        'T-sup-LD': "low: e=-0.253 (little <= 0.237); mid: e=-0.004 (little <= 0.067); high: e=-0.057 (little <= 0.064); the thesis's reason is 'the medial ligaments being stiffer': per millimetre the lateral ones are the stiffer on DM's attachments (test_ligaments.py::test_per_millimetre_the_lateral_ligaments_are_the_stiffer_on_dms_attachments)",
        'T-sup-LB': "low: e=+0.104 (little <= 0.645); mid: e=-0.401 (little <= 0.358); high: e=-0.118 (little <= 0.497); the thesis's reason is 'the medial ligaments being stiffer': per millimetre the lateral ones are the stiffer on DM's attachments (test_ligaments.py::test_per_millimetre_the_lateral_ligaments_are_the_stiffer_on_dms_attachments)",
        'T-abd-LB': "mid: e=+nan (little <= 0.358); I_LB undefined in mid flexion: Table 5.1's collaterals on DM's attachments are all slack from 28 to 83 deg (measured, docs/validation.md)",
        'T-int-LB': 'mid: e=-0.893 (little <= 0.358); not explained by a property measured here',
        'T-int-LD-midhigh': "mid: e=-0.051 (little <= 0.067); sign as stated but below the a-priori 'not little' bar",
        'T-flex-LB-midhigh': 'mid: e=+0.631 (little <= 0.358); high: e=+0.307 (little <= 0.497); not explained by a property measured here',
        'T-flex-LD': 'high: e=+0.109 (little <= 0.064); not explained by a property measured here',
        'T-flex-VV': "mid: e=-0.571 (little <= 0.322); eq. 5.15 taken literally picks up the femur's axial rotation relative to the tibia in flexion",
    },
}


def _ligaments(name: str, dm):
    return load_ligaments("thesis" if name == "cosim-thesis" else "dm", dm=dm)


def _load_case(name: str, dm):
    if name == "synthetic":
        return synthetic_sit_to_stand(n_frames=31)
    from engine.knee.cosimulation import co_simulate
    from engine.predictive import PatientBody

    result = co_simulate(PatientBody(1.68, 66.7), age_years=88.0, ligaments=_ligaments(name, dm), dm=dm,
                         max_iterations=30)
    # dm: converged; Table 5.1's set: converged in 6 passes (measured 2026-12-25; 14-17 passes, depending on the
    # BLAS threads, before the 12-DoF solve kept secant-predicted frames near their neighbour: seated frames
    # and the first frame of the movement, 96.8 deg, had the patella on a second equilibrium 20 mm posterior)
    assert result.status in ("converged", "frames-not-converged"), result.status
    return result.loads


@pytest.fixture(scope="module", params=CASES)
def slopes(request):
    dm = load_dm_model()
    loads = _load_case(request.param, dm)
    case = KneeCase(loads, default_implant(), _ligaments(request.param, dm), dm)
    result = sensitivity(case)
    # every 12-DoF solve of the movement converged; some perturbations leave I_LB undefined in a frame
    # (one side's Table 5.1 ligaments slack), which makes ``result.converged`` False
    assert result.baseline.solver_converged and all(e["solver_converged"] for e in result.effects)
    table = effect_table(result)  # (24, band, index), perturbation order (+step, -step per dof)
    order = [(c, d, s) for c, d, s, _ in perturbations()]
    out = {}
    for component in COMPONENTS:
        for dof in DOFS:
            plus = next(i for i, (c, d, s) in enumerate(order) if (c, d) == (component, dof) and s > 0)
            minus = next(i for i, (c, d, s) in enumerate(order) if (c, d) == (component, dof) and s < 0)
            out[component, dof] = 0.5 * (table[plus] - table[minus])  # (band, index)
    return request.param, out


def check(slopes, component, dof, index, bands, expected):
    failures = []
    for band in bands:
        b, i = BANDS.index(band), INDEX[index]
        e = slopes[component, dof][b, i]
        scale = max(abs(v[b, i]) for v in slopes.values())
        little = abs(e) <= LITTLE * scale
        ok = little if expected == "little" else (not little and np.sign(e) == (1 if expected == "+" else -1))
        if not ok:
            failures.append(f"{band}: e={e:+.3f} (little <= {LITTLE * scale:.3f})")
    return failures


@pytest.mark.parametrize("claim", CLAIMS, ids=[c[0] for c in CLAIMS])
def test_stated_direction(slopes, claim, request):
    case, values = slopes
    claim_id, component, dof, index, bands, expected = claim
    reason = DISAGREEMENTS[case].get(claim_id)
    if reason is not None:
        request.applymarker(pytest.mark.xfail(strict=True, reason=f"{case}: {reason}"))
    failures = check(values, component, dof, index, bands, expected)
    assert not failures, f"{case} {claim_id}: expected {expected} for {component}.{dof} on {index}; " + "; ".join(failures)


def test_stated_count_of_directions_that_hold():
    """What the page and the PDF state (engine.knee.validation_statements): with the default ligaments
    (the ``cosim`` case) this many of §5.7's stated directions hold. Counted from the claims and the
    disagreements above, without a solve: the strict xfails of ``test_stated_direction`` make the
    disagreements exactly the claims that fail on the measured slopes, so a changed model that moves
    the count fails one of those cases (xpass or fail) until DISAGREEMENTS, and then this, is updated."""
    from engine.knee import validation_statements as stated

    ids = [c[0] for c in CLAIMS]
    assert len(set(ids)) == len(ids) == stated.DIRECTIONS_STATED
    assert set(DISAGREEMENTS["cosim"]) <= set(ids)
    assert len(ids) - len(DISAGREEMENTS["cosim"]) == stated.DIRECTIONS_HOLD
