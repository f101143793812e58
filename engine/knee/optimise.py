"""Optimal component placement (thesis eq. 5.16, Table 5.3).

*Predictive Dynamic Simulation of Human Movement Following Hip and Knee Replacement*, PhD thesis,
§5.8. Minimise over the 12 placement DoFs X (``placement.VECTOR_LAYOUT``; mm and deg):

    J(X) = (1/T) ∫_movement w_LD (I_LD − I_LD*)² + w_LB (I_LB − I_LB*)² + w_VV (α_VV − α_VV*)² dt
           + λ ‖X‖²_w,     ‖X‖²_w = Σ_translations (x / 1 mm)² + Σ_rotations (θ / 3°)²

subject to X_min <= X <= X_max (default ±2 mm, ±3°). Three readings of eq. 5.16, each derived in
docs/validation.md ("Knee 12-DoF ... optimisation"):

- the integral runs over the movement (the loads' ``movement_window_s``: seat-off to the end of
  the rise), T its duration: the seated phase and the quiet standing around it are not the
  movement the indices are meant for (as the hip's ``movement_end_s``);
- a millimetre weighs as much as 3° (``DEGREES_PER_MM``): the thesis's own "slight" perturbations
  (Fig. 5.19: 1 mm, 3°); λ makes Table 5.3's displacement for the same weighting cost
  ``REGULARISATION_SHARE`` of the index cost at the start (``regularisation_scale``): along the
  line to the index optimum a quadratic index cost J0 (1 − s)² plus ρ J0 s² is least at
  s = 1/(1 + ρ), so with ρ = 0.1 the regulariser trims 9 % off a move of Table 5.3's size, where
  ‖X‖² in mm² and deg² as printed priced Table 5.3 #1's own move at 36 against an index cost of ~3;
- an undefined index (a compartment lifted off, one side's ligaments slack: ``indices``) enters the
  integrand as ``UNDEFINED_INDEX`` (ln of a 1 % share: the optimiser is kept away from it), and a
  result with such a frame is not ``converged``.

Method: scipy's L-BFGS-B (bounds handled natively) with forward-difference gradients. The 12
perturbed evaluations of one gradient are independent solves, each warm-started from the current
point's solution: ``optimise`` hands them, as one batch, to a caller's ``evaluate_batch``
(``BatchEvaluator``; by default ``evaluate_many``, one after the other, on the movement's frames
only), the point where a service fans them out. A batch evaluator returns, per placement, what J
reads (``IndexSeries``), so a result computed elsewhere (and stored) needs no full
``KneeEvaluation``. A result is ``converged`` only if L-BFGS-B reports success AND every 12-DoF solve
it used converged AND the indices are defined over the movement at the optimum.

``optimise`` holds the loads fixed. ``optimise_recosimulated`` is §5.7's procedure (the simulation
re-run for the placement): optimise on the loads, re-co-simulate at the optimum, optimise again
from there on the new loads, until the placement moves less than 0.05 mm / 0.05°; its gain is the
re-co-simulated cost at the final placement against the cost at the start.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import minimize

from . import indices
from .constants import DEFAULT_PRESET, PRESETS  # Table 5.3; one source (the API serves them)
from .evaluate import KneeCase, KneeEvaluation, evaluate_case, evaluate_many, movement_mask
from .placement import ROTATION_DOFS, VECTOR_LAYOUT, Placement

#: Table 5.3's optimal displacements per preset: femoral [A/P S-I L-M] mm, [A-A I-E F-E] deg, then
#: tibial the same (VECTOR_LAYOUT order), as printed (thesis signs, which are Fig. 5.14's)
TABLE_5_3_DISPLACEMENT = {
    1: (-1.6, 1.3, 0.0, 3.0, -3.0, 0.0, 0.0, -0.9, 0.0, -2.5, 2.6, 0.0),
    2: (-1.0, -0.5, 0.0, 3.0, -3.0, 0.0, 0.0, 1.4, 0.0, -2.0, 0.0, 0.0),
    3: (0.0, 0.0, 0.0, -2.6, -2.8, 0.0, 0.0, 0.0, 0.0, -3.0, 3.0, 0.0),
    4: (-0.4, 0.0, 0.0, -1.0, -3.0, 0.0, 0.0, 0.0, 0.0, -3.0, 3.0, 0.0),
}
DEFAULT_BOUNDS_MM = 2.0
DEFAULT_BOUNDS_DEG = 3.0
#: L-BFGS-B iterations per optimisation (round)
DEFAULT_MAX_ITERATIONS = 30
#: the regulariser's unit equivalence: 1 mm of translation weighs as much as this many degrees
DEGREES_PER_MM = 3.0
#: ρ: Table 5.3's displacement costs this share of the start's index cost (module docstring)
REGULARISATION_SHARE = 0.1
#: the integrand's stand-in for an undefined I_LD / I_LB: |ln(0.99 / 0.01)|
UNDEFINED_INDEX = float(np.log(99.0))
#: forward-difference steps of the gradient (mm, deg)
GRADIENT_STEP_MM = 0.05
GRADIENT_STEP_DEG = 0.15
#: re-co-simulation stops when the placement moves less than this (mm and deg)
RECOSIMULATION_TOLERANCE = 0.05
MAX_RECOSIMULATIONS = 4


@dataclass(frozen=True)
class IndexSeries:
    """What eq. 5.16's integrand reads of one evaluation, per frame (n,): the frames' times (s),
    which frames converged, I_LD, I_LB (dimensionless, NaN where undefined) and α_VV (deg; eqs.
    5.11, 5.13, 5.15)."""

    time_s: np.ndarray
    frames_converged: np.ndarray
    I_LD: np.ndarray
    I_LB: np.ndarray
    alpha_VV_deg: np.ndarray

    @property
    def converged(self) -> bool:
        return bool(np.all(self.frames_converged))

    @classmethod
    def of(cls, evaluation: KneeEvaluation | IndexSeries) -> IndexSeries:
        if isinstance(evaluation, IndexSeries):
            return evaluation
        return cls(evaluation.frames.time_s, evaluation.frames.converged, evaluation.I_LD, evaluation.I_LB,
                   evaluation.alpha_VV_deg)


#: ``evaluate_batch(placements, initial)`` -> one ``KneeEvaluation`` or ``IndexSeries`` per placement
#: (in order), each solved under the optimiser's case warm-started from ``initial`` (n, 11)
BatchEvaluator = Callable[[Sequence[Placement], np.ndarray | None], Sequence[KneeEvaluation | IndexSeries]]
#: ``on_iteration(iteration, max_iterations, cost)`` after each L-BFGS-B iteration (J at its point)
IterationCallback = Callable[[int, int, float], None]


def bounds_vector(bounds_mm: float = DEFAULT_BOUNDS_MM, bounds_deg: float = DEFAULT_BOUNDS_DEG) -> np.ndarray:
    """(12,) symmetric bound of each DoF in VECTOR_LAYOUT order."""
    return np.array([bounds_deg if dof in ROTATION_DOFS else bounds_mm for _, dof in VECTOR_LAYOUT])


def unit_scale() -> np.ndarray:
    """(12,) the regulariser's unit of each DoF: 1 mm, ``DEGREES_PER_MM`` degrees."""
    return np.array([DEGREES_PER_MM if dof in ROTATION_DOFS else 1.0 for _, dof in VECTOR_LAYOUT])


def weighted_norm2(x) -> float:
    """‖X‖²_w of the module docstring (X in mm and deg)."""
    z = np.asarray(x, float) / unit_scale()
    return float(z @ z)


def table_5_3_displacement(weights) -> np.ndarray:
    """Table 5.3's displacement for ``weights`` (a preset's; preset 4's, the combined one, otherwise)."""
    weights = tuple(float(w) for w in weights)
    preset = next((p for p, w in PRESETS.items() if w == weights), 4)
    return np.array(TABLE_5_3_DISPLACEMENT[preset])


def regularisation_scale(index_cost_at_start: float, weights) -> float:
    """λ: Table 5.3's displacement for these weights costs ``REGULARISATION_SHARE`` × the index cost
    at the start (module docstring)."""
    return REGULARISATION_SHARE * float(index_cost_at_start) / weighted_norm2(table_5_3_displacement(weights))


def index_cost(evaluation: KneeEvaluation | IndexSeries, weights, targets, window_s=None) -> float:
    """The integral part of J (module docstring): the time mean over the converged frames of the
    movement ``window_s`` (s, inclusive; every frame when None) of the weighted squared errors;
    an undefined I_LD / I_LB counts as ±``UNDEFINED_INDEX``, whichever is farther from its target."""
    series = IndexSeries.of(evaluation)
    t_all = np.asarray(series.time_s, float)
    use = np.asarray(series.frames_converged, bool)
    if window_s is not None:
        use = use & (t_all >= window_s[0] - 1e-9) & (t_all <= window_s[1] + 1e-9)
    t = t_all[use]
    terms = np.zeros(t.size)
    for w, target, values in zip(weights, targets, (series.I_LD, series.I_LB, series.alpha_VV_deg)):
        if not w:
            continue
        v = np.asarray(values, float)[use]
        stand_in = UNDEFINED_INDEX if target <= 0 else -UNDEFINED_INDEX
        v = np.where(np.isfinite(v), v, stand_in)
        terms = terms + w * (v - target) ** 2
    if t.size == 0:
        return float("nan")
    if t.size == 1:
        return float(terms[0])
    return float(np.trapezoid(terms, t) / (t[-1] - t[0]))


def cost(evaluation: KneeEvaluation | IndexSeries, weights, targets, x=None, scale: float = 1.0,
         window_s=None) -> float:
    """J of the module docstring (eq. 5.16) for one evaluation: ``index_cost`` + ``scale`` ‖X‖²_w
    (x defaults to a ``KneeEvaluation``'s placement vector; an ``IndexSeries`` needs it given)."""
    x = evaluation.placement.as_vector() if x is None else np.asarray(x, float)
    return index_cost(evaluation, weights, targets, window_s) + float(scale) * weighted_norm2(x)


@dataclass
class _Objective:
    case: KneeCase
    weights: tuple
    targets: tuple
    steps: np.ndarray
    initial: np.ndarray | None
    evaluate_batch: BatchEvaluator
    scale: float
    window_s: tuple | None
    evaluations: int = 0
    all_converged: bool = True
    cache: dict = field(default_factory=dict)

    def evaluate(self, x: np.ndarray) -> KneeEvaluation:
        key = tuple(np.round(x, 12))
        if key not in self.cache:
            ev = evaluate_case(self.case, Placement.from_vector(x), initial=self.initial)
            self.evaluations += 1
            self.all_converged &= ev.solver_converged
            self.cache[key] = ev
        return self.cache[key]

    def cost(self, ev, x) -> float:
        return cost(ev, self.weights, self.targets, x, self.scale, self.window_s)

    def value_and_gradient(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        here = self.evaluate(x)
        j0 = self.cost(here, x)
        points = [x + self.steps[i] * np.eye(x.size)[i] for i in range(x.size)]
        perturbed = list(self.evaluate_batch([Placement.from_vector(p) for p in points], here.frames.unknowns))
        if len(perturbed) != len(points):
            raise RuntimeError(f"the batch evaluator returned {len(perturbed)} results for {len(points)} placements")
        self.evaluations += len(perturbed)
        grad = np.empty(x.size)
        for i, ev in enumerate(perturbed):
            self.all_converged &= ev.converged if isinstance(ev, IndexSeries) else ev.solver_converged
            grad[i] = (self.cost(ev, points[i]) - j0) / self.steps[i]
        return j0, grad


@dataclass(frozen=True)
class OptimisationResult:
    placement: Placement
    cost_before: float
    cost_after: float
    before: KneeEvaluation
    after: KneeEvaluation
    converged: bool
    optimiser_message: str
    iterations: int
    evaluations: int
    solve_time_s: float
    regularisation_scale: float = 1.0
    index_cost_before: float = float("nan")
    index_cost_after: float = float("nan")
    #: the bound that stops a DoF: [(component, dof, value)] for DoFs at ±bound at the optimum
    at_bounds: tuple = ()
    #: ``optimise_recosimulated``: one record per optimisation round, and the loop's outcome
    recosimulation: dict | None = None
    #: every 12-DoF solve at the optimiser's trial placements converged over the movement
    trial_solves_converged: bool = True

    def unconverged_rounds(self) -> list[tuple[int, str]]:
        """``optimise_recosimulated``: (round from 1, optimiser message) of each round whose optimisation
        did not converge; the last round confirming a settled placement may end ABNORMAL."""
        if self.recosimulation is None:
            return []
        rounds, settled = self.recosimulation["rounds"], self.recosimulation["settled"]
        return [(i, r["optimiser_message"]) for i, r in enumerate(rounds, 1) if not r["optimiser_converged"]
                and not (settled and i == len(rounds) and r["optimiser_message"].startswith("ABNORMAL"))]

    def status_words(self) -> str:
        """Why the result is or is not ``converged``, in plain words."""
        if self.converged:
            return "converged"
        reasons = []
        message = self.optimiser_message
        if message.startswith("ABNORMAL"):
            reasons.append("the line search found no lower cost along the finite-difference gradient (the cost "
                           "is not smooth at the 12-DoF solver's tolerance); the best placement found is kept")
        elif "ITERATIONS REACHED LIMIT" in message:
            reasons.append("the iteration limit was reached before the optimiser's convergence test")
        elif "still moving" in message:
            reasons.append(message)
        if self.recosimulation is not None:
            # a round whose L-BFGS-B met its convergence test still fails ``optimiser_converged`` when a
            # trial solve or its optimum's frames did not converge or an index was undefined there
            unconverged = self.unconverged_rounds()
            met = [i for i, m in unconverged if m.startswith("CONVERGENCE")]
            stuck = [i for i, m in unconverged if not m.startswith("CONVERGENCE")]
            if stuck:
                reasons.append(f"the optimisation of round(s) {', '.join(map(str, stuck))} did not converge ("
                               + "; ".join(sorted({self.recosimulation['rounds'][i - 1]['optimiser_message']
                                                   for i in stuck})) + ")")
            if met:
                reasons.append(f"the optimiser met its convergence test in round(s) {', '.join(map(str, met))}, but "
                               "at that round's optimum an index was undefined or a 12-DoF solve did not converge")
            failed = [s for s in self.recosimulation["co_simulation_statuses"] if s != "converged"]
            if failed:
                reasons.append(f"{len(failed)} of {len(self.recosimulation['co_simulation_statuses'])} "
                               f"re-co-simulations did not converge ({', '.join(sorted(set(failed)))})")
        if not self.trial_solves_converged:
            reasons.append("some 12-DoF solves at trial placements did not converge over the movement (their "
                           "costs were used as they came)")
        if not self.after.solver_converged:
            reasons.append("some 12-DoF frames of the movement did not converge at the optimum")
        if not self.after.indices_defined:
            reasons.append("an index is undefined at the optimum (a compartment unloaded or one side's ligaments slack)")
        return "; ".join(reasons) or f"not converged ({message})"

    def to_json(self) -> dict:
        """The ``arthroplan knee optimise`` JSON (engine/knee/README.md "CLI")."""
        def bands(ev):
            return {b: {k: ev.bands[b][k] for k in indices.INDEX_NAMES} for b in indices.BANDS}

        return {
            "displacement": self.placement.to_dict(),
            "cost_before": self.cost_before,
            "cost_after": self.cost_after,
            "index_cost_before": self.index_cost_before,
            "index_cost_after": self.index_cost_after,
            "regularisation_scale": self.regularisation_scale,
            "bands_before": bands(self.before),
            "bands_after": bands(self.after),
            "converged": self.converged,
            "indices_defined": self.after.indices_defined,
            "optimiser_message": self.optimiser_message,
            "status": self.status_words(),
            "trial_solves_converged": self.trial_solves_converged,
            "at_bounds": [{"component": c, "dof": d, "value": v} for c, d, v in self.at_bounds],
            "iterations": self.iterations,
            "evaluations": self.evaluations,
            "solve_time_s": self.solve_time_s,
            "recosimulation": self.recosimulation,
        }


def _movement_case(case: KneeCase) -> tuple[KneeCase, np.ndarray]:
    """The case restricted to the movement's frames (what J reads), and which frames those are."""
    keep = movement_mask(case.loads)
    if keep.all():
        return case, keep
    return replace(case, loads=case.loads.frames(np.flatnonzero(keep))), keep


def optimise(
    case: KneeCase,
    weights=PRESETS[DEFAULT_PRESET],
    targets=(0.0, 0.0, 0.0),
    bounds_mm: float = DEFAULT_BOUNDS_MM,
    bounds_deg: float = DEFAULT_BOUNDS_DEG,
    max_iterations: int = DEFAULT_MAX_ITERATIONS,
    start: Placement | None = None,
    evaluate_batch: BatchEvaluator | None = None,
    on_iteration: IterationCallback | None = None,
    scale: float | None = None,
    initial: np.ndarray | None = None,
    movement_only: bool | None = None,
    batch_evaluator: BatchEvaluatorFactory | None = None,
) -> OptimisationResult:
    """Minimise eq. 5.16 from ``start`` (the reference placement by default), the loads held fixed.

    The gradients' perturbed solves go to ``evaluate_batch`` (default: ``evaluate_many`` on the
    movement's frames of ``case``, serially; a given one solves ``case`` as it is) or to the evaluator
    ``batch_evaluator(inner_case)`` makes for the case the optimiser solves (a service's fan-out: the
    movement's frames, as the serial default); ``on_iteration`` hears of each iteration (it may raise
    to stop the optimisation). ``scale``: λ (default ``regularisation_scale`` of the start's index
    cost); ``initial`` (n, 11): a warm start; ``movement_only``: solve only the movement's frames
    inside the optimisation (default: unless ``evaluate_batch`` is given; False reproduces a batch
    evaluator's whole-loads solves exactly)."""
    t0 = time.perf_counter()
    weights, targets = tuple(float(w) for w in weights), tuple(float(t) for t in targets)
    if len(weights) != 3 or len(targets) != 3 or min(weights) < 0:
        raise ValueError("weights and targets are three numbers (I_LD, I_LB, alpha_VV); weights >= 0")
    limit = bounds_vector(bounds_mm, bounds_deg)
    steps = np.array([GRADIENT_STEP_DEG if dof in ROTATION_DOFS else GRADIENT_STEP_MM for _, dof in VECTOR_LAYOUT])
    window = case.loads.movement_window_s
    x0 = np.clip((start or Placement()).as_vector(), -limit, limit)
    before = evaluate_case(case, Placement.from_vector(x0), initial=initial)
    if evaluate_batch is not None and batch_evaluator is not None:
        raise ValueError("give evaluate_batch (it solves the case as given) or batch_evaluator, not both")
    movement_only = evaluate_batch is None if movement_only is None else movement_only
    if movement_only and evaluate_batch is not None:
        raise ValueError("movement_only needs the default evaluator or a batch_evaluator (evaluate_batch solves the "
                         "case as given)")
    inner, keep = _movement_case(case) if movement_only else (case, None)
    inner_initial = before.frames.unknowns if keep is None else before.frames.unknowns[keep]
    if batch_evaluator is not None:
        evaluate_batch = batch_evaluator(inner)
    if evaluate_batch is None:
        def evaluate_batch(placements, initial):
            return evaluate_many(inner, placements, initial=initial)
    index_before = index_cost(before, weights, targets, window)
    scale = regularisation_scale(index_before, weights) if scale is None else float(scale)
    objective = _Objective(inner, weights, targets, steps, inner_initial, evaluate_batch, scale, window,
                           evaluations=1, all_converged=before.solver_converged)
    whole = inner is case  # the optimiser solves every frame: the start is ``before`` itself
    if whole:
        objective.cache[tuple(np.round(x0, 12))] = before
    iterations = {"n": 0}

    def after_iteration(xk: np.ndarray) -> None:
        iterations["n"] += 1
        if on_iteration is not None:  # xk was evaluated by the line search: a cache hit
            on_iteration(iterations["n"], max_iterations, objective.cost(objective.evaluate(xk), xk))

    result = minimize(
        objective.value_and_gradient,
        x0,
        jac=True,
        method="L-BFGS-B",
        bounds=list(zip(-limit, limit)),
        options={"maxiter": max_iterations, "ftol": 1e-6, "gtol": 1e-4},
        callback=after_iteration,
    )
    x_best = np.clip(result.x, -limit, limit)
    if whole:
        after = objective.evaluate(x_best)
    else:  # every frame at the optimum (the optimiser solved the movement's only)
        after = evaluate_case(case, Placement.from_vector(x_best), initial=before.frames.unknowns)
        objective.evaluations += 1
    at_bounds = tuple((c, d, float(v)) for (c, d), v, lim in zip(VECTOR_LAYOUT, x_best, limit)
                      if abs(abs(v) - lim) < 1e-6)
    return OptimisationResult(
        placement=Placement.from_vector(np.round(x_best, 6)),
        cost_before=cost(before, weights, targets, x0, scale, window),
        cost_after=cost(after, weights, targets, x_best, scale, window),
        before=before,
        after=after,
        converged=bool(result.success) and objective.all_converged and after.converged,
        optimiser_message=str(result.message),
        iterations=int(result.nit),
        evaluations=objective.evaluations,
        solve_time_s=time.perf_counter() - t0,
        regularisation_scale=scale,
        index_cost_before=index_before,
        index_cost_after=index_cost(after, weights, targets, window),
        at_bounds=at_bounds,
        trial_solves_converged=objective.all_converged,
    )


#: ``recosimulate(placement)`` -> (loads co-simulated with the implant at that placement, their last
#: 12-DoF pass's unknowns (n, 11) or None, the co-simulation's status)
Recosimulator = Callable[[Placement], tuple]
#: ``batch_evaluator(case)`` -> the ``BatchEvaluator`` of one round, solving ``case`` (that round's loads)
BatchEvaluatorFactory = Callable[[KneeCase], BatchEvaluator]


def optimise_recosimulated(
    case: KneeCase,
    recosimulate: Recosimulator,
    weights=PRESETS[DEFAULT_PRESET],
    targets=(0.0, 0.0, 0.0),
    bounds_mm: float = DEFAULT_BOUNDS_MM,
    bounds_deg: float = DEFAULT_BOUNDS_DEG,
    max_iterations: int = DEFAULT_MAX_ITERATIONS,
    tolerance: float = RECOSIMULATION_TOLERANCE,
    max_rounds: int = MAX_RECOSIMULATIONS,
    initial: np.ndarray | None = None,
    on_iteration: IterationCallback | None = None,
    batch_evaluator: BatchEvaluatorFactory | None = None,
    on_recosimulation: Callable[[int, bool], None] | None = None,
) -> OptimisationResult:
    """Eq. 5.16 with the loads re-co-simulated at the optimum until the placement settles (module
    docstring). ``case`` holds the loads co-simulated at the reference placement (``initial``: their
    unknowns). λ is fixed by the first round. ``batch_evaluator(round_case)``: each round's
    evaluator of the gradients' solves (``optimise``), made for the movement's frames of that round's
    loads (a service's fan-out); None: the serial default on the same frames. ``on_iteration`` hears every round's iterations (each
    round counts from 1); ``on_recosimulation(n, final)`` before each re-co-simulation (n from 1;
    final: the one at the final placement, which only prices it, no optimisation follows). The round that confirms the placement (it moved less
    than ``tolerance``) starts at the previous optimum: its line search finding no lower cost there
    (L-BFGS-B's ABNORMAL) confirms the optimum and does not count against ``converged``. The result's ``cost_after`` / ``after`` are those of
    the final placement on loads co-simulated there (the reported gain); ``converged`` also needs
    the placement to have settled within ``max_rounds`` re-co-simulations and each of them to have
    converged; ``recosimulation`` records every round."""
    t0 = time.perf_counter()
    first = optimise(case, weights, targets, bounds_mm, bounds_deg, max_iterations, initial=initial,
                     on_iteration=on_iteration, batch_evaluator=batch_evaluator)
    scale = first.regularisation_scale
    window0 = case.loads.movement_window_s
    rounds = []
    current, evaluations, all_ok, lbfgs_iterations = first, first.evaluations, first.converged, first.iterations
    trials_ok = first.trial_solves_converged
    settled, statuses = False, []
    final_eval, final_case = None, case
    for n in range(1, max_rounds + 1):
        if on_recosimulation is not None:
            on_recosimulation(n, False)
        loads, unknowns, status = recosimulate(current.placement)
        statuses.append(status)
        all_ok &= status == "converged"
        new_case = replace(case, loads=loads)
        here = evaluate_case(new_case, current.placement, initial=unknowns)
        evaluations += 1
        rounds.append({"displacement": current.placement.to_dict(),
                       "optimiser_message": current.optimiser_message,
                       "optimiser_converged": current.converged,
                       "cost_fixed_loads": current.cost_after,
                       "cost_recosimulated": cost(here, weights, targets, current.placement.as_vector(), scale,
                                                  loads.movement_window_s),
                       "co_simulation_status": status})
        final_eval, final_case = here, new_case
        nxt = optimise(new_case, weights, targets, bounds_mm, bounds_deg, max_iterations, start=current.placement,
                       scale=scale, initial=here.frames.unknowns, on_iteration=on_iteration,
                       batch_evaluator=batch_evaluator)
        evaluations += nxt.evaluations
        lbfgs_iterations += nxt.iterations
        trials_ok &= nxt.trial_solves_converged
        step = np.abs(nxt.placement.as_vector() - current.placement.as_vector())
        confirming = bool(np.all(step < tolerance))
        # the round that confirms the placement starts at the previous optimum: a line search that
        # finds no lower cost there (ABNORMAL) confirms it, it is not a failure
        all_ok &= nxt.converged or (confirming and nxt.optimiser_message.startswith("ABNORMAL")
                                    and nxt.trial_solves_converged and nxt.after.converged)
        current = nxt
        if confirming:
            settled = True
            break
    x = current.placement.as_vector()
    if final_eval is None or not np.array_equal(final_eval.placement.as_vector(), x):
        if on_recosimulation is not None:
            on_recosimulation(len(statuses) + 1, True)
        loads, unknowns, status = recosimulate(current.placement)
        statuses.append(status)
        all_ok &= status == "converged"
        final_case = replace(case, loads=loads)
        final_eval = evaluate_case(final_case, current.placement, initial=unknowns)
        evaluations += 1
    window = final_case.loads.movement_window_s
    cost_after = cost(final_eval, weights, targets, x, scale, window)
    rounds.append({"displacement": current.placement.to_dict(), "optimiser_message": current.optimiser_message,
                   "optimiser_converged": current.converged, "cost_fixed_loads": current.cost_after,
                   "cost_recosimulated": cost_after, "co_simulation_status": statuses[-1]})
    message = first.optimiser_message if settled else (
        f"placement still moving after {max_rounds} re-co-simulations "
        f"(last step {float(np.max(step)):.3f} mm or deg > {tolerance})")
    return OptimisationResult(
        placement=current.placement,
        cost_before=first.cost_before,
        cost_after=cost_after,
        before=first.before,
        after=final_eval,
        converged=bool(settled and all_ok and final_eval.converged),
        optimiser_message=message,
        iterations=lbfgs_iterations,
        evaluations=evaluations,
        solve_time_s=time.perf_counter() - t0,
        regularisation_scale=scale,
        index_cost_before=first.index_cost_before,
        index_cost_after=index_cost(final_eval, weights, targets, window),
        at_bounds=current.at_bounds,
        recosimulation={"settled": settled, "tolerance": tolerance, "rounds": rounds,
                        "co_simulation_statuses": statuses, "window_s": window0},
        trial_solves_converged=trials_ok,
    )

