"""The problems as data (``problems.ProblemSpec``): the thesis's goals per phase, the duration
bounds, re-weighting a goal, bad specs refused, and the prepare/solve split."""

from dataclasses import replace

import numpy as np
import pytest

from engine.predictive import CONDITIONS, REFERENCE_BODY, problems
from engine.predictive.guesses import GuessSource, InitialGuess
from engine.predictive.problems import (
    QUIET_STANDING_UNTIL_S,
    SIT_TO_STAND,
    STOOP,
    ColdGuess,
    Goals,
    PhaseSpec,
    prepare,
    solve,
)

MESH = 10


def test_sit_to_stand_phases_carry_j1_then_j2_with_pain():
    seated, rising = SIT_TO_STAND.phases
    # eq. 4.10: effort, the ankle/knee speed (alpha) and the speed (gamma) terms, no beta term
    assert seated.goals.ankle_knee_speed > 0 and seated.goals.posture == 0 and seated.goals.pain == 0
    # eq. 4.11 plus eqs. 4.12-4.13: effort, posture (beta), speed (gamma), pain; no alpha term
    assert rising.goals.ankle_knee_speed == 0 and rising.goals.posture > 0 and rising.goals.pain > 0
    assert seated.chair_contact and not rising.chair_contact and SIT_TO_STAND.seated_start
    assert STOOP.pick_up is not None and STOOP.pick_up.phase == "bending" and not STOOP.seated_start
    assert all(ph.goals == rising.goals for ph in STOOP.phases)
    # the straight-leg-raise range of the hamstrings holds in the stoop; a rise never nears it
    assert STOOP.hamstring_limit_deg == (80.0, 0.0) and SIT_TO_STAND.hamstring_limit_deg is None


@pytest.mark.parametrize("spec", [SIT_TO_STAND, STOOP], ids=lambda s: s.activity)
def test_the_phase_bounds_leave_room_for_the_horizon(spec):
    first, last = spec.phases
    # the last phase can always fill the 6 s horizon after the shortest and the longest first phase
    assert first.duration_bounds_s[0] + last.duration_bounds_s[1] == pytest.approx(QUIET_STANDING_UNTIL_S)
    assert first.duration_bounds_s[1] + last.duration_bounds_s[0] <= QUIET_STANDING_UNTIL_S


def test_reweighting_a_goal_is_a_replace_of_one_phase():
    heavier = SIT_TO_STAND.reweighted("rising", speed=2.0)
    assert heavier.phase("rising").goals == replace(SIT_TO_STAND.phase("rising").goals, speed=2.0)
    assert heavier.phase("seated") == SIT_TO_STAND.phase("seated")
    assert heavier != SIT_TO_STAND and hash(heavier) != hash(SIT_TO_STAND)
    with pytest.raises(KeyError, match="standing"):
        SIT_TO_STAND.reweighted("standing", speed=2.0)
    with pytest.raises(TypeError):
        SIT_TO_STAND.reweighted("rising", sped=2.0)


@pytest.mark.parametrize("make, message", [
    (lambda: Goals(effort=-1.0), "effort"),
    (lambda: PhaseSpec(name="x", duration_bounds_s=(2.0, 1.0), goals=Goals()), "duration_bounds_s"),
    (lambda: PhaseSpec(name="x", duration_bounds_s=(0.0, 1.0), goals=Goals()), "duration_bounds_s"),
    (lambda: PhaseSpec(name="x", duration_bounds_s=(1.0, 2.0), goals=Goals(), intervals=0), "intervals"),
    (lambda: replace(STOOP, phases=(STOOP.phases[0], STOOP.phases[0])), "distinct"),
    (lambda: replace(STOOP, seated_start=True), "chair contact"),
    (lambda: replace(STOOP, cold_guess=ColdGuess(phase_durations_s=(1.0,))), "one duration per phase"),
    (lambda: replace(STOOP, pick_up=replace(STOOP.pick_up, phase="seated")), "pick_up"),
])
def test_a_bad_spec_is_refused_naming_the_field(make, message):
    with pytest.raises(ValueError, match=message):
        make()


def test_guess_labels():
    assert InitialGuess(GuessSource.COLD).label == "cold" and not InitialGuess(GuessSource.COLD).from_library
    assert InitialGuess(GuessSource.LIBRARY, "healthy").label == "library (healthy)"
    fallback = InitialGuess(GuessSource.LIBRARY_THEN_COLD, "healthy", "Maximum_Iterations_Exceeded")
    assert fallback.from_library and fallback.label == "library (Maximum_Iterations_Exceeded), then cold"


def test_the_parameters_are_named_blocks():
    prepared = prepare(STOOP.with_mesh_intervals(MESH), REFERENCE_BODY, CONDITIONS["healthy"])
    layout = prepared.parameter_layout
    assert layout.size == prepared.nlp["p"].shape[0] == prepared.parameters.size
    assert layout.part(prepared.parameters, "hand_target_m") == pytest.approx(
        problems.STOOP_HAND_HEIGHT_FRACTION * REFERENCE_BODY.height_m)
    np.testing.assert_array_equal(layout.part(prepared.parameters, "start_posture_rad"), prepared.start_posture_rad)
    with pytest.raises(ValueError, match="hand_target_m"):
        layout.values(node=layout.part(prepared.parameters, "node"), start_posture_rad=np.zeros(6), buttock_x_m=0.0)
    with pytest.raises(ValueError, match="chair"):
        prepare(STOOP, chair_friction_coefficient=0.5)



def test_both_activities_take_the_one_list_of_options():
    """``solve_sit_to_stand`` and ``solve_stoop`` share ``PredictionOptions``; the chair friction is
    the sit-to-stand's alone. A name outside the list is refused before anything is built."""
    with pytest.raises(TypeError, match="chair_friction_coefficient"):
        problems.solve_stoop(chair_friction_coefficient=0.5)
    for solve_activity in (problems.solve_sit_to_stand, problems.solve_stoop):
        with pytest.raises(TypeError, match="mesh"):
            solve_activity(mesh=10)
        with pytest.raises(TypeError):
            solve_activity(REFERENCE_BODY, CONDITIONS["healthy"], 10)  # options are keywords only

@pytest.mark.slow
def test_a_reweighted_goal_is_solved_through_the_public_split():
    """Doubling the rising phase's speed weight (gamma, eq. 4.11) makes the speed cost dearer: the
    optimum moves more slowly, and its objective is higher than the default one."""
    default = solve(prepare(SIT_TO_STAND.with_mesh_intervals(MESH)), warm_start=False)
    slower = solve(prepare(SIT_TO_STAND.with_mesh_intervals(MESH).reweighted("rising", speed=2.0)), warm_start=False)
    assert default.converged and slower.converged
    assert slower.objective > default.objective

    def rising_speed_integral(solution) -> float:  # integral of ||qd||^2 over the rise, rad^2/s
        rising = solution.phases[1]
        return float(np.trapezoid(np.sum(rising.qd_rad_s**2, axis=0), rising.time_s))

    assert rising_speed_integral(slower) < 0.95 * rising_speed_integral(default)
    assert slower.initial_guess.source is GuessSource.COLD


def test_posture_joint_weights_leave_a_joint_out_of_the_posture_goal():
    """``Goals.posture_joint_weights`` (the experiment of docs/validation.md, "A stoop a body could
    do"): with the knee at 0 the posture term does not see the knee; empty, it is eq. 4.11's sum."""
    import numpy as np

    from engine.predictive.body import REFERENCE_BODY, sagittal_body
    from engine.predictive.conditions import HEALTHY
    from engine.predictive.musculoskeletal import actuator_layout, build_node_functions, node_parameter_values

    body = sagittal_body(REFERENCE_BODY)
    layout = actuator_layout(False)
    p = node_parameter_values(HEALTHY, -10.0, body)

    def posture_cost(goals, q):
        node = build_node_functions(body, contact=False, goals=goals, final_posture_rad=np.zeros(6), hand_load_kg=0.0,
                                    layout=layout, hip_adduction_rad=0.0, hip_rotation_rad=0.0, hip_pain=False,
                                    knee_pain=False)
        terms = node.outputs(q, np.zeros(6), np.zeros(6), np.zeros(layout.size), 0.0, np.zeros(3), p)[6]
        return float(np.asarray(terms).ravel()[3])

    only_posture = Goals(effort=0.0, speed=0.0, acceleration=0.0, posture=1.0)
    knee_free = replace(only_posture, posture_joint_weights=(("knee", 0.0),))
    bent_knee, bent_hip = np.radians([0, 60, 0, 0, 0, 0]), np.radians([0, 0, 60, 0, 0, 0])
    assert posture_cost(only_posture, bent_hip) > 0.0
    assert posture_cost(only_posture, bent_knee) == pytest.approx(posture_cost(only_posture, bent_hip))
    assert posture_cost(knee_free, bent_knee) == 0.0
    assert posture_cost(knee_free, bent_hip) == pytest.approx(posture_cost(only_posture, bent_hip))
    with pytest.raises(ValueError, match="posture_joint_weights"):
        Goals(posture_joint_weights=(("toe", 0.0),))
