"""Hip muscle geometry: fit vs committed OpenSim samples, physical signs, consistency, casadi."""

import casadi
import numpy as np
import pytest

from engine import muscles
from tools.muscles import fit_from_opensim as fitting

NAMES = muscles.MUSCLE_NAMES
BIARTICULAR = {"bflh", "grac", "recfem", "sart", "semimem", "semiten", "tfl"}


@pytest.fixture(scope="module")
def samples():
    with np.load(fitting.SAMPLES_FILE) as data:
        return dict(data)


def _fit_errors(samples, set_name):
    q = samples[f"q_{set_name}_rad"]
    length = muscles.mtu_length_m(*q.T)
    arms = muscles.moment_arms_m(*q.T)
    pull = muscles.force_direction_on_femur(*q.T)
    rows = {}
    for u, name in enumerate(NAMES):
        truth = fitting.unit_samples(samples, set_name, u)
        # RMS over the coordinates the unit crosses (3 hip angles, + knee for biarticular units)
        crossed = 4 if muscles.HIP_MUSCLES[u].crosses_knee else 3
        arm_err = (arms[:, u] - truth.moment_arm_m)[:, :crossed]
        cos = np.clip(np.sum(pull[:, u] * truth.direction_femur, axis=1), -1, 1)
        rows[name] = (
            1e3 * np.sqrt(np.mean((length[:, u] - truth.length_m) ** 2)),
            1e3 * np.abs(length[:, u] - truth.length_m).max(),
            1e3 * np.sqrt(np.mean(arm_err**2)),
            1e3 * np.abs(arm_err).max(),
            np.degrees(np.sqrt(np.mean(np.arccos(cos) ** 2))),
        )
    return rows


@pytest.mark.parametrize("set_name", ["test", "sagittal_test"])
def test_fit_matches_opensim_samples(samples, set_name):
    rows = _fit_errors(samples, set_name)
    print(f"\n{set_name}: unit  L_rms L_max  MA_rms MA_max (mm)  dir_rms (deg)")
    for name, r in rows.items():
        print(f"{name:11s} {r[0]:6.2f} {r[1]:6.2f} {r[2]:6.2f} {r[3]:6.2f} {r[4]:6.2f}")
    for name, (l_rms, l_max, ma_rms, ma_max, dir_rms) in rows.items():
        assert l_rms < 1.0, name
        assert ma_rms < 3.0, name
        assert dir_rms < 5.0, name


def test_parameters_and_mapping():
    assert len(muscles.HIP_MUSCLES) == 21 and len(set(NAMES)) == 21
    assert NAMES[:5] == ("addmagIsch", "addmagMid", "addmagProx", "bflh", "glmax")
    glmax = muscles.HIP_MUSCLES[NAMES.index("glmax")]
    assert glmax.opensim_names == ("glmax1_r", "glmax2_r", "glmax3_r")
    assert glmax.max_isometric_force_N == pytest.approx(983.8 + 1406.0 + 947.8, abs=0.5)
    for m in muscles.HIP_MUSCLES:
        assert 0.01 < m.optimal_fiber_length_m < 0.5 and 0.01 < m.tendon_slack_length_m < 0.5
        assert 0.0 <= m.pennation_at_optimal_rad < 0.5
    assert {m.name for m in muscles.HIP_MUSCLES if m.crosses_knee} == BIARTICULAR
    every = [n for m in muscles.HIP_MUSCLES for n in m.opensim_names]
    assert len(every) == len(set(every)) == 25  # every hip-crossing muscle of the right leg


def test_knee_moment_arms_only_for_biarticular_units():
    q = np.radians([[10, 5, -5, 30], [60, -10, 10, 90]])
    knee = muscles.knee_moment_arms_m(*q.T)
    for u, name in enumerate(NAMES):
        if name in BIARTICULAR:
            assert np.all(np.abs(knee[:, u]) > 1e-3), name
        else:
            assert np.all(knee[:, u] == 0.0), name
    i = NAMES.index
    assert np.all(knee[:, [i("semiten"), i("semimem"), i("bflh"), i("grac")]] > 0)  # knee flexors
    assert np.all(knee[:, i("recfem")] < 0)  # knee extensor


def test_physical_signs_near_neutral():
    arms = muscles.hip_moment_arms_m(0.0, 0.0, 0.0, np.radians(20.0))
    flexion, adduction = arms[:, 0], arms[:, 1]
    i = NAMES.index
    for name in ("iliacus", "psoas", "recfem", "sart", "tfl"):
        assert flexion[i(name)] > 0.01, name
    for name in ("glmax", "semiten", "semimem", "bflh", "addmagIsch"):
        assert flexion[i(name)] < -0.01, name
    for name in ("glmed1", "glmed2", "glmed3", "glmin1", "glmin2", "glmin3", "tfl"):
        assert adduction[i(name)] < -0.005, name  # abductors
    for name in ("addlong", "addmagMid", "addmagProx", "grac"):
        assert adduction[i(name)] > 0.01, name
    rotation = arms[:, 2]
    for name in ("piri", "glmax", "glmed3"):
        assert rotation[i(name)] < -0.01, name  # external rotators
    for name in ("glmed1", "glmin1"):
        assert rotation[i(name)] > 0.005, name  # anterior abductor fibres rotate internally


def test_engine_import_needs_no_opensim():
    import subprocess
    import sys

    code = "import sys, engine.muscles; print('opensim' in sys.modules, 'scipy' in sys.modules)"
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.split()
    assert out == ["False", "False"]


def test_moment_arms_are_minus_length_gradient():
    rng = np.random.default_rng(3)
    q = np.radians(rng.uniform([-20, -20, -30, 10], [110, 20, 30, 110], size=(20, 4)))
    h = 1e-6
    arms = muscles.moment_arms_m(*q.T)
    for j in range(4):
        dq = np.zeros(4)
        dq[j] = h
        numeric = -(muscles.mtu_length_m(*(q + dq).T) - muscles.mtu_length_m(*(q - dq).T)) / (2 * h)
        np.testing.assert_allclose(arms[..., j], numeric, atol=1e-7)


def test_directions_are_unit_and_pull_towards_pelvis():
    q = np.radians([[0, 0, 0, 0], [90, 10, -20, 90]])
    pull = muscles.force_direction_on_femur(*q.T)
    assert pull.shape == (2, 21, 3)
    np.testing.assert_allclose(np.linalg.norm(pull, axis=-1), 1.0, atol=1e-12)
    assert np.all(pull[0, :, 1] > 0.0)  # standing: every unit pulls the leg upwards
    i = NAMES.index
    assert pull[0, i("glmed1"), 2] < 0.0  # abductors pull medially-upwards towards the ilium


def test_shapes_broadcast():
    assert muscles.mtu_length_m(0.1, 0.0, 0.0, 0.2).shape == (21,)
    assert muscles.hip_moment_arms_m(np.zeros((5, 2)), 0.0, 0.0, 0.3).shape == (5, 2, 21, 3)
    assert muscles.knee_moment_arms_m(np.zeros(7), 0, 0, 0).shape == (7, 21)


def test_casadi_sagittal_matches_numpy():
    hip, knee = casadi.SX.sym("hip"), casadi.SX.sym("knee")
    length = muscles.sagittal_mtu_length_m(hip, knee)
    arm = muscles.sagittal_hip_moment_arm_m(hip, knee)
    knee_arm = muscles.sagittal_knee_moment_arm_m(hip, knee)
    assert length.shape == (21, 1)
    fun = casadi.Function("geometry", [hip, knee], [length, arm, knee_arm, -casadi.jacobian(length, hip)])
    for h_deg, k_deg in [(-20, 5), (0, 0), (45, 60), (100, 110)]:
        h, k = np.radians(h_deg), np.radians(k_deg)
        got = [np.asarray(v).ravel() for v in fun(h, k)]
        np.testing.assert_allclose(got[0], muscles.mtu_length_m(h, 0, 0, k), atol=1e-12)
        np.testing.assert_allclose(got[1], muscles.hip_moment_arms_m(h, 0, 0, k)[:, 0], atol=1e-12)
        np.testing.assert_allclose(got[2], muscles.knee_moment_arms_m(h, 0, 0, k), atol=1e-12)
        np.testing.assert_allclose(got[3], got[1], atol=1e-12)  # exact: moment arm = -dL/dq
    mx = casadi.MX.sym("h")
    assert casadi.Function("f", [mx], [muscles.sagittal_mtu_length_m(mx, 0.5)])(0.3).shape == (21, 1)
    mapped = muscles.sagittal_geometry_function().map(3)
    lengths, arms, _ = (np.asarray(v) for v in mapped(np.radians([0, 45, 100]), np.radians([0, 60, 110])))
    np.testing.assert_allclose(
        lengths[:, 1], muscles.mtu_length_m(np.radians(45), 0, 0, np.radians(60)), atol=1e-12
    )
    np.testing.assert_allclose(
        arms[:, 2], muscles.hip_moment_arms_m(np.radians(100), 0, 0, np.radians(110))[:, 0], atol=1e-12
    )


def test_scaling():
    base = muscles.HIP_MUSCLES
    scaled = muscles.scaled_muscles(1.87, muscles.MODEL_MASS_KG * 8.0)
    for a, b in zip(base, scaled):
        assert b.optimal_fiber_length_m == pytest.approx(1.1 * a.optimal_fiber_length_m)
        assert b.tendon_slack_length_m == pytest.approx(1.1 * a.tendon_slack_length_m)
        assert b.max_isometric_force_N == pytest.approx(4.0 * a.max_isometric_force_N)
    q = (0.3, 0.1, 0.0, 0.4)
    np.testing.assert_allclose(muscles.mtu_length_m(*q, length_scale=1.1), 1.1 * muscles.mtu_length_m(*q))


def test_combined_geometry_equals_separate_calls():
    q = np.radians([[5, 3, -7, 15], [80, -12, 20, 100]]).T
    g = muscles.hip_muscle_geometry(*q, length_scale=1.05)
    np.testing.assert_allclose(g.mtu_length_m, muscles.mtu_length_m(*q, length_scale=1.05), rtol=1e-12)
    np.testing.assert_allclose(g.moment_arms_m, muscles.moment_arms_m(*q, length_scale=1.05), rtol=1e-12)
    np.testing.assert_allclose(
        g.moment_arms_m[..., :3], muscles.hip_moment_arms_m(*q, length_scale=1.05), rtol=1e-12
    )
    np.testing.assert_allclose(g.force_direction_on_femur, muscles.force_direction_on_femur(*q), rtol=1e-12)


@pytest.mark.parametrize("unit", ["glmed1", "semiten"])
def test_committed_tables_reproduce_from_committed_samples(samples, unit):
    """One source of truth: the shipped coefficients are what the script fits to the shipped samples."""
    import json

    report = {e["unit"]: e for e in json.loads(fitting.PARAMETERS_FILE.read_text())["fit_report"]}[unit]
    u = NAMES.index(unit)
    knee = report["crosses_knee"]
    exps = fitting.exponents(report["length_degree"], 4 if knee else 3)
    coefficients = fitting._fit_length(
        samples["q_train_rad"], fitting.unit_samples(samples, "train", u), exps, knee
    )
    table = muscles.geometry.tables()
    rows = {tuple(e): i for i, e in enumerate(table.exponents)}
    committed = table.length_coefficients_m[[rows[tuple(e)] for e in exps], u]
    np.testing.assert_allclose(committed, coefficients, rtol=1e-8, atol=1e-12)


def test_casadi_sagittal_directions_match_numpy():
    hip, knee = casadi.SX.sym("hip"), casadi.SX.sym("knee")
    adduction, rotation = np.radians(-8.0), np.radians(12.0)
    fun = casadi.Function(
        "d", [hip, knee], [muscles.sagittal_force_direction_on_femur(hip, knee, adduction, rotation)]
    )
    for h, k in np.radians([[0, 0], [70, 40], [110, 100]]):
        want = muscles.force_direction_on_femur(h, adduction, rotation, k)
        np.testing.assert_allclose(np.asarray(fun(h, k)), want, atol=1e-12)
        np.testing.assert_allclose(
            muscles.sagittal_force_direction_on_femur(h, k, adduction, rotation), want, atol=1e-15
        )


BUNDLES = "glmax_bundles"


def test_the_glmax_bundle_set_is_the_thesis_set_with_glmax_split():
    """Recorded motions' unit set (``RECORDED_UNIT_SET``): glmax1/2/3 with their own F_max in place of
    the lumped glmax; every other unit's parameters and geometry are the thesis set's."""
    assert muscles.RECORDED_UNIT_SET == BUNDLES and muscles.PREDICTIVE_UNIT_SET == "thesis"
    names = muscles.unit_names(BUNDLES)
    k = NAMES.index("glmax")
    assert names == NAMES[:k] + ("glmax1", "glmax2", "glmax3") + NAMES[k + 1:]
    units = muscles.hip_units(BUNDLES)
    split = units[k:k + 3]
    assert [u.opensim_names for u in split] == [("glmax1_r",), ("glmax2_r",), ("glmax3_r",)]
    np.testing.assert_allclose([u.max_isometric_force_N for u in split], [983.8, 1406.0, 947.8], atol=0.5)
    assert sum(u.max_isometric_force_N for u in split) == pytest.approx(muscles.HIP_MUSCLES[k].max_isometric_force_N)
    assert [u for u in units if u not in split] == [u for u in muscles.HIP_MUSCLES if u.name != "glmax"]
    rng = np.random.default_rng(3)
    box = np.radians(muscles.FITTED_RANGE_DEG)
    q = rng.uniform(box[:, 0], box[:, 1], size=(50, 4)).T
    others = [i for i, n in enumerate(names) if n in NAMES]
    thesis = [NAMES.index(names[i]) for i in others]
    for f in (muscles.mtu_length_m, muscles.moment_arms_m):
        np.testing.assert_allclose(f(*q, unit_set=BUNDLES)[:, others], f(*q)[:, thesis], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(muscles.force_direction_on_femur(*q, unit_set=BUNDLES)[:, others],
                               muscles.force_direction_on_femur(*q)[:, thesis], atol=1e-9)
    assert muscles.scaled_muscles(1.87, 80.0, BUNDLES)[k].max_isometric_force_N == pytest.approx(
        split[0].max_isometric_force_N * (80.0 / muscles.MODEL_MASS_KG) ** (2 / 3))


def test_glmax_bundles_against_opensim_in_sit_to_stand_postures(samples):
    """The single bundles keep their paths' wrap jumps (largest at 25–40° rotation); in sit-to-stand
    postures (flexion > 40°, |adduction| < 15°, |rotation| < 25°) the hip moment-arm RMS against
    OpenSim is 1.0, 1.1 and 0.24 mm (glmax1/2/3; mean moment arms 14–51 mm)."""
    unit_map = fitting.GLMAX_BUNDLES_UNIT_MAP
    names = [n for n, _ in unit_map]
    q = samples["q_test_rad"]
    deg = np.degrees(q)
    region = (deg[:, 0] > 40) & (np.abs(deg[:, 1]) < 15) & (np.abs(deg[:, 2]) < 25)
    assert region.sum() > 100
    arms = muscles.hip_moment_arms_m(*q.T, unit_set=BUNDLES)
    for name, limit in (("glmax1", 1.2), ("glmax2", 1.2), ("glmax3", 0.3)):
        u = names.index(name)
        truth = fitting.unit_samples(samples, "test", u, unit_map).moment_arm_m[:, :3]
        error_mm = 1e3 * (arms[:, u] - truth)
        assert np.sqrt(np.mean(error_mm[region] ** 2)) < limit, name
        assert np.sqrt(np.mean(error_mm**2)) < 5.0, name


def test_committed_bundle_tables_reproduce_from_committed_samples(samples):
    import json

    unit_map = fitting.GLMAX_BUNDLES_UNIT_MAP
    report = {e["unit"]: e for e in json.loads(muscles.parameters_file(BUNDLES).read_text())["fit_report"]}
    table = muscles.geometry.tables(BUNDLES)
    rows = {tuple(e): i for i, e in enumerate(table.exponents)}
    for name in ("glmax1", "glmax2", "glmax3"):
        u = [n for n, _ in unit_map].index(name)
        exps = fitting.exponents(report[name]["length_degree"], 3)
        coefficients = fitting._fit_length(samples["q_train_rad"], fitting.unit_samples(samples, "train", u, unit_map),
                                           exps, False)
        committed = table.length_coefficients_m[[rows[tuple(e)] for e in exps], u]
        np.testing.assert_allclose(committed, coefficients, rtol=1e-8, atol=1e-12)


def test_the_glmax_bundles_set_is_the_thesis_set_but_for_glmax():
    """The two generated unit sets state each shared unit once in substance: every unit other than
    glmax has the same parameters in both, and glmax's three bundles together have its strength."""
    from engine.muscles import hip_units

    thesis = {m.name: m for m in hip_units("thesis")}
    bundles = {m.name: m for m in hip_units(BUNDLES)}
    shared = set(thesis) - {"glmax"}
    assert shared < set(bundles) and set(bundles) - shared == {"glmax1", "glmax2", "glmax3"}
    assert all(bundles[name] == thesis[name] for name in shared)
    total_n = sum(bundles[f"glmax{i}"].max_isometric_force_N for i in (1, 2, 3))
    assert total_n == pytest.approx(thesis["glmax"].max_isometric_force_N, rel=1e-9)
