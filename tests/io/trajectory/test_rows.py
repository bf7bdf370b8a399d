"""The one trajectory row layout (DESIGN.md) and its writer: columns, empty cells, atomic files."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from insgps_ros.io.errors import DataError
from insgps_ros.io.trajectory.csv import open_trajectory, read_trajectory, write_trajectory
from insgps_ros.io.trajectory.rows import OUTPUT_COLUMNS, TrajectoryRows, format_rows
from insgps_ros.nav.gpstime import from_week_tow

DESIGN_OUTPUT = ("gps_week,gps_tow_s,lat_deg,lon_deg,height_m,vel_e_mps,vel_n_mps,vel_u_mps,roll_deg,"
                 "pitch_deg,heading_deg,solution,num_sats,sd_north_m,sd_east_m,sd_up_m,sd_vel_e_mps,sd_vel_n_mps,"
                 "sd_vel_u_mps,sd_roll_deg,sd_pitch_deg,sd_heading_deg")


def _rows() -> TrajectoryRows:
    t = [from_week_tow(2320, 1.5), from_week_tow(2320, 1.515625)]
    return TrajectoryRows.build(t, np.radians([51.0, 51.0]), np.radians([-114.0, -114.0]), [1100.0, 1100.5],
                                vel_enu=np.array([[1.0, 2.0, 3.0], [1.0, 2.0, 3.0]]),
                                heading_rad=np.radians([359.9999999, 90.0]), solution=["dgps", "spp"],
                                num_sats=[9, 5], sd_enu_m=np.array([[0.2, 0.3, 0.5], [1.0, 2.0, 3.0]]))


def test_columns_are_designs_output_layout() -> None:
    assert ",".join(OUTPUT_COLUMNS) == DESIGN_OUTPUT


def test_cells() -> None:
    first, second = (line.split(",") for line in format_rows(_rows()))
    assert first[:2] == ["2320", "1.5000000"] and second[1] == "1.5156250"
    assert first[8] == first[9] == ""                           # no attitude: empty, not "nan"
    assert first[10] == "0.00000" and second[10] == "90.00000"  # 359.99999990 would print as 360
    assert first[11:13] == ["dgps", "9"] and second[11:13] == ["spp", "5"]
    assert first[13:16] == ["0.3000", "0.2000", "0.5000"]       # north, east, up from (east, north, up)
    assert first[16:] == [""] * 6
    reference = format_rows(_rows(), output=False)[0].split(",")
    assert len(reference) == 11


def test_file_reads_back(tmp_path: Path) -> None:
    path = tmp_path / "t.csv"
    write_trajectory(path, _rows(), ["made by a test"])
    lines = path.read_text().splitlines()
    assert lines[0] == "# made by a test" and lines[1] == DESIGN_OUTPUT
    traj = read_trajectory(path)
    assert len(traj) == 2 and traj.values["height_m"][1] == 1100.5
    assert traj.sd["north_m"][0] == 0.3 and math.isnan(traj.values["roll_deg"][0])


def test_failed_or_empty_run_leaves_no_file(tmp_path: Path) -> None:
    path = tmp_path / "t.csv"
    path.write_text("an older result\n")
    with pytest.raises(RuntimeError), open_trajectory(path) as writer:
        writer.write(_rows())
        raise RuntimeError("the run failed half-way")
    assert path.read_text() == "an older result\n"                # untouched
    assert not list(tmp_path.glob(".*partial"))
    fresh = tmp_path / "new.csv"
    with pytest.raises(DataError, match=rf"{fresh}: no rows to write"), open_trajectory(fresh):
        pass
    assert not fresh.exists()


def test_outputs_checked_before_the_work(tmp_path: Path) -> None:
    with pytest.raises(DataError, match=r"is a folder"), open_trajectory(tmp_path):
        raise AssertionError("not reached")
    with pytest.raises(DataError, match=r"folder .*missing does not exist"), \
            open_trajectory(tmp_path / "missing" / "t.csv"):
        raise AssertionError("not reached")


def test_a_large_table_is_formatted_compiled_to_its_last_chunk(tmp_path: Path,
                                                               monkeypatch: pytest.MonkeyPatch) -> None:
    """The formatter is chosen by the table's size: the last, shorter chunk of a large table is not
    sent to the Python path (it was: 15 200 of 115 200 rows of a 30-minute run, 0.4 s a file)."""
    from insgps_ros.io import fixed_format
    from insgps_ros.io.trajectory.rows import CHUNK_ROWS

    n = CHUNK_ROWS + 100
    assert n >= fixed_format.COMPILED_MIN_ROWS and n % CHUNK_ROWS < fixed_format.COMPILED_MIN_ROWS
    t = from_week_tow(2320, 1.5) + np.arange(n, dtype=np.int64) * 15_625_000
    rng = np.random.default_rng(1)
    rows = TrajectoryRows.build(t, np.radians(51.0 + rng.normal(0, 1e-3, n)), np.radians(np.full(n, -114.0)),
                                rng.normal(1100.0, 5.0, n), solution="ins-dgps", num_sats=7,
                                sd_enu_m=np.abs(rng.normal(0, 1, (n, 3))))
    whole = format_rows(rows)          # one call on the whole table (compiled)

    def refuse(*args: object) -> bytes:
        raise AssertionError("Python formatting path used for a large table")

    monkeypatch.setattr(fixed_format, "_format_python", refuse)
    write_trajectory(tmp_path / "big.csv", rows)
    lines = (tmp_path / "big.csv").read_text().splitlines()
    assert lines[0] == ",".join(OUTPUT_COLUMNS) and lines[1:] == whole
