"""The ``diagnostic`` job: a short numerical check that the worker's numpy and CasADi/IPOPT work."""

from __future__ import annotations

import time

from backend.jobs.kinds.diagnostic import DiagnosticParameters, DiagnosticResult
from worker.runners.context import JobContext, JobFailed


def run(params: DiagnosticParameters, ctx: JobContext) -> DiagnosticResult:
    import casadi
    import numpy as np

    if params.fail:
        raise JobFailed("diagnostic failure requested (parameters.fail = true)")
    steps = params.steps
    n = params.matrix_size
    rng = np.random.default_rng(0)
    a = rng.standard_normal((n, n)) + n * np.eye(n)
    b = rng.standard_normal(n)
    x = np.linalg.solve(a, b)
    residual = float(np.linalg.norm(a @ x - b))
    ctx.progress(1 / (steps + 1), "numpy linear solve done", force=True)

    # Rosenbrock's function, minimum at (1, 1): IPOPT with exact derivatives from CasADi.
    z = casadi.SX.sym("z", 2)
    solver = casadi.nlpsol("rosenbrock", "ipopt", {"x": z, "f": (1 - z[0]) ** 2 + 100 * (z[1] - z[0] ** 2) ** 2},
                           {"ipopt.print_level": 0, "print_time": False})
    solution = solver(x0=[-1.2, 1.0])
    stats = solver.stats()
    for step in range(steps):
        time.sleep(params.step_delay_s)
        ctx.progress((step + 2) / (steps + 1), f"step {step + 1} of {steps}", force=True)
    z_opt = [float(v) for v in np.asarray(solution["x"]).ravel()]
    converged = bool(stats["success"]) and max(abs(z_opt[0] - 1), abs(z_opt[1] - 1)) < 1e-6
    if not converged:
        raise JobFailed(f"IPOPT did not solve the Rosenbrock check: {stats['return_status']}")
    return DiagnosticResult(numpy_version=np.__version__, casadi_version=casadi.__version__,
                            linear_solve_residual=residual, ipopt_status=stats["return_status"],
                            ipopt_iterations=int(stats["iter_count"]), rosenbrock_minimum=z_opt)
