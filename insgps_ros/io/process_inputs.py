"""Files -> the inputs of :func:`insgps_ros.nav.filter.process.process` (what ``insgps process`` reads).

IMU (DESIGN.md): an engineering-units file is used as it is (low-pass, average, then the filter
estimates the residual biases) unless a calibration is named; a volts file needs the calibration
of its unit (``--imu-calibration``: a params file with the unit's ``mechanization`` section,
optionally with its ``imu_sampler`` section (channel calibration); without that the channel
scales of config/imu_sampler.yaml are used and said so). Applying one sensor's temperature
polynomials to another's data would be silently wrong, so a volts file without a calibration is refused.

Rate: taken from the file's time tags (median step). The compensation's decimation and cut-off
in config are for 640 Hz; for another rate r the average is round(r / 64) samples (at least 1) and
the cut-off min(configured, 0.8 x the output Nyquist), so a 100 Hz file becomes 50 Hz rows with a
20 Hz cut-off.

Gaps in the samples (README, "Integration filter", decision "IMU gaps"): a gap of a whole number of
sample periods up to ``imu_gap_bridge_max_s`` (config/process.yaml) is bridged by samples
interpolated linearly between the two around it; a longer gap (or one off the sample grid) splits
the rows into parts, each processed on its own (the INS cannot integrate across missing rates; the
filter starts again from GNSS after it). Every gap is reported (line, GPS time, length, what was
done). A step of less than a period after the first (jitter beyond the tolerance) is an error naming
the line.
"""

from __future__ import annotations

import itertools
import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt

from insgps_ros.io import gnss_files
from insgps_ros.io.errors import DataError
from insgps_ros.io.imu.csv import ImuBlock, read_imu_csv
from insgps_ros.io.rinex import read_nav_file
from insgps_ros.nav.errors import NavError
from insgps_ros.nav.filter import measurements as meas
from insgps_ros.nav.filter.engine import ImuRows
from insgps_ros.nav.filter.process import GnssInputs
from insgps_ros.nav.gnss.ephemeris import EphemerisStore
from insgps_ros.nav.gnss.propagation import KlobucharCoefficients
from insgps_ros.nav.gnss.types import Ephemeris, GnssSystem, GpsEphemeris, ReceiverRole
from insgps_ros.nav.gpstime import NS_PER_S
from insgps_ros.nav.imu.compensation import ImuCompensator, LowpassDesign, SensorCompensation
from insgps_ros.params import imu_sampler, mechanization
from insgps_ros.params.gnss import GnssSettings
from insgps_ros.params.process import ProcessSettings, load_process_settings
from insgps_ros.params.spec import ConfigError

log = logging.getLogger(__name__)
FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
OUTPUT_RATE_HZ = 64.0


@dataclass(frozen=True)
class ImuGap:
    """A gap in the IMU samples: the line after it, the last sample before it (GPS ns), its length."""

    line: int
    before_ns: int
    length_s: float
    bridged: bool

    def describe(self, path: Path) -> str:
        from insgps_ros.nav.gpstime import to_week_tow

        week, tow = to_week_tow(self.before_ns)
        what = ("bridged by linear interpolation" if self.bridged
                else "not bridged: the run is split, the filter starts again from GNSS after it")
        return f"{path}:{self.line}: gap of {self.length_s:.3f} s after GPS {week}:{tow:.4f} ({what})"


@dataclass
class ImuInput:
    rows: ImuRows                       # the first part (the whole run when there is no long gap)
    units: str
    rate_hz: float
    calibration: str  # what was applied, for the report
    samples: int
    parts: list[ImuRows] = field(default_factory=list)  # contiguous parts, in time order
    gaps: list[ImuGap] = field(default_factory=list)
    short_parts: list[tuple[int, float]] = field(default_factory=list)   # (start ns, s) left out
    bridged_samples: int = 0


def _design_for_rate(base: LowpassDesign, rate_hz: float) -> LowpassDesign:
    if abs(rate_hz - base.sample_rate_hz) < 1e-6 * base.sample_rate_hz:
        return base
    average = max(1, round(rate_hz / OUTPUT_RATE_HZ))
    nyquist_out = rate_hz / average / 2.0
    cutoff = min(base.cutoff_hz, 0.8 * nyquist_out)
    return LowpassDesign(rate_hz, cutoff, base.order, average)


def load_imu(path: Path, calibration: Path | None, config_dir: Path | None,
             settings: ProcessSettings | None = None,
             mechanization_overrides: Mapping[str, object] | None = None) -> ImuInput:
    """The file's 64 Hz rows in contiguous parts, gaps bridged or split (module docstring)."""
    settings = settings or load_process_settings()
    blocks = read_imu_csv(path)
    first: ImuBlock | None = next(blocks, None)
    if first is None or len(first) < 2:
        raise DataError(f"{path}: fewer than two IMU samples")
    steps = np.diff(first.gps_ns[: min(len(first), 1001)])
    period_ns = int(np.median(steps))
    rate = NS_PER_S / period_ns
    rate = round(rate, 6)
    if abs(NS_PER_S / rate - round(NS_PER_S / rate)) > 1e-3:
        raise DataError(f"{path}: sample period {period_ns} ns gives no whole-ns rate")
    comp_file = calibration
    if first.units == "volts" and comp_file is None:
        raise DataError(
            f"{path}: the file holds raw volts; name the calibration of this unit with "
            "--imu-calibration FILE (config/mechanization.yaml is the shipped simulated "
            "MotionPak's)"
        )
    channels = None
    if comp_file is not None:
        cfg = mechanization.load_mechanization(comp_file, mechanization_overrides)
        if first.units == "volts":
            try:
                channels, _ = imu_sampler.load_channels(comp_file)
                where = f"channels from {comp_file}"
            except ConfigError:
                ch_file = None if config_dir is None else config_dir / "imu_sampler.yaml"
                if ch_file is not None and not ch_file.exists():
                    ch_file = None
                channels, _ = imu_sampler.load_channels(ch_file)
                where = f"channels from {ch_file or 'config/imu_sampler.yaml'}"
            desc = f"{comp_file} ({where})"
        else:
            desc = str(comp_file)
        comp = cfg.compensation
        design = _design_for_rate(cfg.design, rate)
        tolerance = cfg.tolerance_ns
    else:
        own = None if config_dir is None else config_dir / "mechanization.yaml"
        base = mechanization.load_mechanization(own if own is not None and own.exists() else None,
                                                mechanization_overrides)
        comp = SensorCompensation()
        design = _design_for_rate(base.design, rate)
        tolerance = base.tolerance_ns
        desc = "none (engineering units used as they are; the filter estimates the residual biases)"
    if abs(design.sample_rate_hz - rate) > 1e-6 * rate:
        design = _design_for_rate(
            LowpassDesign(rate, min(design.cutoff_hz, 0.4 * rate), design.order, design.average), rate
        )
    chain = ImuCompensator(design, comp, channels, max(tolerance, round(period_ns * 0.01)))
    tol = chain.averager.tolerance_ns
    bridge_max_ns = round(settings.imu_gap_bridge_max_s * NS_PER_S)
    parts: list[tuple[list[IntArray], list[FloatArray], list[FloatArray]]] = [([], [], [])]
    gaps: list[ImuGap] = []
    bridged = 0
    n = 0
    last: tuple[int, FloatArray, int] | None = None      # (GPS ns, samples, line) of the last sample

    def feed(t0: int, samples: FloatArray, line: int) -> None:
        try:
            out = chain.process(t0, samples)
        except NavError as err:
            raise DataError(f"{path}:{line}: {err}") from err
        ends, omega, f = parts[-1]
        ends.append(out.gps_ns_end)
        omega.append(out.omega_ib_b)
        f.append(out.f_b)

    for block in itertools.chain([first], blocks):
        t = block.gps_ns
        prev_t = np.concatenate([[last[0]], t[:-1]]) if last is not None else None
        step = np.diff(t) if prev_t is None else t - prev_t
        off = np.abs(step - period_ns) > tol
        cuts = (np.flatnonzero(off) + (1 if prev_t is None else 0)).tolist()
        # cuts: indices i of the block where sample i does not follow its predecessor
        start = 0
        for i in [*cuts, len(block)]:
            if i > start:
                feed(int(t[start]), block.samples[start:i], int(block.lines[start]))
                n += i - start
                last = (int(t[i - 1]), block.samples[i - 1], int(block.lines[i - 1]))
            if i == len(block):
                break
            assert last is not None
            dt = int(t[i]) - last[0]
            k = round(dt / period_ns)
            if dt < period_ns - tol:
                raise DataError(f"{path}:{block.lines[i]}: jitter in the {rate:g} Hz samples "
                                f"({dt / period_ns:.3f} periods after line {last[2]})")
            on_grid = abs(dt - k * period_ns) <= tol
            gap_s = (dt - period_ns) / NS_PER_S
            if on_grid and dt - period_ns <= bridge_max_ns:
                w = (np.arange(1, k) / k)[:, None]
                fill = last[1][None, :] * (1.0 - w) + block.samples[i][None, :] * w
                feed(last[0] + period_ns, fill, int(block.lines[i]))
                bridged += k - 1
                gaps.append(ImuGap(int(block.lines[i]), last[0], gap_s, True))
            else:
                chain.averager.reset()
                parts.append(([], [], []))
                gaps.append(ImuGap(int(block.lines[i]), last[0], gap_s, False))
            start = i
    rows_parts: list[ImuRows] = []
    short: list[tuple[int, float]] = []
    for ends, omega, f in parts:
        if not ends or not sum(len(e) for e in ends):
            continue
        rows = ImuRows(np.concatenate(ends), np.concatenate(omega), np.concatenate(f),
                       design.output_period_ns)
        span = (rows.end_ns - rows.start_ns) / NS_PER_S
        if len(rows) < 2 or span < settings.imu_part_min_s:
            short.append((rows.start_ns, span))
            continue
        rows_parts.append(rows)
    if not rows_parts:
        raise DataError(f"{path}: no stretch of IMU samples of {settings.imu_part_min_s:g} s or more "
                        f"({len(gaps)} gaps)" if gaps else f"{path}: too few samples for one "
                        f"{OUTPUT_RATE_HZ:g} Hz row")
    for g in gaps:
        log.warning("%s", g.describe(path))
    for t0, span in short:
        log.warning("%s: part of %.1f s from GPS ns %d between gaps is shorter than imu_part_min_s "
                    "(%g s): left out", path, span, t0, settings.imu_part_min_s)
    return ImuInput(rows_parts[0], first.units, rate, desc, n, rows_parts, gaps, short, bridged)


def load_gnss(
    remote: Path, nav: Path | Sequence[Path], master: Path | None, master_pos_e: np.ndarray | None,
    settings: GnssSettings,
) -> tuple[GnssInputs, str]:
    """Observation epochs, ephemerides and models; the master position note for the report.

    ``nav``: one navigation file or several (one per system, or mixed); the Klobuchar set of the
    first RINEX file that has one."""
    iono: KlobucharCoefficients | None = None
    navs = [nav] if isinstance(nav, Path) else list(nav)
    ephemerides: list[Ephemeris] = []
    for path in navs:
        if gnss_files.sniff_format(path) == "rinex_nav":
            nav_file = read_nav_file(path)
            # every system: DDs of every system configured; Galileo F/NAV where I/NAV is absent
            ephemerides += nav_file.all_ephemerides + nav_file.galileo_fnav
            if iono is None and nav_file.klobuchar_alpha is not None and nav_file.klobuchar_beta is not None:
                iono = KlobucharCoefficients(nav_file.klobuchar_alpha, nav_file.klobuchar_beta)
        else:
            from_log, log_iono = gnss_files.load_log_broadcast(path)
            ephemerides += [e for e in from_log if isinstance(e, GpsEphemeris) and e.system is GnssSystem.GPS]
            iono = iono or log_iono          # GPS LNAV subframe 4 page 18, when the log holds one
    iono = iono or settings.solver.klobuchar_default
    store = EphemerisStore(settings.ephemeris, ephemerides)
    if len(store) == 0:
        raise DataError(f"{', '.join(map(str, navs))}: no usable GPS ephemeris")
    rem = list(gnss_files.load_observation_epochs(remote, ReceiverRole.REMOTE, "remote"))
    if not rem:
        raise DataError(f"{remote}: no observation epochs")
    mas = None
    note = "single receiver (no master)"
    if master is not None:
        mas = list(gnss_files.load_observation_epochs(master, ReceiverRole.MASTER, "master"))
        if master_pos_e is None:
            header = gnss_files.load_station_position(master)
            if header is None or float(np.linalg.norm(header)) < 6.0e6:
                raise DataError(f"{master}: no station position in the header; give --master-position X,Y,Z")
            master_pos_e = np.asarray(header, dtype=np.float64)
            where = np.round(master_pos_e, 4).tolist()
            note = f"master {master} at its header position {where} m (APPROX POSITION XYZ)"
        else:
            note = f"master {master} at {np.round(master_pos_e, 4).tolist()} m (--master-position)"
    ud = meas.UndifferencedSettings(
        settings.solver.signal,
        settings.solver.elevation_mask_rad,
        settings.solver.atmosphere,
        settings.solver.tropo_mapping,
        iono,
        settings.solver.apply_ionosphere,
        settings.solver.apply_troposphere,
    )
    return GnssInputs(
        store,
        settings.solver,
        settings.dd,
        ud,
        rem,
        mas,
        None if master_pos_e is None else np.asarray(master_pos_e, dtype=np.float64),
    ), note


def check_lever_arm(arm: tuple[float, float, float]) -> np.ndarray:
    a = np.array(arm, dtype=np.float64)
    if not np.all(np.isfinite(a)) or float(np.linalg.norm(a)) > 100.0:
        raise DataError(f"--lever-arm {list(arm)} m: expected three finite numbers within 100 m")
    return a
