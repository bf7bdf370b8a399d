"""Shared fixtures: paths to ../shared/data, isolated ROS domain ids for process tests."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SHARED_DATA = ROOT.parent / "shared" / "data"


@pytest.fixture
def shared_data() -> Path:
    """The real third-party data folder; tests using it skip when it is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real data folder {SHARED_DATA} is absent")
    return SHARED_DATA


@pytest.fixture
def ros_domain_env() -> dict[str, str]:
    """Environment for child processes on a ROS domain id no other test run on this host uses."""
    domain = 1 + (os.getpid() % 100)
    return dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_LOCALHOST_ONLY="0",
                ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
