"""Shared fixtures for the hip engine tests: small synthetic motions and the shared OpenSim data."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from worker.engine.hip import Motion, synthetic

SHARED_DATA = Path(__file__).resolve().parents[3].parent / "shared" / "data" / "opensim-gait2392-walk"


@pytest.fixture(scope="session")
def daily() -> list[Motion]:
    """Three synthetic activities, 1,000 frames together."""
    return synthetic.daily_activities(1000)


@pytest.fixture(scope="session")
def small_daily() -> list[Motion]:
    """The same activities with few frames, for brute-force references."""
    return synthetic.daily_activities(90)


@pytest.fixture(scope="session")
def gait_dir() -> Path:
    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared OpenSim data not found at {SHARED_DATA}")
    return SHARED_DATA


@pytest.fixture
def single_frame():
    """A factory of one-frame motions: ``single_frame(flexion=..., force=(...), body_weight_N=...)``."""
    return _single_frame


def _single_frame(flexion=0.0, adduction=0.0, rotation=0.0, force=(0.0, -1000.0, 0.0), body_weight_N=None):
    return Motion(
        name="pose",
        time_s=np.array([0.0]),
        hip_flexion_deg=np.array([flexion]),
        hip_adduction_deg=np.array([adduction]),
        hip_rotation_deg=np.array([rotation]),
        force_on_head_femur_N=np.array([force], dtype=float),
        body_weight_N=body_weight_N,
    )
