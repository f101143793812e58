"""Plain numbers and names of the knee engine (a leaf module, no imports): the flexion bands of the indices,
Table 5.3's weightings of the placement cost, the scene artifact's name and the names of the ligament sets.
The API serves them (``GET /api/v1/reference``)
without loading the knee solvers; ``indices`` and ``optimise`` take them from here.

Thesis: *Predictive Dynamic Simulation of Human Movement Following Hip and Knee Replacement*, PhD thesis,
§5.6 (bands) and Table 5.3 (weightings).
"""

from __future__ import annotations

#: band edges, degrees of knee flexion: low < 30 <= mid <= 60 < high
BAND_EDGES_DEG = (30.0, 60.0)
BANDS = ("low", "mid", "high")
#: Table 5.3's four weightings [w_LD, w_LB, w_VV] of eq. 5.16
PRESETS = {1: (4.0, 0.0, 0.0), 2: (0.0, 4.0, 0.0), 3: (0.0, 0.0, 1.0), 4: (4.0, 4.0, 1.0)}
#: the preset used when neither a preset nor weights are given (all three indices)
DEFAULT_PRESET = 4
#: the artifact a knee job stores its 3D scene under (``scene.knee_scene``)
SCENE_FILE = "knee-scene.json"
#: the ligament sets ``ligaments.load_ligaments`` accepts: ``jw_calibrated`` (DM's strands with slack lengths
#: calibrated by eq. 5.10 on a TKA patient's measured gait forces), ``dm`` (DM's 149 strands), ``thesis``
#: (Table 5.1's bundles)
LIGAMENT_SETS = ("jw_calibrated", "dm", "thesis")
#: those of them whose slack lengths were calibrated on another patient's measured knee forces (shipped
#: files: ``ligaments.CALIBRATED_SETS``)
CALIBRATED_LIGAMENT_SETS = ("jw_calibrated",)
#: the set of a patient without measured knee forces (the CLI's, the co-simulation's and the knee jobs'
#: default). Still ``dm``: ``jw_calibrated`` now converges like it for a JW-like patient (5 passes each, measured
#: 2026-12-25, ``test_cosimulation.py::test_jw_calibrated_co_simulation_converges_like_dm``), but the figures the
#: page and the PDF state (``validation_statements``), the §5.7 directions and the sensitivity tables are
#: measured on ``dm`` and not yet re-measured on it (docs/validation.md, "The product's default ligament set")
DEFAULT_LIGAMENT_SET = "dm"
