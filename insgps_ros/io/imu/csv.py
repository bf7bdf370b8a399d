"""IMU CSV files (../shared/DESIGN.md): 640 Hz raw samples, streamed in blocks.

Comment lines start with ``#``; the first other line is the header. Two layouts, told apart by
the header (columns found by name; extra columns are ignored):

    engineering: gps_week,gps_tow_s,gyro_x_dps,gyro_y_dps,gyro_z_dps,accel_x_mps2,accel_y_mps2,
                 accel_z_mps2,temp_C
    volts:       gps_week,gps_tow_s,gyro_x_V,gyro_y_V,gyro_z_V,accel_x_V,accel_y_V,accel_z_V,temp_V

Body axes are the thesis b frame (x right, y forward, z up); values as the sensor outputs them,
errors included. Blocks carry GPS ns times, the 7 channels (rad/s, m/s^2, °C for engineering;
volts unchanged) and each row's line number. A malformed line, a non-finite value or a time that
does not increase is a DataError naming the file and line. An engineering file's ``temp_C`` may be
empty (an IMU without a temperature channel): it reads as NaN. Reading is chunked (numpy parses a
chunk of lines at once; on failure the chunk is re-read line by line to name the bad line).
"""

from __future__ import annotations

import io
import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, TextIO

import numpy as np
import numpy.typing as npt

from insgps_ros.io.errors import DataError
from insgps_ros.nav.gpstime import NS_PER_S, NS_PER_WEEK

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
Units = Literal["engineering", "volts"]

ENGINEERING_COLUMNS = ("gps_week", "gps_tow_s", "gyro_x_dps", "gyro_y_dps", "gyro_z_dps", "accel_x_mps2",
                       "accel_y_mps2", "accel_z_mps2", "temp_C")
VOLTS_COLUMNS = ("gps_week", "gps_tow_s", "gyro_x_V", "gyro_y_V", "gyro_z_V", "accel_x_V", "accel_y_V",
                 "accel_z_V", "temp_V")
_D2R = math.pi / 180.0
# engineering file units -> SI, per channel
_ENG_TO_SI = np.array([_D2R, _D2R, _D2R, 1.0, 1.0, 1.0, 1.0])


@dataclass(frozen=True)
class ImuBlock:
    """Consecutive samples: times (GPS ns), channels (n, 7), source line numbers."""

    gps_ns: IntArray
    samples: FloatArray
    lines: IntArray
    units: Units

    def __len__(self) -> int:
        return len(self.gps_ns)


def _layout(path: Path, lineno: int, header: list[str]) -> tuple[Units, list[int]]:
    for units, cols in (("engineering", ENGINEERING_COLUMNS), ("volts", VOLTS_COLUMNS)):
        if all(c in header for c in cols):
            return units, [header.index(c) for c in cols]  # type: ignore[return-value]
    raise DataError(f"{path}:{lineno}: header {header} is neither the engineering layout "
                    f"{','.join(ENGINEERING_COLUMNS)} nor the volts layout {','.join(VOLTS_COLUMNS)}")


def _parse_slow(path: Path, lines: list[tuple[int, str]], ncols: int, idx: list[int]) -> FloatArray:
    out = np.empty((len(lines), len(idx)))
    for r, (lineno, text) in enumerate(lines):
        cells = text.split(",")
        if len(cells) != ncols:
            raise DataError(f"{path}:{lineno}: {len(cells)} cells, header has {ncols}")
        for c, i in enumerate(idx):
            try:
                out[r, c] = float(cells[i]) if cells[i].strip() else math.nan
            except ValueError as err:
                raise DataError(f"{path}:{lineno}: column {i + 1}: not a number: "
                                f"{cells[i].strip()!r}") from err
    return out


_CHUNK_BYTES = 4 << 20


def read_imu_csv(path: Path, block_lines: int = 65_536) -> Iterator[ImuBlock]:
    """Stream an IMU CSV file in blocks of at most ``block_lines`` samples.

    The data are read in binary chunks of a few MB and parsed by numpy's C reader in one call per
    chunk (115 MB in about 1 s); a chunk with comment or blank lines, or one that does not parse,
    goes through the line-by-line path, which names the bad line.
    """
    path = Path(path)
    try:
        fh = open(path, "rb")  # noqa: SIM115 - closed by the with below; open errors named here
    except OSError as err:
        raise DataError(f"{path}: cannot open IMU file: {err}") from err
    with fh:
        header: list[str] | None = None
        lineno = 0
        while header is None:
            raw = fh.readline()
            if not raw:
                raise DataError(f"{path}: no header line")
            lineno += 1
            s = raw.decode("utf-8", errors="replace").strip()
            if not s or s.startswith("#"):
                continue
            header = [c.strip() for c in s.split(",")]
        units, idx = _layout(path, lineno, header)
        ncols = len(header)
        last_ns: int | None = None
        last_line = 0
        carry = b""
        while True:
            data = fh.read(_CHUNK_BYTES)
            buf = carry + data
            if not buf:
                break
            if data:
                cut = buf.rfind(b"\n")
                if cut < 0:
                    carry = buf
                    continue
                chunk, carry = buf[: cut + 1], buf[cut + 1 :]
            else:
                chunk, carry = buf, b""
            first = lineno + 1
            lines_in_chunk = chunk.count(b"\n") + (0 if chunk.endswith(b"\n") else 1)
            lineno += lines_in_chunk
            values, line_nos = _parse_chunk(path, chunk, first, ncols, idx, lines_in_chunk)
            for start in range(0, len(values), block_lines):
                part = slice(start, start + block_lines)
                block = _finish(path, values[part], line_nos[part], units, last_ns, last_line)
                last_ns, last_line = int(block.gps_ns[-1]), int(block.lines[-1])
                yield block
            if not data:
                break


def _parse_chunk(path: Path, chunk: bytes, first_line: int, ncols: int,
                 idx: list[int], n: int) -> tuple[FloatArray, IntArray]:
    """The chunk's ``n`` lines (counted by the caller) as values and line numbers."""
    clean = b"#" not in chunk and b"\n\n" not in chunk and not chunk.startswith(b"\n") and b"\r" not in chunk
    if clean:
        try:
            table = np.loadtxt(io.BytesIO(chunk), delimiter=",", ndmin=2, dtype=np.float64)
            if table.shape == (n, ncols):
                return table[:, idx], first_line + np.arange(n, dtype=np.int64)
        except ValueError:
            pass
    lines = []
    for k, raw in enumerate(chunk.split(b"\n")):
        t = raw.decode("utf-8", errors="replace").strip()
        if t and not t.startswith("#"):
            lines.append((first_line + k, t))
    if not lines:
        return np.empty((0, len(idx))), np.empty(0, np.int64)
    return _parse_lines(path, lines, ncols, idx), np.array([n for n, _ in lines], dtype=np.int64)


def _parse_lines(path: Path, lines: list[tuple[int, str]], ncols: int, idx: list[int]) -> FloatArray:
    text = "\n".join(t for _, t in lines)
    try:
        table = np.loadtxt(io.StringIO(text), delimiter=",", ndmin=2, dtype=np.float64)
        if table.shape[1] != ncols:
            raise ValueError("column count")
        out: FloatArray = table[:, idx]
        return out
    except ValueError:
        return _parse_slow(path, lines, ncols, idx)


def _finish(path: Path, values: FloatArray, line_nos: IntArray, units: Units, last_ns: int | None,
            last_line: int) -> ImuBlock:
    # an engineering file's temperature may be empty: the IMU has no temperature channel (NaN; a
    # calibration with temperature terms then refuses the file, see compensation.compensate)
    checked = values[:, :8] if units == "engineering" else values
    bad = ~np.isfinite(checked).all(axis=1)
    if np.any(bad):
        i = int(np.argmax(bad))
        raise DataError(f"{path}:{line_nos[i]}: non-finite value in {values[i].tolist()}")
    week = values[:, 0]
    if np.any(week != np.round(week)) or np.any(week < 0):
        i = int(np.argmax((week != np.round(week)) | (week < 0)))
        raise DataError(f"{path}:{line_nos[i]}: gps_week {float(week[i])!r} is not a whole week number")
    gps_ns = week.astype(np.int64) * NS_PER_WEEK + np.round(values[:, 1] * NS_PER_S).astype(np.int64)
    steps = np.diff(gps_ns)
    if np.any(steps <= 0):
        i = int(np.argmax(steps <= 0)) + 1
        raise DataError(f"{path}:{line_nos[i]}: time does not increase (line {line_nos[i - 1]} has "
                        f"the same or a later time)")
    if last_ns is not None and gps_ns[0] <= last_ns:
        raise DataError(f"{path}:{line_nos[0]}: time does not increase (line {last_line} has the same "
                        "or a later time)")
    samples = values[:, 2:9]
    if units == "engineering":
        samples = samples * _ENG_TO_SI
    return ImuBlock(gps_ns, np.ascontiguousarray(samples), line_nos, units)


class ImuCsvWriter:
    """Writes an IMU CSV: engineering samples in SI (converted to deg/s) or volts."""

    def __init__(self, out: TextIO, units: Units, comments: list[str] | None = None) -> None:
        self._out = out
        self.units = units
        for c in comments or []:
            out.write(f"# {c}\n")
        out.write(",".join(ENGINEERING_COLUMNS if units == "engineering" else VOLTS_COLUMNS) + "\n")

    def write(self, gps_ns: IntArray, samples: FloatArray) -> None:
        ns = np.asarray(gps_ns, dtype=np.int64)
        vals = np.asarray(samples, dtype=np.float64)
        if self.units == "engineering":
            vals = vals / _ENG_TO_SI
        week = ns // NS_PER_WEEK
        tow_ns = ns - week * NS_PER_WEEK
        rows = []
        for w, t, v in zip(week.tolist(), tow_ns.tolist(), vals.tolist(), strict=True):
            sec, frac = divmod(t, NS_PER_S)
            rows.append(f"{w},{sec}.{frac:09d}," + ",".join("" if x != x else f"{x:.10g}" for x in v))
        self._out.write("\n".join(rows) + ("\n" if rows else ""))
