"""Measure the stoop and sit-to-stand with and without first-order activation dynamics.

    OPENBLAS_NUM_THREADS=1 python -m tools.predictive.activation_dynamics_experiment stoop 25 on

Arguments: activity (stoop | sit_to_stand), mesh intervals per phase, off | on (the
``actuators.ActivationDynamics`` defaults) or on:<tau_act_ms>:<tau_deact_ms>, and optionally
``graded``: the first phase's mesh graded towards its end (each interval 1/1.08 of the one before,
the mirror of the last phase's grading), so that the nodes crowd at the join; ``mu=<coefficient>``:
the sit-to-stand's chair friction cone. Healthy, reference
body, cold start, unexpanded solver. Prints one JSON line: IPOPT status and iterations, solve and
build time, the load average, peak hip contact force, posture and hip moment at the peak and at the
stoop's pick-up, and the fastest activation and hip-moment rates (docs/validation.md, "A stoop a body
could do").
"""

from __future__ import annotations

import json
import os
import sys
from dataclasses import replace

import numpy as np

from engine.predictive.actuators import ActivationDynamics
from engine.predictive.body import REFERENCE_BODY
from engine.predictive.conditions import HEALTHY
from engine.predictive.problems import LAST_PHASE_MESH_GROWTH, SIT_TO_STAND, STOOP, prepare, solve


def _dynamics(arg: str) -> ActivationDynamics | None:
    if arg == "off":
        return None
    if arg == "on":
        return ActivationDynamics()
    _, act_ms, deact_ms = arg.split(":")
    return ActivationDynamics(float(act_ms) / 1000.0, float(deact_ms) / 1000.0)


def main(argv: list[str]) -> int:
    activity, intervals, flag = argv[0], int(argv[1]), argv[2]
    spec = {"stoop": STOOP, "sit_to_stand": SIT_TO_STAND}[activity]
    spec = replace(spec.with_mesh_intervals(intervals), activation_dynamics=_dynamics(flag))
    extras = argv[3:]
    graded = "graded" in extras
    mu = next((float(x.split("=")[1]) for x in extras if x.startswith("mu=")), None)
    if graded:
        first = spec.phases[0]
        spec = replace(spec, phases=(replace(first, mesh_growth=1.0 / LAST_PHASE_MESH_GROWTH),) + spec.phases[1:])
    prepared = prepare(spec, REFERENCE_BODY, HEALTHY, chair_friction_coefficient=mu)
    sol = solve(prepared, warm_start=False)
    t = sol.time_s
    hip_bw = np.linalg.norm(sol.hip_force_on_head_femur_N, axis=1) / sol.body.weight_N
    ang = sol.joint_angles_deg
    hip_moment = sol.torques_Nm["hip"]
    k = int(np.argmax(hip_bw))
    a = np.vstack(list(sol.activations.values()))
    dt = np.diff(t)
    keep = dt > 1e-9  # phase joins repeat a node
    rate_a = np.abs(np.diff(a, axis=1))[:, keep] / dt[keep]
    rate_m = np.abs(np.diff(hip_moment))[keep] / dt[keep]
    out = {
        "activity": activity, "intervals": intervals, "activation_dynamics": flag, "graded_first_phase": graded, "chair_friction_coefficient": mu,
        "status": sol.ipopt_status, "iterations": sol.iterations, "objective": round(sol.objective, 6),
        "solve_s": round(sol.solve_time_s, 1), "build_s": round(sol.build_time_s, 1),
        "loadavg": os.getloadavg(),
        # the series' largest (one value per instant: what the summary reported before 2026-12-25)
        "peak_hip_bw_series": round(float(hip_bw.max()), 3), "peak_t_s": round(float(t[k]), 3),
        "at_peak_deg": {j: round(float(ang[j][k]), 1) for j in ("ankle", "knee", "hip", "lumbar")},
        "hip_moment_at_peak_Nm": round(float(hip_moment[k]), 1),
        "max_activation_rate_1_s": round(float(rate_a.max()), 1),
        "max_hip_moment_rate_Nm_s": round(float(rate_m.max()), 0),
    }
    if spec.activation_dynamics is not None:
        # the excitation each node's rate needs (ActivationDynamics), and how many are at a bound of [0, 1]
        e = []
        for ph in sol.phases:
            rate, act = sol.decision_blocks[f"{ph.name}_ad"], ph.activations
            gain = 0.5 + 1.5 * act
            d = spec.activation_dynamics
            e.append(np.where(rate >= 0, act + d.activation_time_constant_s * gain * rate,
                              act + d.deactivation_time_constant_s * rate / gain))
        e = np.hstack(e)
        out["excitation_range"] = [round(float(e.min()), 4), round(float(e.max()), 4)]
        out["excitation_at_0_or_1_share"] = round(float(np.mean((e < 1e-3) | (e > 1 - 1e-3))), 4)
        out["excitation_at_0_while_falling_share"] = round(float(np.mean((e < 1e-3) & (np.hstack(
            [sol.decision_blocks[f"{ph.name}_ad"] for ph in sol.phases]) < -1e-3))), 4)
    first, second = sol.phases[0], sol.phases[1]
    # at the join of the two phases (the same instant twice): what jumps
    out["join_activation_jump_max"] = round(float(np.abs(first.activations[:, -1] - second.activations[:, 0]).max()), 3)
    out["join_hip_moment_jump_Nm"] = round(float(second.torques_Nm[2, 0] - first.torques_Nm[2, -1]), 1)
    out["join_hip_qdd_jump_deg_s2"] = round(float(np.degrees(second.qdd_rad_s2[2, 0] - first.qdd_rad_s2[2, -1])), 0)
    # Solution's series drop each later phase's first node (the join repeated): the peak over every node,
    # what the summary reports
    out["peak_hip_bw_every_node"] = round(sol.peak_hip_contact_force_bw, 3)
    out["peak_every_node_t_s"] = round(sol.peak_hip_contact_force_time_s, 3)
    out["join_hip_bw"] = [round(float(np.linalg.norm(ph.hip_force_head_femur_N[:, i]) / sol.body.weight_N), 3)
                          for ph, i in ((first, -1), (second, 0))]
    out["first_interval_s"] = [round(float(np.diff(ph.time_s)[i]), 4) for ph, i in ((first, -1), (second, 0))]
    if activity == "stoop":
        j = len(sol.phases[0].time_s) - 1  # the pick-up: the first phase's last node
        out.update(pick_up_s=round(float(t[j]), 3),
                   pick_up_deg={n: round(float(ang[n][j]), 1) for n in ("ankle", "knee", "hip", "lumbar")},
                   hip_bw_at_pick_up=round(float(hip_bw[j]), 3),
                   hip_moment_at_pick_up_Nm=round(float(hip_moment[j]), 1))
    else:
        out.update(lift_off_s=sol.lift_off_s, peak_hip_flexion_deg=round(float(ang["hip"].max()), 2))
    print(json.dumps(out))
    return 0 if sol.converged else 1


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
