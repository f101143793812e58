"""A peak hip contact force against the range instrumented implants measure in vivo
(``engine.predictive.plausibility.HipLoadCheck``): one block for predicted and recorded motions."""

from __future__ import annotations

from pydantic import Field

from backend.jobs.contract import JobResultModel


class HipLoadCheck(JobResultModel):
    """The peak hip contact force (predicted, or computed from a recorded motion) against the range
    measured in vivo (``engine.predictive.plausibility``)."""

    peak_bw: float
    in_vivo_range_bw: list[float] = Field(description="Lowest and highest measured peak, body weights")
    above_measured: bool
    source: str = Field(description="The publication the range comes from")
