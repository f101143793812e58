"""The predictive problems as data: sit-to-stand (eqs. 4.8-4.11) and stooping/lifting (eqs. 4.14-4.15).

A ``ProblemSpec`` names the phases, each with its duration bounds, mesh and ``Goals`` (the cost
terms of eqs. 4.10-4.13 it integrates), whether the motion starts seated on a chair, the pick-up
of the stoop and the hand load; ``SIT_TO_STAND`` and ``STOOP`` are the thesis's two problems.
``prepare(spec, body, condition, settings)`` builds (or takes from the cache) the NLP and sets
its parameters; ``solve(prepared)`` runs IPOPT from the library or the cold guess.

Sit-to-stand, two phases (thesis Fig. 4.3), the first of free duration:
  1. seated (eqs. 4.6-4.7 at the seat point under the proximal thighs; no slip: its horizontal
     position is fixed), from the seated posture at rest (zero speeds and accelerations) until
     lift-off, where the chair force reaches zero (tissue strain delta = 0); cost J1 (eq. 4.10)
     plus the condition's ``seated_posture_weight`` term (see ``conditions``);
  2. free of the chair (delta <= 0) until quiet standing: the standing posture at rest with zero
     accelerations; cost J2 (eq. 4.11) plus the condition's pain terms (eqs. 4.12-4.13).
As in the thesis the second stage ends at t_f = 6 s, late enough not to force the duration. The
movement's duration is reported as the time the centre of mass completes 98 % of its rise
(``Solution.duration_s``), the time speeds fall below 5 deg/s as ``settling_time_s``. The second
stage's mesh is graded (each interval 8 % longer than the previous one) so that the nodes are
where the motion is. The seat height follows from the seated posture with the tissue compressed
to carry 80 % of body weight (thesis §4.2.1); ``chair_height_scale`` then moves the seat and the
knee angle of the seated posture (thesis §4.3.2).

Stooping/lifting: standing at rest -> bend down until the hands reach h_target (eq. 4.14, the hand
height of the chain with the angles of eq. 4.15) -> rise to standing at rest; 5 kg in each hand;
both phases cost J2 with the pain terms; the bending duration is free and the rise ends at 6 s.
The hands are at rest where they take the load (their velocity is zero at the end of bending):
the thesis leaves the grip phase out, so the pick-up is an instant, and a hand cannot take a load
while moving past it. No hamstring is ever longer than at the end of a straight-leg raise
(``HAMSTRING_LIMIT_DEG``): without that range a stoop could bend the hip to 106 deg with the knee
hyperextended, which no body can. Why its hip contact force is high: docs/validation.md,
"Predictive problems".

Everywhere: joint limits, activations in [0, 1], the centre of pressure within the foot and a
non-negative vertical ground force (eq. 4.9).

Solving: the NLP of a problem structure (the spec, locked joints, which pain terms, held hip
adduction/rotation, and for the unexpanded solver the body) is built once per process and cached;
every condition field is a parameter value, so a what-if re-solve skips the build and costs only
IPOPT's iterations. ``SolverSettings.expand`` chooses between the two solvers (build time against
time per iteration: docs/validation.md, "Predictive problems").
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import Any

import casadi as ca
import numpy as np

from . import guesses as guess_library
from . import hip_muscles
from .actuators import BUTTOCK_CONTACT, ActivationDynamics
from .body import (
    BODY_PARAMETERS,
    JOINTS,
    REFERENCE_BODY,
    PatientBody,
    SagittalBody,
    sagittal_body,
    symbolic_body,
)
from .conditions import CHAIR_HEIGHT_SCALE_RANGE, HEALTHY, Condition
from .guesses import GuessSource, InitialGuess
from .model import N_DOF, build_dynamics
from .musculoskeletal import (
    JOINT_INDEX,
    N_NODE_PARAMETERS,
    ActuatorLayout,
    Goals,
    NodeFunctions,
    actuator_layout,
    build_node_functions,
    node_parameter_values,
)
from .pelvis import PelvicTilts, check_within_limits, with_pelvis_tilt
from .progress import CancelFn, IterationMonitor, ProgressFn
from .solution import PhaseResult, Solution, evaluate_phase
from .transcription import PhaseSpec, Transcription, VariableBounds

__all__ = [
    "SIT_TO_STAND", "STOOP", "ColdGuess", "Goals", "PhaseSpec", "PickUp", "PredictionOptions", "PreparedProblem",
    "ProblemSpec", "SolverSettings", "prepare", "solve", "solve_sit_to_stand", "solve_stoop",
]

#: 2: each hip unit's own calibrated passive curve (``passive_curves``); 3: the hamstrings'
#: passive curves recalibrated in deep hip flexion and the stoop's hamstring range
MODEL_VERSION = "sagittal-6dof-21hip-3"
#: end of the problem (thesis: t_f = 6 s, "sufficiently large" not to force the duration)
QUIET_STANDING_UNTIL_S = 6.0
LAST_PHASE_MESH_GROWTH = 1.08
#: mesh intervals per phase unless a caller asks for another mesh
DEFAULT_MESH_INTERVALS = 25
#: the motion is over once every joint is slower than this (thesis: "joint speeds negligible")
NEGLIGIBLE_SPEED_DEG_S = 5.0
#: a library guess that has not converged after this many iterations is abandoned for the cold
#: guess (docs/validation.md, "Predictive problems")
WARM_START_ITERATION_LIMIT = 120
#: IPOPT's bound_push for a start from the library (``SolverSettings.warm_started``)
WARM_BOUND_PUSH = 1e-3
#: IPOPT's initial barrier parameter for a start from the library, monotone barrier strategy
#: (``SolverSettings.warm_started``)
WARM_MU_INIT = 1e-5
#: fraction of body weight on the chair when seated still (thesis §4.2.1, ref. [187])
SEATED_CHAIR_LOAD_BW = 0.8
STANDING_DEG = {"ankle": 0.0, "knee": 0.0, "hip": 0.0, "lumbar": 0.0, "shoulder": 0.0, "elbow": 0.0}
#: seated reference posture: the average initial posture of the thesis's healthy sit-to-stand
SEATED_REFERENCE_DEG = {"ankle": 12.0, "knee": 100.0, "hip": 75.0, "lumbar": 0.0, "shoulder": 0.0, "elbow": 20.0}
JOINT_LIMITS_DEG = {"ankle": (-30.0, 40.0), "knee": (-5.0, 120.0), "hip": (-30.0, 120.0),
                        "lumbar": (-30.0, 70.0), "shoulder": (-60.0, 170.0), "elbow": (-10.0, 150.0)}
MAX_SPEED_RAD_S = 15.0
MAX_ACCELERATION_RAD_S2 = 400.0
#: the stooping task: hands to this fraction of body height above the ground, 5 kg per hand
#: (thesis §4.4 gives the load but no height)
STOOP_HAND_HEIGHT_FRACTION = 0.15
STOOP_LOAD_PER_HAND_KG = 5.0
#: the hands come to rest where they take the load (see the module docstring)
STOOP_HANDS_AT_REST_AT_PICK_UP = True
#: the seat height (m) of a problem without a chair: far below the feet, so no contact
NO_SEAT_HEIGHT_M = -10.0
#: the hamstrings are never longer than at this (hip flexion, knee flexion) in deg: the upper end of
#: a passive straight-leg raise (80-90 deg leg elevation is quoted as normal, and includes some pelvic
#: rotation; measured means are lower, e.g. 57 +- 17 deg in Boyd et al. 2012, BMC Musculoskelet
#: Disord 13:245); docs/validation.md, "Predictive problems", "A stoop a body could do"
HAMSTRING_LIMIT_DEG = (80.0, 0.0)
#: default patient hip adduction and rotation (deg) for the hip contact force in the femur frame
DEFAULT_HIP_ADDUCTION_DEG = 0.0
DEFAULT_HIP_ROTATION_DEG = 0.0

# Phase duration bounds (s). The thesis fixes only the end, t_f = 6 s (§4.3.1), and leaves the
# phase durations free; these bounds are this model's choice (since its first version), wide
# around the optima (no reference solve has a phase at a bound: docs/validation.md, "Predictive
# problems"); a healthy lift-off comes at about a third of the rise (thesis §4.2.1, ref. [188]).
#: before lift-off (sit-to-stand's first phase)
SEATED_DURATION_BOUNDS_S = (0.15, 3.0)
#: bending down to the pick-up (the stoop's first phase)
BENDING_DURATION_BOUNDS_S = (0.3, 3.0)
#: the last phase (the rise to quiet standing) lasts at least this long; at most, the horizon
#: less the shortest first phase (``last_phase_duration_bounds_s``)
RISING_MIN_DURATION_S = 2.0


def last_phase_duration_bounds_s(first_phase_bounds_s: tuple[float, float]) -> tuple[float, float]:
    """Duration bounds (s) of the last phase after a first phase with ``first_phase_bounds_s``: from
    ``RISING_MIN_DURATION_S`` to the horizon ``QUIET_STANDING_UNTIL_S`` less the first's minimum."""
    return RISING_MIN_DURATION_S, QUIET_STANDING_UNTIL_S - first_phase_bounds_s[0]


#: J1 (eq. 4.10) plus the condition's seated posture term (a deviation, see ``conditions``)
J1_SEATED = Goals(effort=1.0, ankle_knee_speed=1.0, speed=1.0, seated_posture=1.0)
#: J2 (eq. 4.11) plus the pain terms (eqs. 4.12-4.13)
J2_WITH_PAIN = Goals(effort=1.0, speed=1.0, posture=1.0, pain=1.0)


@dataclass(frozen=True, kw_only=True)
class PickUp:
    """The stoop's pick-up at the end of phase ``phase``: the hands at ``hand_height_fraction`` of
    body height above the ground (eqs. 4.14-4.15); ``hands_at_rest``: their velocity is zero there."""

    phase: str
    hand_height_fraction: float = STOOP_HAND_HEIGHT_FRACTION
    hands_at_rest: bool = STOOP_HANDS_AT_REST_AT_PICK_UP


@dataclass(frozen=True, kw_only=True)
class ColdGuess:
    """The cold initial guess: a straight path in joint space start -> middle -> final posture,
    one leg per phase, each reached within ``reach_s`` of its phase start and then held.

    ``phase_durations_s``: the guessed phase durations (s, one per phase); the middle posture is
    ``middle_posture_deg`` (joint, deg) pairs if given, else the start posture with the hip flexed
    by ``middle_hip_lean_deg`` more (lean forward before lift-off).
    """

    phase_durations_s: tuple[float, ...]
    middle_posture_deg: tuple[tuple[str, float], ...] | None = None
    middle_hip_lean_deg: float = 0.0
    reach_s: float = 1.5


@dataclass(frozen=True, kw_only=True)
class ProblemSpec:
    """One predictive problem as data (eqs. 4.8-4.9 with the phases' goals).

    ``activity``: the name of the motion (the guess library's key, ``Solution.activity``);
    ``phases``: in time order, the last one ending in quiet standing at ``end_time_s``;
    ``seated_start``: starts seated at rest on the chair (the first phase in chair contact, the
    others clear of it: the lift-off constraints), else standing at rest; ``pick_up``: the stoop's
    hand target; ``hand_load_per_hand_kg``: carried in each hand in every phase (kg);
    ``hamstring_limit_deg``: the hamstrings' range (see the field); ``activation_dynamics``: an
    experiment, off (None) by default: the activations follow excitations with first-order dynamics
    (``actuators.ActivationDynamics``; not in the thesis; measured: docs/validation.md, "A stoop a body
    could do").
    Re-weight a goal with ``reweighted`` (``dataclasses.replace`` on the phase's goals).
    """

    activity: str
    phases: tuple[PhaseSpec, ...]
    cold_guess: ColdGuess
    seated_start: bool = False
    pick_up: PickUp | None = None
    hand_load_per_hand_kg: float = 0.0
    end_time_s: float = QUIET_STANDING_UNTIL_S
    #: (hip, knee) flexion in deg at which the hamstrings reach their longest: at every node no
    #: hamstring unit is longer than there (a straight-leg-raise range); None: no such limit
    hamstring_limit_deg: tuple[float, float] | None = None
    activation_dynamics: ActivationDynamics | None = None

    def __post_init__(self) -> None:
        names = [ph.name for ph in self.phases]
        if len(names) < 2 or len(set(names)) != len(names):
            raise ValueError(f"{self.activity}: phases {names} must be two or more, with distinct names")
        if len(self.cold_guess.phase_durations_s) != len(self.phases):
            raise ValueError(f"{self.activity}: cold_guess.phase_durations_s needs one duration per phase")
        contact = [ph.chair_contact for ph in self.phases]
        if contact != ([True] + [False] * (len(self.phases) - 1) if self.seated_start else [False] * len(self.phases)):
            raise ValueError(f"{self.activity}: only the first phase of a seated start is in chair contact")
        if self.pick_up is not None and self.pick_up.phase not in names:
            raise ValueError(f"{self.activity}: pick_up.phase {self.pick_up.phase!r} is not one of {names}")
        if not self.hand_load_per_hand_kg >= 0.0:
            raise ValueError(f"{self.activity}: hand_load_per_hand_kg={self.hand_load_per_hand_kg} must be >= 0")

    def phase(self, name: str) -> PhaseSpec:
        for ph in self.phases:
            if ph.name == name:
                return ph
        raise KeyError(f"{self.activity} has no phase {name!r}")

    def reweighted(self, phase: str, **goals: float) -> ProblemSpec:
        """A copy with some goal weights of one phase changed, e.g. ``reweighted("rising", speed=2.0)``."""
        self.phase(phase)
        return replace(self, phases=tuple(replace(ph, goals=replace(ph.goals, **goals)) if ph.name == phase else ph
                                          for ph in self.phases))

    def with_mesh_intervals(self, intervals: int) -> ProblemSpec:
        """A copy with ``intervals`` mesh intervals in every phase."""
        return replace(self, phases=tuple(replace(ph, intervals=intervals) for ph in self.phases))


SIT_TO_STAND = ProblemSpec(
    activity="sit_to_stand",
    phases=(
        PhaseSpec(name="seated", duration_bounds_s=SEATED_DURATION_BOUNDS_S, goals=J1_SEATED,
                  intervals=DEFAULT_MESH_INTERVALS, chair_contact=True),
        PhaseSpec(name="rising", duration_bounds_s=last_phase_duration_bounds_s(SEATED_DURATION_BOUNDS_S),
                  goals=J2_WITH_PAIN, intervals=DEFAULT_MESH_INTERVALS, mesh_growth=LAST_PHASE_MESH_GROWTH),
    ),
    seated_start=True,
    cold_guess=ColdGuess(phase_durations_s=(0.6, 5.4), middle_hip_lean_deg=15.0),
)

STOOP = ProblemSpec(
    activity="stoop",
    phases=(
        PhaseSpec(name="bending", duration_bounds_s=BENDING_DURATION_BOUNDS_S, goals=J2_WITH_PAIN,
                  intervals=DEFAULT_MESH_INTERVALS),
        PhaseSpec(name="rising", duration_bounds_s=last_phase_duration_bounds_s(BENDING_DURATION_BOUNDS_S),
                  goals=J2_WITH_PAIN, intervals=DEFAULT_MESH_INTERVALS, mesh_growth=LAST_PHASE_MESH_GROWTH),
    ),
    pick_up=PickUp(phase="bending"),
    hand_load_per_hand_kg=STOOP_LOAD_PER_HAND_KG,
    hamstring_limit_deg=HAMSTRING_LIMIT_DEG,
    cold_guess=ColdGuess(phase_durations_s=(1.0, 5.0), middle_posture_deg=(
        ("ankle", 15.0), ("knee", 60.0), ("hip", 90.0), ("lumbar", 20.0), ("shoulder", 10.0), ("elbow", 0.0))),
)


@dataclass(frozen=True)
class SolverSettings:
    """IPOPT settings: mumps, exact Hessian, adaptive barrier update (the choices and their
    measurements: docs/validation.md, "Predictive problems")."""

    max_iterations: int = 500
    tolerance: float = 1e-6
    constraint_tolerance: float = 1e-6
    #: a flat optimum is accepted once optimal to ``acceptable_tolerance`` for
    #: ``acceptable_iterations`` iterations, feasibility still to ``constraint_tolerance``
    acceptable_tolerance: float = 1e-4
    acceptable_iterations: int = 10
    mu_strategy: str = "adaptive"
    #: how far IPOPT pushes the initial point inside the bounds (IPOPT's bound_push and
    #: bound_frac; default 0.01); a library start uses ``warm_started()``
    bound_push: float = 0.01
    #: IPOPT's initial barrier parameter (None: IPOPT's default 0.1); used with
    #: ``mu_strategy="monotone"`` by ``warm_started()``
    mu_init: float | None = None
    #: True: the whole NLP is expanded to one SX graph before IPOPT (slow to build, fast to
    #: iterate); the body is then a parameter and one build serves every patient (the worker's
    #: choice). False: the body is built in as constants, the per-node functions are mapped (quick
    #: to build, slower iterations).
    expand: bool = False

    def warm_started(self) -> SolverSettings:
        """Settings for a start from a solved case: the guess is moved less far from its active
        bounds (``WARM_BOUND_PUSH``), and the barrier starts small (``WARM_MU_INIT``) and decreases
        monotonically (a solved case is already near the central path of the new problem)."""
        return replace(self, bound_push=WARM_BOUND_PUSH, mu_strategy="monotone", mu_init=WARM_MU_INIT)


# --- the parameter vector ----------------------------------------------------------------------------
@dataclass(frozen=True)
class ParameterLayout:
    """Named blocks of the NLP's parameter vector p, in order: ``node`` (the node functions'
    condition weights, seat height and body, ``musculoskeletal.node_parameter_values``),
    ``start_posture_rad`` (6), ``buttock_x_m`` (1, the seat point's fixed horizontal position),
    ``hand_target_m`` (1, h_target of eq. 4.14) and, in a problem with the patient's pelvic tilts,
    ``final_posture_rad`` (6, the standing posture)."""

    blocks: tuple[tuple[str, int], ...]

    @classmethod
    def for_problem(cls, final_posture_parameter: bool) -> ParameterLayout:
        blocks = (("node", N_NODE_PARAMETERS), ("start_posture_rad", N_DOF), ("buttock_x_m", 1), ("hand_target_m", 1))
        return cls(blocks + ((("final_posture_rad", N_DOF),) if final_posture_parameter else ()))

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.blocks)

    @property
    def size(self) -> int:
        return sum(n for _, n in self.blocks)

    def __contains__(self, name: str) -> bool:
        return name in self.names

    def _range(self, name: str) -> tuple[int, int]:
        start = 0
        for block, n in self.blocks:
            if block == name:
                return start, start + n
            start += n
        raise KeyError(f"no parameter block {name!r}; blocks: {', '.join(self.names)}")

    def part(self, p, name: str):
        """Block ``name`` of ``p`` (a symbol or values): one entry for a block of size 1."""
        start, stop = self._range(name)
        return p[start] if stop == start + 1 else p[start:stop]

    def body_part(self, p):
        """The patient's body within the ``node`` block (``body.BODY_PARAMETERS``)."""
        _start, stop = self._range("node")
        return p[stop - len(BODY_PARAMETERS):stop]

    def node_parameters(self, p):
        """The node functions' p: ``node``, then ``final_posture_rad`` when the problem has it."""
        if "final_posture_rad" in self:
            parts = (self.part(p, "node"), self.part(p, "final_posture_rad"))
            return ca.vertcat(*parts) if isinstance(p, ca.MX) else np.concatenate(parts)
        return self.part(p, "node")

    def values(self, **blocks: np.ndarray | float) -> np.ndarray:
        """p from a value per block name."""
        if set(blocks) != set(self.names):
            raise ValueError(f"parameter blocks {sorted(blocks)} are not {sorted(self.names)}")
        parts = [np.atleast_1d(np.asarray(blocks[name], dtype=float)) for name in self.names]
        for (name, n), part in zip(self.blocks, parts):
            if part.shape != (n,):
                raise ValueError(f"parameter block {name!r} has shape {part.shape}, expected ({n},)")
        return np.concatenate(parts)


def _rad(pose_deg: dict[str, float]) -> np.ndarray:
    return np.radians([pose_deg[j] for j in JOINTS])


@dataclass(frozen=True)
class SeatedStart:
    """Seated posture (rad), seat height (m) and the buttock point's horizontal position (m)."""

    posture_rad: np.ndarray
    seat_height_m: float
    buttock_x_m: float


def seated_start(body: SagittalBody, chair_height_scale: float, locked: dict[str, float]) -> SeatedStart:
    """Seated posture for a seat ``chair_height_scale`` times the reference seat height.

    The feet, the ankle angle and the pelvis/trunk orientation stay those of the reference posture;
    the knee flexes (a lower seat) or extends (a higher seat) until the buttocks, compressed to
    carry ``SEATED_CHAIR_LOAD_BW`` of body weight, rest on the seat (thesis §4.3.2: chair height
    changes the initial joint angles).
    """
    points = build_dynamics(body).points
    contact = BUTTOCK_CONTACT.for_body_mass(body.body.mass_kg)
    strain0 = contact.strain_for_force(SEATED_CHAIR_LOAD_BW * body.body.weight_N)
    compressed_m = body.buttock_tissue_m * (1.0 - strain0)
    reference = _rad(SEATED_REFERENCE_DEG)
    for joint, angle_deg in locked.items():
        reference[JOINT_INDEX[joint]] = math.radians(angle_deg)

    def seat_for(knee_rad: float) -> tuple[float, np.ndarray]:
        q = reference.copy()
        shift = knee_rad - reference[JOINT_INDEX["knee"]]
        q[JOINT_INDEX["knee"]] = knee_rad
        q[JOINT_INDEX["hip"]] += shift  # keeps the pelvis orientation
        buttock = np.asarray(points(q)[0]).ravel()
        return float(buttock[1] - compressed_m), q

    target = chair_height_scale * seat_for(reference[JOINT_INDEX["knee"]])[0]
    lo, hi = math.radians(40.0), math.radians(120.0)  # the seat lowers as the knee flexes
    if not seat_for(hi)[0] <= target <= seat_for(lo)[0]:
        raise ValueError(f"chair_height_scale={chair_height_scale} gives no seated posture with the knee "
                         "between 40 and 120 deg")
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if seat_for(mid)[0] > target else (lo, mid)
    seat, q0 = seat_for(0.5 * (lo + hi))
    return SeatedStart(q0, seat, float(np.asarray(points(q0)[0]).ravel()[0]))


def seat_height_range_m(body: PatientBody) -> tuple[float, float]:
    """Lowest and highest seat (m above the floor) a sit-to-stand of ``body`` can start from:
    ``CHAIR_HEIGHT_SCALE_RANGE`` times the reference seat height of this body."""
    reference = seated_start(sagittal_body(body), 1.0, {}).seat_height_m
    low, high = CHAIR_HEIGHT_SCALE_RANGE
    return low * reference, high * reference



@dataclass
class _Structure:
    """A built NLP with its solver, reusable for every condition with the same structure."""

    spec: ProblemSpec
    transcription: Transcription
    solver_factory: object
    nlp: dict
    layout: ActuatorLayout
    nodes: list[NodeFunctions]
    parameters: ParameterLayout
    build_time_s: float
    final_posture_rad: np.ndarray
    hip_adduction_rad: float
    hip_rotation_rad: float


def _bounds(layout: ActuatorLayout, locked: dict[str, float]) -> VariableBounds:
    q_min = np.radians([JOINT_LIMITS_DEG[j][0] for j in JOINTS])
    q_max = np.radians([JOINT_LIMITS_DEG[j][1] for j in JOINTS])
    mask = np.zeros(N_DOF, dtype=bool)
    a_max = np.ones(layout.size)
    for joint, angle_deg in locked.items():
        i = JOINT_INDEX[joint]
        q_min[i] = q_max[i] = math.radians(angle_deg)
        mask[i] = True
        for k in range(layout.size):
            if layout.joint_of(k) == joint:
                a_max[k] = 0.0
    return VariableBounds(q_min, q_max, MAX_SPEED_RAD_S, MAX_ACCELERATION_RAD_S2,
                          np.zeros(layout.size), a_max, mask)


# --- building --------------------------------------------------------------------------------------
#: built problems kept per process: an expanded one (with its two solvers) takes some hundred MB
#: (docs/validation.md, "Predictive problems"), so a worker stays within a few GB
BUILD_CACHE_SIZE = 8


@lru_cache(maxsize=BUILD_CACHE_SIZE)
def _build(spec: ProblemSpec, body: PatientBody | None, locked: tuple[tuple[str, float], ...],
           hip_adduction_deg: float, hip_rotation_deg: float, use_hip_muscles: bool,
           pain_terms: tuple[bool, bool], chair_friction_coefficient: float | None,
           final_posture_parameter: bool) -> _Structure:
    """Build (and cache) the NLP of ``spec``; conditions enter only as parameter values.

    ``body=None``: the patient's body is a parameter too, so one build serves every patient
    (``SolverSettings.expand``); otherwise ``body`` is built in as constants.
    ``pain_terms``: (hip, knee) pain terms in the graph; ``chair_friction_coefficient``: see
    ``solve_sit_to_stand`` (None: no friction cone); ``final_posture_parameter``: the standing
    posture (end constraint and posture goal) is the parameter block ``final_posture_rad``, so one
    build serves every patient's pelvic tilts (``pelvis``); False: the upright standing posture.
    """
    started = time.perf_counter()
    sbody = None if body is None else sagittal_body(body)
    layout = actuator_layout(use_hip_muscles)
    bounds = _bounds(layout, dict(locked))
    final = _rad(STANDING_DEG)
    hand_load = 2.0 * spec.hand_load_per_hand_kg
    add, rot = math.radians(hip_adduction_deg), math.radians(hip_rotation_deg)
    parameters = ParameterLayout.for_problem(final_posture_parameter)
    p = ca.MX.sym("p", parameters.size)
    node_p = parameters.node_parameters(p)
    final_target = parameters.part(p, "final_posture_rad") if final_posture_parameter else final
    body_p = parameters.body_part(p)
    nodes = [build_node_functions(sbody, contact=ph.chair_contact, goals=ph.goals, final_posture_rad=final,
                                  hand_load_kg=hand_load, layout=layout, hip_adduction_rad=add,
                                  hip_rotation_rad=rot, hip_pain=pain_terms[0], knee_pain=pain_terms[1],
                                  final_posture_parameter=final_posture_parameter)
             for ph in spec.phases]
    tr = Transcription()
    phases = [tr.add_phase(ph, n, bounds, layout.size, node_p, spec.activation_dynamics)
              for ph, n in zip(spec.phases, nodes)]
    first, last = phases[0], phases[-1]
    free = tr.free_dof
    tr.add_constraint("start.posture", first.q[free, 0] - parameters.part(p, "start_posture_rad")[free], 0.0, 0.0)
    tr.add_constraint("start.rest", ca.vertcat(first.qd[free, 0], first.qdd[free, 0]), 0.0, 0.0)
    tr.add_constraint("end.posture", last.q[free, -1] - final_target[free], 0.0, 0.0)
    tr.add_constraint("end.rest", ca.vertcat(last.qd[free, -1], last.qdd[free, -1]), 0.0, 0.0)
    if spec.seated_start:
        seated, name = first, spec.phases[0].name
        # node 0 is fixed by the start posture already: a repeated equality is a singular KKT row
        tr.add_constraint(f"{name}.no_slip", seated.buttock_x_m[1:] - parameters.part(p, "buttock_x_m"), 0.0, 0.0)
        tr.add_constraint(f"{name}.contact", seated.strain[:-1], 0.0, np.inf)
        tr.add_constraint("lift_off.chair_force_zero", seated.strain[-1], 0.0, 0.0)
        for ph, variables in zip(spec.phases[1:], phases[1:]):
            tr.add_constraint(f"{ph.name}.clear_of_chair", variables.strain, -np.inf, 0.0)
        if chair_friction_coefficient is not None:
            mu_normal = chair_friction_coefficient * seated.chair_normal_bw
            tr.add_constraint(f"{name}.friction_cone", ca.vertcat(mu_normal - seated.fx, mu_normal + seated.fx),
                              0.0, np.inf)
    if spec.pick_up is not None:
        at = phases[[ph.name for ph in spec.phases].index(spec.pick_up.phase)]
        symbol = ca.SX.sym("p_body", len(BODY_PARAMETERS))
        hand_height = build_dynamics(sbody or symbolic_body(symbol), hand_load, parameters=symbol).points(
            at.q[:, -1], body_p)[1][1]
        tr.add_constraint(f"{spec.pick_up.phase}.hand_at_target", hand_height - parameters.part(p, "hand_target_m"),
                          0.0, 0.0)
        if spec.pick_up.hands_at_rest:
            tr.add_constraint(f"{spec.pick_up.phase}.hands_at_rest", hand_velocity(hand_load, sbody)(
                at.q[:, -1], at.qd[:, -1], body_p), 0.0, 0.0)
    if spec.hamstring_limit_deg is not None and use_hip_muscles:
        stretch = hamstring_stretch()
        limit = stretch(*(math.radians(a) for a in spec.hamstring_limit_deg))
        hip, knee = JOINT_INDEX["hip"], JOINT_INDEX["knee"]
        for ph, variables in zip(spec.phases, phases):
            tr.add_constraint(f"{ph.name}.hamstring_range",
                              stretch.map(variables.q.shape[1])(variables.q[hip, :], variables.q[knee, :])
                              - ca.repmat(limit, 1, variables.q.shape[1]), -np.inf, 0.0)
    tr.add_constraint("end.time", sum(ph.duration for ph in phases), spec.end_time_s, spec.end_time_s)
    nlp = tr.nlp(p)
    built = _Structure(spec, tr, None, nlp, layout, nodes, parameters, 0.0, final, add, rot)
    built.solver_factory = _solver_cache(nlp, nlp["x"].shape[0], nlp["g"].shape[0])
    built.build_time_s = time.perf_counter() - started
    return built


def build_cache_info():
    """Hits and misses of the per-process cache of built problem structures (``functools``)."""
    return _build.cache_info()


def clear_build_cache() -> None:
    """Forget every built problem structure (the next solve of each builds it again)."""
    _build.cache_clear()


def hamstring_stretch() -> ca.Function:
    """(hip flexion rad, knee flexion rad) -> the hamstring units' musculotendon lengths
    (``passive_curves.BIARTICULAR_HIP_EXTENSORS``) over their optimal fibre lengths, at the Rajagopal
    model's size (the ratio does not depend on the patient's height: both scale with it)."""
    from engine.muscles import HIP_MUSCLES, sagittal_mtu_length_m

    from .passive_curves import BIARTICULAR_HIP_EXTENSORS

    qh, qk = ca.SX.sym("hip"), ca.SX.sym("knee")
    lengths = ca.vec(sagittal_mtu_length_m(qh, qk))
    index = [i for i, m in enumerate(HIP_MUSCLES) if m.name in BIARTICULAR_HIP_EXTENSORS]
    scale = ca.DM([1.0 / HIP_MUSCLES[i].optimal_fiber_length_m for i in index])
    return ca.Function("hamstring_stretch", [qh, qk], [lengths[index] * scale])


def hand_velocity(hand_load_kg: float, body: SagittalBody | None = None) -> ca.Function:
    """(q rad, qd rad/s, body parameters) -> the hand's velocity in the world frame (2, m/s); a
    given ``body`` is built in (the body parameters are then ignored)."""
    q, qd = ca.SX.sym("q", N_DOF), ca.SX.sym("qd", N_DOF)
    symbol = ca.SX.sym("p_body", len(BODY_PARAMETERS))
    hand = build_dynamics(body or symbolic_body(symbol), hand_load_kg, parameters=symbol).points(q, symbol)[1]
    return ca.Function("hand_velocity", [q, qd, symbol], [ca.jtimes(hand, q, qd)])


def _solver_cache(nlp: dict, n_x: int, n_g: int):
    """Callable settings -> (nlpsol, monitor, seconds spent building now); built once per settings.

    One ``IterationMonitor`` stays attached to the solver; each solve hands it its own progress
    and cancellation callbacks, so a what-if re-solve reuses the solver.
    """
    cache: dict = {}
    #: the derivative functions IPOPT uses (exact Hessian of the Lagrangian, constraint Jacobian,
    #: objective gradient), generated by the first solver and handed to the next one built with
    #: other IPOPT options (warm-start settings): deriving them is nearly all of an expanded build
    derivatives: dict[bool, dict[str, ca.Function]] = {}

    def make(settings: SolverSettings):
        if settings in cache:
            solver, monitor = cache[settings]
            return solver, monitor, 0.0
        started = time.perf_counter()
        monitor = IterationMonitor(n_x, n_g)
        opts = {
            "expand": settings.expand,
            "print_time": False,
            "ipopt.print_level": 0,
            "ipopt.sb": "yes",
            "ipopt.linear_solver": "mumps",
            "ipopt.max_iter": settings.max_iterations,
            "ipopt.tol": settings.tolerance,
            "ipopt.constr_viol_tol": settings.constraint_tolerance,
            "ipopt.hessian_approximation": "exact",
            "ipopt.mu_strategy": settings.mu_strategy,
            "ipopt.bound_push": settings.bound_push,
            "ipopt.bound_frac": settings.bound_push,
            "ipopt.acceptable_tol": settings.acceptable_tolerance,
            "ipopt.acceptable_iter": settings.acceptable_iterations,
            "ipopt.acceptable_constr_viol_tol": settings.constraint_tolerance,
            "iteration_callback": monitor,
            # the parameters' multipliers are never used; computing them needs another derivative
            "calc_lam_p": False,
        }
        if settings.mu_init is not None:
            opts["ipopt.mu_init"] = settings.mu_init
        opts.update(derivatives.get(settings.expand, {}))
        if len(cache) >= 2:  # a couple of live solvers per problem keeps memory flat
            cache.pop(next(iter(cache)))
        solver = ca.nlpsol("predictive", "ipopt", nlp, opts)
        if settings.expand not in derivatives:
            derivatives[settings.expand] = {option: solver.get_function(name) for option, name in (
                ("hess_lag", "nlp_hess_l"), ("jac_g", "nlp_jac_g"), ("grad_f", "nlp_grad_f"))}
        cache[settings] = (solver, monitor)
        return solver, monitor, time.perf_counter() - started

    return make


# --- initial guesses -----------------------------------------------------------------------------------
def _cold_guess(built: _Structure, start_rad: np.ndarray, final_rad: np.ndarray) -> dict[str, np.ndarray]:
    """The spec's ``ColdGuess``: a straight path in joint space start -> middle -> final posture."""
    guess = built.spec.cold_guess
    if guess.middle_posture_deg is not None:
        middle = _rad(dict(guess.middle_posture_deg))
    else:
        middle = start_rad.copy()
        middle[JOINT_INDEX["hip"]] += math.radians(guess.middle_hip_lean_deg)
    waypoints = [start_rad, middle, final_rad]
    values: dict[str, np.ndarray] = {}
    for k, (ph, T) in enumerate(zip(built.spec.phases, guess.phase_durations_s)):
        # reach the next waypoint within ``reach_s`` of the phase start, then hold it
        t = T * ph.node_fractions
        s = np.clip(t / min(T, guess.reach_s), 0.0, 1.0)
        q = waypoints[k][:, None] + (waypoints[k + 1] - waypoints[k])[:, None] * s[None, :]
        tag = ph.name
        values[f"{tag}_q"] = q
        values[f"{tag}_qd"] = np.gradient(q, t, axis=1)
        values[f"{tag}_qdd"] = np.zeros_like(q)
        values[f"{tag}_a"] = np.full((built.layout.size, ph.intervals + 1), 0.1)
        values[f"{tag}_ad"] = np.zeros((built.layout.size, ph.intervals + 1))  # with activation dynamics
        values[f"{tag}_fx"] = np.zeros((1, ph.intervals + 1))
        values[f"{tag}_T"] = np.array([[T]])
    return values


def _shift_to_start(values: dict[str, np.ndarray], phases: tuple[PhaseSpec, ...],
                    start_rad: np.ndarray, final_rad: np.ndarray | None = None) -> None:
    """Move a stored solution onto this problem's start posture (another chair, a locked joint):
    the offset applies in full in the first phase and fades out linearly to the common final
    posture; with ``final_rad`` (another standing pelvis) it fades into the offset of the final posture."""
    first = phases[0].name
    offset = start_rad - values[f"{first}_q"][:, 0]
    end_offset = None if final_rad is None else final_rad - values[f"{phases[-1].name}_q"][:, -1]
    total = sum(float(values[f"{ph.name}_T"][0, 0]) for ph in phases)
    t0 = 0.0
    for ph in phases:
        T = float(values[f"{ph.name}_T"][0, 0])
        t = t0 + T * ph.node_fractions
        fade = np.ones_like(t) if ph is phases[0] else np.clip((total - t) / (total - t0), 0.0, 1.0)
        shift = offset[:, None] * fade[None, :]
        if end_offset is not None:
            shift = shift + end_offset[:, None] * (1.0 - fade)[None, :]
        values[f"{ph.name}_q"] = values[f"{ph.name}_q"] + shift
        t0 += T


def _run_ipopt(solver, monitor: IterationMonitor, x0: np.ndarray, lbx, ubx, lbg, ubg, p, on_progress,
               should_cancel, iteration_limit: int | None = None) -> tuple[dict, str, bool, int]:
    monitor.start(lbg, ubg, on_progress, should_cancel, iteration_limit)
    try:
        result = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, p=p)
    finally:
        monitor.stop()
    stats = solver.stats()
    status = str(stats.get("return_status", "unknown"))
    converged = bool(stats.get("success", False))
    if monitor.cancelled:
        status, converged = "Cancelled", False
    elif monitor.limited:
        status, converged = f"Stopped_After_{iteration_limit}_Iterations", False
    return result, status, converged, int(stats.get("iter_count", -1))


# --- prepare and solve -----------------------------------------------------------------------------
@dataclass(frozen=True)
class PreparedProblem:
    """A problem ready for IPOPT: its built structure (shared by every problem with the same
    structure), the parameter values of this body and condition, and the boundary postures (rad).

    ``build_time_s``: seconds ``prepare`` spent building the structure (0 when it was cached).
    """

    spec: ProblemSpec
    body: PatientBody
    condition: Condition
    settings: SolverSettings
    structure: _Structure = field(repr=False)
    parameters: np.ndarray = field(repr=False)
    start_posture_rad: np.ndarray = field(repr=False)
    final_posture_rad: np.ndarray = field(repr=False)
    hip_adduction_deg: float
    hip_rotation_deg: float
    chair_friction_coefficient: float | None
    pelvic_tilts: PelvicTilts | None
    build_time_s: float

    @property
    def nlp(self) -> dict:
        """The CasADi NLP (x, f, g, p)."""
        return self.structure.nlp

    @property
    def transcription(self) -> Transcription:
        return self.structure.transcription

    @property
    def parameter_layout(self) -> ParameterLayout:
        return self.structure.parameters

    @property
    def activation_names(self) -> tuple[str, ...]:
        return self.structure.layout.names


def prepare(spec: ProblemSpec, body: PatientBody = REFERENCE_BODY, condition: Condition = HEALTHY,
            settings: SolverSettings = SolverSettings(), *,
            hip_adduction_deg: float = DEFAULT_HIP_ADDUCTION_DEG, hip_rotation_deg: float = DEFAULT_HIP_ROTATION_DEG,
            use_hip_muscles: bool | None = None, chair_friction_coefficient: float | None = None,
            pelvic_tilts: PelvicTilts | None = None) -> PreparedProblem:
    """Build (or take from the cache) the NLP of ``spec`` and set its parameters for ``body`` and
    ``condition``; the keyword arguments as ``PredictionOptions`` and ``solve_sit_to_stand``.
    ValueError for a friction coefficient below 0 or without a chair, and for tilts that put a joint
    outside its range."""
    if chair_friction_coefficient is not None:
        if not spec.seated_start:
            raise ValueError("chair_friction_coefficient: this problem does not start seated on a chair")
        if not chair_friction_coefficient >= 0.0:
            raise ValueError(f"chair_friction_coefficient={chair_friction_coefficient} must be >= 0")
    use_muscles = hip_muscles.available() if use_hip_muscles is None else use_hip_muscles
    # an expanded solver is slow to build but fast to iterate: it is built once for every patient
    # (body as a parameter); the unexpanded one is built for this body alone
    key = (spec, None if settings.expand else body, tuple(sorted(condition.locked_joints)),
           float(hip_adduction_deg), float(hip_rotation_deg), use_muscles,
           (condition.hip_force_weight_per_bw2 > 0, condition.knee_load_weight_per_bw2 > 0),
           None if chair_friction_coefficient is None else float(chair_friction_coefficient),
           pelvic_tilts is not None)
    started = time.perf_counter()
    misses = _build.cache_info().misses
    built = _build(*key)
    build_time = (time.perf_counter() - started) if _build.cache_info().misses > misses else 0.0
    locked = condition.locked
    sbody = sagittal_body(body)
    final_rad = built.final_posture_rad
    if pelvic_tilts is not None:
        final_rad = final_rad.copy()
        for joint, angle_deg in locked.items():
            final_rad[JOINT_INDEX[joint]] = math.radians(angle_deg)
        final_rad = with_pelvis_tilt(final_rad, pelvic_tilts.standing_deg, locked)
        check_within_limits(final_rad, JOINT_LIMITS_DEG, f"standing pelvic tilt of {pelvic_tilts.standing_deg:g} deg")
    if spec.seated_start:
        start = seated_start(sbody, condition.chair_height_scale, locked)
        start_rad, seat_h, buttock_x = start.posture_rad, start.seat_height_m, start.buttock_x_m
        if pelvic_tilts is not None:
            if pelvic_tilts.sitting_deg is None:
                raise ValueError("a motion from a seated start with the patient's tilts needs the sitting pelvic tilt")
            start_rad = with_pelvis_tilt(start_rad, pelvic_tilts.sitting_deg, locked)
            check_within_limits(start_rad, JOINT_LIMITS_DEG,
                                f"sitting pelvic tilt of {pelvic_tilts.sitting_deg:g} deg")
    else:
        start_rad = final_rad.copy()
        seat_h, buttock_x = NO_SEAT_HEIGHT_M, 0.0
    hand_target_m = 0.0 if spec.pick_up is None else spec.pick_up.hand_height_fraction * body.height_m
    blocks = {"node": node_parameter_values(condition, seat_h, sbody), "start_posture_rad": start_rad,
              "buttock_x_m": buttock_x, "hand_target_m": hand_target_m}
    if "final_posture_rad" in built.parameters:
        blocks["final_posture_rad"] = final_rad
    return PreparedProblem(spec, body, condition, settings, built, built.parameters.values(**blocks), start_rad,
                           final_rad, hip_adduction_deg, hip_rotation_deg, chair_friction_coefficient,
                           pelvic_tilts, build_time)


def solve(prepared: PreparedProblem, *, warm_start: bool = True, on_progress: ProgressFn | None = None,
          should_cancel: CancelFn | None = None) -> Solution:
    """Solve a prepared problem with IPOPT.

    ``warm_start``: start from the library of solved cases (``guesses``) when it holds this
    activity, shifted onto this problem's boundary postures, with ``SolverSettings.warm_started``;
    a library start not converged within ``WARM_START_ITERATION_LIMIT`` iterations is abandoned
    for the cold guess (``ProblemSpec.cold_guess``). ``on_progress(iteration, objective, inf_pr)``
    is called per IPOPT iteration and ``should_cancel()`` polled there (True stops the solve,
    reported as status "Cancelled").
    """
    built, spec, settings, condition = prepared.structure, prepared.spec, prepared.settings, prepared.condition
    start_rad, final_rad, p = prepared.start_posture_rad, prepared.final_posture_rad, prepared.parameters
    tilted = prepared.pelvic_tilts is not None
    tr = built.transcription
    lbx, ubx, lbg, ubg = tr.bounds()
    guess = InitialGuess(GuessSource.COLD)
    values = None
    if warm_start:
        values = guess_library.load(spec.activity, [ph.name for ph in spec.phases],
                                    [ph.node_fractions for ph in spec.phases], built.layout.names,
                                    case=condition.name)
        if values is not None:
            guess = InitialGuess(GuessSource.LIBRARY, guess_library.stored_case(spec.activity, condition.name))
    if values is None:
        values = _cold_guess(built, start_rad, final_rad)
    else:
        _shift_to_start(values, spec.phases, start_rad, final_rad if tilted else None)
        for ph in spec.phases:  # a case stored without activation dynamics: its activations held
            values.setdefault(f"{ph.name}_ad", np.zeros_like(values[f"{ph.name}_a"]))
    solver, monitor, solver_build_time = built.solver_factory(
        settings.warm_started() if guess.from_library else settings)
    started = time.perf_counter()
    cpu_started = time.process_time()
    warm_limit = WARM_START_ITERATION_LIMIT if guess.from_library else None
    result, status, converged, iterations = _run_ipopt(solver, monitor, tr.pack(values), lbx, ubx, lbg, ubg, p,
                                                        on_progress, should_cancel, warm_limit)
    if guess.from_library and not converged and not monitor.cancelled:
        # a stored case far from this problem can lead IPOPT astray: fall back to the cold guess
        guess = InitialGuess(GuessSource.LIBRARY_THEN_COLD, guess.library_case, status)
        solver, monitor, more_build_time = built.solver_factory(settings)
        solver_build_time += more_build_time
        result, status, converged, more = _run_ipopt(solver, monitor, tr.pack(_cold_guess(built, start_rad, final_rad)),
                                                     lbx, ubx, lbg, ubg, p, on_progress, should_cancel)
        iterations += more
    solve_time = time.perf_counter() - started
    solve_cpu_time = time.process_time() - cpu_started
    x = np.asarray(result["x"]).ravel()
    blocks = tr.unpack(x)
    phases: list[PhaseResult] = []
    t0 = 0.0
    node_p = built.parameters.node_parameters(p)
    for ph, node in zip(spec.phases, built.nodes):
        result_phase = evaluate_phase(ph, node, blocks, node_p, t0, built.layout)
        phases.append(result_phase)
        t0 = result_phase.time_s[-1]
    return Solution(
        activity=spec.activity,
        condition=condition,
        body=prepared.body,
        converged=converged,
        ipopt_status=status,
        iterations=iterations,
        solve_time_s=solve_time,
        build_time_s=prepared.build_time_s + solver_build_time,
        solve_cpu_time_s=solve_cpu_time,
        objective=float(result["f"]),
        phases=phases,
        activation_names=built.layout.names,
        muscle_names=built.layout.muscle_names,
        hip_adduction_deg=prepared.hip_adduction_deg,
        hip_rotation_deg=prepared.hip_rotation_deg,
        initial_guess=guess,
        model_version=MODEL_VERSION,
        decision_blocks=blocks,
        lift_off=spec.seated_start,
        negligible_speed_deg_s=NEGLIGIBLE_SPEED_DEG_S,
        chair_friction_coefficient=prepared.chair_friction_coefficient,
        pelvic_tilts=prepared.pelvic_tilts,
    )


@dataclass(frozen=True)
class PredictionOptions:
    """What a caller of ``solve_sit_to_stand`` and ``solve_stoop`` chooses beside the body and the
    condition (their keyword arguments, one list for both activities).

    ``mesh_intervals`` per phase; ``warm_start``, ``on_progress``, ``should_cancel``: see ``solve``;
    ``hip_adduction_deg``, ``hip_rotation_deg``: the hip's out-of-plane angles held constant (deg;
    the model is sagittal); ``settings``: IPOPT's (``SolverSettings``). The hip muscles are used
    when ``engine.muscles`` is available (``use_hip_muscles=None``).

    ``pelvic_tilts`` (optional, default None = the model's own pelvis): the patient's sitting and
    standing tilts (deg, anterior positive) set the pelvis of the seated start and of the final
    quiet standing (``pelvis``); ValueError when a tilt puts a joint outside the model's range.
    """

    on_progress: ProgressFn | None = None
    should_cancel: CancelFn | None = None
    warm_start: bool = True
    mesh_intervals: int = DEFAULT_MESH_INTERVALS
    hip_adduction_deg: float = DEFAULT_HIP_ADDUCTION_DEG
    hip_rotation_deg: float = DEFAULT_HIP_ROTATION_DEG
    settings: SolverSettings = SolverSettings()
    use_hip_muscles: bool | None = None
    pelvic_tilts: PelvicTilts | None = None


def _predict(spec: ProblemSpec, body: PatientBody, condition: Condition, options: PredictionOptions,
             chair_friction_coefficient: float | None = None) -> Solution:
    """``prepare`` then ``solve`` ``spec`` with ``options``: the one body of both activities' solves."""
    prepared = prepare(spec.with_mesh_intervals(options.mesh_intervals), body, condition, options.settings,
                       hip_adduction_deg=options.hip_adduction_deg, hip_rotation_deg=options.hip_rotation_deg,
                       use_hip_muscles=options.use_hip_muscles, chair_friction_coefficient=chair_friction_coefficient,
                       pelvic_tilts=options.pelvic_tilts)
    return solve(prepared, warm_start=options.warm_start, on_progress=options.on_progress,
                 should_cancel=options.should_cancel)


def solve_sit_to_stand(body: PatientBody = REFERENCE_BODY, condition: Condition = HEALTHY, *,
                       chair_friction_coefficient: float | None = None, **options: Any) -> Solution:
    """Predict a sit-to-stand (thesis §4.3, ``SIT_TO_STAND``) for ``body`` under ``condition``;
    ``options``: the fields of ``PredictionOptions`` (TypeError for another name).

    ``chair_friction_coefficient`` (optional, default None = no limit): bounds the seat's
    horizontal force on the buttocks by mu times its normal force (a Coulomb cone). Without it the
    no-slip seat may push horizontally with up to 1 BW whatever its normal force; at seat-off, when
    the normal force falls to zero, the predicted rise can then lean on a horizontal seat force
    larger than the normal one, which a chair cannot give, and which the feet balance with a
    backward ground force that loads the knee (docs/validation.md, "Knee co-simulation").
    """
    return _predict(SIT_TO_STAND, body, condition, PredictionOptions(**options), chair_friction_coefficient)


def solve_stoop(body: PatientBody = REFERENCE_BODY, condition: Condition = HEALTHY, **options: Any) -> Solution:
    """Predict a stoop-and-lift (thesis §4.4, ``STOOP``, 5 kg per hand); ``options`` as
    ``solve_sit_to_stand`` (no chair friction: the stoop has no chair).

    The chair height of the condition plays no role here; with ``pelvic_tilts`` the stoop starts
    and ends in quiet standing with the standing tilt (the sitting tilt is not used).
    """
    return _predict(STOOP, body, condition, PredictionOptions(**options))
