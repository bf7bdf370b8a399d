"""``insgps imu-sim`` + ``insgps ins`` end to end, and the CLI's refusals of bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from insgps_ros.cli import main
from insgps_ros.io.trajectory.csv import read_trajectory
from insgps_ros.nav import attitude as att
from insgps_ros.nav import earth
from insgps_ros.nav import trajectory as tr
from insgps_ros.nav.gpstime import from_week_tow
from insgps_ros.params import mechanization
from insgps_ros.params.spec import render_node

WEEK, TOW = 2300, 345_600.0


def mechanization_file(**changes: object) -> str:
    """The shipped mechanization section with ``changes``: a complete file, as the loader wants."""
    values = {**mechanization.load_params().as_dict(), **changes}
    return render_node(mechanization.NODE, mechanization.SPECS, values)  # type: ignore[arg-type]


# the ideal simulated sensor: nothing to compensate
NO_CALIBRATION = mechanization_file(
    **{f"{s}_{a}_{u}": [0.0] for s, u in (("gyro_drift_poly", "dps"), ("accel_bias_poly", "mg"))
       for a in "xyz"},
    gyro_scale_error_percent=[0.0] * 3, accel_scale_error_percent=[0.0] * 3,
    gyro_misalignment_deg=[0.0] * 6, accel_misalignment_deg=[0.0] * 6)


@pytest.fixture(scope="module")
def ideal_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("ins_cli")
    assert main(["imu-sim", "--scenario", "van", "--minutes", "3", "--ideal", "--units", "volts",
                 "--imu", str(d / "imu.csv"), "--truth", str(d / "truth.csv")]) == 0
    (d / "ideal.yaml").write_text(NO_CALIBRATION)
    return d


def test_free_inertial_from_a_mid_file_epoch_matches_truth(ideal_run: Path,
                                                           capsys: pytest.CaptureFixture[str]) -> None:
    """Ideal volts file, start at tow +50 s (in the stop before the first acceleration), 120 s of
    acceleration, turn and climb. Bounds: the truth CSV's rounding of the initial attitude
    (1e-5 deg) and the output's (1e-9 deg, 1e-4 m) dominate; measured 3 mm, 2e-4 m/s, 2e-5 deg."""
    out = ideal_run / "sol.csv"
    rc = main(["ins", "--imu", str(ideal_run / "imu.csv"), "--initial", str(ideal_run / "truth.csv"),
               "--start-tow", str(TOW + 50), "--seconds", "120", "--out", str(out),
               "--config", str(ideal_run / "ideal.yaml")])
    assert rc == 0
    assert "7680 epochs at 64 Hz" in capsys.readouterr().out
    sol = read_trajectory(out)
    traj = tr.van_trajectory(3.0, start_gps_ns=from_week_tow(WEEK, TOW))
    truth = traj.sample_gps(sol.gps_ns)
    d2r = np.pi / 180
    pos = earth.geodetic_to_ecef_array(sol.values["lat_deg"] * d2r, sol.values["lon_deg"] * d2r,
                                       sol.values["height_m"])
    assert np.linalg.norm(pos - truth.pos_e, axis=1).max() < 0.02
    vel = np.column_stack([sol.values[c] for c in ("vel_e_mps", "vel_n_mps", "vel_u_mps")])
    assert np.abs(vel - truth.vel_l).max() < 1e-3
    dcm = att.dcm_l_b_from_euler(sol.values["roll_deg"] * d2r, sol.values["pitch_deg"] * d2r,
                                 att.yaw_from_heading(sol.values["heading_deg"] * d2r))
    yaw_true = att.yaw_from_heading(truth.heading_rad)
    dcm_true = att.dcm_l_b_from_euler(truth.roll_rad, truth.pitch_rad, yaw_true)
    assert np.degrees(att.rotation_angle_between(dcm, dcm_true).max()) < 1e-3
    # 64 Hz, stamped at interval ends (delay-corrected), first stamp just after the start epoch.
    assert np.all(np.diff(sol.gps_ns) - 15_625_000 <= 1_000)
    assert 0 < sol.gps_ns[0] - from_week_tow(WEEK, TOW + 50) <= 15_625_000


def test_engineering_file_with_default_start(tmp_path: Path) -> None:
    assert main(["imu-sim", "--scenario", "static", "--minutes", "0.5", "--ideal", "--units", "engineering",
                 "--imu", str(tmp_path / "imu.csv"), "--truth", str(tmp_path / "truth.csv")]) == 0
    (tmp_path / "ideal.yaml").write_text(NO_CALIBRATION)
    assert main(["ins", "--imu", str(tmp_path / "imu.csv"), "--initial", str(tmp_path / "truth.csv"),
                 "--out", str(tmp_path / "sol.csv"), "--config", str(tmp_path / "ideal.yaml")]) == 0
    sol = read_trajectory(tmp_path / "sol.csv")
    assert len(sol) == 1920  # 19201 samples = 1920 groups of 10; the first step is the partial one
    assert np.abs(sol.values["height_m"] - 1100.0).max() < 1e-3


def test_refusals_name_the_file(ideal_run: Path, tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    imu, truth = str(ideal_run / "imu.csv"), str(ideal_run / "truth.csv")
    common = ["--out", str(tmp_path / "x.csv"), "--config", str(ideal_run / "ideal.yaml")]
    assert main(["ins", "--imu", imu, "--initial", truth, "--start-tow", "1.5", *common]) == 2
    assert "--start-tow 1.5 s is outside the rows (345600.000..345780.000 s of week)" in caplog.text
    # IMU starting after the initial epoch
    lines = (ideal_run / "imu.csv").read_text().splitlines()
    late = tmp_path / "late.csv"
    late.write_text("\n".join(lines[:2] + lines[1000:1200]) + "\n")
    assert main(["ins", "--imu", str(late), "--initial", truth, *common]) == 2
    assert "late.csv: IMU data start at" in caplog.text and "after the initial epoch" in caplog.text
    # a dropped sample: named by file and line
    gap = tmp_path / "gap.csv"
    gap.write_text("\n".join(lines[:500] + lines[501:3000]) + "\n")
    assert main(["ins", "--imu", str(gap), "--initial", truth, *common]) == 0    # usable up to the gap
    assert "gap.csv:501: gap or jitter in the 640 Hz samples (2.000 periods); navigation ends" in caplog.text
    kept = read_trajectory(tmp_path / "x.csv")
    assert 0 < (kept.gps_ns[-1] - kept.gps_ns[0]) / 1e9 < 499 / 640
    (tmp_path / "x.csv").unlink()
    # a gap at the very start leaves nothing to navigate: refused, and nothing half-written
    early = tmp_path / "early.csv"
    early.write_text("\n".join(lines[:3] + lines[4:3000]) + "\n")
    assert main(["ins", "--imu", str(early), "--initial", truth, *common]) == 2
    assert "early.csv:4: gap or jitter" in caplog.text
    assert not (tmp_path / "x.csv").exists() and not list(tmp_path.glob(".*partial"))
    bad_cfg = tmp_path / "bad.yaml"
    bad_cfg.write_text(mechanization_file(lowpass_cutoff_hz=400.0))
    assert main(["ins", "--imu", imu, "--initial", truth, "--out", str(tmp_path / "y.csv"),
                 "--config", str(bad_cfg)]) == 2
    assert "bad.yaml: mechanization: low-pass: cutoff_hz 400.0 must be in" in caplog.text
