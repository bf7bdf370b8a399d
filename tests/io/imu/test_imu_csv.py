"""IMU CSV reader/writer: both layouts, streaming, and every kind of broken line named by line."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest

from insgps_ros.io.errors import DataError
from insgps_ros.io.imu.csv import ENGINEERING_COLUMNS, VOLTS_COLUMNS, ImuCsvWriter, read_imu_csv
from insgps_ros.nav.gpstime import NS_PER_WEEK

T_NS = 1_562_500
GOOD_ENG = """# a comment
gps_week,gps_tow_s,gyro_x_dps,gyro_y_dps,gyro_z_dps,accel_x_mps2,accel_y_mps2,accel_z_mps2,temp_C
2300,345600.0000000,0.1,0.2,-0.3,0.01,0.02,9.8,25.5

2300,345600.0015625,0.1,0.2,-0.3,0.01,0.02,9.8,25.5
# comment in the middle
2300,345600.0031250,90,0,0,0,0,9.8,25.5
"""


def _write(tmp_path: Path, text: str, name: str = "imu.csv") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_engineering_layout_is_read_in_si(tmp_path: Path) -> None:
    blocks = list(read_imu_csv(_write(tmp_path, GOOD_ENG)))
    assert len(blocks) == 1
    b = blocks[0]
    assert b.units == "engineering"
    assert b.gps_ns.tolist() == [2300 * NS_PER_WEEK + 345600 * 10**9 + k * T_NS for k in range(3)]
    assert b.lines.tolist() == [3, 5, 7]
    assert b.samples[2, 0] == pytest.approx(np.pi / 2)
    assert b.samples[0, 5] == 9.8 and b.samples[0, 6] == 25.5


def test_volts_layout_columns_by_name_and_extra_columns(tmp_path: Path) -> None:
    text = "temp_V,extra," + ",".join(VOLTS_COLUMNS[:-1]) + "\n" + "2.98,x,2300,10.0,1,2,3,4,5,6\n"
    b = next(read_imu_csv(_write(tmp_path, text)))
    assert b.units == "volts"
    np.testing.assert_array_equal(b.samples[0], [1, 2, 3, 4, 5, 6, 2.98])


def test_round_trip_and_block_streaming(tmp_path: Path) -> None:
    rng = np.random.default_rng(2)
    ns = 2300 * NS_PER_WEEK + 604_799 * 10**9 + np.arange(2000, dtype=np.int64) * T_NS  # crosses the week
    ns[1000:] += 0  # still increasing over the week boundary
    values = rng.normal(size=(2000, 7))
    buf = io.StringIO()
    ImuCsvWriter(buf, "engineering", ["made by the test"]).write(ns, values)
    p = _write(tmp_path, buf.getvalue())
    blocks = list(read_imu_csv(p, block_lines=300))
    assert [len(b) for b in blocks] == [300] * 6 + [200]
    np.testing.assert_array_equal(np.concatenate([b.gps_ns for b in blocks]), ns)
    np.testing.assert_allclose(np.concatenate([b.samples for b in blocks]), values, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize(("text", "message"), [
    ("", ": no header line"),
    ("a,b,c\n1,2,3\n", ":1: header .* is neither the engineering layout"),
    (GOOD_ENG.replace("0.02,9.8,25.5\n\n", "0.02,9.8\n\n"), ":3: 8 cells, header has 9"),
    (GOOD_ENG.replace("90,0,0", "90,zero,0"), ":7: column 4: not a number: 'zero'"),
    (GOOD_ENG.replace("90,0,0", "90,nan,0"), ":7: non-finite value"),
    (GOOD_ENG.replace("2300,345600.0031250", "2300,345600.0015625"), ":7: time does not increase"),
    (GOOD_ENG.replace("2300,345600.0031250", "2300.5,345600.0031250"), ":7: gps_week 2300.5"),
])
def test_broken_files_name_file_and_line(tmp_path: Path, text: str, message: str) -> None:
    p = _write(tmp_path, text, "broken.csv")
    with pytest.raises(DataError, match=rf"broken\.csv{message}"):
        list(read_imu_csv(p))


def test_time_order_checked_across_blocks(tmp_path: Path) -> None:
    rows = [f"2300,{10 + k * 0.0015625:.7f},0,0,0,0,0,9.8,25" for k in range(10)]
    lines = [",".join(ENGINEERING_COLUMNS), *rows]
    lines[5] = "2300,10.0000000,0,0,0,0,0,9.8,25"  # file line 6, first of the second block
    p = _write(tmp_path, "\n".join(lines) + "\n", "order.csv")
    with pytest.raises(DataError, match=r"order\.csv:6: time does not increase \(line 5 has"):
        list(read_imu_csv(p, block_lines=4))


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="cannot open IMU file"):
        list(read_imu_csv(tmp_path / "nope.csv"))
