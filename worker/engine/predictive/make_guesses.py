"""Write the stored initial-guess library: the healthy solutions at the reference body, cold-started.

    python -m worker.engine.predictive.make_guesses

Re-run after a change to the model or the problems; the files go to ``guesses/``.
"""

from __future__ import annotations

from . import guesses
from .body import REFERENCE_BODY
from .conditions import HEALTHY
from .problems import solve_sit_to_stand, solve_stoop


def main() -> int:
    status = 0
    for activity, solve in (("sit_to_stand", solve_sit_to_stand), ("stoop", solve_stoop)):
        solution = solve(REFERENCE_BODY, HEALTHY, warm_start=False)
        print(f"{activity}: {solution.ipopt_status}, {solution.iterations} iterations, "
              f"{solution.solve_time_s:.2f} s")
        if not solution.converged:
            status = 1
            continue
        names = [p.name for p in solution.phases]
        fractions = [(p.time_s - p.time_s[0]) / p.duration_s for p in solution.phases]
        path = guesses.save(activity, solution.decision_blocks, names, fractions, solution.activation_names)
        print(f"  -> {path}")
    return status


if __name__ == "__main__":
    raise SystemExit(main())
