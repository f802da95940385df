"""Shared fixtures.

``shared_data`` is the one way tests reach the real motion capture in ``../shared/data``: where
it is absent (a fresh clone) the test is skipped with the reason; in CI (``CI=true``) it fails.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("MOTIONVIEWER_SHARED_DATA", ROOT.parent / "shared" / "data"))


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """Folder of the real clips (``bandai-walks/``, ``cmu-142/``, ``cmu-asf-amc/``)."""
    if not (SHARED_DATA / "SHA256SUMS").is_file():
        msg = f"real motion capture not found at {SHARED_DATA} (set MOTIONVIEWER_SHARED_DATA)"
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(msg + " - CI must have ../shared/data")
        pytest.skip(msg)
    return SHARED_DATA


@pytest.fixture(scope="session")
def bandai_normal(shared_data):
    return shared_data / "bandai-walks" / "dataset-1_walk_normal_001.bvh"


@pytest.fixture(scope="session")
def bandai_old(shared_data):
    return shared_data / "bandai-walks" / "dataset-1_walk_old_001.bvh"


@pytest.fixture(scope="session")
def cmu_happy(shared_data):
    return shared_data / "cmu-142" / "142_08.bvh"


@pytest.fixture(scope="session")
def cmu_clumsy(shared_data):
    return shared_data / "cmu-142" / "142_02.bvh"
