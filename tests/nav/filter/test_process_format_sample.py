"""``insgps process`` on ../shared/data/format_sample, run as a user runs it (its README's command).

The sample is an error-free 3-minute van run from an independent simulator in exactly the DESIGN.md
formats: a correct integration reproduces its truth to centimetres and 0.02 deg; anything larger is
a convention or format mismatch (axes, heading sign, lever arm, time tags, DD pairing). Measured when
written: smoothed position RMS 1-4 mm (max 7 mm), velocity < 0.3 mm/s, attitude < 0.001 deg; without
the heading file (heading aligned by the yaw GSF, then carried back to the start) the same.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from insgps_ros.io.trajectory.csv import read_trajectory
from insgps_ros.nav import earth

MASTER = "-1640342.2869,-3667321.4890,4938626.0607"
LEVER = "0.25,1.10,1.35"


def _run(
    sample: Path, out: Path, heading: bool, negative_form: str = "="
) -> subprocess.CompletedProcess[str]:
    cmd = [
        sys.executable,
        "-m",
        "insgps_ros.cli",
        "process",
        "--remote",
        "remote.obs",
        "--master",
        "master.obs",
    ]
    cmd += [f"--master-position={MASTER}"] if negative_form == "=" else ["--master-position", MASTER]
    cmd += ["--nav", "nav.rnx", "--imu", "imu.csv"]
    if heading:
        cmd += ["--heading", "heading.csv"]
    cmd += [f"--lever-arm={LEVER}", "--out", str(out), "--reference", "truth.csv"]
    return subprocess.run(cmd, cwd=sample, capture_output=True, text=True, timeout=600)


def _errors(solution: Path, truth_path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    sol = read_trajectory(solution)
    truth = read_trajectory(truth_path)
    common, i_s, i_t = np.intersect1d(sol.gps_ns, truth.gps_ns, return_indices=True)
    s, t = sol.values, truth.values
    lat = np.radians(t["lat_deg"][i_t])
    m_rad, n_rad = earth.radii_of_curvature(float(lat.mean()))
    pos = np.stack(
        [
            (s["lat_deg"][i_s] - t["lat_deg"][i_t]) * math.pi / 180 * m_rad,
            (s["lon_deg"][i_s] - t["lon_deg"][i_t]) * math.pi / 180 * n_rad * np.cos(lat),
            s["height_m"][i_s] - t["height_m"][i_t],
        ],
        axis=1,
    )
    vel = np.stack([s[c][i_s] - t[c][i_t] for c in ("vel_e_mps", "vel_n_mps", "vel_u_mps")], axis=1)
    att = np.stack(
        [
            s["roll_deg"][i_s] - t["roll_deg"][i_t],
            s["pitch_deg"][i_s] - t["pitch_deg"][i_t],
            (s["heading_deg"][i_s] - t["heading_deg"][i_t] + 180.0) % 360.0 - 180.0,
        ],
        axis=1,
    )
    return pos, vel, att, len(common)


@pytest.mark.parametrize("heading", [True, False])
def test_format_sample_reproduces_truth(shared_data: Path, tmp_path: Path, heading: bool) -> None:
    sample = shared_data / "format_sample"
    result = _run(sample, tmp_path, heading, "=" if heading else " ")
    assert result.returncode == 0, result.stdout + result.stderr
    truth = sample / "truth.csv"
    n_truth = len(read_trajectory(truth))
    for name in ("solution.csv", "forward.csv"):
        pos, vel, att, n = _errors(tmp_path / name, truth)
        assert n >= n_truth - 64, (name, n, n_truth)  # the whole run, from the first GPS epoch
        if name == "forward.csv" and not heading:
            continue  # live-like: the heading is unknown until the van has moved (GSF alignment)
        assert np.sqrt((pos**2).mean(axis=0)).max() < 0.02, (name, np.sqrt((pos**2).mean(axis=0)))
        assert np.abs(pos).max() < 0.05, name
        assert np.abs(vel).max() < 0.01, name
        assert np.abs(att).max() < 0.02, (name, np.abs(att).max(axis=0))
    report = (tmp_path / "report.md").read_text()
    assert "Errors against" in report and "NEES" in report
    header = (tmp_path / "solution.csv").read_text().splitlines()
    cols = next(line for line in header if not line.startswith("#")).split(",")
    assert cols[11:13] == ["solution", "num_sats"]
    assert cols[13:16] == ["sd_north_m", "sd_east_m", "sd_up_m"]


def test_failed_run_leaves_no_result(shared_data: Path, tmp_path: Path) -> None:
    sample = shared_data / "format_sample"
    bad_imu = tmp_path / "imu.csv"
    lines = (sample / "imu.csv").read_text().splitlines()
    lines[2000] = lines[2000].replace(",", ";", 1)
    bad_imu.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "insgps_ros.cli",
            "process",
            "--remote",
            "remote.obs",
            "--master",
            "master.obs",
            f"--master-position={MASTER}",
            "--nav",
            "nav.rnx",
            "--imu",
            str(bad_imu),
            "--out",
            str(out),
        ],
        cwd=sample,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode != 0
    assert f"{bad_imu}:" in result.stderr
    assert not out.exists() or not any(p.suffix in (".csv", ".md") for p in out.iterdir())
