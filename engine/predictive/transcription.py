"""Direct collocation of a multi-phase optimal control problem, trapezoidal rule, implicit dynamics.

Each phase has its own free duration T and N equal mesh intervals; on its N+1 nodes the decision
variables are the joint angles q, speeds qd, accelerations qdd and the activations a (and, in a
phase with buttock contact, the horizontal friction force). Between nodes k and k+1:

    q_{k+1} = q_k + h/2 (qd_k + qd_{k+1}),   qd_{k+1} = qd_k + h/2 (qdd_k + qdd_{k+1}),  h = T/N,

and at every node the equations of motion hold as the residual M q'' + c + g - tau - J^T F = 0
(implicit dynamics: no mass-matrix inverse, a sparse and well-conditioned Jacobian). The cost
integrals use the same trapezoidal rule. Phases join with continuous q and qd. Node functions
are evaluated with ``Function.map`` over the mesh, and the NLP is expanded to SX for IPOPT with
exact Hessians.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .actuators import ActivationDynamics
from .model import N_DOF
from .musculoskeletal import Goals, NodeFunctions

#: bound of the lifted hip contact force variable (body weights)
HIP_FORCE_MAX_BW = 20.0


@dataclass(frozen=True, kw_only=True)
class PhaseSpec:
    """One phase of the motion: its name, duration bounds (s), goals, mesh and chair contact.

    ``goals``: the cost terms integrated over the phase (``musculoskeletal.Goals``);
    ``intervals``: mesh intervals of the phase; ``chair_contact``: the buttocks rest on the seat
    (eqs. 4.6-4.7) and the seat's horizontal force is a control; ``mesh_growth``: ratio of
    consecutive interval lengths (1: uniform; > 1 puts the nodes where the motion is).
    """

    name: str
    duration_bounds_s: tuple[float, float]
    goals: Goals
    intervals: int = 25
    chair_contact: bool = False
    mesh_growth: float = 1.0

    def __post_init__(self) -> None:
        low, high = self.duration_bounds_s
        if not 0.0 < low <= high:
            raise ValueError(f"phase {self.name!r}: duration_bounds_s={self.duration_bounds_s} must satisfy "
                             "0 < low <= high")
        if self.intervals < 1:
            raise ValueError(f"phase {self.name!r}: intervals={self.intervals} must be >= 1")
        if not self.mesh_growth > 0.0:
            raise ValueError(f"phase {self.name!r}: mesh_growth={self.mesh_growth} must be > 0")

    @property
    def interval_fractions(self) -> np.ndarray:
        """Each interval's share of the phase duration (sums to 1)."""
        w = self.mesh_growth ** np.arange(self.intervals)
        return w / w.sum()

    @property
    def node_fractions(self) -> np.ndarray:
        """Normalised node times 0..1."""
        return np.concatenate([[0.0], np.cumsum(self.interval_fractions)])


@dataclass(frozen=True)
class VariableBounds:
    """Box bounds at every node (rad, rad/s, rad/s^2, activations) and locked-joint mask."""

    q_min_rad: np.ndarray
    q_max_rad: np.ndarray
    qd_max_rad_s: float
    qdd_max_rad_s2: float
    a_min: np.ndarray
    a_max: np.ndarray
    locked: np.ndarray  # bool per DoF: held at q_min = q_max with zero speed and no dynamics
    friction_max_bw: float = 1.0


@dataclass
class PhaseVariables:
    """Symbolic decision variables of one phase (columns = nodes)."""

    q: ca.MX
    qd: ca.MX
    qdd: ca.MX
    a: ca.MX
    fx: ca.MX
    hip_force: ca.MX
    duration: ca.MX
    spec: PhaseSpec
    buttock_x_m: ca.MX | None = None
    strain: ca.MX | None = None
    chair_normal_bw: ca.MX | None = None
    #: da/dt (1/s) at the nodes, with activation dynamics only
    activation_rate: ca.MX | None = None

    @property
    def nodes(self) -> int:
        return self.spec.intervals + 1


@dataclass
class _Block:
    symbol: ca.MX
    lower: np.ndarray
    upper: np.ndarray


@dataclass
class Transcription:
    """Builds the NLP; problem-specific constraints are added with ``add_constraint``."""

    phases: list[PhaseVariables] = field(default_factory=list)
    _blocks: list[_Block] = field(default_factory=list)
    _g: list[ca.MX] = field(default_factory=list)
    _lbg: list[np.ndarray] = field(default_factory=list)
    _ubg: list[np.ndarray] = field(default_factory=list)
    _objective: ca.MX = field(default_factory=lambda: ca.MX(0.0))
    _constraint_names: list[tuple[str, int]] = field(default_factory=list)
    free_dof: list[int] = field(default_factory=lambda: list(range(N_DOF)))

    def variable(self, name: str, shape: tuple[int, int], lower, upper) -> ca.MX:
        sym = ca.MX.sym(name, *shape)
        lo = np.broadcast_to(np.asarray(lower, dtype=float), shape).copy()
        hi = np.broadcast_to(np.asarray(upper, dtype=float), shape).copy()
        self._blocks.append(_Block(sym, lo, hi))
        return sym

    def add_constraint(self, name: str, expr: ca.MX, lower, upper) -> None:
        expr = ca.vec(expr)
        n = expr.shape[0]
        self._g.append(expr)
        self._lbg.append(np.broadcast_to(np.asarray(lower, dtype=float).ravel(order="F")
                                         if np.ndim(lower) else lower, (n,)).copy())
        self._ubg.append(np.broadcast_to(np.asarray(upper, dtype=float).ravel(order="F")
                                         if np.ndim(upper) else upper, (n,)).copy())
        self._constraint_names.append((name, n))

    def add_objective(self, expr: ca.MX) -> None:
        self._objective = self._objective + expr

    # --- phases ---------------------------------------------------------------------------------
    def add_phase(self, spec: PhaseSpec, node: NodeFunctions, bounds: VariableBounds,
                  n_activations: int, parameters: ca.MX,
                  activation_dynamics: ActivationDynamics | None = None) -> PhaseVariables:
        """``activation_dynamics``: the activations become states (trapezoidal collocation of their
        rate, continuous between phases) whose rate lies within ``ActivationDynamics.rate_bounds_1_s``."""
        n = spec.intervals + 1
        tag = spec.name
        q_lo = np.repeat(bounds.q_min_rad[:, None], n, 1)
        q_hi = np.repeat(bounds.q_max_rad[:, None], n, 1)
        v_lim = np.where(bounds.locked, 0.0, bounds.qd_max_rad_s)[:, None].repeat(n, 1)
        acc_lim = np.where(bounds.locked, 0.0, bounds.qdd_max_rad_s2)[:, None].repeat(n, 1)
        fx_lim = bounds.friction_max_bw if spec.chair_contact else 0.0
        phase = PhaseVariables(
            q=self.variable(f"{tag}_q", (N_DOF, n), q_lo, q_hi),
            qd=self.variable(f"{tag}_qd", (N_DOF, n), -v_lim, v_lim),
            qdd=self.variable(f"{tag}_qdd", (N_DOF, n), -acc_lim, acc_lim),
            a=self.variable(f"{tag}_a", (n_activations, n), bounds.a_min[:, None].repeat(n, 1),
                            bounds.a_max[:, None].repeat(n, 1)),
            fx=self.variable(f"{tag}_fx", (1, n), -fx_lim, fx_lim),
            hip_force=self.variable(f"{tag}_fh", (3, n), -HIP_FORCE_MAX_BW if node.lifts_hip_force else 0.0,
                                    HIP_FORCE_MAX_BW if node.lifts_hip_force else 0.0),
            duration=self.variable(f"{tag}_T", (1, 1), *spec.duration_bounds_s),
            spec=spec,
        )
        fractions = spec.interval_fractions
        h = phase.duration * ca.DM(fractions).T  # (1, N) interval lengths
        # locked joints are fixed variables: constraints on them only would be empty rows that
        # make the KKT matrix singular, so every state constraint is imposed on the free joints
        free = self.free_dof = [int(i) for i in np.flatnonzero(~bounds.locked)]
        h_rows = ca.repmat(h, len(free), 1)
        q, qd, qdd = phase.q[free, :], phase.qd[free, :], phase.qdd[free, :]
        self.add_constraint(f"{tag}.collocation_q", q[:, 1:] - q[:, :-1] - h_rows / 2 * (qd[:, 1:] + qd[:, :-1]),
                            0.0, 0.0)
        self.add_constraint(f"{tag}.collocation_qd", qd[:, 1:] - qd[:, :-1]
                            - h_rows / 2 * (qdd[:, 1:] + qdd[:, :-1]), 0.0, 0.0)
        args = (phase.q, phase.qd, phase.qdd, phase.a, phase.fx, phase.hip_force, parameters)
        residual, cop, phase.buttock_x_m, phase.strain, hip_force_gap, phase.chair_normal_bw = (
            node.constraints.map(n)(*args))
        if node.lifts_hip_force:
            self.add_constraint(f"{tag}.hip_force", hip_force_gap, 0.0, 0.0)
        # a locked joint is held by a constraint torque: its equation of motion is not imposed
        self.add_constraint(f"{tag}.dynamics", residual[free, :], 0.0, 0.0)
        self.add_constraint(f"{tag}.cop_and_unilateral_ground", cop, 0.0, np.inf)
        if activation_dynamics is not None:
            self.add_activation_dynamics(phase, activation_dynamics, bounds, h)
        integrand = node.cost.map(n)(*args)
        weights = np.zeros(n)  # trapezoidal quadrature weights on the (possibly graded) mesh
        weights[:-1] += 0.5 * fractions
        weights[1:] += 0.5 * fractions
        self.add_objective(phase.duration * ca.mtimes(integrand, ca.DM(weights)))
        if self.phases:
            prev = self.phases[-1]
            self.add_constraint(f"{tag}.continuity_q", phase.q[free, 0] - prev.q[free, -1], 0.0, 0.0)
            self.add_constraint(f"{tag}.continuity_qd", phase.qd[free, 0] - prev.qd[free, -1], 0.0, 0.0)
            if activation_dynamics is not None:
                active = self._active_rows(bounds)
                self.add_constraint(f"{tag}.continuity_a", phase.a[active, 0] - prev.a[active, -1], 0.0, 0.0)
        self.phases.append(phase)
        return phase

    @staticmethod
    def _active_rows(bounds: VariableBounds) -> list[int]:
        # a locked joint's activations are fixed at 0: rows on them alone would be empty
        return [int(i) for i in np.flatnonzero(bounds.a_max > bounds.a_min)]

    def add_activation_dynamics(self, phase: PhaseVariables, dynamics: ActivationDynamics,
                                 bounds: VariableBounds, h: ca.MX) -> None:
        """The rate variable ``{phase}_ad`` of ``phase.a``, trapezoidal collocation on the interval
        lengths ``h`` (1 x N) and the excitation range (``ActivationDynamics.excitation_margins``)."""
        tag, n = phase.spec.name, phase.nodes
        active = self._active_rows(bounds)
        slowest, fastest = dynamics.rate_limits_1_s
        limit = np.zeros((bounds.a_min.size, 1))
        lo, hi = limit.copy(), limit.copy()
        lo[active], hi[active] = slowest, fastest
        phase.activation_rate = self.variable(f"{tag}_ad", (bounds.a_min.size, n), lo.repeat(n, 1), hi.repeat(n, 1))
        a, ad = phase.a[active, :], phase.activation_rate[active, :]
        h_rows = ca.repmat(h, len(active), 1)
        self.add_constraint(f"{tag}.collocation_a", a[:, 1:] - a[:, :-1] - h_rows / 2 * (ad[:, 1:] + ad[:, :-1]),
                            0.0, 0.0)
        # an excitation in [0, 1] reaches the rate
        self.add_constraint(f"{tag}.excitation_in_range", ca.vertcat(*dynamics.excitation_margins(a, ad)),
                            0.0, np.inf)

    # --- the NLP --------------------------------------------------------------------------------
    @property
    def x(self) -> ca.MX:
        return ca.vertcat(*[ca.vec(b.symbol) for b in self._blocks])

    def bounds(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        lbx = np.concatenate([b.lower.ravel(order="F") for b in self._blocks])
        ubx = np.concatenate([b.upper.ravel(order="F") for b in self._blocks])
        return lbx, ubx, np.concatenate(self._lbg), np.concatenate(self._ubg)

    def nlp(self, parameters: ca.MX) -> dict[str, ca.MX]:
        return {"x": self.x, "f": self._objective, "g": ca.vertcat(*self._g), "p": parameters}

    def pack(self, values: dict[ca.MX, np.ndarray]) -> np.ndarray:
        """Decision vector from a value per symbol (missing symbols: midpoint of the bounds)."""
        parts = []
        for b in self._blocks:
            v = values.get(b.symbol.name())
            if v is None:
                lo, hi = np.nan_to_num(b.lower, neginf=-1.0), np.nan_to_num(b.upper, posinf=1.0)
                v = 0.5 * (lo + hi)
            v = np.clip(np.broadcast_to(np.asarray(v, dtype=float), b.lower.shape), b.lower, b.upper)
            parts.append(v.ravel(order="F"))
        return np.concatenate(parts)

    def unpack(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """Values of every named block of a decision vector."""
        out, offset = {}, 0
        for b in self._blocks:
            size = b.lower.size
            out[b.symbol.name()] = np.asarray(x[offset:offset + size]).reshape(b.lower.shape, order="F")
            offset += size
        return out
