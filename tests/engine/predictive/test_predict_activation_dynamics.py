"""The activation-dynamics experiment (issue 23; ``actuators.ActivationDynamics``, off by default).

De Groote et al. (2016) first-order dynamics, without smoothing:
da/dt = (e - a) / (tau_act (0.5 + 1.5 a)) for e >= a, (e - a)(0.5 + 1.5 a) / tau_deact for e < a.
Closed forms of the step responses (separable):
  e = 1 from a = 0:   t(a) = tau_act (-1.5 a - 2 ln(1 - a))
  e = 0 from a = a0:  t(a) = tau_deact (2 ln(a0 / a) - 2 ln((0.5 + 1.5 a0) / (0.5 + 1.5 a)))
"""

from __future__ import annotations

import math
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from engine.predictive.actuators import ActivationDynamics
from engine.predictive.musculoskeletal import Goals
from engine.predictive.problems import SIT_TO_STAND, STOOP, prepare, solve
from engine.predictive.transcription import PhaseSpec, PhaseVariables, Transcription, VariableBounds

TAU_ACT_S, TAU_DEACT_S = 0.015, 0.060


def rise_time_s(a: float, tau_act_s: float = TAU_ACT_S) -> float:
    return tau_act_s * (-1.5 * a - 2.0 * math.log(1.0 - a))


def fall_time_s(a: float, a0: float = 1.0, tau_deact_s: float = TAU_DEACT_S) -> float:
    return tau_deact_s * (2.0 * math.log(a0 / a) - 2.0 * math.log((0.5 + 1.5 * a0) / (0.5 + 1.5 * a)))


def test_the_defaults_are_opensims_and_the_experiment_is_off():
    dynamics = ActivationDynamics()
    assert (dynamics.activation_time_constant_s, dynamics.deactivation_time_constant_s) == (TAU_ACT_S, TAU_DEACT_S)
    assert STOOP.activation_dynamics is None and SIT_TO_STAND.activation_dynamics is None
    with pytest.raises(ValueError, match="must be > 0"):
        ActivationDynamics(0.0, 0.06)


def _integrate(dynamics: ActivationDynamics, excitation: float, a0: float, t_end_s: float, steps: int = 4000):
    """RK4 of da/dt = rate_1_s(e, a)."""
    a, h = a0, t_end_s / steps
    f = dynamics.rate_1_s
    for _ in range(steps):
        k1 = f(excitation, a)
        k2 = f(excitation, a + h / 2 * k1)
        k3 = f(excitation, a + h / 2 * k2)
        k4 = f(excitation, a + h * k3)
        a += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return a


@pytest.mark.parametrize("target", [0.2, 0.5, 0.9])
def test_activation_follows_a_step_in_excitation_with_the_stated_time_constants(target):
    dynamics = ActivationDynamics()
    # half activation 9.5 ms after a full excitation, and from full activation to half 26.8 ms after none
    assert rise_time_s(0.5) == pytest.approx(9.54e-3, abs=1e-5)
    assert fall_time_s(0.5) == pytest.approx(26.78e-3, abs=1e-5)
    assert _integrate(dynamics, 1.0, 0.0, rise_time_s(target)) == pytest.approx(target, abs=1e-6)
    assert _integrate(dynamics, 0.0, 1.0, fall_time_s(target)) == pytest.approx(target, abs=1e-6)
    # other time constants scale the time axis
    slow = ActivationDynamics(0.1, 0.4)
    assert _integrate(slow, 1.0, 0.0, rise_time_s(target, 0.1)) == pytest.approx(target, abs=1e-6)
    # a partial excitation: activation settles at it
    assert _integrate(dynamics, 0.3, 0.0, 0.5) == pytest.approx(0.3, abs=1e-6)


def test_the_rate_bounds_are_the_rates_of_no_and_full_excitation():
    dynamics = ActivationDynamics()
    for a in np.linspace(0.0, 1.0, 11):
        low, high = dynamics.rate_bounds_1_s(a)
        assert low == pytest.approx(dynamics.rate_1_s(0.0, a)) and high == pytest.approx(dynamics.rate_1_s(1.0, a))
        # the margins are >= 0 exactly on [low, high]: the NLP's excitation range
        for rate, inside in ((low, True), (high, True), (0.5 * (low + high), True), (low - 0.1, False),
                             (high + 0.1, False)):
            margins = dynamics.excitation_margins(a, rate)
            assert bool(min(margins) >= -1e-12) is inside
    assert dynamics.rate_limits_1_s == (pytest.approx(-2.0 / TAU_DEACT_S), pytest.approx(2.0 / TAU_ACT_S))


def _fastest_change(dynamics: ActivationDynamics, a0: float, t_end_s: float, rise: bool, intervals: int = 200):
    """Drive one activation from a0 as far up (or down) as an excitation in [0, 1] allows within t_end_s,
    with the transcription's own collocation and excitation range: a small NLP solved by IPOPT."""
    tr = Transcription()
    n = intervals + 1
    spec = PhaseSpec(name="test", duration_bounds_s=(t_end_s, t_end_s), goals=Goals(), intervals=intervals)
    a = tr.variable("test_a", (1, n), 0.0, 1.0)
    placeholder = ca.MX.sym("unused")
    phase = PhaseVariables(q=placeholder, qd=placeholder, qdd=placeholder, a=a, fx=placeholder,
                           hip_force=placeholder, duration=placeholder, spec=spec)
    bounds = VariableBounds(np.zeros(6), np.zeros(6), 0.0, 0.0, np.zeros(1), np.ones(1), np.zeros(6, bool))
    tr.add_activation_dynamics(phase, dynamics, bounds, ca.MX(ca.DM(t_end_s * spec.interval_fractions).T))
    tr.add_constraint("start", a[0, 0], a0, a0)
    tr.add_objective(-a[0, -1] if rise else a[0, -1])
    solver = ca.nlpsol("s", "ipopt", tr.nlp(ca.MX.sym("p", 0)), {"print_time": False, "ipopt.print_level": 0,
                                                                  "ipopt.sb": "yes", "ipopt.tol": 1e-10})
    lbx, ubx, lbg, ubg = tr.bounds()
    x0 = np.concatenate([np.full(n, a0), np.zeros(n)])
    result = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, p=np.zeros(0))
    assert solver.stats()["success"]
    return float(tr.unpack(np.asarray(result["x"]).ravel())["test_a"][0, -1])


@pytest.mark.parametrize("target", [0.5, 0.9])
def test_the_transcribed_dynamics_give_the_analytic_step_responses(target):
    """The fastest rise and fall the NLP allows are the step responses of e = 1 and e = 0."""
    dynamics = ActivationDynamics()
    assert _fastest_change(dynamics, 0.0, rise_time_s(target), rise=True) == pytest.approx(target, abs=1e-3)
    assert _fastest_change(dynamics, 1.0, fall_time_s(target), rise=False) == pytest.approx(target, abs=1e-3)


@pytest.mark.slow
def test_a_stoop_with_activation_dynamics_keeps_every_excitation_in_range():
    """Solved (10 intervals per phase, cold): the activations are continuous at the pick-up, and the
    excitation recovered from each interval's activation change lies in [0, 1]."""
    dynamics = ActivationDynamics()
    spec = replace(STOOP.with_mesh_intervals(10), activation_dynamics=dynamics)
    solution = solve(prepare(spec), warm_start=False)
    assert solution.converged
    first, second = solution.phases
    np.testing.assert_allclose(first.activations[:, -1], second.activations[:, 0], atol=1e-7)
    for ph in solution.phases:
        rate = solution.decision_blocks[f"{ph.name}_ad"]
        a = ph.activations
        h = np.diff(ph.time_s)
        np.testing.assert_allclose(np.diff(a, axis=1), h / 2 * (rate[:, 1:] + rate[:, :-1]), atol=1e-7)
        gain = 0.5 + 1.5 * a
        excitation = np.where(rate >= 0, a + TAU_ACT_S * gain * rate, a + TAU_DEACT_S * rate / gain)
        assert excitation.min() >= -1e-6 and excitation.max() <= 1.0 + 1e-6


@pytest.mark.slow
def test_the_reported_peak_hip_force_is_the_largest_at_any_node():
    """Issue 23: the series drop each later phase's first node (the join's instant twice); without
    activation dynamics the optimum switches there, and the default stoop's largest hip force is that
    dropped node's (measured 2026-12-25: 5.53 BW where the series' largest is 4.97; docs/validation.md
    'Activation dynamics at the turn'). The summary's peak and its hip load check read every node."""
    solution = solve(prepare(STOOP), warm_start=False)
    assert solution.converged
    weight = solution.body.weight_N
    every_node = max(float(np.linalg.norm(ph.hip_force_head_femur_N, axis=0).max()) for ph in solution.phases)
    summary = solution.summary()
    assert summary["peak_hip_contact_force_bw"] * weight == pytest.approx(every_node, rel=1e-12)
    assert summary["hip_load_check"]["peak_bw"] == summary["peak_hip_contact_force_bw"]
    assert summary["hip_load_check"]["above_measured"]
    # the peak is the pick-up's second value, which the series (one value per instant) leave out
    pick_up_s = float(solution.phases[0].time_s[-1])
    assert solution.peak_hip_contact_force_time_s == pick_up_s
    second = float(np.linalg.norm(solution.phases[1].hip_force_head_femur_N[:, 0])) / weight
    assert summary["peak_hip_contact_force_bw"] == second
    series_largest = float(np.linalg.norm(solution.hip_force_on_head_femur_N, axis=1).max()) / weight
    assert series_largest < second - 0.3
    assert np.all(np.diff(solution.time_s) > 0)
