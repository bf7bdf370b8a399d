"""Imports of other IMU logs into the engineering IMU CSV layout (:mod:`insgps_ros.io.imu.csv`).

RTKLIB-style accelerometer/gyro logs (the ``../shared/data/imu_gnss`` sets of rtklibexplorer's
GNSS_IMU: ``imu_1730.csv``, ``imu_1934.csv``), :func:`import_accel_gyro_csv`:

- Columns, no header: ``ax,ay,az`` in g, ``gx,gy,gz`` in deg/s, ``t`` in milliseconds of the IMU's
  own clock since power-up. Lines with another cell count (a first line cut by the logger) or
  cells that are not numbers are skipped and counted, with their line numbers.
- Axes: ``axes`` maps the sensor's axes onto the body frame of DESIGN.md (x right, y forward,
  z up): ``"x,y,z"`` (default) keeps them, ``"-y,x,z"`` makes body x = -sensor y, body y =
  sensor x. An accelerometer at rest reads +1 g on the axis pointing up; the import reports the
  mean specific force of the first second so the z axis can be checked.
- Time: the RTKLIB time-tag file (``<log>.tag``, written by RTKLIB's stream server) maps the
  bytes of the log to GPS time of reception: a 64-byte header ("TIMETAG RTKLIB ...", the start
  tick in ms as uint32 at byte 60), the start time (uint32 seconds of a time_t counted in GPST,
  then a float64 fraction), then (uint32 ms since the start, uint32 bytes written) pairs. The
  byte counts are of the stream as received, with CR LF line ends (the stored logs have LF: one
  byte per line is added back). Each row gets its reception time; the IMU clock ``t`` is then
  fitted to them (offset and rate, least squares), and the fit is moved down to the earliest
  reception (a sample cannot arrive before it was measured: the fastest delivery is taken as zero
  latency). The result is GPS time of measurement to within that smallest latency (a few ms over
  USB), with the IMU clock's rate error removed.
- Sampling: the logs' intervals jitter (6-9 ms, 8-11 ms: millisecond time stamps of an irregular
  read loop), while the compensation chain needs a uniform grid. Samples are interpolated
  linearly onto a uniform ``rate_hz`` grid (default 128 Hz: twice the 64 Hz output, about the
  logs' own rates; vehicle dynamics are a few Hz); intervals longer than
  ``max_interval_s`` are gaps: nothing is interpolated across them, they stay gaps in the output
  and are reported (line, length).
- Temperature: these IMUs have none; ``temp_C`` is left empty (a calibration with temperature
  terms then refuses the file).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt

from insgps_ros.io.atomic import atomic_output
from insgps_ros.io.errors import DataError
from insgps_ros.io.imu.csv import ImuCsvWriter
from insgps_ros.nav.gpstime import GPS_EPOCH_UNIX_S, NS_PER_S

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
STANDARD_GRAVITY_MPS2 = 9.80665
_TAG_HEADER = b"TIMETAG RTKLIB"
_TAG_HEADER_LEN = 64


@dataclass(frozen=True)
class TimeTags:
    """An RTKLIB time-tag file: GPS ns of reception of the first ``bytes_total[i]`` bytes."""

    start_gps_ns: int
    gps_ns: IntArray
    bytes_total: IntArray


def read_rtklib_tag(path: Path) -> TimeTags:
    data = Path(path).read_bytes()
    if not data.startswith(_TAG_HEADER) or len(data) < _TAG_HEADER_LEN + 12:
        raise DataError(f"{path}: not an RTKLIB time-tag file (no 'TIMETAG RTKLIB' header)")
    seconds, fraction = struct.unpack_from("<Id", data, _TAG_HEADER_LEN)
    start = (seconds - GPS_EPOCH_UNIX_S) * NS_PER_S + round(fraction * NS_PER_S)
    body = data[_TAG_HEADER_LEN + 12:]
    if len(body) % 8:
        raise DataError(f"{path}: {len(body) % 8} stray bytes after the last (tick, position) record")
    records = np.frombuffer(body, dtype="<u4").reshape(-1, 2).astype(np.int64)
    if len(records) == 0:
        raise DataError(f"{path}: no time-tag records")
    if np.any(np.diff(records[:, 0]) < 0) or np.any(np.diff(records[:, 1]) < 0):
        raise DataError(f"{path}: ticks or byte positions decrease")
    return TimeTags(start, start + records[:, 0] * 1_000_000, records[:, 1])


def parse_axes(text: str) -> tuple[npt.NDArray[np.intp], FloatArray]:
    """``"-y,x,z"`` -> (sensor index per body axis, sign per body axis)."""
    parts = [p.strip().lower() for p in text.split(",")]
    index, sign = [], []
    for p in parts:
        neg = p.startswith("-")
        name = p.lstrip("+-")
        if name not in ("x", "y", "z"):
            break
        index.append("xyz".index(name))
        sign.append(-1.0 if neg else 1.0)
    if len(parts) != 3 or len(index) != 3 or sorted(index) != [0, 1, 2]:
        raise DataError(f"axes {text!r}: expected a signed permutation of x,y,z for body x,y,z, e.g. -y,x,z")
    return np.array(index, dtype=np.intp), np.array(sign)


@dataclass
class ImportReport:
    source: Path
    lines: int = 0
    rows: int = 0
    written: int = 0
    skipped: list[tuple[int, str]] = field(default_factory=list)
    gaps: list[tuple[int, float]] = field(default_factory=list)        # (line after the gap, s)
    rate_hz: float = math.nan
    input_rate_hz: float = math.nan
    interval_ms: tuple[float, float] = (math.nan, math.nan)            # min, max of the input
    clock_rate_ppm: float = math.nan
    latency_ms: tuple[float, float] = (math.nan, math.nan)             # median, max after the fit
    start_gps_ns: int = 0
    end_gps_ns: int = 0
    first_second_f_g: tuple[float, float, float] = (math.nan, math.nan, math.nan)


def _read_rows(path: Path, report: ImportReport) -> tuple[FloatArray, IntArray, IntArray]:
    """Numeric rows (n, 7), their line numbers, and the raw stream bytes up to each row's end."""
    rows: list[list[float]] = []
    lines: list[int] = []
    ends: list[int] = []
    raw = 0
    try:
        fh = path.open("rb")
    except OSError as err:
        raise DataError(f"{path}: cannot open IMU log: {err.strerror or err}") from err
    with fh:
        for lineno, line in enumerate(fh, start=1):
            raw += len(line) + (1 if line.endswith(b"\n") and not line.endswith(b"\r\n") else 0)
            report.lines = lineno
            cells = line.strip().split(b",")
            if len(cells) != 7:
                report.skipped.append((lineno, f"{len(cells)} cells, expected 7"))
                continue
            try:
                values = [float(c) for c in cells]
            except ValueError:
                report.skipped.append((lineno, "not a number"))
                continue
            if not all(math.isfinite(v) for v in values):
                report.skipped.append((lineno, "not a finite number"))
                continue
            rows.append(values)
            lines.append(lineno)
            ends.append(raw)
    if len(rows) < 2:
        raise DataError(f"{path}: {len(rows)} usable rows (ax,ay,az [g], gx,gy,gz [deg/s], t [ms])")
    return np.array(rows), np.array(lines, dtype=np.int64), np.array(ends, dtype=np.int64)


def import_accel_gyro_csv(path: Path, tags: Path, out: Path, axes: str = "x,y,z", rate_hz: float = 128.0,
                          max_interval_s: float = 0.05) -> ImportReport:
    """Import an RTKLIB-tagged ``ax,ay,az,gx,gy,gz,t`` log into the engineering IMU CSV ``out``."""
    path = Path(path)
    index, sign = parse_axes(axes)
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise DataError(f"rate {rate_hz} Hz not allowed; a positive number")
    report = ImportReport(path, rate_hz=rate_hz)
    values, lines, ends = _read_rows(path, report)
    report.rows = len(values)
    t_ms = values[:, 6]
    steps = np.diff(t_ms)
    if np.any(steps <= 0):
        i = int(np.argmax(steps <= 0)) + 1
        raise DataError(f"{path}:{lines[i]}: IMU time {t_ms[i]:g} ms does not increase (line {lines[i - 1]})")
    report.interval_ms = (float(steps.min()), float(steps.max()))
    report.input_rate_hz = 1000.0 / float(np.median(steps))

    # times of measurement from the reception tags
    tag = read_rtklib_tag(tags)
    k = np.searchsorted(tag.bytes_total, ends, side="left")
    if np.any(k >= len(tag.bytes_total)):
        late = int(np.argmax(k >= len(tag.bytes_total)))
        raise DataError(f"{tags}: the tags end at byte {int(tag.bytes_total[-1])}, line {lines[late]} of "
                        f"{path} ends at byte {int(ends[late])}: not this log's tag file")
    received = tag.gps_ns[k]
    x = (t_ms - t_ms[0]) / 1000.0
    y = (received - received[0]) / NS_PER_S
    slope, intercept = np.polyfit(x, y, 1)
    fit = intercept + slope * x
    shift = float(np.min(y - fit))                    # the earliest delivery: zero latency
    measured_s = fit + shift
    latency_ms = (y - measured_s) * 1000.0
    report.latency_ms = (float(np.median(latency_ms)), float(np.max(latency_ms)))
    report.clock_rate_ppm = (slope - 1.0) * 1e6
    t_gps_ns = received[0] + np.round(measured_s * NS_PER_S).astype(np.int64)

    # body axes, SI
    f_b = values[:, 0:3][:, index] * sign * STANDARD_GRAVITY_MPS2
    w_b = values[:, 3:6][:, index] * sign * (math.pi / 180.0)
    first = t_gps_ns - t_gps_ns[0] <= NS_PER_S
    report.first_second_f_g = tuple(float(v) for v in f_b[first].mean(axis=0) / STANDARD_GRAVITY_MPS2)  # type: ignore[assignment]

    # uniform grid per gap-free segment
    period_ns = round(NS_PER_S / rate_hz)
    gap_ns = round(max_interval_s * NS_PER_S)
    breaks = np.flatnonzero(np.diff(t_gps_ns) > gap_ns) + 1
    report.gaps = [(int(lines[b]), (int(t_gps_ns[b]) - int(t_gps_ns[b - 1])) / NS_PER_S) for b in breaks]
    with atomic_output(out) as fh:
        writer = ImuCsvWriter(fh, "engineering", [
            f"imported by insgps imu-import from {path.name} with time tags {Path(tags).name}",
            f"axes {axes} (body x right, y forward, z up); accel g -> m/s^2, gyro deg/s; "
            f"resampled to {rate_hz:g} Hz (input {report.input_rate_hz:.1f} Hz, intervals "
            f"{report.interval_ms[0]:g}..{report.interval_ms[1]:g} ms); no temperature channel",
            f"IMU clock rate {report.clock_rate_ppm:+.1f} ppm vs GPS; reception latency median "
            f"{report.latency_ms[0]:.1f} ms, max {report.latency_ms[1]:.1f} ms (minimum taken as 0)",
            *(f"gap of {s:.3f} s before line {line} of {path.name} (not interpolated)"
              for line, s in report.gaps)])
        for seg_start, seg_end in zip([0, *breaks.tolist()], [*breaks.tolist(), len(t_gps_ns)], strict=True):
            t = t_gps_ns[seg_start:seg_end]
            if len(t) < 2:
                continue
            first_ns = -(-int(t[0]) // period_ns) * period_ns
            grid = np.arange(first_ns, int(t[-1]) + 1, period_ns, dtype=np.int64)
            if len(grid) == 0:
                continue
            rel, grid_rel = (t - t[0]).astype(np.float64), (grid - t[0]).astype(np.float64)
            samples = np.full((len(grid), 7), math.nan)
            for c in range(3):
                samples[:, c] = np.interp(grid_rel, rel, w_b[seg_start:seg_end, c])
                samples[:, 3 + c] = np.interp(grid_rel, rel, f_b[seg_start:seg_end, c])
            writer.write(grid, samples)
            report.written += len(grid)
            report.end_gps_ns = int(grid[-1])
            if report.start_gps_ns == 0:
                report.start_gps_ns = int(grid[0])
    return report
