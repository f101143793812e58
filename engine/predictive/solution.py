"""The result of a predictive simulation, sealed unless it converged (as Moco's MocoSolution).

Every accessor of the motion raises ``UnconvergedSolutionError`` for a solution whose solve did not
converge (or was cancelled) until ``unseal()`` is called, so a failed solve cannot be shown as a
result by accident. Angles are in degrees and speeds in deg/s at this interface.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from engine import __version__ as ENGINE_VERSION

from .body import JOINTS, PatientBody
from .conditions import Condition
from .guesses import InitialGuess
from .musculoskeletal import COST_TERMS, ActuatorLayout, NodeFunctions
from .pelvis import PelvicTilts, pelvis_tilt_deg
from .plausibility import HipLoadCheck
from .transcription import PhaseSpec

#: OpenSim coordinate names (Rajagopal / gait2392) of the six joints in a .mot file
OPENSIM_COORDINATES = {"ankle": "ankle_angle_r", "knee": "knee_angle_r", "hip": "hip_flexion_r",
                           "lumbar": "lumbar_extension", "shoulder": "arm_flex_r", "elbow": "elbow_flex_r"}
#: sign that turns our flexion-positive angle into the Rajagopal coordinate's sense (knee_angle_r
#: is positive in flexion there, lumbar_extension positive in extension)
_OPENSIM_SIGN = {"ankle": 1.0, "knee": 1.0, "hip": 1.0, "lumbar": -1.0, "shoulder": 1.0, "elbow": 1.0}


#: the movement ends when the centre of mass is within this fraction of its excursion of the end
DURATION_COM_FRACTION_LEFT = 0.02


class UnconvergedSolutionError(RuntimeError):
    """Reading the motion of a solution that did not converge, without ``unseal()``."""


@dataclass(frozen=True)
class PhaseResult:
    """One phase on its mesh nodes: SI units, rad; forces in N (world frame unless stated)."""

    name: str
    time_s: np.ndarray
    q_rad: np.ndarray  # (6, n)
    qd_rad_s: np.ndarray
    qdd_rad_s2: np.ndarray
    activations: np.ndarray  # (n_a, n)
    chair_force_N: np.ndarray  # (2, n) on the buttocks
    ground_force_N: np.ndarray  # (2, n) on both feet
    cop_x_m: np.ndarray  # (n,) anterior of the ankle
    hip_force_head_femur_N: np.ndarray  # (3, n) on ONE femoral head, femur frame
    knee_force_N: np.ndarray  # (2, n) net, both legs, world
    muscle_forces_N: np.ndarray  # (21, n) one leg
    torques_Nm: np.ndarray  # (6, n) actuator torques, both sides
    hand_m: np.ndarray  # (2, n)
    com_m: np.ndarray  # (2, n) whole-body centre of mass
    cost_terms: np.ndarray  # (len(COST_TERMS), n) integrands
    duration_s: float


def evaluate_phase(spec: PhaseSpec, node: NodeFunctions, blocks: dict[str, np.ndarray],
                   node_p: np.ndarray, t0_s: float, layout: ActuatorLayout) -> PhaseResult:
    tag = spec.name
    n = spec.intervals + 1
    q, qd, qdd = blocks[f"{tag}_q"], blocks[f"{tag}_qd"], blocks[f"{tag}_qdd"]
    a, fx, duration = blocks[f"{tag}_a"], blocks[f"{tag}_fx"], float(blocks[f"{tag}_T"][0, 0])
    out = node.outputs.map(n)(q, qd, qdd, a, fx, blocks[f"{tag}_fh"], node_p)
    chair, ground, cop, hip, muscles, torques, terms, hand, knee, com = (np.asarray(o) for o in out)
    return PhaseResult(tag, t0_s + duration * spec.node_fractions, q, qd, qdd, a, chair, ground, cop.ravel(),
                       hip, knee, muscles, torques, hand, com, terms, duration)


def _trunk_lean_deg(q_deg: np.ndarray) -> np.ndarray:
    """Forward lean of the trunk (L4-L5 -> shoulder) from the vertical, deg, from (6, n) angles in deg."""
    ankle, knee, hip, lumbar = (q_deg[JOINTS.index(j)] for j in ("ankle", "knee", "hip", "lumbar"))
    return ankle - knee + hip + lumbar


def _join(parts: list[np.ndarray]) -> np.ndarray:
    """Concatenate phases along time, dropping each later phase's first (shared) node: the series
    have one value per instant, so their time increases strictly. The dropped node is a second,
    equally real value at the join wherever the NLP does not tie the phases (activations, q̈, the
    seat's and the hip's forces; q and q̇ are continuous), so statistics read ``_every_node``."""
    return np.concatenate([parts[0]] + [p[..., 1:] for p in parts[1:]], axis=-1)


@dataclass
class Solution:
    """A predicted motion. Read ``converged`` first: accessors raise unless it is True."""

    activity: str
    condition: Condition
    body: PatientBody
    converged: bool
    ipopt_status: str
    iterations: int
    solve_time_s: float
    build_time_s: float
    solve_cpu_time_s: float
    objective: float
    phases: list[PhaseResult]
    activation_names: tuple[str, ...]
    muscle_names: tuple[str, ...]
    hip_adduction_deg: float
    hip_rotation_deg: float
    initial_guess: InitialGuess
    model_version: str
    decision_blocks: dict[str, np.ndarray] = field(repr=False)
    lift_off: bool = True
    negligible_speed_deg_s: float = 5.0
    code_version: str = ENGINE_VERSION
    #: the seat's Coulomb friction coefficient the problem enforced (None: no friction cone)
    chair_friction_coefficient: float | None = None
    #: the patient's pelvic tilts the problem's boundary postures used (None: the model's pelvis)
    pelvic_tilts: PelvicTilts | None = None
    _unsealed: bool = False

    @property
    def guess_source(self) -> str:
        """Where the initial guess came from, in words (``InitialGuess.label``)."""
        return self.initial_guess.label

    # --- sealing ----------------------------------------------------------------------------------
    def unseal(self) -> Solution:
        """Allow reading a non-converged solution (for diagnosis only)."""
        self._unsealed = True
        return self

    @property
    def sealed(self) -> bool:
        return not (self.converged or self._unsealed)

    def _check(self) -> None:
        if self.sealed:
            raise UnconvergedSolutionError(
                f"{self.activity} solve did not converge (IPOPT: {self.ipopt_status}); "
                "check Solution.converged or call unseal() to inspect it")

    def _series(self, attr: str) -> np.ndarray:
        self._check()
        return _join([getattr(p, attr) for p in self.phases])

    def _every_node(self, attr: str) -> np.ndarray:
        """Every phase's nodes in time order, both sides of each join included (the same instant
        twice): what a peak or any other statistic is taken over."""
        self._check()
        return np.concatenate([getattr(p, attr) for p in self.phases], axis=-1)

    # --- the motion ---------------------------------------------------------------------------------
    @property
    def time_s(self) -> np.ndarray:
        return self._series("time_s")

    @property
    def joint_angles_deg(self) -> dict[str, np.ndarray]:
        q = np.degrees(self._series("q_rad"))
        return {j: q[i] for i, j in enumerate(JOINTS)}

    @property
    def joint_velocities_deg_s(self) -> dict[str, np.ndarray]:
        qd = np.degrees(self._series("qd_rad_s"))
        return {j: qd[i] for i, j in enumerate(JOINTS)}

    @property
    def activations(self) -> dict[str, np.ndarray]:
        a = self._series("activations")
        return {name: a[i] for i, name in enumerate(self.activation_names)}

    @property
    def chair_force_N(self) -> np.ndarray:
        """(n, 2) force of the chair on the buttocks (anterior, up), N."""
        return self._series("chair_force_N").T

    @property
    def foot_force_N(self) -> np.ndarray:
        """(n, 2) ground force on both feet (anterior, up), N."""
        return self._series("ground_force_N").T

    @property
    def centre_of_mass_m(self) -> np.ndarray:
        """(n, 2) whole-body centre of mass (anterior, up), m, world frame."""
        return self._series("com_m").T

    @property
    def centre_of_pressure_m(self) -> np.ndarray:
        return self._series("cop_x_m")

    @property
    def hip_force_on_head_femur_N(self) -> np.ndarray:
        """(n, 3) force on one (right) femoral head, femur frame X ant, Y sup, Z lat (N)."""
        return self._series("hip_force_head_femur_N").T

    @property
    def muscle_forces_N(self) -> dict[str, np.ndarray]:
        f = self._series("muscle_forces_N")
        return {name: f[i] for i, name in enumerate(self.muscle_names)}

    @property
    def torques_Nm(self) -> dict[str, np.ndarray]:
        t = self._series("torques_Nm")
        return {j: t[i] for i, j in enumerate(JOINTS)}

    @property
    def trunk_lean_deg(self) -> np.ndarray:
        """Forward lean of the trunk (L4-L5 -> shoulder) from the vertical, deg."""
        return _trunk_lean_deg(np.degrees(self._series("q_rad")))

    @property
    def pelvic_tilt_deg(self) -> np.ndarray:
        """Anterior tilt of the pelvis segment from the upright standing pelvis, deg
        (``pelvis``; HIP-CONVENTIONS sign, positive anterior)."""
        return pelvis_tilt_deg(self._series("q_rad"))

    @property
    def peak_hip_contact_force_bw(self) -> float:
        """Largest resultant force on one femoral head over every node, both sides of a join
        included, body weights. Without activation dynamics the optimum switches at a join (the
        stoop's pick-up, the sit-to-stand's lift-off), and the later phase's first node can carry
        the larger force (docs/validation.md, "Activation dynamics at the turn")."""
        hip = np.linalg.norm(self._every_node("hip_force_head_femur_N"), axis=0)
        return float(hip.max() / self.body.weight_N)

    @property
    def peak_hip_contact_force_time_s(self) -> float:
        """When ``peak_hip_contact_force_bw`` occurs, s (a join's instant when it is at a join)."""
        hip = np.linalg.norm(self._every_node("hip_force_head_femur_N"), axis=0)
        return float(self._every_node("time_s")[int(np.argmax(hip))])

    @property
    def lift_off_s(self) -> float | None:
        self._check()
        return float(self.phases[0].time_s[-1]) if self.lift_off else None

    @property
    def duration_s(self) -> float:
        """Duration of the movement (s): until the whole-body centre of mass has completed 98 % of
        its vertical excursion for good (rise of a sit-to-stand; return to standing height after a
        stoop). The motion then creeps into the exact final posture, which the thesis's 6 s
        horizon includes but an observer would not count as part of the movement."""
        t = self.time_s
        height = self._series("com_m")[1]
        distance = np.abs(height - height[-1])
        threshold = DURATION_COM_FRACTION_LEFT * distance.max()
        outside = np.nonzero(distance > threshold)[0]
        if outside.size == 0:
            return 0.0
        k = int(outside[-1])
        if k + 1 >= t.size:
            return float(t[-1])
        frac = (distance[k] - threshold) / max(distance[k] - distance[k + 1], 1e-12)
        return float(t[k] + frac * (t[k + 1] - t[k]))

    @property
    def settling_time_s(self) -> float:
        """Time (s) after which every joint speed stays below ``negligible_speed_deg_s``."""
        t = self.time_s
        speed = np.abs(np.degrees(self._series("qd_rad_s"))).max(axis=0)
        moving = np.nonzero(speed >= self.negligible_speed_deg_s)[0]
        if moving.size == 0:
            return 0.0
        k = int(moving[-1])
        if k + 1 >= t.size:
            return float(t[-1])
        s0, s1 = speed[k], speed[k + 1]
        frac = (s0 - self.negligible_speed_deg_s) / max(s0 - s1, 1e-12)
        return float(t[k] + frac * (t[k + 1] - t[k]))

    @property
    def movement_end_s(self) -> float:
        """End of the movement (s): the first mesh node at or after ``settling_time_s``. After it
        the problem's horizon (``end_time_s``) holds quiet standing, the same posture at rest, which
        ``to_json(movement_only=True)`` and ``frames_columns(movement_only=True)`` leave out."""
        return float(self.time_s[self._movement_nodes - 1])

    @property
    def _movement_nodes(self) -> int:
        t = self.time_s
        return int(min(t.size, np.searchsorted(t, self.settling_time_s - 1e-9) + 1))

    @property
    def end_time_s(self) -> float:
        """End of the simulated interval (s): the problem's horizon."""
        self._check()
        return float(self.phases[-1].time_s[-1])

    @property
    def costs_by_term(self) -> dict[str, float]:
        """Integral of each cost term over the motion (trapezoidal), dimensionless."""
        self._check()
        totals = dict.fromkeys(COST_TERMS, 0.0)
        for ph in self.phases:
            for i, name in enumerate(COST_TERMS):
                totals[name] += float(np.trapezoid(ph.cost_terms[i], ph.time_s))
        return totals

    # --- summaries and exports ------------------------------------------------------------------------
    def summary(self) -> dict:
        """Scalar results (the CLI JSON keys without the time series)."""
        base = {
            "activity": self.activity,
            "condition": json.loads(self.condition.to_json()),
            "body": {"height_m": self.body.height_m, "mass_kg": self.body.mass_kg, "sex": self.body.sex},
            "converged": self.converged,
            "ipopt_status": self.ipopt_status,
            "iterations": self.iterations,
            "solve_time_s": self.solve_time_s,
            "build_time_s": self.build_time_s,
            "solve_cpu_time_s": self.solve_cpu_time_s,
            "initial_guess": self.guess_source,
            # 0: the hip was driven by a torque-generator pair and the contact force lacks muscles
            "hip_muscle_count": len(self.muscle_names),
            "model_version": self.model_version,
            "code_version": self.code_version,
        }
        if self.chair_friction_coefficient is not None:
            base["chair_friction_coefficient"] = self.chair_friction_coefficient
        if self.pelvic_tilts is not None:
            base["pelvic_tilts"] = self.pelvic_tilts.to_json()
        if self.sealed:
            return base
        ang = self.joint_angles_deg
        # peaks over every node, both sides of a join (q is continuous there, the hip force is not)
        q_deg = np.degrees(self._every_node("q_rad"))
        peak = {j: float(q_deg[i].max()) for i, j in enumerate(JOINTS)}
        peak_hip_bw = self.peak_hip_contact_force_bw
        weight = self.body.weight_N
        base.update(
            duration_s=self.duration_s,
            settling_time_s=self.settling_time_s,
            lift_off_s=self.lift_off_s,
            peak_hip_flexion_deg=peak["hip"],
            peak_knee_flexion_deg=peak["knee"],
            peak_lumbar_flexion_deg=peak["lumbar"],
            peak_trunk_lean_deg=float(_trunk_lean_deg(q_deg).max()),
            peak_hip_contact_force_bw=peak_hip_bw,
            movement_end_s=self.movement_end_s,
            simulated_until_s=self.end_time_s,
            hip_load_check=HipLoadCheck(peak_hip_bw).to_json(),
            chair_force_start_bw=float(self.chair_force_N[0, 1] / weight),
            start_hip_flexion_deg=float(ang["hip"][0]),
            start_pelvic_tilt_deg=float(self.pelvic_tilt_deg[0]),
            end_pelvic_tilt_deg=float(self.pelvic_tilt_deg[-1]),
            objective=self.objective,
            costs_by_term=self.costs_by_term,
        )
        return base

    def to_json(self, movement_only: bool = False) -> str:
        """Summary plus the time series (deg, deg/s, N); a failed solve carries no motion.
        ``movement_only``: the series end at ``movement_end_s`` (``series_until_s`` says so)."""
        data = self.summary()
        if not self.sealed:
            n = self._movement_nodes if movement_only else self.time_s.size

            def cut(values: np.ndarray) -> list:
                return values[:n].tolist()

            data["series_until_s"] = float(self.time_s[n - 1])
            data["series"] = {
                "time_s": cut(self.time_s),
                "joint_angles_deg": {k: cut(v) for k, v in self.joint_angles_deg.items()},
                "joint_velocities_deg_s": {k: cut(v) for k, v in self.joint_velocities_deg_s.items()},
                "activations": {k: cut(v) for k, v in self.activations.items()},
                "chair_force_N": cut(self.chair_force_N),
                "foot_force_N": cut(self.foot_force_N),
                "hip_force_on_head_femur_N": cut(self.hip_force_on_head_femur_N),
                "torques_Nm": {k: cut(v) for k, v in self.torques_Nm.items()},
            }
        return json.dumps(data)

    def to_mot(self, path: str | Path) -> None:
        """OpenSim motion file of the coordinates (inDegrees=yes, OpenSim sign conventions)."""
        t = self.time_s
        ang = self.joint_angles_deg
        columns = ["time"] + [OPENSIM_COORDINATES[j] for j in JOINTS]
        rows = np.column_stack([t] + [_OPENSIM_SIGN[j] * ang[j] for j in JOINTS])
        header = (f"{self.activity}\nversion=1\nnRows={rows.shape[0]}\nnColumns={rows.shape[1]}\n"
                  "inDegrees=yes\nendheader\n" + "\t".join(columns) + "\n")
        body = "\n".join("\t".join(f"{v:.6f}" for v in row) for row in rows)
        Path(path).write_text(header + body + "\n")

    def to_hip_motion(self, name: str | None = None):
        """The predicted hip kinematics and contact force as a ``engine.hip.motion.Motion``
        (right hip), ready for the AID/AED and cup optimisation of ``engine.hip``: every node, each
        phase join's second value after its first (``frames_columns`` merged with
        ``join_frames_columns``), so the search sees the join's worst instant."""
        from engine.frames import ANGLE_COLUMNS, FORCE_COLUMNS, TIME_COLUMN, merge_frames
        from engine.hip.motion import Motion

        every = merge_frames(self.frames_columns(), self.join_frames_columns())
        flexion, adduction, rotation = (every[c] for c in ANGLE_COLUMNS)
        return Motion(
            name=name or f"{self.activity}:{self.condition.name}",
            time_s=every[TIME_COLUMN],
            hip_flexion_deg=flexion,
            hip_adduction_deg=adduction,
            hip_rotation_deg=rotation,
            force_on_head_femur_N=np.column_stack([every[c] for c in FORCE_COLUMNS]),
            body_weight_N=self.body.weight_N,
        )

    def frames_columns(self, movement_only: bool = False) -> dict[str, np.ndarray]:
        """The frames columns (``engine.frames``) of this motion: right hip, N on the head;
        ``movement_only``: until ``movement_end_s``, without the quiet standing after it."""
        from engine.frames import frames_columns

        n = self._movement_nodes if movement_only else self.time_s.size
        return frames_columns(self.time_s[:n], self.joint_angles_deg["hip"][:n], self.hip_adduction_deg,
                              self.hip_rotation_deg, self.hip_force_on_head_femur_N[:n], self.body.weight_N)

    def join_frames_columns(self, movement_only: bool = False) -> dict[str, np.ndarray]:
        """The frames columns of each phase join's second node (the later phase's first), which the
        series and ``frames_columns`` leave out (``_join``): the same instant as the previous frame,
        q continuous, but the hip force of the later phase (no activation dynamics: it can jump).
        A cup search over every node takes ``engine.frames.merge_frames`` of both;
        ``movement_only``: the joins up to ``movement_end_s``."""
        from engine.frames import frames_columns

        self._check()
        end_s = self.movement_end_s if movement_only else self.end_time_s
        joins = [p for p in self.phases[1:] if p.time_s[0] <= end_s + 1e-12]
        time_s = np.array([p.time_s[0] for p in joins], float)
        flexion = np.array([np.degrees(p.q_rad[JOINTS.index("hip"), 0]) for p in joins], float)
        force = np.array([p.hip_force_head_femur_N[:, 0] for p in joins], float).reshape(len(joins), 3)
        return frames_columns(time_s, flexion, self.hip_adduction_deg, self.hip_rotation_deg, force,
                              self.body.weight_N)

    def to_frames_csv(self, path: str | Path) -> None:
        """The frames CSV (docs/conventions.md): time, hip angles (deg), force on the head (N), body weight."""
        from engine.frames import frames_csv_text

        Path(path).write_text(frames_csv_text(self.frames_columns()))
