"""Hip muscle recruitment by static optimisation (thesis eqs. 3.13–3.15), all frames at once.

Per frame:  min Σ (f_i/F_i)^p  subject to  Ψ f = τ,  f ≥ 0,
with Ψ (k×m) the moment arms about the k balanced axes. Thesis eq. 3.13 has p = 3 (the default;
Crowninshield & Brand 1981's endurance criterion) and F_i = maximal isometric force; ``exponent``
p = 2 is OpenSim's default, and F_i may vary per frame (e.g. the active force-length-velocity
capacity OpenSim divides by with use_muscle_physiology). Thesis eq. 3.14 balances the hip
alone (k = 3: flexion, adduction, internal rotation; m = 23 hip units of recorded motions); the pipeline's default
whole-leg problem adds knee flexion and ankle dorsiflexion (k = 5, m = 38), as OpenSim's static
optimisation balances every coordinate. Writing x_i = f_i/F_i and A = Ψ·diag(F), the KKT
conditions give x_i = (max(0, (Aᵀλ)_i)/p)^{1/(p−1)}, so the problem reduces to k unknown
multipliers λ per frame: the concave dual
D(λ) = λ·τ − (p−1) Σ (max(0, Aᵀλ)/p)^{p/(p−1)} (p = 3: λ·τ − 2 Σ (·/3)^{3/2}) is maximised by a
damped Newton method, frame by frame in one compiled loop (numba; k×k solves), instead of a
general NLP solver per frame.

Upper bound: eq. 3.15 only asks f ≥ 0; here also f ≤ F (activation ≤ 1, ``MAX_ACTIVATION``),
otherwise a moment about an axis the muscles barely reach (e.g. internal rotation near full
hip extension) is "balanced" by several times a muscle's maximal force and co-contraction,
giving contact forces of 5–15 BW. Saturated muscles simply drop out of the Newton curvature.

Reserve torques: 2k ideal actuators (±0.1 N·m per unit, about each balanced axis) join the muscles
with the same cost, as OpenSim's reserve actuators do. They stay near zero whenever the
muscles can balance the moment and take over what they cannot (e.g. a moment direction outside
the cone of the muscles' moment arms), which also keeps every frame feasible. A frame is
reported as balanced when the reserves carry less than ``RESERVE_TOLERANCE_NM``.

Hip contact force (eq. 3.16): the net force the pelvis exerts on the leg through the hip
(from inverse dynamics) minus the muscle forces acting on the leg, i.e.
F_hip = Σ m(a − g) − Σ f_i û_i − F_ground, expressed in the femur frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

RESERVE_STRENGTH_NM = 0.1
#: upper bound on f/F: a muscle cannot exceed its maximal isometric force (OpenSim's SO bounds
#: activation by 1 likewise); beyond it the reserves take over and the frame is flagged
MAX_ACTIVATION = 1.0
RESERVE_TOLERANCE_NM = 1.0


@dataclass(frozen=True)
class StaticOptimisationResult:
    """Per-frame muscle forces (N, (n, m)), reserve torques (N·m, (n, k), signed, about the
    balanced axes, the hip's [flexion, adduction, internal rotation] first) and solver status."""

    muscle_forces_N: np.ndarray
    reserve_torques_Nm: np.ndarray
    moment_residual_Nm: np.ndarray  # (n, k): Ψf + reserve − τ after the solve
    converged: np.ndarray  # (n,) bool
    iterations: int

    @property
    def balanced(self) -> np.ndarray:
        """Frames whose hip moment the muscles alone balance (reserves below tolerance)."""
        return np.abs(self.reserve_torques_Nm).max(axis=1) < RESERVE_TOLERANCE_NM


def solve_static_optimisation(
    moment_arms_m: np.ndarray,
    max_isometric_force_N: np.ndarray,
    hip_moment_Nm: np.ndarray,
    *,
    max_activation: float | None = MAX_ACTIVATION,
    exponent: float = 3.0,
    max_iterations: int = 80,
    tolerance_Nm: float = 1e-6,
) -> StaticOptimisationResult:
    """Solve eqs. 3.13–3.15 for every frame.

    moment_arms_m: (n, m, k) moment arm of each muscle about the k balanced axes (m; k = 3 for
    the hip of eq. 3.14); max_isometric_force_N: (m,) fixed strengths F_i (eq. 3.13), or (n, m)
    per-frame strengths (e.g. the active force-length-velocity capacity, ``muscle_strength_N``);
    hip_moment_Nm: (n, k) net joint moments the muscles must produce about the same axes (N·m);
    max_activation: upper bound on f_i/F_i (None: eq. 3.15 alone, f ≥ 0 unbounded above);
    exponent: p of the cost Σ (f_i/F_i)^p, p > 1 (3: thesis eq. 3.13; 2: OpenSim's default).
    """
    arms = np.asarray(moment_arms_m, float)
    tau = np.asarray(hip_moment_Nm, float)
    n, m, k = arms.shape
    F0 = np.broadcast_to(np.asarray(max_isometric_force_N, float), (n, m))
    p = float(exponent)
    if not p > 1.0:
        raise ValueError(f"exponent must be > 1, got {exponent}")
    reserves = RESERVE_STRENGTH_NM * np.concatenate([np.eye(k), -np.eye(k)], axis=0)  # (2k, k)
    A = np.concatenate(
        [arms * F0[:, :, None], np.broadcast_to(reserves, (n, 2 * k, k))], axis=1
    )  # (n, m+2k, k)

    # per-actuator upper bound on x: muscles at max_activation, reserves unbounded
    upper = np.full(m + 2 * k, np.inf)
    if max_activation is not None:
        upper[:m] = max_activation
    s_cap = p * upper ** (p - 1.0)  # where x(s) = (s/p)^{1/(p−1)} reaches the bound

    bound = np.where(np.isfinite(upper), upper, 0.0)

    scale = 1.0 + np.abs(tau).max() if n else 1.0
    lam = np.empty((n, k))
    x = np.empty((n, m + 2 * k))
    residual = np.empty((n, k))
    frame_iterations = np.zeros(n, dtype=np.int64)
    _dual_newton(np.ascontiguousarray(A), np.ascontiguousarray(tau), upper, s_cap, bound, p, tolerance_Nm * scale,
                 1e-12 * scale, max_iterations, lam, x, residual, frame_iterations)  # fmt: skip
    iterations = int(frame_iterations.max()) if n else 1
    forces = x[:, :m] * F0
    reserve = RESERVE_STRENGTH_NM * (x[:, m : m + k] - x[:, m + k :])
    converged = np.abs(residual).max(axis=1) < 1e-4 * scale
    return StaticOptimisationResult(forces, reserve, residual, converged, iterations)


@numba.njit(cache=True, nogil=True)
def _dual_newton(A, tau, upper, s_cap, bound, p, tolerance, ridge, max_iterations, lam, x, residual, iterations):
    """Damped Newton ascent on the concave dual D(λ), frame by frame: multipliers ``lam`` (n, k),
    primal ``x`` (n, M), ``residual`` Aᵀx − τ (n, k) and ``iterations`` (n,) are written.

    A (n, M, k) actuator moment arms × strengths, tau (n, k); upper, s_cap, bound (M,): the cap on
    x, the s = Aλ where x(s) reaches it, and the cap where finite (else 0). Each frame starts
    from the multipliers of the minimum-Σx² problem (close, and a valid ascent start) and stops
    when max |∇D| < ``tolerance``; ``iterations[f]``: the iteration that found it so
    (max_iterations if none did). The Newton matrix gets ``ridge``·I; the step is halved while the
    dual decreases (30 trials, then halved once more)."""
    n, M, k = A.shape
    s = np.empty(M)
    v = np.empty(M)
    root = np.empty(M)
    s_step = np.empty(M)
    grad = np.empty(k)
    step = np.empty(k)
    trial_lam = np.empty(k)
    H = np.empty((k, k))
    for f in range(n):
        Af = A[f]
        lf = lam[f]
        for a in range(k):
            for b in range(a, k):
                acc = 0.0
                for i in range(M):
                    acc += Af[i, a] * Af[i, b]
                H[a, b] = acc
                H[b, a] = acc
            H[a, a] += 1e-9
            grad[a] = tau[f, a]
        _solve_in_place(H, grad, lf)
        iterations[f] = max_iterations
        for iteration in range(1, max_iterations + 1):
            for i in range(M):
                acc = 0.0
                for j in range(k):
                    acc += Af[i, j] * lf[j]
                s[i] = acc
                v[i] = max(acc, 0.0) / p
                root[i] = np.sqrt(v[i]) if p == 3.0 else v[i] ** (1.0 / (p - 1.0))
            # the primal x(s) = min((s/p)^{1/(p−1)}, cap) and the dual's gradient τ − A x
            # (an actuator at x = 0 adds nothing: skipped)
            for j in range(k):
                grad[j] = tau[f, j]
            for i in range(M):
                xi = min(root[i], upper[i])
                if xi != 0.0:
                    for j in range(k):
                        grad[j] -= Af[i, j] * xi
            worst = 0.0
            for j in range(k):
                worst = max(worst, abs(grad[j]))
            if worst < tolerance:
                iterations[f] = iteration
                break
            # dx/ds = (s/p)^{(2−p)/(p−1)} / (p (p−1)) below the cap (p = 3: 1/(2√(3s))); saturated
            # or inactive actuators add no curvature (skipped); H is symmetric
            for a in range(k):
                for b in range(k):
                    H[a, b] = 0.0
            for i in range(M):
                if s[i] > 0.0 and s[i] < s_cap[i]:
                    c = (1.0 / root[i] if p == 3.0 else v[i] ** ((2.0 - p) / (p - 1.0))) / (p * (p - 1.0))
                    for a in range(k):
                        ca = Af[i, a] * c
                        for b in range(a, k):
                            H[a, b] += ca * Af[i, b]
            for a in range(k):
                H[a, a] += ridge
                for b in range(a + 1, k):
                    H[b, a] = H[a, b]
            _solve_in_place(H, grad, step)
            for i in range(M):
                acc = 0.0
                for j in range(k):
                    acc += Af[i, j] * step[j]
                s_step[i] = acc
            # backtracking: the dual at λ (its below-cap part from the roots above) and along the step
            base = 0.0
            for j in range(k):
                base += lf[j] * tau[f, j]
            for i in range(M):
                sp = max(s[i], 0.0)
                if sp >= s_cap[i]:
                    base += bound[i] ** p - sp * bound[i]
                else:
                    base += (1.0 - p) * (v[i] * root[i] if p == 3.0 else v[i] ** (p / (p - 1.0)))
            floor = base - 1e-12 * abs(base)
            t = 1.0
            for _ in range(30):  # t = 1, 1/2, …, 2^−29; 2^−30 if none is accepted
                for j in range(k):
                    trial_lam[j] = lf[j] + t * step[j]
                if not _dual(trial_lam, tau[f], s, s_step, t, s_cap, bound, p) < floor:
                    break
                t *= 0.5
            for j in range(k):
                lf[j] += t * step[j]
        for j in range(k):
            residual[f, j] = -tau[f, j]
        for i in range(M):
            acc = 0.0
            for j in range(k):
                acc += Af[i, j] * lf[j]
            w = max(acc, 0.0) / p
            x[f, i] = min(np.sqrt(w) if p == 3.0 else w ** (1.0 / (p - 1.0)), upper[i])
            for j in range(k):
                residual[f, j] += Af[i, j] * x[f, i]


@numba.njit(cache=True, nogil=True)
def _dual(lam, tau, s, s_step, t, s_cap, bound, p):
    """D at λ with Aᵀλ = s + t·s_step: λ·τ + Σ min over 0 ≤ x ≤ cap of (x^p − s·x), i.e.
    (1−p)(s/p)^{p/(p−1)} below the cap (p = 3: −2(s/3)^{3/2}) and cap^p − s·cap above it."""
    value = 0.0
    for j in range(len(lam)):
        value += lam[j] * tau[j]
    for i in range(len(s)):
        sp = max(s[i] + t * s_step[i], 0.0)
        if sp >= s_cap[i]:
            value += bound[i] ** p - sp * bound[i]
        else:
            w = min(sp, s_cap[i]) / p
            value += (1.0 - p) * (w * np.sqrt(w) if p == 3.0 else w ** (p / (p - 1.0)))
    return value


@numba.njit(cache=True, nogil=True)
def _solve_in_place(H, b, x):
    """x = H⁻¹ b by Gaussian elimination with partial pivoting (H, b overwritten; k small)."""
    k = len(b)
    for c in range(k):
        pivot = c
        for r in range(c + 1, k):
            if abs(H[r, c]) > abs(H[pivot, c]):
                pivot = r
        if pivot != c:
            for j in range(k):
                H[c, j], H[pivot, j] = H[pivot, j], H[c, j]
            b[c], b[pivot] = b[pivot], b[c]
        for r in range(c + 1, k):
            factor = H[r, c] / H[c, c]
            for j in range(c, k):
                H[r, j] -= factor * H[c, j]
            b[r] -= factor * b[c]
    for r in range(k - 1, -1, -1):
        acc = b[r]
        for j in range(r + 1, k):
            acc -= H[r, j] * x[j]
        x[r] = acc / H[r, r]


def hip_contact_force_on_head(
    net_force_on_femur_femur_N: np.ndarray,
    muscle_forces_N: np.ndarray,
    muscle_directions_on_femur: np.ndarray,
) -> np.ndarray:
    """Eq. 3.16 in the femur frame: (n, 3) force the pelvis exerts on the femoral head.

    net_force_on_femur_femur_N: (n, 3) net hip intersegmental force on the leg (inverse
    dynamics); muscle_forces_N (n, m); muscle_directions_on_femur (n, m, 3) unit vectors of
    each muscle's pull on the leg, femur frame.
    """
    muscle_pull = np.einsum("nk,nkj->nj", muscle_forces_N, muscle_directions_on_femur)
    return np.asarray(net_force_on_femur_femur_N) - muscle_pull
