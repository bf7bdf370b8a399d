"""Shared fixtures: paths to ../shared/data, isolated ROS domain ids for process tests."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from insgps_ros.nodes.domains import DomainLease, lease_domain
from tests.faults.ros import GraphRun, run_faulted_graph

ROOT = Path(__file__).resolve().parent.parent
SHARED_DATA = ROOT.parent / "shared" / "data"
# ROS domain ids of test graphs (benchmarks and the demo lease theirs from other ranges)
TEST_DOMAINS = (1, 120)


@pytest.fixture
def shared_data() -> Path:
    """The real third-party data folder; tests using it skip when it is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real data folder {SHARED_DATA} is absent")
    return SHARED_DATA


@pytest.fixture
def ros_domain() -> Iterator[Callable[[], int]]:
    """Lease ROS domain ids (lock files, insgps_ros/nodes/domains.py) held until the test ends:
    no other test run, benchmark or demo on this host gets the same id while it is leased."""
    leases: list[DomainLease] = []

    def lease() -> int:
        leases.append(lease_domain(TEST_DOMAINS[0], TEST_DOMAINS[1]))
        return leases[-1].domain_id

    yield lease
    for held in leases:
        held.release()


@pytest.fixture
def ros_domain_env(ros_domain: Callable[[], int]) -> dict[str, str]:
    """Environment for child processes on a leased ROS domain id, discovery on this host only
    (Jazzy's ROS_AUTOMATIC_DISCOVERY_RANGE; ROS_LOCALHOST_ONLY is deprecated and removed here), and
    the launcher's nodes in the normal scheduling class (INSGPS_REALTIME_PRIORITY=0,
    params/realtime.py): tests share the cores with each other, FIFO threads would starve them."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain()), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               INSGPS_REALTIME_PRIORITY="0")
    env.pop("ROS_LOCALHOST_ONLY", None)
    return env


@pytest.fixture(scope="session")
def faulted_graph(tmp_path_factory: pytest.TempPathFactory) -> GraphRun:
    """The one shared ``insgps run --simulate --record`` with GPS faults in the simulated receivers
    (tests/faults/ros.py): tests/nodes/test_graph.py and tests/faults/test_graph_gnss_faults.py assert
    on it, so the graph runs once per session."""
    if not (SHARED_DATA / "static_pair" / "base.nav").is_file():
        pytest.skip(f"real broadcast ephemerides {SHARED_DATA}/static_pair/base.nav absent")
    leases = [lease_domain(*TEST_DOMAINS), lease_domain(*TEST_DOMAINS)]
    try:
        return run_faulted_graph(tmp_path_factory.mktemp("faulted_graph"), leases[0].domain_id,
                                 leases[1].domain_id)
    finally:
        for held in leases:
            held.release()
