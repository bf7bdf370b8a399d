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
20 Hz cut-off. The rows must be gap-free (a gap is an error naming the line).
"""

from __future__ import annotations

import itertools
import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np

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
from insgps_ros.nav.gnss.types import ReceiverRole
from insgps_ros.nav.gpstime import NS_PER_S
from insgps_ros.nav.imu.compensation import ImuCompensator, LowpassDesign, SensorCompensation
from insgps_ros.params import imu_sampler, mechanization
from insgps_ros.params.gnss import GnssSettings
from insgps_ros.params.spec import ConfigError

log = logging.getLogger(__name__)
OUTPUT_RATE_HZ = 64.0


@dataclass
class ImuInput:
    rows: ImuRows
    units: str
    rate_hz: float
    calibration: str  # what was applied, for the report
    samples: int


def _design_for_rate(base: LowpassDesign, rate_hz: float) -> LowpassDesign:
    if abs(rate_hz - base.sample_rate_hz) < 1e-6 * base.sample_rate_hz:
        return base
    average = max(1, round(rate_hz / OUTPUT_RATE_HZ))
    nyquist_out = rate_hz / average / 2.0
    cutoff = min(base.cutoff_hz, 0.8 * nyquist_out)
    return LowpassDesign(rate_hz, cutoff, base.order, average)


def load_imu(path: Path, calibration: Path | None, config_dir: Path | None) -> ImuInput:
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
        cfg = mechanization.load_mechanization(comp_file)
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
        base = mechanization.load_mechanization(own if own is not None and own.exists() else None)
        comp = SensorCompensation()
        design = _design_for_rate(base.design, rate)
        tolerance = base.tolerance_ns
        desc = "none (engineering units used as they are; the filter estimates the residual biases)"
    if abs(design.sample_rate_hz - rate) > 1e-6 * rate:
        design = _design_for_rate(
            LowpassDesign(rate, min(design.cutoff_hz, 0.4 * rate), design.order, design.average), rate
        )
    chain = ImuCompensator(design, comp, channels, max(tolerance, round(period_ns * 0.01)))
    ends, omega, f = [], [], []
    n = 0
    for block in itertools.chain([first], blocks):
        off = np.abs(np.diff(block.gps_ns) - period_ns) > chain.averager.tolerance_ns
        if np.any(off):
            i = int(np.argmax(off)) + 1
            raise DataError(
                f"{path}:{block.lines[i]}: gap or jitter in the {rate:g} Hz samples "
                f"({(block.gps_ns[i] - block.gps_ns[i - 1]) / period_ns:.3f} periods)"
            )
        try:
            out = chain.process(int(block.gps_ns[0]), block.samples)
        except NavError as err:
            raise DataError(f"{path}:{block.lines[0]}: {err}") from err
        ends.append(out.gps_ns_end)
        omega.append(out.omega_ib_b)
        f.append(out.f_b)
        n += len(block)
    rows = ImuRows(np.concatenate(ends), np.concatenate(omega), np.concatenate(f), design.output_period_ns)
    if len(rows) < 2:
        raise DataError(f"{path}: too few samples for one {OUTPUT_RATE_HZ:g} Hz row")
    return ImuInput(rows, first.units, rate, desc, n)


def load_gnss(
    remote: Path, nav: Path, master: Path | None, master_pos_e: np.ndarray | None, settings: GnssSettings
) -> tuple[GnssInputs, str]:
    """Observation epochs, ephemerides and models; the master position note for the report."""
    iono = settings.solver.klobuchar_default
    if gnss_files.sniff_format(nav) == "rinex_nav":
        nav_file = read_nav_file(nav)
        ephemerides = nav_file.all_ephemerides     # GPS, Galileo, BeiDou: DDs of every system configured
        if nav_file.klobuchar_alpha is not None and nav_file.klobuchar_beta is not None:
            iono = KlobucharCoefficients(nav_file.klobuchar_alpha, nav_file.klobuchar_beta)
    else:
        ephemerides = gnss_files.load_gps_ephemerides(nav)
    store = EphemerisStore(settings.ephemeris, ephemerides)
    if len(store) == 0:
        raise DataError(f"{nav}: no usable GPS ephemeris")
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
