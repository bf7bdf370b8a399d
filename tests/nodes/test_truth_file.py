"""``insgps run --simulate`` writes the simulated drive beside its simulation.yaml (launch.write_truth),
the reference a user gives ``insgps report SOLUTION --reference RUN/truth.csv`` for a replayed bag."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from insgps_ros.io.trajectory.csv import read_trajectory
from insgps_ros.nav import earth
from insgps_ros.nodes import launch
from insgps_ros.params.simulation import load_drive, load_simulation


def test_truth_file_is_the_simulated_drive(tmp_path: Path) -> None:
    sim_file = launch.prepare_simulation(launch.RunOptions(simulate=True, duration_s=30.0), tmp_path)
    out = launch.write_truth(sim_file)
    assert out == tmp_path / launch.TRUTH_FILE
    truth = read_trajectory(out)
    traj = load_drive(load_simulation(sim_file)).trajectory
    # 64 Hz over the whole drive, from its first instant
    step = np.diff(truth.gps_ns)
    assert np.all(step == step[0]) and abs(step[0] - 1e9 / launch.TRUTH_RATE_HZ) <= 1
    assert truth.gps_ns[0] == traj.sample_times_ns(launch.TRUTH_RATE_HZ)[0]
    # positions and heading equal the drive's at those times (to the file's printed digits)
    s = traj.sample_gps(truth.gps_ns)
    v = truth.values
    pos_e = earth.geodetic_to_ecef_array(np.radians(v["lat_deg"]), np.radians(v["lon_deg"]), v["height_m"])
    assert np.max(np.linalg.norm(pos_e - s.pos_e, axis=1)) < 1e-3
    dh = (np.degrees(s.heading_rad) - truth.values["heading_deg"] + 180.0) % 360.0 - 180.0
    assert np.max(np.abs(dh)) < 1e-5
