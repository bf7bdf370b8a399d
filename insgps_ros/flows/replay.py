"""Offline replay of a bag through the core of ``insgps process`` (``insgps replay BAG``; no DDS).

The raw topics of the bag (:mod:`insgps_ros.nodes.topics`) become the inputs of
:func:`insgps_ros.nav.filter.process.process` with the *current* configuration (``--config DIR`` or
the shipped files): ``RawImuBlock`` samples -> the exact sample grid
(:class:`~insgps_ros.nav.live.resample.GridResampler`) -> the compensation chain of the
mechanization node (volts with the channel calibration of imu_sampler.yaml, engineering units as
they are) -> 64 Hz rows; ``ObservationEpoch`` (remote, master), ``GpsEphemeris``,
``DualAntennaHeading`` through :mod:`insgps_ros.nodes.convert`; the averaging groups start on the
absolute grid of the output rate, as in both live nodes
(:func:`~insgps_ros.nav.live.rows.first_on_output_grid`), so the rows are the live rows. Then the
forward filter and the RTS smoother, exactly as for files.

What a bag may lack, and what is done (each said in :attr:`ReplayResult.notes`):
- no master observations: single-receiver (undifferenced) processing;
- no remote observations or no ephemerides, but the receiver's own fixes
  (``/insgps/gps/remote/fix``): loosely coupled on those fixes;
- none of these, or no IMU samples: BagError naming the bag, the missing topic and the topics
  the bag has;
- no heading: processed without heading updates;
- gaps in the IMU samples (lost blocks, a recorder restarted): the run is split at each gap longer
  than the resampler bridges, each part processed on its own (the filter re-initializes from GNSS
  after the gap) and the parts' rows concatenated; counted;
- sample times that step back (the clock model jumped: a sampler that tagged its first blocks on
  the timebase's coarse first model before the PPS-disciplined one, a re-acquisition): a new part
  at the step, as the live nodes' RowBuilder does (:mod:`insgps_ros.nav.live.rows`); the earlier
  part's rows that the samples after the step cover again are superseded (the newer model is the
  timebase's better knowledge), counted (``imu_rows_superseded``), not used, so the solution stays
  in time order; counted (``imu_time_steps_back``) and said, as are blocks stamped while the clock
  was not locked (``STATUS_TIME_UNLOCKED``) with their largest time sigma; a block whose own sample
  times do not increase is not used (counted);
- a message type from another version of the messages: BagError naming the type (:mod:`.reader`);
- a bag cut short: read to its last complete message.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from insgps_ros.io.bags.errors import BagError
from insgps_ros.io.bags.reader import Bag, open_bag
from insgps_ros.io.errors import DataError
from insgps_ros.nav import earth
from insgps_ros.nav.errors import NavError
from insgps_ros.nav.filter import measurements as meas
from insgps_ros.nav.filter import output
from insgps_ros.nav.filter import process as pr
from insgps_ros.nav.filter.engine import ImuRows
from insgps_ros.nav.filter.kalman import UpdateResult, UpdateSummary
from insgps_ros.nav.filter.output import Solution
from insgps_ros.nav.filter.record import EpochRecord
from insgps_ros.nav.gnss.ephemeris import EphemerisStore
from insgps_ros.nav.gnss.types import Ephemeris, GpsEphemeris, ObservationEpoch
from insgps_ros.nav.imu.compensation import ImuCompensator, SensorCompensation
from insgps_ros.nav.live.resample import GridResampler
from insgps_ros.nav.live.rows import first_on_output_grid
from insgps_ros.params import ekf as ekf_params
from insgps_ros.params import imu_sampler, mechanization
from insgps_ros.params.gnss import GnssSettings, load_gnss_settings

FloatArray = npt.NDArray[np.float64]


def _config_file(folder: Path | None, name: str) -> Path | None:
    if folder is None:
        return None
    p = folder / name
    return p if p.exists() else None


@dataclass
class ReplayInputs:
    segments: list[ImuRows]
    gnss: pr.GnssInputs | None
    fixes: list[pr.ReceiverFix]
    headings: list[pr.HeadingObservation]
    units: str
    rate_hz: float
    counts: Counter[str] = field(default_factory=Counter)
    notes: list[str] = field(default_factory=list)


@dataclass
class ReplayResult:
    forward: Solution
    smoothed: Solution | None
    results: list[UpdateResult | UpdateSummary]
    mode: str
    inputs: ReplayInputs
    notes: list[str]
    stats: Counter[str]
    # the forward pass's epochs (posterior states: what the live ekf publishes as FilterCorrection)
    forward_epochs: list[EpochRecord] = field(default_factory=list)


def _topics() -> Any:
    from insgps_ros.nodes import topics

    return topics


def read_inputs(bag: Bag, gnss_settings: GnssSettings, mech: mechanization.MechanizationConfig,
                config_dir: Path | None, master_pos_e: FloatArray | None = None,
                progress: Callable[[int], None] | None = None) -> ReplayInputs:
    """The bag's raw topics as the inputs of the forward filter (module docstring)."""
    from insgps_ros.nodes import convert

    tp = _topics()
    have = bag.topics
    if tp.RAW_IMU not in have or bag.count(tp.RAW_IMU) == 0:
        raise BagError(f"{bag.path}: no IMU samples ({tp.RAW_IMU}, insgps_msgs/msg/RawImuBlock): nothing to "
                       f"integrate; the bag holds {sorted(have) or 'no topics'}")
    wanted = [tp.RAW_IMU, tp.REMOTE_OBS, tp.MASTER_OBS, tp.EPHEMERIS, tp.KEPLER_EPHEMERIS,
              tp.GLONASS_EPHEMERIS, tp.HEADING, tp.RECEIVER_FIX]
    bag.check_types([t for t in wanted if t in have])
    counts: Counter[str] = Counter()
    notes = list(bag.notes)
    remote: list[ObservationEpoch] = []
    master: list[ObservationEpoch] = []
    # every system's ephemerides (bags before KeplerEphemeris/GlonassEphemeris hold GPS only)
    ephemerides: dict[tuple[int, int, int, int, str], Ephemeris] = {}
    headings: list[pr.HeadingObservation] = []
    fixes: list[pr.ReceiverFix] = []
    station: FloatArray | None = None
    compensator: ImuCompensator | None = None
    resampler: GridResampler | None = None
    units = ""
    rate = math.nan
    seg_t: list[list[Any]] = [[]]
    seg_w: list[list[Any]] = [[]]
    seg_f: list[list[Any]] = [[]]
    last_index: int | None = None
    steps_back: list[float] = []        # seconds the sample times stepped back, per step
    max_unlocked_sigma_ns = 0.0
    for m in bag.messages(set(wanted)):
        msg = bag.deserialize(m)
        if m.topic == tp.RAW_IMU:
            counts["imu_blocks"] += 1
            if compensator is None:
                rate = float(msg.sample_rate_hz)
                if abs(rate - mech.design.sample_rate_hz) > 1e-6 * rate:
                    raise BagError(f"{bag.path}: {tp.RAW_IMU} at {rate:g} Hz; the mechanization config is "
                                   f"for {mech.design.sample_rate_hz:g} Hz (sample_rate_hz)")
                units = "volts" if int(msg.units) == int(msg.UNITS_VOLTS) else "engineering"
                # DESIGN.md: engineering units are used as they are (the filter estimates the residual
                # biases); volts get the channel calibration and the compensation of this unit's config
                channels = None
                comp = SensorCompensation()
                if units == "volts":
                    channels, _ = imu_sampler.load_channels(_config_file(config_dir, "imu_sampler.yaml"))
                    comp = mech.compensation
                compensator = ImuCompensator(mech.design, comp, channels, mech.tolerance_ns)
                resampler = GridResampler(mech.design.sample_period_ns)
            elif abs(float(msg.sample_rate_hz) - rate) > 1e-9:
                counts["imu_blocks_wrong_rate"] += 1
                continue
            if last_index is not None and int(msg.first_sample_index) != last_index:
                counts["imu_sample_index_jumps"] += 1
            last_index = int(msg.first_sample_index) + int(msg.num_samples)
            counts["imu_samples"] += int(msg.num_samples)
            counts["imu_lost_samples_reported"] += int(msg.lost_samples)
            if int(msg.status) & int(msg.STATUS_TIME_UNLOCKED):
                counts["imu_blocks_time_unlocked"] += 1
                max_unlocked_sigma_ns = max(max_unlocked_sigma_ns, float(msg.time_sigma_ns))
            times, samples = convert.raw_imu_samples(msg)
            assert resampler is not None
            if len(times) > 1 and np.any(np.diff(times) <= 0):
                counts["imu_blocks_times_not_increasing"] += 1     # no order to interpolate in
                counts["imu_samples_not_used"] += len(times)
                continue
            last_t = resampler.last_time_ns
            if len(times) and last_t is not None and int(times[0]) <= last_t:
                # the sample times went back: the clock model jumped (the first PPS edge after
                # coarse time, a re-acquisition). As the live nodes (nav/live/rows.py RowBuilder): a
                # new part from these samples, not across the jump
                counts["imu_time_steps_back"] += 1
                steps_back.append((last_t - int(times[0])) / 1e9 + 1.0 / rate)
                resampler = GridResampler(mech.design.sample_period_ns)
                compensator.averager.reset()
                if seg_t[-1]:
                    seg_t.append([])
                    seg_w.append([])
                    seg_f.append([])
            for grid, values in resampler.process(times, samples):
                av = compensator.averager
                if av.next_sample_ns is not None and int(grid[0]) != av.next_sample_ns:
                    counts["imu_gaps"] += 1
                    av.reset()
                    if seg_t[-1]:
                        seg_t.append([])
                        seg_w.append([])
                        seg_f.append([])
                if av.next_sample_ns is None:
                    # the averaging groups on the output grid, as the live nodes start them
                    start = first_on_output_grid(grid, mech.design.sample_period_ns * mech.design.average)
                    if start is None:
                        continue
                    grid, values = grid[start:], values[start:]
                block = compensator.process(int(grid[0]), values)
                if len(block):
                    seg_t[-1].append(block.gps_ns_end)
                    seg_w[-1].append(block.omega_ib_b)
                    seg_f[-1].append(block.f_b)
            if progress is not None:
                progress(int(times[-1]))
        elif m.topic == tp.REMOTE_OBS:
            remote.append(convert.observation_epoch_core(msg))
        elif m.topic == tp.MASTER_OBS:
            e = convert.observation_epoch_core(msg)
            if station is None and e.station_position_e_m is not None:
                station = np.asarray(e.station_position_e_m, dtype=np.float64)
            master.append(e)
        elif m.topic in (tp.EPHEMERIS, tp.KEPLER_EPHEMERIS, tp.GLONASS_EPHEMERIS):
            try:
                eph = (convert.gps_ephemeris_core(msg) if m.topic == tp.EPHEMERIS else
                       convert.kepler_ephemeris_core(msg) if m.topic == tp.KEPLER_EPHEMERIS else
                       convert.glonass_ephemeris_core(msg))
            except ValueError:
                counts["ephemerides_refused"] += 1
                continue
            ephemerides.setdefault((int(eph.system), eph.prn, eph.toe_gps_ns, eph.iode,
                                    eph.nav_message if isinstance(eph, GpsEphemeris) else ""), eph)
        elif m.topic == tp.HEADING:
            if not int(msg.flags) & int(msg.FLAG_HEADING_VALID):
                counts["headings_invalid"] += 1
                continue
            h = convert.dual_antenna_heading_core(msg)
            if not (math.isfinite(h.heading_sigma_rad) and h.heading_sigma_rad > 0):
                counts["headings_without_sigma"] += 1
                continue
            headings.append(pr.HeadingObservation(h.gps_ns, h.heading_rad, float(h.heading_sigma_rad)))
        elif m.topic == tp.RECEIVER_FIX:
            fix = _receiver_fix(msg, convert)
            if fix is not None:
                fixes.append(fix)
    dt_ns = mech.design.output_period_ns
    parts = [(np.concatenate(t), np.vstack(w), np.vstack(f)) for t, w, f in zip(seg_t, seg_w, seg_f,
                                                                               strict=True) if t]
    # After a step back, the samples after it cover again the time the part before it ends in, on
    # the newer clock model (the timebase's better knowledge: a PPS edge after coarse time, a
    # re-acquisition): the earlier part's rows from there on are superseded, counted, not used
    # (kept, the solution would go back in time and hold two states for one time)
    kept = []
    for k, (t, w, f) in enumerate(parts):
        later = min((int(p[0][0]) - dt_ns for p in parts[k + 1:]), default=None)
        if later is not None:
            keep = t <= later
            counts["imu_rows_superseded"] += int(len(t) - np.count_nonzero(keep))
            t, w, f = t[keep], w[keep], f[keep]
        if len(t) >= 64:
            kept.append(ImuRows(t, w, f, dt_ns))
        elif len(t):
            counts["imu_segments_too_short"] += 1
    segments = sorted(kept, key=lambda r: r.start_ns)
    if not segments:
        raise BagError(f"{bag.path}: {tp.RAW_IMU} holds too few samples for one second of rows")
    if counts["imu_blocks_time_unlocked"]:
        notes.append(f"{counts['imu_blocks_time_unlocked']} IMU block(s) stamped while the timebase was not "
                     f"locked to PPS (STATUS_TIME_UNLOCKED; time sigma up to "
                     + (f"{max_unlocked_sigma_ns / 1e6:.1f} ms)" if max_unlocked_sigma_ns >= 1e6 else
                        f"{max_unlocked_sigma_ns / 1e3:.1f} us)"))
    if steps_back:
        notes.append(f"the IMU sample times stepped back {len(steps_back)} time(s) (by up to "
                     f"{max(steps_back):.3f} s: the clock model jumped): a new part at each; "
                     f"{counts['imu_rows_superseded'] * dt_ns / 1e9:.2f} s of rows before a step, covered "
                     f"again by the samples after it, not used")
    if counts["imu_gaps"] or steps_back:
        notes.append(f"{counts['imu_gaps']} gap(s) and {len(steps_back)} step(s) back in the IMU samples: "
                     f"processed as {len(segments)} parts, each initialized from GNSS")
    if counts["imu_blocks_times_not_increasing"]:
        notes.append(f"{counts['imu_blocks_times_not_increasing']} IMU block(s) whose own sample times do "
                     f"not increase: not used ({counts['imu_samples_not_used']} samples)")
    remote.sort(key=lambda e: e.gps_ns)
    master.sort(key=lambda e: e.gps_ns)
    headings.sort(key=lambda h: h.gps_ns)
    counts.update({"remote_epochs": len(remote), "master_epochs": len(master),
                   "ephemerides": len(ephemerides), "headings": len(headings), "receiver_fixes": len(fixes)})
    gnss: pr.GnssInputs | None = None
    missing = [t for t, v in ((tp.REMOTE_OBS, remote), (tp.EPHEMERIS, ephemerides)) if not v]
    if not missing:
        store = EphemerisStore(gnss_settings.ephemeris, list(ephemerides.values()))
        if len(store) == 0:
            missing = [tp.EPHEMERIS]
    if missing:
        if fixes:
            notes.append(f"no {' and no '.join(missing)} in the bag: loosely coupled on the receiver's own "
                         f"fixes ({tp.RECEIVER_FIX}, {len(fixes)})")
            fixes.sort(key=lambda x: x.gps_ns)
        else:
            raise BagError(f"{bag.path}: no {' and no '.join(missing)} and no receiver fixes "
                           f"({tp.RECEIVER_FIX}): nothing to aid the INS with; the bag holds {sorted(have)}")
    else:
        s = gnss_settings.solver
        mpos = master_pos_e if master_pos_e is not None else station
        mas: list[ObservationEpoch] | None = master or None
        if mas is not None and mpos is None:
            raise BagError(f"{bag.path}: {tp.MASTER_OBS} carries no station position; give --master-position")
        if mas is None:
            notes.append(f"no master observations ({tp.MASTER_OBS}): single-receiver processing")
        ud = meas.UndifferencedSettings(s.signal, s.elevation_mask_rad, s.atmosphere, s.tropo_mapping,
                                        s.klobuchar_default, s.apply_ionosphere, s.apply_troposphere)
        gnss = pr.GnssInputs(store, s, gnss_settings.dd, ud, remote, mas,
                             None if mas is None else np.asarray(mpos, dtype=np.float64))
        fixes = []
    if tp.HEADING not in have:
        notes.append(f"no dual-antenna heading ({tp.HEADING})")
    return ReplayInputs(segments, gnss, fixes, headings, units, rate, counts, notes)


def _receiver_fix(msg: Any, convert: Any) -> pr.ReceiverFix | None:
    """A receiver NavSatFix (REP-145: ENU covariance, m^2) as a loosely coupled position fix."""
    if int(msg.status.status) < 0 or int(msg.position_covariance_type) == 0:
        return None
    lat, lon = math.radians(msg.latitude), math.radians(msg.longitude)
    if not (math.isfinite(lat) and math.isfinite(lon) and math.isfinite(msg.altitude)):
        return None
    pos = earth.geodetic_to_ecef(lat, lon, float(msg.altitude))
    r = earth.dcm_e_l(lat, lon)
    cov = r @ np.asarray(msg.position_covariance, dtype=np.float64).reshape(3, 3) @ r.T
    gps_ns = convert.gps_ns_of(msg.header.stamp, convert.leap_seconds(0))
    gps_ns = convert.gps_ns_of(msg.header.stamp, convert.leap_seconds(gps_ns))
    return pr.ReceiverFix(gps_ns, pos, cov)


def options_from_config(config_dir: Path | None, lever_arm_b_m: FloatArray | None = None
                        ) -> tuple[pr.ProcessOptions, mechanization.MechanizationConfig, GnssSettings]:
    """The ProcessOptions ``insgps process`` builds from its parameter files."""
    ekf_file = _config_file(config_dir, "ekf.yaml")
    ekf = ekf_params.load_ekf_settings(ekf_file)
    fcfg = ekf.filter
    if lever_arm_b_m is not None:
        fcfg = dataclasses.replace(fcfg, lever_arm_b_m=lever_arm_b_m)
    mech = mechanization.load_mechanization(_config_file(config_dir, "mechanization.yaml"))
    options = pr.ProcessOptions(filter=fcfg, alignment=ekf_params.load_alignment(ekf_file),
                                strapdown=mech.strapdown, levelling_max_s=ekf.levelling_max_s,
                                moving_tilt_sigma_rad=ekf.moving_tilt_sigma_rad, use_gsf=ekf.gsf_enabled,
                                second_pass=ekf.second_pass, smooth=ekf.smoother)
    return options, mech, load_gnss_settings(_config_file(config_dir, "gnss.yaml"))


def _concat(parts: list[Solution]) -> Solution:
    return output.concatenate(parts)


def replay(bag_path: Path, config_dir: Path | None = None, lever_arm_b_m: FloatArray | None = None,
           master_pos_e: FloatArray | None = None,
           progress: Callable[[int], None] | None = None) -> ReplayResult:
    """Read the bag, run forward filter + smoother per contiguous IMU part (module docstring)."""
    options, mech, gnss_settings = options_from_config(config_dir, lever_arm_b_m)
    bag = open_bag(bag_path)
    inputs = read_inputs(bag, gnss_settings, mech, config_dir, master_pos_e, progress)
    forward: list[Solution] = []
    smoothed: list[Solution] = []
    results: list[UpdateResult | UpdateSummary] = []
    epochs: list[EpochRecord] = []
    stats: Counter[str] = Counter()
    notes = list(inputs.notes)
    mode = ""
    for k, rows in enumerate(inputs.segments):
        opt = dataclasses.replace(options, start_ns=rows.start_ns, end_ns=rows.end_ns) \
            if len(inputs.segments) > 1 else options
        try:
            res = pr.process(rows, opt, inputs.gnss, inputs.fixes or None, inputs.headings)
        except NavError as err:
            if len(inputs.segments) == 1:
                raise
            notes.append(f"IMU part {k + 1} of {len(inputs.segments)} "
                         f"({(rows.end_ns - rows.start_ns) / 1e9:.1f} s) not processed: {err}")
            stats["parts_not_processed"] += 1
            continue
        mode = res.mode
        forward.append(res.forward)
        if res.smoothed is not None:
            smoothed.append(res.smoothed)
        results += res.final.results
        epochs += res.first.record.epochs
        stats.update(res.stats)
    if not forward:
        raise DataError(f"{bag_path}: no part of the bag could be processed ({'; '.join(notes)})")
    return ReplayResult(_concat(forward), _concat(smoothed) if smoothed else None, results, mode, inputs,
                        notes, stats, epochs)


# sensor_msgs/NavSatStatus: GBAS_FIX (DD with a base station), FIX, NO_FIX (coasting on the INS)
FIX_STATUS = {"ins-dgps": 2, "ins-spp": 0, "ins-gnss": 0, "ins-free": -1, "ins-align": 0}


def write_output_bag(path: Path, solutions: dict[str, Solution], storage: str = "mcap",
                     frame_id: str = "imu") -> dict[str, int]:
    """The solutions as ``sensor_msgs/NavSatFix`` on the given topics (REP-145: ENU covariance in m^2,
    diagonal from the sigmas, DIAGONAL_KNOWN; stamp and log time = time of validity, UTC).

    Built with the rosbags typestore, not rclpy: 10 us a message against 260 us for an rclpy
    message through nodes/convert (measured), which would double the replay of a long bag."""
    from insgps_ros.io.bags import BagRecorder, RecorderSettings
    from insgps_ros.io.bags.typestore import typestore
    from insgps_ros.nav.gpstime import leap_seconds_at, to_unix_ns

    store = typestore()
    t = store.types
    nav_sat_fix, header = t["sensor_msgs/msg/NavSatFix"], t["std_msgs/msg/Header"]
    stamp = t["builtin_interfaces/msg/Time"]
    status_t = t["sensor_msgs/msg/NavSatStatus"]
    deg = 180.0 / math.pi
    counts: dict[str, int] = {}
    with BagRecorder(path, RecorderSettings(storage=storage)) as rec:
        for topic, sol in solutions.items():
            if not len(sol):
                continue
            day = dt.datetime.fromtimestamp(to_unix_ns(int(sol.gps_ns[0])) // 10**9, tz=dt.UTC).date()
            leap = leap_seconds_at(day)
            var = np.where(np.isfinite(sol.sd_enu_m), sol.sd_enu_m, 0.0) ** 2
            for i in range(len(sol)):
                unix = to_unix_ns(int(sol.gps_ns[i]), leap)
                cov = np.zeros(9)
                cov[[0, 4, 8]] = var[i]
                msg = nav_sat_fix(
                    header=header(stamp=stamp(sec=unix // 10**9, nanosec=unix % 10**9), frame_id=frame_id),
                    status=status_t(status=FIX_STATUS.get(str(sol.mode[i]), 0), service=1),
                    latitude=float(sol.lat_rad[i]) * deg, longitude=float(sol.lon_rad[i]) * deg,
                    altitude=float(sol.height_m[i]), position_covariance=cov, position_covariance_type=2)
                data = store.serialize_cdr(msg, "sensor_msgs/msg/NavSatFix")
                rec.write(topic, "sensor_msgs/msg/NavSatFix", data, unix)
            counts[topic] = len(sol)
    return counts
