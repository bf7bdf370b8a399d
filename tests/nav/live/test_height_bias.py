"""No height bias in the simulated world of ``insgps run --simulate``: its receivers and the filter
model the same physics.

The world as a run makes it (nodes/sim_receivers.py ``Streams``: the drive of simulation.yaml, the
base of receiver_sim.yaml, the 60-epoch chunks, the UBX and RTCM 3 bytes decoded as the gps_parser
decodes them, the base position the filter takes from RTCM 1005) and the MotionPak model along the
same drive, through the filter the ekf runs (the offline forward pass: the live ekf is that filter,
tests/nav/live/test_live.py), scored by the run's own error table
(:func:`insgps_ros.nav.live.evaluate.navigation_report`, after its 30 s settling time).

- Every random GNSS error off (receiver noise and multipath zero), every model difference kept
  (true atmosphere vs the solvers' standard one, 1.2 x Klobuchar, receiver clocks, tag offset,
  light time, the MotionPak's biases, scale factors and noise): any systematic difference between
  the simulated receivers and the filter -- antenna vs IMU point, master height, troposphere or
  ionosphere at one receiver only, gravity, accelerometer bias, the error table's reference -- is
  a mean error. It must stay below 5 % of the filter's own sigma on every axis (measured when
  written: below 2 mm against sigmas 0.21-0.45 m; 0.5 m added to the base height the filter gets:
  +0.50 m Up, the third test).
- The shipped errors: the mean errors of the run are one realization of the code noise and
  multipath (the filter takes DD pseudoranges without carrier smoothing; the multipath is
  correlated over 30 s; the same in every run: fixed seeds and start epoch), inside twice the
  filter's sigma. (Averaged over other seeds a smaller negative mean Up remains with the 60-epoch
  chunks of nodes/sim_receivers.py, not yet explained: README, the daemon's demo figures.)
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from insgps_ros.io.receivers.decoder import ReceiverDecoder
from insgps_ros.nav import earth
from insgps_ros.nav.filter import process as pr
from insgps_ros.nav.filter.measurements import UndifferencedSettings
from insgps_ros.nav.gnss.ephemeris import EphemerisStore
from insgps_ros.nav.gnss.types import ObservationEpoch, ReceiverRole
from insgps_ros.nav.imu.compensation import ImuCompensator
from insgps_ros.nav.imu.motionpak import simulate as imu_simulate
from insgps_ros.nav.live.evaluate import navigation_report
from insgps_ros.nav.live.rows import RowBuilder
from insgps_ros.nodes import sim_receivers
from insgps_ros.nodes.launch import RunOptions, _copy_config, prepare_simulation
from insgps_ros.params import ekf as ekf_params
from insgps_ros.params.gnss import load_gnss_settings
from insgps_ros.params.imu_sampler import load_channels
from insgps_ros.params.mechanization import load_mechanization
from insgps_ros.params.simulation import load_motionpak, load_simulation
from tests.conftest import SHARED_DATA

pytestmark = pytest.mark.skipif(
    not (SHARED_DATA / "static_pair" / "base.nav").is_file(),
    reason=f"real broadcast ephemerides {SHARED_DATA}/static_pair/base.nav absent",
)

MINUTES = 3.0          # 60 s static, then the van cycle (turns, hills)
SETTLE_S = 30.0        # the run's error table (nodes/launch.py)
NO_NOISE = {k: 0.0 for k in ("code_sigma_floor_m", "code_sigma_elevation_m", "phase_sigma_floor_m",
                             "phase_sigma_elevation_m", "doppler_sigma_floor_mps",
                             "doppler_sigma_elevation_mps", "code_multipath_sigma_m",
                             "phase_multipath_sigma_m")}


def _run_folder(tmp: Path, gnss_sim: dict[str, object]) -> Path:
    """A run folder as ``insgps run --simulate`` prepares it, the shipped config with overrides."""
    folder = tmp / "config_in"
    folder.mkdir(parents=True)
    for f in _copy_config(RunOptions(), tmp / "shipped").iterdir():
        shutil.copy(f, folder / f.name)
    for name, values in (("simulation", {"drive_minutes": MINUTES}), ("gnss_sim", gnss_sim)):
        doc = yaml.safe_load((folder / f"{name}.yaml").read_text())
        doc[name]["ros__parameters"].update(values)
        (folder / f"{name}.yaml").write_text(yaml.safe_dump(doc))
    run = tmp / "run"
    run.mkdir()
    sim_file = prepare_simulation(RunOptions(folder, True, MINUTES * 60.0), run)
    _copy_config(RunOptions(folder), run)
    return sim_file


Epochs = list[ObservationEpoch]


def _decoded(streams: sim_receivers.Streams) -> tuple[Epochs, Epochs, np.ndarray]:
    """Remote and master epochs and the base position, from the bytes the receivers send."""
    start = streams.drive.start_gps_ns
    vehicle = ReceiverDecoder(ReceiverRole.REMOTE, "sim-remote", start)
    base = ReceiverDecoder(ReceiverRole.MASTER, "sim-master", start)
    records: dict[str, list[object]] = {"remote": [], "master": []}
    for data, _pulses, rtcm in streams.chunks():
        for m in data:
            records["remote"] += vehicle.feed(m.data)
        for m in rtcm:
            records["master"] += base.feed(m.data)
    records["remote"] += vehicle.flush()
    records["master"] += base.flush()
    remote = [r for r in records["remote"] if isinstance(r, ObservationEpoch)]
    master = [r for r in records["master"] if isinstance(r, ObservationEpoch)]
    station = next(e.station_position_e_m for e in master if e.station_position_e_m is not None)
    return remote, master, np.asarray(station, dtype=np.float64)


@pytest.fixture(scope="module")
def imu_rows(tmp_path_factory: pytest.TempPathFactory) -> tuple[object, object]:
    """The drive (the same in every variant) and the MotionPak's rows along it."""
    sim_file = _run_folder(tmp_path_factory.mktemp("imu"), {})
    sim = load_simulation(sim_file)
    streams = sim_receivers.Streams(sim_file)
    mech = load_mechanization()
    channels, _ = load_channels()
    builder = RowBuilder(ImuCompensator(mech.design, mech.compensation, channels, mech.tolerance_ns), 1e6)
    for times, volts in imu_simulate(streams.drive.trajectory, load_motionpak(sim), block_samples=64):
        builder.add_samples(times, volts)
    return streams.drive, builder.store.rows()


def _mean_error_and_sigma(tmp: Path, gnss_sim: dict[str, object], imu: tuple[object, object],
                          base_shift_up_m: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The run's error table (mean N, E, U) and the filter's mean sigma (N, E, U), forward filter."""
    drive, rows = imu
    streams = sim_receivers.Streams(_run_folder(tmp, gnss_sim))
    assert streams.drive.start_gps_ns == drive.start_gps_ns  # type: ignore[attr-defined]
    remote, master, station = _decoded(streams)
    assert np.allclose(station, streams.drive.base_pos_e, atol=1e-3)   # RTCM 1005: 0.1 mm steps
    lat, lon, _ = earth.ecef_to_geodetic(station)
    station = station + earth.dcm_e_l(lat, lon) @ np.array([0.0, 0.0, base_shift_up_m])
    s = load_gnss_settings()
    ud = UndifferencedSettings(s.solver.signal, s.solver.elevation_mask_rad, s.solver.atmosphere,
                               s.solver.tropo_mapping, s.solver.klobuchar_default, s.solver.apply_ionosphere,
                               s.solver.apply_troposphere)
    gnss = pr.GnssInputs(EphemerisStore(s.ephemeris, streams.ephemerides), s.solver, s.dd, ud, remote, master,
                         station)
    ekf = ekf_params.load_ekf_settings()
    options = pr.ProcessOptions(
        filter=ekf.filter, alignment=ekf_params.load_alignment(), strapdown=load_mechanization().strapdown,
        levelling_max_s=ekf.levelling_max_s, moving_tilt_sigma_rad=ekf.moving_tilt_sigma_rad,
        use_gsf=ekf.gsf_enabled, second_pass=False, smooth=False)
    sol = pr.process(rows, options, gnss).forward  # type: ignore[arg-type]
    report = navigation_report(drive.trajectory, sol, SETTLE_S)  # type: ignore[attr-defined]
    keep = sol.gps_ns >= int(sol.gps_ns[0]) + round(SETTLE_S * 1e9)
    sigma_enu = sol.sd_enu_m[keep].mean(axis=0)
    return np.asarray(report.table.pos_mean), sigma_enu[[1, 0, 2]]


def test_no_bias_without_random_errors(tmp_path: Path, imu_rows: tuple[object, object]) -> None:
    mean, sigma = _mean_error_and_sigma(tmp_path, NO_NOISE, imu_rows)
    print(f"\nno random GNSS error: mean error N/E/U {mean.round(4).tolist()} m, "
          f"filter sigma {sigma.round(3).tolist()} m")
    assert np.all(np.abs(mean) < 0.05 * sigma), (mean, sigma)


def test_the_shipped_errors_inside_the_sigmas(tmp_path: Path, imu_rows: tuple[object, object]) -> None:
    mean, sigma = _mean_error_and_sigma(tmp_path, {}, imu_rows)
    print(f"\nshipped gnss_sim.yaml: mean error N/E/U {mean.round(3).tolist()} m, "
          f"filter sigma {sigma.round(3).tolist()} m")
    assert np.all(np.abs(mean) < 2.0 * sigma), (mean, sigma)


def test_the_check_sees_a_wrong_base_height(tmp_path: Path, imu_rows: tuple[object, object]) -> None:
    """The first test's check can fail: the base 0.5 m higher for the filter than for the receivers
    (an antenna height, a geoid height forgotten) is a 0.5 m mean error Up."""
    mean, sigma = _mean_error_and_sigma(tmp_path, NO_NOISE, imu_rows, base_shift_up_m=0.5)
    print(f"\nbase 0.5 m up: mean error N/E/U {mean.round(4).tolist()} m")
    assert abs(mean[2] - 0.5) < 0.05 * sigma[2] and np.all(np.abs(mean[:2]) < 0.05 * sigma[:2]), mean
