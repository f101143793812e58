"""The ``knee_placement`` job kind (thesis §5.8, eq. 5.16, Table 5.3): the component placement
(12 DoFs within bounds) that brings I_LD, I_LB and α_VV closest to the surgeon's targets over the
patient's co-simulated sit-to-stand, with the weights of a Table 5.3 preset or the surgeon's own.

``KneeTargetFields`` are shared with a plan's knee part."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from backend.jobs.contract import JobKind, JobParameters, JobResultModel
from backend.jobs.kinds.knee_evaluation import (
    KneeBands,
    KneeCaseFields,
    KneeFrame,
    KneeLoadsReference,
    KneeResultProvenance,
    check,
)
from backend.jobs.kinds.knee_sensitivity import FanOutSummary
from backend.jobs.queues import SIMULATION_QUEUE
from engine.knee.constants import DEFAULT_PRESET, PRESETS

#: the artifact with the three index plots (thesis Fig. 5.20) for the report
INDEX_PLOTS = "knee-indices.png"
#: Table 5.3's weightings [w_LD, w_LB, w_VV] (the engine's, ``engine.knee.constants``)
PRESET_WEIGHTS = PRESETS


class KneeWeights(JobParameters):
    w_LD: float = Field(ge=0, le=100)
    w_LB: float = Field(ge=0, le=100)
    w_VV: float = Field(ge=0, le=100, description="per deg²")


class KneeTargets(JobParameters):
    I_LD: float = Field(0.0, ge=-1, le=1, description="I_LD*, dimensionless")
    I_LB: float = Field(0.0, ge=-1, le=1, description="I_LB*, dimensionless")
    alpha_VV_deg: float = Field(0.0, ge=-10, le=10, description="α_VV*, deg, varus positive")


class KneeTargetFields(JobParameters):
    """Targets, weights (a Table 5.3 preset or custom) and bounds of eq. 5.16."""

    targets: KneeTargets = Field(default_factory=KneeTargets)
    preset: Literal[1, 2, 3, 4] | None = Field(None, description="Table 5.3: 1 load distribution, 2 ligament "
                                                                  "balance, 3 varus/valgus, 4 all three")
    weights: KneeWeights | None = Field(None, description="Custom weights (instead of preset)")
    bounds_mm: float = Field(2.0, ge=0.1, le=10, description="± bound of each translation, mm")
    bounds_deg: float = Field(3.0, ge=0.1, le=15, description="± bound of each rotation, deg")
    max_iterations: int = Field(15, ge=1, le=50, description="L-BFGS-B iterations per round")
    max_recosimulations: int = Field(4, ge=1, le=8, description="§5.7: the sit-to-stand is re-co-simulated "
                                     "at each round's optimum and optimised again on the new loads until the "
                                     "placement moves < 0.05 mm / 0.05°, at most this many times")

    @model_validator(mode="after")
    def _one_weighting(self) -> KneeTargetFields:
        if self.preset is not None and self.weights is not None:
            raise ValueError("give preset or weights, not both")
        if self.weights is not None and not (self.weights.w_LD or self.weights.w_LB or self.weights.w_VV):
            raise ValueError("at least one weight must be positive")
        return self

    def weight_vector(self) -> tuple[float, float, float]:
        if self.weights is not None:
            return (self.weights.w_LD, self.weights.w_LB, self.weights.w_VV)
        return PRESET_WEIGHTS[self.preset or DEFAULT_PRESET]


class KneePlacementParameters(KneeCaseFields, KneeTargetFields, KneeLoadsReference):
    """Optimal placement of the femoral and tibial components (eq. 5.16) from the reference one."""


class PlacementFanOut(FanOutSummary):
    """How the gradients' perturbed solves ran: one batch of 12 sub-tasks per gradient."""

    batches: int = Field(description="Gradients whose solves were fanned out")


#: why a field is null in some results stored before it was reported (migration 0011 fills the rest)
_BEFORE = "null only in a result stored before it was reported (2026-12-24) {}, which does not say"


class RecosimulationRound(JobResultModel):
    """One optimisation round (§5.7): its optimum, priced on the loads it was optimised on and on loads
    re-co-simulated at it."""

    displacement: dict[str, dict[str, float]] = Field(description="{femoral|tibial: {dof: mm or deg}}")
    optimiser_message: str
    optimiser_converged: bool
    cost_fixed_loads: float = Field(description="J (eq. 5.16, dimensionless) on the loads the round optimised on")
    cost_recosimulated: float = Field(description="J at the same placement on loads re-co-simulated there")
    co_simulation_status: str = Field(description="That re-co-simulation's status (converged, sek-not-converged, "
                                                  "frames-not-converged)")


class Recosimulation(JobResultModel):
    """The rounds of re-co-simulation (§5.7; ``optimise_recosimulated``)."""

    settled: bool = Field(description="The placement moved less than the tolerance in the last round")
    tolerance: float = Field(description="mm for translations, deg for rotations")
    rounds: list[RecosimulationRound] = Field(description="Each round, then the final placement's record")
    co_simulation_statuses: list[str] = Field(description="Every re-co-simulation's status, in order")
    window_s: list[float] | None = Field(description="The reference loads' movement window (seat-off to the end "
                                                     "of the rise), s; null: every frame")
    max_recosimulations: int = Field(description="The job's limit on re-co-simulations")
    wall_time_s: float = Field(description="Wall time of the re-co-simulations, s")
    base: str = Field(description="What the re-co-simulations started from: this job's co-simulation, or "
                                  "(stored loads) the co-simulation's loop re-run here on the evaluation's stored "
                                  "prediction (the prediction re-run too when none was stored)")


class AtBound(JobResultModel):
    component: Literal["femoral", "tibial"]
    dof: str
    value: float = Field(description="mm or deg: the bound the placement reached")


class KneePlacementResult(KneeResultProvenance):
    """``OptimisationResult.to_json`` plus the frames before and after (for the index plots)."""

    displacement: dict[str, dict[str, float]] = Field(description="{femoral|tibial: {dof: mm or deg}}, "
                                                                   "signs of Fig. 5.14")
    cost_before: float = Field(description="J (eq. 5.16, dimensionless) at the reference placement")
    cost_after: float = Field(description="J at the placement found, on loads re-co-simulated there (results "
                                          "from before re-co-simulation: on the reference placement's loads)")
    fixed_load_cost_after: float = Field(description="J at the first round's optimum on the reference placement's "
                                                     "loads (what cost_after was before re-co-simulation)")
    recosimulation: Recosimulation | None = Field(None, description="null: the loads were not re-co-simulated "
                                                                    "(results stored before 2026-12-25)")
    index_cost_before: float = Field(description="J's index terms (no regulariser) at the reference placement")
    index_cost_after: float = Field(description="J's index terms at the placement found")
    regularisation_scale: float | None = Field(None, description="λ of eq. 5.16's regulariser ‖X‖²_w (derived from "
                                                                 "the reference costs); null in results stored "
                                                                 "before it (2026-12-24), whose regulariser was the "
                                                                 "unweighted ‖X‖² (λ = 1)")
    bands_before: KneeBands
    bands_after: KneeBands = Field(description="Band means at the placement found, on loads re-co-simulated there")
    indices_defined: bool = Field(description="Every index is defined at the placement found (no converged frame "
                                              "of the movement has I_LD or I_LB undefined)")
    status: str | None = Field(None, description="The engine's account of the outcome in words; "
                                                 + _BEFORE.format("that did not converge"))
    trial_solves_converged: bool | None = Field(None, description="Every 12-DoF solve at a trial placement "
                                                                  "converged; " + _BEFORE.format("that did not "
                                                                                                 "converge"))
    at_bounds: list[AtBound] = Field(description="Degrees of freedom whose displacement reached its bound")
    converged: bool = Field(description="Every round's L-BFGS-B reported success, every 12-DoF solve it used "
                                        "converged, every re-co-simulation converged and the placement settled")
    optimiser_message: str = Field(description="L-BFGS-B's own message")
    optimiser_status: str | None = Field(None, description="The optimiser's outcome in plain words; null in results "
                                                           "stored before it was reported (2026-12-17), which the "
                                                           "rest of the result cannot give")
    iterations: int
    evaluations: int
    solve_time_s: float
    weights: KneeWeights
    targets: KneeTargets
    bounds_mm: float
    bounds_deg: float
    frames_before: list[KneeFrame]
    frames_after: list[KneeFrame]
    fan_out: PlacementFanOut | None = Field(None, description="Absent from results made before the fan-out")


KIND = JobKind("knee_placement", KneePlacementParameters, KneePlacementResult, SIMULATION_QUEUE, check)
