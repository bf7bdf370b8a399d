"""Fixtures for the receiver-stream tests: real captures from ../shared/data."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture
def receivers_dir(shared_data: Path) -> Path:
    return shared_data / "receivers"


@pytest.fixture
def walk_ubx(shared_data: Path) -> Path:
    path = shared_data / "imu_gnss" / "walk_0827" / "gnss_1730.ubx"
    if not path.is_file():
        pytest.skip(f"{path} is absent")
    return path
