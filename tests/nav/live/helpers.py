"""The simulated drive and the in-order feed of the live objects, shared by tests/nav/live/test_live.py
and tests/faults/test_gnss_faults.py: the ekf node's LiveFilter and the mechanization node's
RealtimeIns given the data in time order, the remote epochs and headings 150 ms and the master's
400 ms late, as the nodes would get them."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from insgps_ros.io.gnss_files import load_gps_ephemerides
from insgps_ros.nav.filter import process as pr
from insgps_ros.nav.gnss.ephemeris import EphemerisStore
from insgps_ros.nav.gnss.simulate import SimulationResult, simulate
from insgps_ros.nav.gpstime import NS_PER_S
from insgps_ros.nav.imu.motionpak import MotionPakSimulator
from insgps_ros.nav.imu.motionpak import simulate as imu_simulate
from insgps_ros.nav.live.drive import build_drive
from insgps_ros.nav.live.filter import LiveFilter
from insgps_ros.nav.live.realtime import Correction, RealtimeIns
from insgps_ros.params.gnss import load_gnss_settings
from insgps_ros.params.gnss_sim import load_simulation_config
from insgps_ros.params.imu_sampler import load_channels
from insgps_ros.params.imu_sim import load_motionpak_model

REMOTE_LATENCY_NS = 150_000_000
MASTER_LATENCY_NS = 400_000_000


@dataclass
class SimulatedDrive:
    ephs: list[Any]
    epoch: int                   # GPS ns of the drive's start; the first epoch is 1 s later
    drive: Any
    settings: Any
    gnss: SimulationResult
    blocks: list[Any]            # (times, volts) RawImuBlock-like blocks of 64 samples
    n_epochs: int


def simulated_drive(minutes: float, lever_b_m: np.ndarray) -> SimulatedDrive:
    """A van drive of ``minutes`` (60 s static first) with the MotionPak model at 640 Hz and DGPS
    observables from the real broadcast orbits of static_pair/base.nav (skips when absent)."""
    from tests.conftest import SHARED_DATA

    nav = SHARED_DATA / "static_pair" / "base.nav"
    if not nav.is_file():
        pytest.skip(f"real broadcast ephemerides {nav} are absent")
    ephs = load_gps_ephemerides(nav)
    toes = sorted(e.toe_gps_ns for e in ephs)
    epoch = toes[len(toes) // 2] // NS_PER_S * NS_PER_S
    drive = build_drive(epoch, 35.1347, 136.9776, 105.0, (300.0, 400.0, 0.0), 45.0, minutes, lever_b_m)
    settings = load_gnss_settings()
    n = int(minutes * 60) - 2
    gnss = simulate(EphemerisStore(settings.ephemeris, ephs), settings.solver.klobuchar_default,
                    load_simulation_config(), epoch + NS_PER_S, n, drive.antenna, drive.base_pos_e)
    channels, daq = load_channels()
    imu = MotionPakSimulator(load_motionpak_model(), channels, daq, power_on_gps_ns=epoch - 1800 * NS_PER_S)
    blocks = list(imu_simulate(drive.trajectory, imu, block_samples=64))
    return SimulatedDrive(ephs, epoch, drive, settings, gnss, blocks, n)


def feed(lf: LiveFilter, rt: RealtimeIns, blocks: Sequence[Any], remote: Sequence[Any], master: Sequence[Any],
         headings: Sequence[pr.HeadingObservation] = (), master_late_ns: Sequence[int] = ()
         ) -> tuple[list[Any], list[Any]]:
    """Everything in time order through the live filter and the real-time INS: (filter results,
    real-time outputs). A batch of results (the catch-up after initialization): the newest is applied.
    ``master_late_ns``: the first master epochs arrive this much later still (one per epoch)."""
    ri = mi = hi = 0
    results: list[Any] = []
    outputs: list[Any] = []
    for times, volts in blocks:
        now = int(times[-1])
        while ri < len(remote) and remote[ri].gps_ns + REMOTE_LATENCY_NS <= now:
            lf.add_remote(remote[ri])
            ri += 1
        while mi < len(master) and master[mi].gps_ns + MASTER_LATENCY_NS + (
                master_late_ns[mi] if mi < len(master_late_ns) else 0) <= now:
            lf.add_master(master[mi])
            mi += 1
        while hi < len(headings) and headings[hi].gps_ns + REMOTE_LATENCY_NS <= now:
            lf.add_heading(headings[hi])
            hi += 1
        lf.add_samples(times, volts)
        rt.add_samples(times, volts)
        new = lf.step()
        results += new
        if new:
            r = new[-1]
            rt.apply(Correction(len(results), r.gps_ns, r.state.pos_e, r.state.vel_e, r.state.q_e_b,
                                r.covariance, r.gyro_drift_b, r.accel_bias_b))
        outputs += rt.outputs()
    return results, outputs
