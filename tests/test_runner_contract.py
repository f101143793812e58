"""Every runner returns its kind's result model (issue 21, step 4): the annotation of each
``worker.runners.<kind>.run`` names ``JOB_KINDS[kind].result``, and ``run_job`` stores only an
instance of it (a runner returning a dict or another model is refused, naming the kind)."""

from __future__ import annotations

import typing

import pytest

from backend.jobs.kinds import JOB_KINDS
from backend.jobs.kinds.diagnostic import DiagnosticResult
from backend.jobs.kinds.hip_inverse_dynamics import HipInverseDynamicsResult
from worker.runners import RUNNERS
from worker.tasks import stored_result


def test_every_kind_has_a_runner() -> None:
    assert set(RUNNERS) == set(JOB_KINDS)


@pytest.mark.parametrize("kind", sorted(JOB_KINDS))
def test_runner_is_annotated_to_return_its_kinds_result_model(kind: str) -> None:
    hints = typing.get_type_hints(RUNNERS[kind])
    assert hints.get("return") is JOB_KINDS[kind].result, (
        f"worker.runners.{kind}.run returns {hints.get('return')!r}, not {JOB_KINDS[kind].result.__name__}")
    assert hints.get("params") is JOB_KINDS[kind].parameters


def _diagnostic() -> DiagnosticResult:
    return DiagnosticResult(numpy_version="2", casadi_version="3", linear_solve_residual=1e-12,
                            ipopt_status="Solve_Succeeded", ipopt_iterations=21, rosenbrock_minimum=[1.0, 1.0])


def test_stored_result_is_the_models_json_dump() -> None:
    output = _diagnostic()
    assert stored_result("diagnostic", output) == output.model_dump(mode="json")


@pytest.mark.parametrize("output", [_diagnostic().model_dump(mode="json"), None])
def test_stored_result_refuses_what_is_not_the_model(output: object) -> None:
    with pytest.raises(TypeError, match="the diagnostic runner returned .* not DiagnosticResult"):
        stored_result("diagnostic", output)


def test_stored_result_refuses_another_kinds_model() -> None:
    with pytest.raises(TypeError, match="hip_inverse_dynamics runner returned DiagnosticResult, not "
                                        + HipInverseDynamicsResult.__name__):
        stored_result("hip_inverse_dynamics", _diagnostic())
