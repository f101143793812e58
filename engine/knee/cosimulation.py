"""Co-simulation of the SEK musculoskeletal model and the 12-DoF knee (thesis Fig. 5.5).

*Predictive Dynamic Simulation of Human Movement Following Hip and Knee Replacement*, PhD thesis,
§5.4.3. The loop:

1. predict the sit-to-stand (``predictive.solve_sit_to_stand``) for the patient, every muscle's
   strength scaled by 0.85 per decade after 50 (§5.3) on top of the condition's own scale, on a
   seat with Coulomb friction (``CHAIR_FRICTION_COEFFICIENT``);
2. with the current SEK joint Psi, find the knee loads (``motion_loads``: the six knee muscles'
   tensions and the distal-femur reaction, with the frontal-plane load of ``frontal`` for the
   feet's placement);
3. solve the 12-DoF knee at every frame (``equilibrium.solve_frames``) under those loads;
4. refit Psi_F/T and Psi_P/F to the converged frames (``SEKJoint.fit``);
5. scale each frame's muscle tensions so that the 12-DoF knee balances the knee moment through its
   own geometry (the flexion balance, below);
6. repeat 2-5 until Psi changes by less than ``tolerance_mm`` / ``tolerance_deg`` over the motion's
   flexion range and the flexion balance holds.

The flexion balance: the 12-DoF knee prescribes flexion, so its moment about the flexion axis is
not in its residual; the static optimisation shares the knee moment with Rajagopal's moment arms,
and those tensions, pulling along DM's lines through the patella, contacts and ligaments, need not
carry the same moment in the 12-DoF knee (``KneeFrames.unbalanced_flexion_moment_Nm``). As in
OpenSim JAM's COMAK, where the muscles balance the primary coordinate with the secondary ones in
equilibrium, each frame's tensions (their SO sharing kept) are scaled by s so that the femur's
net flexion moment vanishes: with the moment of the thigh's load on the shank about the axis, a,
and the rest (tensions, contacts, ligaments, taken to scale with s), b, s <- -a s / b. Frames whose
knee moment is below ``ACTIVE_MOMENT_NM_PER_KG`` keep s = 1: there the ligaments' and contacts'
own moment, not the muscles', dominates (in quiet standing 5.3 N m, the contacts' forces passing
anterior of the flexion axis), and a scale on near-zero tensions cannot balance it. Their muscles
balance it instead by a moment dM added to the knee moment the static optimisation shares
(``balance_moment_Nm``), dM <- dM + m, m the frame's unbalanced moment: for one knee moment
the SO's sum of cubed activations gives tensions proportional to the moment, so a scale s is the
moment s M, and dM is the same balance where M is near zero (COMAK's muscles balance the primary
coordinate whatever its moment: Smith et al. 2016, J Biomech Eng 138:021017).

The loop starts from a passive flexion sweep of the same 12-DoF knee (``SEKJoint.passive``).
What Psi changes here: the patella's pose in the femur, which moves the rectus femoris's line
and with it the distal-femur reaction, and the 12-DoF solve's warm start. The planar predictive
model keeps its pin knee, so the prediction (step 1) is made once: the knee's secondary
translations (about 1 cm) against a 0.4 m shank barely change the body's dynamics, which is why
the thesis saw the loop settle after about two iterations.

Every failure is reported, not hidden: a prediction that did not converge stops the loop (status
``prediction-failed``); 12-DoF frames that did not converge are left out of the SEK fit and counted
in each iteration's record; ``converged`` is True only when Psi met the tolerance AND every frame
of the final 12-DoF solve converged. ``require_converged()`` raises otherwise (as
``predictive.Solution`` does). Progress: ``on_progress(stage, iteration, value)`` with stage
``"predict"`` (value: IPOPT objective) or ``"knee"`` (value: the largest Psi change in mm, nan for
the first pass); ``should_cancel()`` is polled inside the prediction and between stages.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from engine.predictive import (
    HEALTHY,
    Condition,
    PatientBody,
    Solution,
    solve_sit_to_stand,
    strength_for_age,
)

from .dm_model import DMKnee, load_dm_model
from .equilibrium import KneeFrames, KneeModel, solve_frames
from .frontal import Stance
from .implant import Implant, default_implant
from .ligaments import DEFAULT_LIGAMENT_SET, LigamentSet, load_ligaments
from .loads import KneeLoads
from .motion_loads import DEFAULT_STANCE, MotionKneeLoads, knee_loads_from_solution
from .placement import Placement
from .sek import SEKChange, SEKJoint

CoSimulationProgressFn = Callable[[str, int, float], None]
#: Coulomb friction of the seat for the prediction (``solve_sit_to_stand``'s friction cone): cloth
#: on a chair seat, an assumed mid value of 0.3-0.6. Without a cone the predicted seat-off leans on
#: a horizontal seat force larger than the normal one (docs/validation.md, "Knee co-simulation")
CHAIR_FRICTION_COEFFICIENT = 0.5
TOLERANCE_MM = 0.1
TOLERANCE_DEG = 0.1
MAX_ITERATIONS = 10
#: passes allowed to a re-co-simulation at a displaced placement: Psi settles in ~4 passes from the
#: base's, the flexion balance's residual falls by ~15 % a pass (measured 2.8 -> 0.32 N m in 11 passes
#: at preset 1's optimum)
RECOSIMULATION_MAX_ITERATIONS = 20
#: frames whose knee moment is above this (N m per kg of body mass) get the flexion balance
ACTIVE_MOMENT_NM_PER_KG = 0.1
#: the flexion balance holds when every such frame's unbalanced moment is below this, N m per kg
FLEXION_TOLERANCE_NM_PER_KG = 0.005


class UnconvergedCoSimulationError(RuntimeError):
    """Using a co-simulation whose loop, prediction or 12-DoF frames did not converge."""


@dataclass(frozen=True)
class CoSimulationIteration:
    """One pass of steps 2-5: the SEK change it caused (None on the first pass, which starts from
    the given or default Psi), how many 12-DoF frames converged, and the flexion balance's residual."""

    iteration: int
    sek_change: SEKChange | None
    frames_converged: int
    n_frames: int
    peak_total_force_bw: float
    knee_time_s: float
    #: the largest |unbalanced flexion moment| over the balanced frames of this pass, N m
    unbalanced_flexion_Nm: float = float("nan")


@dataclass(frozen=True)
class CoSimulationResult:
    """The co-simulated sit-to-stand: loads, 12-DoF frames and SEK of the last pass, and the history.

    ``status``: "converged", "sek-not-converged" (``max_iterations`` reached), "frames-not-converged"
    (Psi met the tolerance but some final frames did not converge), "prediction-failed" or
    "cancelled". ``iterations``: passes of steps 2-4 made.
    """

    status: str
    iterations: int
    history: tuple[CoSimulationIteration, ...]
    prediction: Solution
    motion_loads: MotionKneeLoads | None
    frames: KneeFrames | None
    sek: SEKJoint | None
    tolerance_mm: float
    tolerance_deg: float
    solve_time_s: float

    @property
    def converged(self) -> bool:
        return self.status == "converged"

    @property
    def loads(self) -> KneeLoads | None:
        return None if self.motion_loads is None else self.motion_loads.loads

    def summary(self) -> dict:
        """JSON-ready account of the loop: status, iterations, each pass's SEK change (mm, deg) and
        12-DoF convergence, tolerances, time, and the prediction's own summary."""
        def change(c: SEKChange | None):
            return None if c is None else {"tibiofemoral_mm": c.tibiofemoral_mm, "tibiofemoral_deg": c.tibiofemoral_deg,
                                           "patellofemoral_mm": c.patellofemoral_mm,
                                           "patellofemoral_deg": c.patellofemoral_deg}
        return {
            "status": self.status, "converged": self.converged, "iterations": self.iterations,
            "tolerance_mm": self.tolerance_mm, "tolerance_deg": self.tolerance_deg, "solve_time_s": self.solve_time_s,
            "history": [{"iteration": h.iteration, "sek_change": change(h.sek_change),
                         "frames_converged": h.frames_converged, "n_frames": h.n_frames,
                         "peak_total_force_bw": h.peak_total_force_bw, "knee_time_s": h.knee_time_s,
                         "unbalanced_flexion_Nm": h.unbalanced_flexion_Nm}
                        for h in self.history],
            "prediction": self.prediction.summary(),
        }

    def require_converged(self) -> CoSimulationResult:
        if not self.converged:
            raise UnconvergedCoSimulationError(f"co-simulation {self.status} after {self.iterations} iterations")
        return self

    def total_force_bw(self) -> np.ndarray:
        """(n,) magnitude of the total tibiofemoral contact force of the last pass, body weights."""
        frames = self._frames()
        weight = self.prediction.body.weight_N
        return np.linalg.norm(frames.medial_force_N + frames.lateral_force_N, axis=1) / weight

    def medial_fraction(self) -> np.ndarray:
        """(n,) medial share of the sum of the two compartments' force magnitudes."""
        frames = self._frames()
        medial = np.linalg.norm(frames.medial_force_N, axis=1)
        lateral = np.linalg.norm(frames.lateral_force_N, axis=1)
        return medial / np.maximum(medial + lateral, 1e-9)

    def _frames(self) -> KneeFrames:
        if self.frames is None:
            raise UnconvergedCoSimulationError(f"co-simulation {self.status}: no 12-DoF frames")
        return self.frames


def aged_condition(condition: Condition, age_years: float | None) -> Condition:
    """``condition`` with the age's strength (§5.3, ``strength_for_age``) folded into its strength scale:
    the condition ``co_simulate`` predicts the sit-to-stand with."""
    strength = condition.strength_scale * (1.0 if age_years is None else strength_for_age(age_years))
    return condition if strength == condition.strength_scale else condition.with_(strength_scale=strength)


def co_simulate(body: PatientBody, condition: Condition = HEALTHY, *, age_years: float | None = None,
                implant: Implant | None = None, ligaments: LigamentSet | str = DEFAULT_LIGAMENT_SET,
                placement: Placement | None = None, sek: SEKJoint | None = None,
                tolerance_mm: float = TOLERANCE_MM, tolerance_deg: float = TOLERANCE_DEG,
                max_iterations: int = MAX_ITERATIONS, solution: Solution | None = None,
                chair_friction_coefficient: float | None = CHAIR_FRICTION_COEFFICIENT,
                on_progress: CoSimulationProgressFn | None = None,
                should_cancel: Callable[[], bool] | None = None, dm: DMKnee | None = None,
                solve_knee: Callable[[KneeLoads, KneeModel, np.ndarray | None], KneeFrames] | None = None,
                stance: Stance | None = DEFAULT_STANCE, balance_flexion: bool = True,
                tension_scale: np.ndarray | None = None, initial: np.ndarray | None = None,
                balance_moment_Nm: np.ndarray | None = None) -> CoSimulationResult:
    """Fig. 5.5's loop for ``body`` (module docstring). ``solution``: a converged prediction to reuse
    (its body/condition are then the caller's responsibility); ``sek``: the starting Psi (a passive
    flexion sweep of the 12-DoF knee otherwise, ``SEKJoint.passive``); ``solve_knee(loads, model, initial)``: the 12-DoF solver
    (``equilibrium.solve_frames``; replaceable for tests); ``stance``: the feet's placement for the
    frontal-plane knee load (``frontal.Stance``; None: the planar load, no adduction moment);
    ``balance_flexion``: step 5 (False: the SO tensions as they are); ``tension_scale`` (n,),
    ``balance_moment_Nm`` (n,) and ``initial`` (n, 11): the flexion balance's scale and moment and
    the 12-DoF unknowns to start from (a converged neighbouring co-simulation's: ``recosimulator``;
    None: scale 1, moment 0 and the first pass continued frame by frame)."""
    started = time.perf_counter()
    dm = load_dm_model() if dm is None else dm
    implant = default_implant() if implant is None else implant
    ligament_set = load_ligaments(ligaments, dm=dm) if isinstance(ligaments, str) else ligaments
    model = KneeModel.build(dm, implant, ligament_set, placement)
    solve_knee = solve_knee or (lambda loads, m, initial: solve_frames(loads, m, initial))
    cancelled = should_cancel or (lambda: False)

    def result(status, iterations, history, prediction, motion_loads=None, frames=None, psi=None):
        return CoSimulationResult(status, iterations, tuple(history), prediction, motion_loads, frames, psi,
                                  tolerance_mm, tolerance_deg, time.perf_counter() - started)

    if solution is None:
        aged = aged_condition(condition, age_years)
        forward = (lambda i, objective, _inf: on_progress("predict", i, objective)) if on_progress else None
        solution = solve_sit_to_stand(body, aged, on_progress=forward, should_cancel=should_cancel,
                                      chair_friction_coefficient=chair_friction_coefficient)
    if not solution.converged:
        status = "cancelled" if solution.ipopt_status in ("Cancelled", "User_Requested_Stop") else "prediction-failed"
        return result(status, 0, [], solution)

    psi = SEKJoint.passive(model, solution.body.mass_kg, solve_knee) if sek is None else sek

    def loads_for(psi: SEKJoint, scale, moment=None) -> MotionKneeLoads:
        return knee_loads_from_solution(solution, age_years=age_years, sek=psi, dm=dm, stance=stance,
                                        tension_scale=scale, balance_moment_Nm=moment)

    status, iterations, history, motion_loads, frames, psi = iterate_knee(
        model, psi, loads_for, solution.body, solve_knee, tolerance_mm=tolerance_mm, tolerance_deg=tolerance_deg,
        max_iterations=max_iterations, balance_flexion=balance_flexion, tension_scale=tension_scale,
        balance_moment_Nm=balance_moment_Nm, initial=initial, on_progress=on_progress, should_cancel=cancelled)
    return result(status, iterations, history, solution, motion_loads, frames, psi)


def iterate_knee(model: KneeModel, psi: SEKJoint, loads_for: Callable[..., MotionKneeLoads],
                 body: PatientBody, solve_knee: Callable[[KneeLoads, KneeModel, np.ndarray | None], KneeFrames], *,
                 tolerance_mm: float = TOLERANCE_MM, tolerance_deg: float = TOLERANCE_DEG,
                 max_iterations: int = MAX_ITERATIONS, balance_flexion: bool = True,
                 tension_scale: np.ndarray | None = None, initial: np.ndarray | None = None,
                 on_progress: CoSimulationProgressFn | None = None,
                 should_cancel: Callable[[], bool] = lambda: False,
                 balance_moment_Nm: np.ndarray | None = None):
    """Steps 2–6 of the loop (module docstring) from the SEK joint ``psi``: ``loads_for(psi, scale,
    moment)`` gives the knee loads of the motion (a prediction's, or a recorded one's) for a Psi, a
    tension scale and a balance moment. Returns (status, iterations, history, motion loads, frames,
    psi) of the last pass; status ``converged``, ``frames-not-converged``, ``sek-not-converged`` or ``cancelled``."""
    history: list[CoSimulationIteration] = []
    # the first 12-DoF pass continues frame by frame from the least-flexed one (solve_frames'
    # own start): started at every frame from a poor Psi (DM's extended-knee defaults at 100 deg
    # flexion) the seated frames reach a second equilibrium with the patella 60 mm proximal
    # (measured), which is no knee; later passes start from the previous pass's frames (and the
    # first from ``initial`` when given: a neighbouring co-simulation's frames)
    motion_loads = frames = None
    flexion_range = None
    scale, extra = tension_scale, balance_moment_Nm
    for iteration in range(1, max_iterations + 1):
        if should_cancel():
            return "cancelled", iteration - 1, history, motion_loads, frames, psi
        knee_started = time.perf_counter()
        motion_loads = loads_for(psi, scale, extra)
        frames = solve_knee(motion_loads.loads, model, initial)
        usable = np.asarray(frames.converged, bool)
        flexion = np.asarray(frames.knee_flexion_deg, float)
        flexion_range = (float(flexion.min()), float(flexion.max()))
        change = None
        if usable.sum() >= 2:
            new_psi = SEKJoint.fit(flexion, frames.knee_q, frames.pf_q, use=usable,
                                   source=f"co-simulation iteration {iteration}")
            change = new_psi.change_from(psi, flexion_range)
        else:
            new_psi = psi
        balanced_by, new_scale, new_extra, unbalanced = _flexion_balance(motion_loads, frames, model, usable,
                                                                         balance_flexion)
        weight = body.weight_N
        total = np.linalg.norm(frames.medial_force_N + frames.lateral_force_N, axis=1) / weight
        history.append(CoSimulationIteration(iteration, change, int(usable.sum()), int(usable.size),
                                             float(total[usable].max()) if usable.any() else float("nan"),
                                             time.perf_counter() - knee_started, unbalanced))
        if on_progress is not None:
            on_progress("knee", iteration, np.nan if change is None else
                        max(change.tibiofemoral_mm, change.patellofemoral_mm))
        if usable.sum() < 2:
            return "frames-not-converged", iteration, history, motion_loads, frames, psi
        # the change is measured between the Psi these loads used and the Psi their frames give
        # back: once below tolerance, the loads and frames are consistent with one Psi
        balanced = not balanced_by.any() or unbalanced <= FLEXION_TOLERANCE_NM_PER_KG * body.mass_kg
        if change.within(tolerance_mm, tolerance_deg) and balanced:
            status = "converged" if usable.all() else "frames-not-converged"
            return status, iteration, history, motion_loads, frames, psi
        psi = new_psi
        scale, extra = new_scale, new_extra
        initial = frames.unknowns
    return "sek-not-converged", max_iterations, history, motion_loads, frames, psi


def _flexion_balance(motion_loads: MotionKneeLoads, frames: KneeFrames, model: KneeModel, usable: np.ndarray,
                     enabled: bool) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None, float]:
    """Step 5 (module docstring): (the frames it applies to (n,), the next tension scale (n,) and
    balance moment (n,) N m, or None when disabled, the largest |unbalanced flexion moment| over those
    frames in N m). Frames of little knee moment keep s = 1 and get the moment dM."""
    n = usable.size
    unbalanced = getattr(frames, "unbalanced_flexion_moment_Nm", None)
    if not enabled or unbalanced is None:
        return np.zeros(n, bool), None, None, float("nan")
    mass = motion_loads.loads.body_mass_kg
    scale = motion_loads.tension_scale if motion_loads.tension_scale is not None else np.ones(n)
    shank = motion_loads.shank_moment_femur_Nm @ model.flexion_axis_femur  # a: the thigh's load on the shank
    rest = unbalanced - shank  # b: tensions (with the rectus's share of the reaction), contacts, ligaments
    active = usable & (np.abs(motion_loads.knee_flexion_moment_Nm) > ACTIVE_MOMENT_NM_PER_KG * mass) & (shank * rest < 0)
    new_scale = np.where(active, -shank * scale / np.where(active, rest, 1.0), 1.0)
    extra = motion_loads.balance_moment_Nm if motion_loads.balance_moment_Nm is not None else np.zeros(n)
    passive = usable & ~active
    # an unconverged frame keeps its moment; a frame the scale balances has none
    new_extra = np.where(active, 0.0, extra + np.where(passive, unbalanced, 0.0))
    balanced = active | passive
    worst = float(np.abs(unbalanced[balanced]).max()) if balanced.any() else 0.0
    return balanced, new_scale, new_extra, worst


def recosimulator(base: CoSimulationResult, body: PatientBody, condition: Condition = HEALTHY, *,
                  age_years: float | None = None, implant: Implant | None = None,
                  ligaments: LigamentSet | str = DEFAULT_LIGAMENT_SET, dm: DMKnee | None = None,
                  stance: Stance | None = DEFAULT_STANCE, max_iterations: int = RECOSIMULATION_MAX_ITERATIONS,
                  on_progress: CoSimulationProgressFn | None = None, should_cancel: Callable[[], bool] | None = None):
    """``optimise.Recosimulator`` for ``base``'s patient: Fig. 5.5's loop re-run with the implant at
    a placement, on ``base``'s prediction (made once: the planar model has a pin knee), starting
    from ``base``'s SEK joint, flexion-balance scale and 12-DoF solution (warm-started frames that
    move far from their guess are re-solved by continuation, ``solve_frames``). Returns (loads,
    the last pass's unknowns, the loop's status: "cancelled" when ``should_cancel()`` said so
    between passes). ``on_progress`` / ``should_cancel``: ``co_simulate``'s, for every run."""
    if base.prediction is None or base.sek is None:
        raise UnconvergedCoSimulationError(f"co-simulation {base.status}: nothing to re-co-simulate from")
    dm = load_dm_model() if dm is None else dm
    scale = None if base.motion_loads is None else base.motion_loads.tension_scale
    moment = None if base.motion_loads is None else base.motion_loads.balance_moment_Nm
    unknowns = None if base.frames is None else base.frames.unknowns

    def run(placement: Placement):
        result = co_simulate(body, condition, age_years=age_years, implant=implant, ligaments=ligaments,
                             placement=placement, sek=base.sek, solution=base.prediction, dm=dm, stance=stance,
                             max_iterations=max_iterations, tension_scale=scale, balance_moment_Nm=moment,
                             initial=unknowns,
                             on_progress=on_progress, should_cancel=should_cancel)
        if result.status == "cancelled" and result.loads is None:
            return None, None, result.status
        if result.loads is None or result.frames is None:
            raise UnconvergedCoSimulationError(f"re-co-simulation at {placement.to_dict()}: {result.status}")
        return result.loads, result.frames.unknowns, result.status

    return run
