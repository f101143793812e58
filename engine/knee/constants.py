"""Plain numbers and names of the knee engine (a leaf module, no imports): the flexion bands of the indices,
and Table 5.3's weightings of the placement cost. The API serves them (``GET /api/v1/reference``)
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
