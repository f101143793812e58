"""Job runners: one module per job kind, named as the kind (``backend.jobs.kinds``), whose ``run``
turns validated parameters into the kind's result by calling the engine. A runner reports progress
through its ``JobContext`` and returns an instance of the kind's result model (``JobKind.result``),
which ``worker.tasks.run_job`` stores as ``model_dump(mode="json")``.

Adding a kind: docs/job-kinds.md.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

from backend.jobs.contract import JobParameters, JobResultModel
from backend.jobs.kinds import JOB_KINDS
from worker.runners.context import JobCancelled, JobContext, JobFailed

Runner = Callable[[JobParameters, JobContext], JobResultModel]

#: the runner of each registered kind, from the module of the same name
RUNNERS: dict[str, Runner] = {name: importlib.import_module(f"worker.runners.{name}").run for name in JOB_KINDS}

__all__ = ["RUNNERS", "JobCancelled", "JobContext", "JobFailed", "Runner"]
