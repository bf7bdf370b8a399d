"""Core types <-> ROS messages: the one place where fields are copied across the boundary.

Field by field, no arithmetic beyond units the messages name (DESIGN.md: no navigation math in the
nodes). Times: every ``header.stamp`` is the time of validity in GPS time converted to ROS time
(UTC, ``leap_seconds`` from config or the receiver). Missing observables are ``nan`` in the core and
"flag not set" in the messages.
"""

from __future__ import annotations

import array
import datetime as dt
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from insgps_msgs.msg import (
    ClockModel,
    DualAntennaHeading,
    FilterCorrection,
    GlonassEphemeris,
    GpsEphemeris,
    InsState,
    KeplerEphemeris,
    ObservationEpoch,
    RawImuBlock,
)
from insgps_msgs.msg import SatelliteObservation as SatMsg
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Imu, NavSatFix, NavSatStatus, TimeReference

from insgps_ros.io.daq.tagger import TaggedBlock
from insgps_ros.io.receivers.types import FixType, ReceiverFix
from insgps_ros.nav import earth
from insgps_ros.nav.gnss import types as gt
from insgps_ros.nav.gpstime import NS_PER_S, from_unix_ns, leap_seconds_at, to_unix_ns
from insgps_ros.nav.live.filter import EpochResult
from insgps_ros.nav.live.outputs import NavOutput
from insgps_ros.nav.live.realtime import Correction, InsOutput
from insgps_ros.nav.timing.discipline import ClockEstimate
from insgps_ros.nav.timing.timebase import ClockStatus


def _f64_sequence(values: Any) -> array.array[float]:
    """A float64[] message field from an array: array.array built from the bytes in one copy (rosidl
    builds it element by element from a numpy array: ~10 us for 289 values)."""
    return array.array("d", np.ascontiguousarray(values, dtype=np.float64).tobytes())


def _i64_sequence(values: Any) -> array.array[int]:
    return array.array("q", np.ascontiguousarray(values, dtype=np.int64).tobytes())


# ------------------------------------------------------------------ time
def leap_seconds(gps_ns: int) -> int:
    """GPS - UTC at a GPS time, from the leap-second table of :mod:`insgps_ros.nav.gpstime`."""
    day = dt.datetime.fromtimestamp(to_unix_ns(int(gps_ns)) // NS_PER_S, tz=dt.UTC).date()
    return leap_seconds_at(day)


def unix_of(gps_ns: int) -> int:
    """GPS ns -> Unix (UTC) ns with the table's leap seconds (latency measurements against the host clock)."""
    return to_unix_ns(int(gps_ns), leap_seconds(gps_ns))


def stamp(gps_ns: int, leap_seconds: int) -> Time:
    """GPS ns -> ROS time (UTC)."""
    sec, nsec = divmod(to_unix_ns(int(gps_ns), leap_seconds), NS_PER_S)
    return Time(sec=int(sec), nanosec=int(nsec))


def stamp_from_unix_ns(unix_ns: int) -> Time:
    sec, nsec = divmod(int(unix_ns), NS_PER_S)
    return Time(sec=int(sec), nanosec=int(nsec))


def gps_ns_of(time: Any, leap_seconds: int) -> int:
    """ROS time (UTC) -> GPS ns."""
    return from_unix_ns(int(time.sec) * NS_PER_S + int(time.nanosec), leap_seconds)


# ------------------------------------------------------------------ clock
def clock_model(estimate: ClockEstimate, status: ClockStatus, counts: Mapping[str, int],
                leap_seconds: int, frame_id: str = "gps_time") -> ClockModel:
    msg = ClockModel()
    msg.header.stamp = stamp(estimate.gps_ns(estimate.reference_local_ns), leap_seconds)
    msg.header.frame_id = frame_id
    msg.status = int(status)
    msg.reference_local_ns = int(estimate.reference_local_ns)
    msg.offset_ns = int(estimate.offset_ns + round(estimate.offset_residual_ns))
    msg.drift_ppb = float(estimate.drift_ppb)
    msg.offset_sigma_ns = estimate.offset_sigma_ns
    msg.drift_sigma_ppb = estimate.drift_sigma_ppb
    msg.offset_drift_covariance_ns_ppb = float(estimate.covariance[0, 1])
    msg.white_frequency_noise_ns2_per_s = float(estimate.q_wf)
    msg.frequency_random_walk_ppb2_per_s = float(estimate.q_rwf)
    msg.leap_seconds = int(leap_seconds)
    msg.pps_count = int(counts.get("pps_accepted", 0))
    msg.pps_missed = int(counts.get("pps_missed", 0))
    return msg


def clock_estimate(msg: Any) -> ClockEstimate:
    cov = np.array([[msg.offset_sigma_ns**2, msg.offset_drift_covariance_ns_ppb],
                    [msg.offset_drift_covariance_ns_ppb, msg.drift_sigma_ppb**2]])
    return ClockEstimate(int(msg.reference_local_ns), int(msg.offset_ns), 0.0, float(msg.drift_ppb), cov,
                         float(msg.white_frequency_noise_ns2_per_s),
                         float(msg.frequency_random_walk_ppb2_per_s))


def time_reference(edge_gps_ns: int, edge_system_unix_ns: int, leap_seconds: int, source: str
                   ) -> TimeReference:
    """sensor_msgs/TimeReference of one PPS edge: header.stamp = the host's system clock at the edge,
    time_ref = the edge's GPS time (as UTC) — the pair a user compares the host clock with."""
    msg = TimeReference()
    msg.header.stamp = stamp_from_unix_ns(edge_system_unix_ns)
    msg.header.frame_id = "pps"
    msg.time_ref = stamp(edge_gps_ns, leap_seconds)
    msg.source = source
    return msg


# ------------------------------------------------------------------ IMU samples
def raw_imu_block(block: TaggedBlock, rate_hz: float, leap_seconds: int, frame_id: str = "imu",
                  units: int = RawImuBlock.UNITS_VOLTS) -> RawImuBlock:
    msg = RawImuBlock()
    msg.header.stamp = stamp(block.first_gps_ns, leap_seconds)
    msg.header.frame_id = frame_id
    msg.sequence = int(block.sequence)
    msg.first_sample_index = int(block.first_sample_index)
    msg.first_sample_gps_time_ns = int(block.first_gps_ns)
    msg.sample_rate_hz = float(rate_hz)
    msg.units = units
    msg.status = int(block.status)
    msg.num_samples = block.num_samples
    msg.lost_samples = int(block.lost_samples)
    msg.time_sigma_ns = float(block.time_sigma_ns)
    msg.samples = _f64_sequence(block.samples)
    if block.sample_gps_ns is not None:
        msg.sample_gps_time_ns = _i64_sequence(block.sample_gps_ns)
    return msg


def raw_imu_samples(msg: Any) -> tuple[np.ndarray, np.ndarray]:
    """(gps_ns per sample, samples (n, 7)) of a RawImuBlock, without copying the samples."""
    n = int(msg.num_samples)
    samples = np.frombuffer(msg.samples, dtype=np.float64).reshape(n, RawImuBlock.NUM_CHANNELS) \
        if n else np.empty((0, RawImuBlock.NUM_CHANNELS))
    if len(msg.sample_gps_time_ns):
        times = np.frombuffer(msg.sample_gps_time_ns, dtype=np.int64)
    else:
        period = NS_PER_S / msg.sample_rate_hz
        times = msg.first_sample_gps_time_ns + np.rint(np.arange(n) * period).astype(np.int64)
    return times, samples


def raw_imu_is_volts(msg: Any) -> bool:
    """True for raw DAQ volts, False for engineering units; ValueError for another ``units``."""
    units = int(msg.units)
    if units == RawImuBlock.UNITS_VOLTS:
        return True
    if units == RawImuBlock.UNITS_ENGINEERING:
        return False
    raise ValueError(
        f"RawImuBlock {msg.sequence}: units {units} is neither UNITS_VOLTS ({RawImuBlock.UNITS_VOLTS}) "
        f"nor UNITS_ENGINEERING ({RawImuBlock.UNITS_ENGINEERING})"
    )


# ------------------------------------------------------------------ GNSS
_FLAG_P = SatMsg.FLAG_PSEUDORANGE_VALID
_FLAG_L = SatMsg.FLAG_CARRIER_VALID
_FLAG_D = SatMsg.FLAG_DOPPLER_VALID


def _finite(value: float) -> bool:
    return value is not None and math.isfinite(value)


def _zero_nan(value: float) -> float:
    return float(value) if _finite(value) else 0.0


def observation_epoch(epoch: gt.ObservationEpoch, leap_seconds: int) -> ObservationEpoch:
    msg = ObservationEpoch()
    msg.header.stamp = stamp(epoch.gps_ns, leap_seconds)
    msg.header.frame_id = epoch.receiver_id
    msg.role = int(epoch.role)
    msg.receiver_id = epoch.receiver_id
    msg.gps_time_ns = int(epoch.gps_ns)
    msg.receiver_clock_bias_s = _zero_nan(epoch.receiver_clock_bias_s)
    msg.clock_bias_applied = bool(epoch.clock_bias_applied)
    msg.epoch_flag = int(epoch.epoch_flag)
    if epoch.station_position_e_m is not None:
        x, y, z = (float(v) for v in epoch.station_position_e_m)
        msg.station_position_e_m.x, msg.station_position_e_m.y, msg.station_position_e_m.z = x, y, z
    out = []
    for o in epoch.observations:
        s = SatMsg()
        s.system, s.prn, s.signal = int(o.system), int(o.prn), o.signal
        s.frequency_hz = _zero_nan(o.frequency_hz)
        s.pseudorange_m = _zero_nan(o.pseudorange_m)
        s.carrier_phase_cycles = _zero_nan(o.carrier_phase_cycles)
        s.doppler_hz = _zero_nan(o.doppler_hz)
        s.cn0_dbhz = _zero_nan(o.cn0_dbhz)
        s.lock_time_s = _zero_nan(o.lock_time_s)
        s.pseudorange_sigma_m = _zero_nan(o.pseudorange_sigma_m)
        s.carrier_phase_sigma_cycles = _zero_nan(o.carrier_phase_sigma_cycles)
        s.doppler_sigma_hz = _zero_nan(o.doppler_sigma_hz)
        s.flags = ((_FLAG_P if _finite(o.pseudorange_m) else 0)
                   | (_FLAG_L if _finite(o.carrier_phase_cycles) else 0)
                   | (_FLAG_D if _finite(o.doppler_hz) else 0)
                   | (SatMsg.FLAG_HALF_CYCLE_RESOLVED if o.half_cycle_resolved else 0)
                   | (SatMsg.FLAG_CYCLE_SLIP if o.cycle_slip else 0))
        out.append(s)
    msg.observations = out
    return msg


def _nan_zero(value: float) -> float:
    return float(value) if value != 0.0 else math.nan


def observation_epoch_core(msg: Any) -> gt.ObservationEpoch:
    obs = []
    for s in msg.observations:
        flags = int(s.flags)
        obs.append(gt.SignalObservation(
            system=gt.GnssSystem(int(s.system)), prn=int(s.prn), signal=str(s.signal),
            pseudorange_m=float(s.pseudorange_m) if flags & _FLAG_P else math.nan,
            carrier_phase_cycles=float(s.carrier_phase_cycles) if flags & _FLAG_L else math.nan,
            doppler_hz=float(s.doppler_hz) if flags & _FLAG_D else math.nan,
            cn0_dbhz=_nan_zero(s.cn0_dbhz), lock_time_s=float(s.lock_time_s),
            frequency_hz=_nan_zero(s.frequency_hz), cycle_slip=bool(flags & SatMsg.FLAG_CYCLE_SLIP),
            half_cycle_resolved=bool(flags & SatMsg.FLAG_HALF_CYCLE_RESOLVED),
            pseudorange_sigma_m=_nan_zero(s.pseudorange_sigma_m),
            carrier_phase_sigma_cycles=_nan_zero(s.carrier_phase_sigma_cycles),
            doppler_sigma_hz=_nan_zero(s.doppler_sigma_hz)))
    p = msg.station_position_e_m
    station = np.array([p.x, p.y, p.z]) if (p.x, p.y, p.z) != (0.0, 0.0, 0.0) else None
    return gt.ObservationEpoch(
        gps_ns=int(msg.gps_time_ns), observations=obs, receiver_id=str(msg.receiver_id),
        role=gt.ReceiverRole(int(msg.role)), epoch_flag=int(msg.epoch_flag),
        receiver_clock_bias_s=float(msg.receiver_clock_bias_s),
        clock_bias_applied=bool(msg.clock_bias_applied),
        station_position_e_m=station)


_EPH_FIELDS = ("prn", "week", "toe_s", "toc_s", "sqrt_a_sqrtm", "eccentricity", "i0_rad", "omega0_rad",
               "omega_rad", "m0_rad", "delta_n_radps", "idot_radps", "omega_dot_radps", "cuc_rad",
               "cus_rad", "crc_m", "crs_m", "cic_rad", "cis_rad", "af0_s", "af1_sps", "af2_sps2", "tgd_s",
               "iode", "iodc", "health", "ura_m", "fit_interval_h")


def gps_ephemeris(eph: gt.GpsEphemeris, received_gps_ns: int, leap_seconds: int) -> GpsEphemeris:
    msg = GpsEphemeris()
    msg.header.stamp = stamp(received_gps_ns, leap_seconds)
    for name in _EPH_FIELDS:
        value = getattr(eph, name)
        setattr(msg, name, type(getattr(msg, name))(value))
    msg.transmission_time_s = float(eph.transmission_tow_s)
    return msg


def gps_ephemeris_core(msg: Any) -> gt.GpsEphemeris:
    values = {name: getattr(msg, name) for name in _EPH_FIELDS}
    return gt.GpsEphemeris(**values, transmission_tow_s=float(msg.transmission_time_s))


_KEPLER_SYSTEMS = (gt.GnssSystem.GALILEO, gt.GnssSystem.BEIDOU)
_GLONASS_FIELDS = ("prn", "frequency_channel", "toe_gps_ns", "minus_tau_n_s", "gamma_n", "health", "age_days",
                   "transmission_gps_ns", "ura_m", "fit_interval_h")
_GLONASS_VECTORS = ("pos_e_m", "vel_e_mps", "acc_e_mps2")


def ephemeris_message(eph: gt.Ephemeris, received_gps_ns: int, leap_seconds: int) -> Any:
    """The message of any ephemeris: GpsEphemeris (GPS LNAV), KeplerEphemeris (Galileo I/NAV and
    F/NAV, BeiDou), GlonassEphemeris. ValueError for a system without a message (QZSS, SBAS)."""
    if isinstance(eph, gt.GlonassEphemeris):
        return glonass_ephemeris(eph, received_gps_ns, leap_seconds)
    if eph.system is gt.GnssSystem.GPS:
        return gps_ephemeris(eph, received_gps_ns, leap_seconds)
    return kepler_ephemeris(eph, received_gps_ns, leap_seconds)


def kepler_ephemeris(eph: gt.GpsEphemeris, received_gps_ns: int, leap_seconds: int) -> KeplerEphemeris:
    if eph.system not in _KEPLER_SYSTEMS:
        raise ValueError(f"{eph.sat_id}: no KeplerEphemeris for {eph.system.name} (Galileo and BeiDou travel "
                         "as KeplerEphemeris, GPS as GpsEphemeris)")
    msg = KeplerEphemeris()
    msg.header.stamp = stamp(received_gps_ns, leap_seconds)
    msg.system = int(eph.system)
    msg.nav_message = eph.nav_message
    for name in _EPH_FIELDS:
        setattr(msg, name, type(getattr(msg, name))(getattr(eph, name)))
    msg.transmission_time_s = float(eph.transmission_tow_s)
    return msg


def kepler_ephemeris_core(msg: Any) -> gt.GpsEphemeris:
    system = gt.GnssSystem(int(msg.system))
    if system not in _KEPLER_SYSTEMS:
        raise ValueError(f"KeplerEphemeris with system {int(msg.system)} ({system.name}): only Galileo and "
                         "BeiDou travel as KeplerEphemeris")
    values = {name: getattr(msg, name) for name in _EPH_FIELDS}
    return gt.GpsEphemeris(**values, transmission_tow_s=float(msg.transmission_time_s), system=system,
                           nav_message=str(msg.nav_message))


def glonass_ephemeris(eph: gt.GlonassEphemeris, received_gps_ns: int, leap_seconds: int) -> GlonassEphemeris:
    msg = GlonassEphemeris()
    msg.header.stamp = stamp(received_gps_ns, leap_seconds)
    for name in _GLONASS_FIELDS:
        setattr(msg, name, type(getattr(msg, name))(getattr(eph, name)))
    for name in _GLONASS_VECTORS:
        setattr(msg, name, np.asarray(getattr(eph, name), dtype=np.float64))
    return msg


def glonass_ephemeris_core(msg: Any) -> gt.GlonassEphemeris:
    values: dict[str, Any] = {name: getattr(msg, name) for name in _GLONASS_FIELDS}
    for name in ("prn", "frequency_channel", "toe_gps_ns", "health", "age_days", "transmission_gps_ns"):
        values[name] = int(values[name])
    for name in ("minus_tau_n_s", "gamma_n", "ura_m", "fit_interval_h"):
        values[name] = float(values[name])
    for name in _GLONASS_VECTORS:
        x, y, z = (float(v) for v in getattr(msg, name))
        values[name] = (x, y, z)
    return gt.GlonassEphemeris(**values)


def dual_antenna_heading(h: gt.AntennaHeading, leap_seconds: int) -> DualAntennaHeading:
    msg = DualAntennaHeading()
    msg.header.stamp = stamp(h.gps_ns, leap_seconds)
    msg.header.frame_id = h.receiver_id
    msg.receiver_id = h.receiver_id
    msg.gps_time_ns = int(h.gps_ns)
    msg.heading_rad = float(h.heading_rad)
    msg.pitch_rad = _zero_nan(h.pitch_rad)
    msg.heading_sigma_rad = _zero_nan(h.heading_sigma_rad)
    msg.pitch_sigma_rad = _zero_nan(h.pitch_sigma_rad)
    msg.baseline_length_m = _zero_nan(h.baseline_length_m)
    e, n, u = (_zero_nan(v) for v in h.baseline_enu_m)
    msg.baseline_enu_m.x, msg.baseline_enu_m.y, msg.baseline_enu_m.z = e, n, u
    msg.flags = ((DualAntennaHeading.FLAG_HEADING_VALID if _finite(h.heading_rad) else 0)
                 | (DualAntennaHeading.FLAG_PITCH_VALID if _finite(h.pitch_rad) else 0)
                 | (DualAntennaHeading.FLAG_CARRIER_FIXED if h.carrier_fixed else 0))
    return msg


def dual_antenna_heading_core(msg: Any) -> gt.AntennaHeading:
    flags = int(msg.flags)
    return gt.AntennaHeading(
        gps_ns=int(msg.gps_time_ns), heading_rad=float(msg.heading_rad),
        pitch_rad=float(msg.pitch_rad) if flags & DualAntennaHeading.FLAG_PITCH_VALID else math.nan,
        heading_sigma_rad=_nan_zero(msg.heading_sigma_rad), pitch_sigma_rad=_nan_zero(msg.pitch_sigma_rad),
        baseline_length_m=_nan_zero(msg.baseline_length_m),
        baseline_enu_m=(msg.baseline_enu_m.x, msg.baseline_enu_m.y, msg.baseline_enu_m.z),
        carrier_fixed=bool(flags & DualAntennaHeading.FLAG_CARRIER_FIXED), receiver_id=str(msg.receiver_id))


# A base-station correction (DGNSS, RTK) is ground-based augmentation.
_FIX_STATUS = {FixType.NO_FIX: NavSatStatus.STATUS_NO_FIX, FixType.TIME_ONLY: NavSatStatus.STATUS_NO_FIX,
               FixType.DEAD_RECKONING: NavSatStatus.STATUS_NO_FIX,
               FixType.DGNSS: NavSatStatus.STATUS_GBAS_FIX, FixType.RTK_FLOAT: NavSatStatus.STATUS_GBAS_FIX,
               FixType.RTK_FIXED: NavSatStatus.STATUS_GBAS_FIX}


def receiver_nav_sat_fix(fix: ReceiverFix, leap_seconds: int, frame_id: str) -> NavSatFix:
    """The receiver's own solution as NavSatFix (REP-145: ENU covariance in m², diagonal when only the
    receiver's horizontal/vertical sigmas are known, UNKNOWN when none are)."""
    msg = NavSatFix()
    msg.header.stamp = stamp(fix.gps_ns, leap_seconds)
    msg.header.frame_id = frame_id
    msg.status.status = _FIX_STATUS.get(fix.fix_type, NavSatStatus.STATUS_FIX)
    msg.status.service = NavSatStatus.SERVICE_GPS
    msg.latitude = math.degrees(fix.lat_rad)
    msg.longitude = math.degrees(fix.lon_rad)
    msg.altitude = _zero_nan(fix.height_m) if _finite(fix.height_m) else math.nan
    h, v = fix.horizontal_sigma_m, fix.vertical_sigma_m
    if _finite(h) and _finite(v):
        # Receivers report the horizontal accuracy as one number: split it evenly over E and N.
        var_e = var_n = h * h / 2.0
        msg.position_covariance = [var_e, 0.0, 0.0, 0.0, var_n, 0.0, 0.0, 0.0, v * v]
        msg.position_covariance_type = NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN
    else:
        msg.position_covariance_type = NavSatFix.COVARIANCE_TYPE_UNKNOWN
    return msg


def nav_sat_fix(lat_rad: float, lon_rad: float, height_m: float, cov_enu_m2: np.ndarray, gps_ns: int,
                leap_seconds: int, frame_id: str, status: int) -> NavSatFix:
    """A NavSatFix from a filter position with its full ENU covariance (m²)."""
    msg = NavSatFix()
    msg.header.stamp = stamp(gps_ns, leap_seconds)
    msg.header.frame_id = frame_id
    msg.status.status = status
    msg.status.service = NavSatStatus.SERVICE_GPS
    msg.latitude, msg.longitude, msg.altitude = math.degrees(lat_rad), math.degrees(lon_rad), float(height_m)
    msg.position_covariance = [float(v) for v in np.asarray(cov_enu_m2, dtype=np.float64).reshape(9)]
    msg.position_covariance_type = NavSatFix.COVARIANCE_TYPE_KNOWN
    return msg


def enu_covariance(cov_e: np.ndarray, lat_rad: float, lon_rad: float) -> np.ndarray:
    """An e-frame (ECEF) 3x3 covariance expressed in local ENU axes."""
    r = earth.dcm_e_l(lat_rad, lon_rad)
    out: np.ndarray = r.T @ np.asarray(cov_e, dtype=np.float64) @ r
    return out


# ------------------------------------------------------------------ navigation outputs
def _xyz(target: Any, v: Any) -> None:
    target.x, target.y, target.z = (float(x) for x in v)


def _quat_msg(target: Any, q_wxyz: Any) -> None:
    target.w, target.x, target.y, target.z = (float(x) for x in q_wxyz)


def _quat_core(q: Any) -> np.ndarray:
    return np.array([q.w, q.x, q.y, q.z])


_INS_MODES = {0: "aligning", 1: "free_inertial", 2: "aided"}


def _set_stamp(target: Any, gps_ns: int, leap_seconds: int) -> None:
    """``stamp`` into an existing builtin_interfaces/Time (the reused 64 Hz messages)."""
    sec, nsec = divmod(to_unix_ns(int(gps_ns), leap_seconds), NS_PER_S)
    target.sec, target.nanosec = int(sec), int(nsec)


def _xyz_array(target: Any, v: np.ndarray) -> None:
    x, y, z = np.asarray(v, dtype=np.float64).tolist()
    target.x, target.y, target.z = x, y, z


def _flat(m: np.ndarray, n: int) -> np.ndarray:
    """A float64 array of ``n`` values for a fixed-size message array (the setter copies it)."""
    return np.asarray(m, dtype=np.float64).reshape(n)


# The 64 Hz outputs (InsState, Imu, Odometry) fill a message given by the caller, so a node can
# reuse one object per topic (publish() serializes at once); every field is written on each call.
# Array fields take float64 arrays (no Python float lists: rosidl copies an array in one call).

def ins_state(out: InsOutput, nav: NavOutput, leap: int, frame_id: str = "earth",
              msg: InsState | None = None) -> InsState:
    msg = InsState() if msg is None else msg
    _set_stamp(msg.header.stamp, out.gps_ns, leap)
    msg.header.frame_id = frame_id
    msg.gps_time_ns = int(out.gps_ns)
    msg.mode = int(out.mode)
    _xyz_array(msg.position_e_m, out.pos_e)
    _xyz_array(msg.vel_e_mps, out.vel_e)
    q = msg.quat_e_b
    q.w, q.x, q.y, q.z = np.asarray(out.q_e_b, dtype=np.float64).tolist()
    msg.lat_rad, msg.lon_rad, msg.height_m = nav.lat_rad, nav.lon_rad, nav.height_m
    msg.roll_rad, msg.pitch_rad, msg.heading_rad = nav.roll_rad, nav.pitch_rad, nav.heading_rad
    _xyz_array(msg.gyro_drift_radps, out.gyro_drift_b)
    _xyz_array(msg.accel_bias_mps2, out.accel_bias_b)
    msg.state_dim = int(out.covariance.shape[0])
    msg.covariance = _f64_sequence(out.covariance)
    return msg


def ins_state_core(msg: Any) -> tuple[int, int, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                     np.ndarray]:
    """(gps_ns, mode, pos_e, vel_e, q_e_b, covariance, gyro_drift_b, accel_bias_b) of an InsState."""
    n = int(msg.state_dim)
    cov = np.frombuffer(msg.covariance, dtype=np.float64).reshape(n, n).copy() if n else np.zeros((0, 0))
    p, v = msg.position_e_m, msg.vel_e_mps
    g, a = msg.gyro_drift_radps, msg.accel_bias_mps2
    return (int(msg.gps_time_ns), int(msg.mode), np.array([p.x, p.y, p.z]), np.array([v.x, v.y, v.z]),
            _quat_core(msg.quat_e_b), cov, np.array([g.x, g.y, g.z]), np.array([a.x, a.y, a.z]))


def imu(out: InsOutput, nav: NavOutput, leap: int, frame_id: str, msg: Imu | None = None) -> Imu:
    """sensor_msgs/Imu: orientation of the ROS body in ENU, rates and specific force in ROS body axes."""
    msg = Imu() if msg is None else msg
    _set_stamp(msg.header.stamp, out.gps_ns, leap)
    msg.header.frame_id = frame_id
    o = msg.orientation
    o.x, o.y, o.z, o.w = nav.quat_enu_ros_xyzw.tolist()
    msg.orientation_covariance = _flat(nav.att_cov_enu_rad2, 9)
    _xyz_array(msg.angular_velocity, nav.omega_ros_b)
    msg.angular_velocity_covariance = _flat(nav.omega_cov_ros_b, 9)
    _xyz_array(msg.linear_acceleration, nav.f_ros_b)
    msg.linear_acceleration_covariance = _flat(nav.f_cov_ros_b, 9)
    return msg


def odometry(out: InsOutput, nav: NavOutput, enu_m: np.ndarray, leap: int, frame_id: str,
             child_frame_id: str, msg: Odometry | None = None) -> Odometry:
    """nav_msgs/Odometry: pose in the local ENU frame ``frame_id``, twist in the ROS body frame."""
    msg = Odometry() if msg is None else msg
    _set_stamp(msg.header.stamp, out.gps_ns, leap)
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    pose = msg.pose.pose
    _xyz_array(pose.position, np.asarray(enu_m, dtype=np.float64))
    o = pose.orientation
    o.x, o.y, o.z, o.w = nav.quat_enu_ros_xyzw.tolist()
    cov = np.zeros((6, 6))
    cov[:3, :3] = nav.pos_cov_enu_m2
    cov[3:, 3:] = nav.att_cov_enu_rad2
    msg.pose.covariance = cov.reshape(36)
    _xyz_array(msg.twist.twist.linear, nav.vel_ros_b_mps)
    _xyz_array(msg.twist.twist.angular, nav.omega_ros_b)
    tw = np.zeros((6, 6))
    tw[:3, :3] = nav.vel_cov_ros_b
    tw[3:, 3:] = nav.omega_cov_ros_b
    msg.twist.covariance = tw.reshape(36)
    return msg


def filter_correction(r: EpochResult, sequence: int, leap: int) -> FilterCorrection:
    msg = FilterCorrection()
    msg.header.stamp = stamp(r.gps_ns, leap)
    msg.header.frame_id = "earth"
    msg.sequence = int(sequence)
    msg.gps_time_ns = int(r.gps_ns)
    msg.kind, msg.mode, msg.num_sats = r.kind, r.mode, int(r.num_sats)
    _xyz(msg.position_e_m, r.state.pos_e)
    _xyz(msg.vel_e_mps, r.state.vel_e)
    _quat_msg(msg.quat_e_b, r.state.q_e_b)
    _xyz(msg.delta_position_e_m, r.dx[0:3])
    _xyz(msg.delta_vel_e_mps, r.dx[3:6])
    _xyz(msg.misalignment_e_rad, r.dx[6:9])
    _xyz(msg.gyro_drift_radps, r.gyro_drift_b)
    _xyz(msg.accel_bias_mps2, r.accel_bias_b)
    msg.covariance = _f64_sequence(r.covariance)
    return msg


def correction_core(msg: Any) -> Correction:
    n = FilterCorrection.STATE_DIM
    cov = np.frombuffer(msg.covariance, dtype=np.float64)
    if cov.size != n * n:
        raise ValueError(f"FilterCorrection {msg.sequence}: covariance has {cov.size} values, not {n * n}")
    p, v = msg.position_e_m, msg.vel_e_mps
    g, a = msg.gyro_drift_radps, msg.accel_bias_mps2
    return Correction(int(msg.sequence), int(msg.gps_time_ns), np.array([p.x, p.y, p.z]),
                      np.array([v.x, v.y, v.z]), _quat_core(msg.quat_e_b), cov.reshape(n, n).copy(),
                      np.array([g.x, g.y, g.z]), np.array([a.x, a.y, a.z]))


# NavSatFix status of a filter solution: honest about what the position rests on
FIX_STATUS = {"ins-dgps": NavSatStatus.STATUS_GBAS_FIX, "ins-spp": NavSatStatus.STATUS_FIX,
              "ins-gnss": NavSatStatus.STATUS_FIX, "ins-free": NavSatStatus.STATUS_NO_FIX,
              "ins-align": NavSatStatus.STATUS_NO_FIX}
