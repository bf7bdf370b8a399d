"""Fixtures for the I/O tests: real receiver captures from ../shared/data."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.conftest import SHARED_DATA


@pytest.fixture
def receivers_dir(shared_data: Path) -> Path:
    return shared_data / "receivers"


@pytest.fixture
def walk_ubx(shared_data: Path) -> Path:
    path = shared_data / "imu_gnss" / "walk_0827" / "gnss_1730.ubx"
    if not path.is_file():
        pytest.skip(f"{path} is absent")
    return path


@pytest.fixture(scope="session")
def walk_decoded() -> tuple[list, object]:
    """Every record of walk_0827/gnss_1730.ubx and its decoder (decoded once per session: ~5 s)."""
    from insgps_ros.io.receivers.decoder import ReceiverDecoder
    from insgps_ros.nav.gnss.types import ReceiverRole

    path = SHARED_DATA / "imu_gnss" / "walk_0827" / "gnss_1730.ubx"
    if not path.is_file():
        pytest.skip(f"{path} is absent")
    decoder = ReceiverDecoder(ReceiverRole.REMOTE, "walk")
    records = []
    with path.open("rb") as fh:
        while data := fh.read(65536):
            records += decoder.feed(data)
    records += decoder.flush()
    return records, decoder
