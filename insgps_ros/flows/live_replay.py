"""``insgps replay --live``: what the running graph gave, against the offline forward filter.

The graph's ekf publishes, for each GNSS (or heading) epoch it processed, a ``FilterCorrection``:
the corrected state of the IMU point at the epoch's time (the state after the update and the
feedback). The offline forward filter of ``insgps replay`` (:mod:`.replay`) records the same
posterior state at each of its epochs (``EpochRecord.post_nav``), and ``forward.csv`` is the
trajectory between those posteriors on the 1/64 s grid. When the live ekf runs the same
computation on the same data, the two agree at every epoch to numerical noise (float rounding in
different summation orders: micrometres, microdegrees); :func:`compare` measures it:
position, velocity and attitude differences (max and RMS) at the epochs both have, and which
epochs only one of them has (an epoch the live filter dropped as late). Both start at the same
epoch from the same state (one initialization rule, :func:`~insgps_ros.nav.alignment.start_levelling`)
on the same rows, and the node publishes every epoch, also those of the catch-up batch after its
initialization.

Nothing here touches ROS: the live side comes from a recorded bag (:func:`corrections_from_bag`)
or from messages collected by the launcher (:func:`states_of_corrections`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from insgps_ros.nav.filter.output import Solution
from insgps_ros.nav.filter.record import EpochRecord
from insgps_ros.nav.live.filter import EpochResult

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
# reception times come from each filter's own approximate antenna position: the same epoch in two
# runs that differ slightly lands a few ns apart; two distinct epochs are >= 1/64 s apart
MATCH_NS = 1_000_000


@dataclass
class EpochStates:
    """Posterior states at epochs: times (GPS ns), kinds, e-frame position, velocity, q_e_b."""

    gps_ns: IntArray
    kind: list[str]
    pos_e: FloatArray
    vel_e: FloatArray
    q_e_b: FloatArray

    def __len__(self) -> int:
        return len(self.gps_ns)


def _states(rows: Sequence[tuple[int, str, FloatArray, FloatArray, FloatArray]]) -> EpochStates:
    order = sorted(range(len(rows)), key=lambda i: rows[i][0])
    rows = [rows[i] for i in order]
    return EpochStates(
        np.array([r[0] for r in rows], dtype=np.int64),
        [r[1] for r in rows],
        np.array([r[2] for r in rows], dtype=np.float64).reshape(-1, 3),
        np.array([r[3] for r in rows], dtype=np.float64).reshape(-1, 3),
        np.array([r[4] for r in rows], dtype=np.float64).reshape(-1, 4),
    )


def states_of_records(epochs: Iterable[EpochRecord]) -> EpochStates:
    """The offline forward pass's posteriors (``end`` and epochs without a state left out)."""
    rows = []
    for e in epochs:
        if e.post_nav is None or e.kind == "end":
            continue
        rows.append((int(e.gps_ns), e.kind, e.post_nav[0:3], e.post_nav[3:6], e.post_nav[6:10]))
    return _states(rows)


def states_of_results(results: Iterable[EpochResult]) -> EpochStates:
    """The live filter's own results (:class:`~insgps_ros.nav.live.filter.EpochResult`), as the ekf
    node publishes them, without DDS."""
    return _states([(r.gps_ns, r.kind, r.state.pos_e, r.state.vel_e, r.state.q_e_b) for r in results])


class _Xyz(Protocol):
    x: float
    y: float
    z: float


class _Quat(_Xyz, Protocol):
    w: float


class CorrectionMessage(Protocol):
    """The fields of ``insgps_msgs/FilterCorrection`` read here (rclpy and rosbags objects alike)."""

    gps_time_ns: int
    kind: str
    position_e_m: _Xyz
    vel_e_mps: _Xyz
    quat_e_b: _Quat


def states_of_corrections(msgs: Iterable[CorrectionMessage]) -> EpochStates:
    """FilterCorrection messages (rclpy or rosbags objects: same field names) as states."""
    rows = []
    for m in msgs:
        p, v, q = m.position_e_m, m.vel_e_mps, m.quat_e_b
        rows.append((int(m.gps_time_ns), str(m.kind), np.array([p.x, p.y, p.z]), np.array([v.x, v.y, v.z]),
                     np.array([q.w, q.x, q.y, q.z])))
    return _states(rows)


def corrections_from_bag(bag_path: Path) -> EpochStates:
    """The ``/insgps/ekf/correction`` messages a ``--record`` bag holds."""
    from insgps_ros.io.bags.reader import open_bag
    from insgps_ros.nodes import topics

    bag = open_bag(bag_path)
    if topics.CORRECTION not in bag.topics:
        from insgps_ros.io.bags.errors import BagError

        raise BagError(f"{bag_path}: no {topics.CORRECTION} (the ekf's corrections); the bag holds "
                       f"{sorted(bag.topics)}")
    return states_of_corrections(bag.deserialize(m) for m in bag.messages({topics.CORRECTION}))


@dataclass
class Agreement:
    live_epochs: int
    offline_epochs: int
    matched: int
    only_live: int          # live epochs the offline pass does not have
    only_offline: int       # offline epochs inside the live span that the live run did not publish
    pos_max_m: float
    pos_rms_m: float
    vel_max_mps: float
    vel_rms_mps: float
    att_max_deg: float
    att_rms_deg: float
    worst_gps_ns: int       # the epoch of the largest position difference
    first_gps_ns: int
    last_gps_ns: int

    def line(self) -> str:
        return (f"live vs offline forward at {self.matched} common epochs (live {self.live_epochs}, "
                f"offline {self.offline_epochs}; only live {self.only_live}, only offline "
                f"{self.only_offline}): position max {self.pos_max_m:.3g} m / RMS {self.pos_rms_m:.3g} m, "
                f"velocity max {self.vel_max_mps:.3g} / RMS {self.vel_rms_mps:.3g} m/s, attitude max "
                f"{self.att_max_deg:.3g} / RMS {self.att_rms_deg:.3g} deg")


def _angle_between(qa: FloatArray, qb: FloatArray) -> FloatArray:
    """Rotation angle (rad) between unit quaternions, rows [w, x, y, z]."""
    dot = np.abs(np.einsum("ij,ij->i", qa / np.linalg.norm(qa, axis=1)[:, None],
                           qb / np.linalg.norm(qb, axis=1)[:, None]))
    return np.asarray(2.0 * np.arccos(np.clip(dot, 0.0, 1.0)), dtype=np.float64)


def match(live: EpochStates, offline: EpochStates, tolerance_ns: int = MATCH_NS) -> tuple[IntArray, IntArray]:
    """Indices (live, offline) of the epochs both have (nearest within ``tolerance_ns``)."""
    if len(live) == 0 or len(offline) == 0:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    j = np.clip(np.searchsorted(offline.gps_ns, live.gps_ns), 1, len(offline) - 1)
    left = offline.gps_ns[j - 1]
    right = offline.gps_ns[j]
    nearest = np.where(np.abs(live.gps_ns - left) <= np.abs(right - live.gps_ns), j - 1, j)
    if len(offline) == 1:
        nearest = np.zeros(len(live), np.int64)
    ok = np.abs(offline.gps_ns[nearest] - live.gps_ns) <= tolerance_ns
    return np.flatnonzero(ok).astype(np.int64), nearest[ok].astype(np.int64)


def compare(live: EpochStates, offline: EpochStates, tolerance_ns: int = MATCH_NS) -> Agreement:
    """Differences at the common epochs (module docstring)."""
    il, io = match(live, offline, tolerance_ns)
    if len(il) == 0:
        nan = math.nan
        return Agreement(len(live), len(offline), 0, len(live), len(offline), nan, nan, nan, nan, nan, nan,
                         0, 0, 0)
    dp = np.linalg.norm(live.pos_e[il] - offline.pos_e[io], axis=1)
    dv = np.linalg.norm(live.vel_e[il] - offline.vel_e[io], axis=1)
    da = np.degrees(_angle_between(live.q_e_b[il], offline.q_e_b[io]))
    t0, t1 = int(live.gps_ns[il[0]]), int(live.gps_ns[il[-1]])
    inside = (offline.gps_ns >= t0 - tolerance_ns) & (offline.gps_ns <= t1 + tolerance_ns)
    return Agreement(
        len(live), len(offline), len(il), len(live) - len(il), int(inside.sum()) - len(np.unique(io)),
        float(dp.max()), float(np.sqrt(np.mean(dp**2))), float(dv.max()), float(np.sqrt(np.mean(dv**2))),
        float(da.max()), float(np.sqrt(np.mean(da**2))), int(live.gps_ns[il[int(np.argmax(dp))]]), t0, t1)


def differences(live: EpochStates, offline: EpochStates, tolerance_ns: int = MATCH_NS
                ) -> tuple[IntArray, FloatArray, FloatArray]:
    """Per common epoch: time, position difference (m), attitude difference (deg)."""
    il, io = match(live, offline, tolerance_ns)
    dp = np.linalg.norm(live.pos_e[il] - offline.pos_e[io], axis=1)
    da = np.degrees(_angle_between(live.q_e_b[il], offline.q_e_b[io]))
    return live.gps_ns[il], dp, da


@dataclass
class StreamAgreement:
    """A recorded output stream against the offline forward solution at the same times."""

    topic: str
    compared: int
    pos_max_m: float        # NavSatFix: horizontal and vertical together; nan for Imu
    pos_rms_m: float
    att_max_deg: float      # Imu: orientation; nan for NavSatFix
    att_rms_deg: float
    att_p50_deg: float
    att_p95_deg: float

    def line(self) -> str:
        if math.isfinite(self.pos_max_m):
            return (f"{self.topic}: {self.compared} fixes against the forward filter's epochs: position max "
                    f"{self.pos_max_m:.3g} m / RMS {self.pos_rms_m:.3g} m")
        return (f"{self.topic}: {self.compared} rows against forward.csv's rows: orientation median "
                f"{self.att_p50_deg:.3g}, 95 % {self.att_p95_deg:.3g}, max {self.att_max_deg:.3g} deg, RMS "
                f"{self.att_rms_deg:.3g} deg")


def _gps_ns_of_stamp(stamp: Any) -> int:
    import datetime as dt

    from insgps_ros.nav.gpstime import from_unix_ns, leap_seconds_at

    unix = int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
    return from_unix_ns(unix, leap_seconds_at(dt.datetime.fromtimestamp(unix // 10**9, tz=dt.UTC).date()))


def fixes_against(bag_path: Path, offline: EpochStates) -> StreamAgreement:
    """The recorded ``/insgps/fix`` (the ekf's NavSatFix of the IMU point at each epoch) against the
    offline forward filter's posterior at that epoch (geodetic, WGS-84)."""
    from insgps_ros.io.bags.reader import open_bag
    from insgps_ros.nav import earth
    from insgps_ros.nodes import topics

    bag = open_bag(bag_path)
    t, pos = [], []
    for m in bag.messages({topics.FIX}):
        msg = bag.deserialize(m)
        t.append(_gps_ns_of_stamp(msg.header.stamp))
        pos.append(earth.geodetic_to_ecef(math.radians(msg.latitude), math.radians(msg.longitude),
                                          float(msg.altitude)))
    n = len(t)
    live = EpochStates(np.array(t, dtype=np.int64), ["fix"] * n, np.array(pos).reshape(-1, 3),
                       np.zeros((n, 3)), np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)))
    il, io = match(live, offline)
    d = np.linalg.norm(live.pos_e[il] - offline.pos_e[io], axis=1) if len(il) else np.array([math.nan])
    nan = math.nan
    return StreamAgreement(topics.FIX, len(il), float(d.max()), float(np.sqrt(np.mean(d**2))), nan, nan, nan,
                           nan)


def imu_against(bag_path: Path, forward: Solution) -> StreamAgreement:
    """The recorded ``/insgps/imu`` orientation (the real-time INS, 64 Hz) against ``forward.csv``'s
    attitude at the same rows. The real-time row at t was computed before the correction of the
    epoch just before t reached the mechanization (the ekf waits ``live_hold_s`` of data), so
    rows in that window differ by that correction; the others are the forward filter's."""
    from insgps_ros.io.bags.reader import open_bag
    from insgps_ros.nav.live.outputs import nav_output
    from insgps_ros.nodes import topics

    bag = open_bag(bag_path)
    t, q = [], []
    for m in bag.messages({topics.IMU}):
        msg = bag.deserialize(m)
        t.append(_gps_ns_of_stamp(msg.header.stamp))
        o = msg.orientation
        q.append([o.w, o.x, o.y, o.z])
    t_arr = np.array(t, dtype=np.int64)
    # the real-time rows are stamped at their interval ends, which the low-pass delay shifts off the
    # 1/64 s grid of forward.csv (2.2 ms here): the forward attitude is interpolated to each stamp
    # (normalized linear interpolation of q_e_b over one 1/64 s step: < 1e-9 rad at these rates)
    g = forward.gps_ns
    k = np.searchsorted(g, t_arr, side="right") - 1
    ok = (k >= 0) & (k < len(g) - 1)
    ok[ok] &= (g[k[ok] + 1] - g[k[ok]]) <= 2 * (g[1] - g[0]) if len(g) > 1 else False
    zeros17, zeros3 = np.zeros((17, 17)), np.zeros(3)
    ref = []
    for i, tt in zip(k[ok], t_arr[ok], strict=True):
        f = (tt - g[i]) / (g[i + 1] - g[i])
        qa, qb = forward.q_e_b[i], forward.q_e_b[i + 1]
        qb = qb if float(qa @ qb) >= 0 else -qb
        qi = (1 - f) * qa + f * qb
        pi = (1 - f) * forward.pos_e[i] + f * forward.pos_e[i + 1]
        x, y, z, w = nav_output(pi, forward.vel_e[i], qi / np.linalg.norm(qi), zeros17, zeros3,
                                zeros3).quat_enu_ros_xyzw
        ref.append([w, x, y, z])
    nan = math.nan
    if not ref:
        return StreamAgreement(topics.IMU, 0, nan, nan, nan, nan, nan, nan)
    da = np.degrees(_angle_between(np.array(q)[ok], np.array(ref)))
    return StreamAgreement(topics.IMU, int(ok.sum()), nan, nan, float(da.max()),
                           float(np.sqrt(np.mean(da**2))), float(np.percentile(da, 50)),
                           float(np.percentile(da, 95)))


def live_filter_on_bag(bag_path: Path, config_dir: Path | None = None) -> tuple[EpochStates, dict[str, int]]:
    """The ekf node's computation without DDS: :class:`~insgps_ros.nav.live.filter.LiveFilter` fed a
    recorded bag's raw topics in the order they arrived (log time), as ``EkfApp`` takes them (a step
    after each IMU block; headings without a valid flag or sigma skipped), with the configuration
    of ``config_dir`` (default: the shipped one). Returns its epochs and its counters. Compared with
    the offline forward filter of :func:`insgps_ros.flows.replay.replay` on the same bag it shows
    whether live and post-mission are one computation, independently of what the recorded run's
    own ekf managed to publish (a loaded machine makes a node fall behind)."""
    import dataclasses

    from insgps_ros.flows.replay import _config_file, options_from_config
    from insgps_ros.io.bags.reader import open_bag
    from insgps_ros.nav.filter import process as pr
    from insgps_ros.nav.filter.measurements import UndifferencedSettings
    from insgps_ros.nav.gnss.ephemeris import EphemerisStore
    from insgps_ros.nav.imu.compensation import ImuCompensator
    from insgps_ros.nav.live.filter import LiveFilter, LiveSettings
    from insgps_ros.nav.live.rows import RowBuilder
    from insgps_ros.nodes import convert, topics
    from insgps_ros.params import ekf as ekf_params
    from insgps_ros.params.files import config_path
    from insgps_ros.params.imu_sampler import load_channels
    from insgps_ros.params.spec import load_node

    options, mech, gnss = options_from_config(config_dir)
    options = dataclasses.replace(options, second_pass=False, smooth=False)
    p = load_node(_config_file(config_dir, "ekf.yaml") or config_path("ekf.yaml"), "ekf", ekf_params.SPECS)
    channels, _ = load_channels(_config_file(config_dir, "imu_sampler.yaml"))
    s = gnss.solver
    ud = UndifferencedSettings(s.signal, s.elevation_mask_rad, s.atmosphere, s.tropo_mapping,
                               s.klobuchar_default, s.apply_ionosphere, s.apply_troposphere)
    inputs = pr.GnssInputs(EphemerisStore(gnss.ephemeris, []), s, gnss.dd, ud)
    rows = RowBuilder(ImuCompensator(mech.design, mech.compensation, channels, mech.tolerance_ns),
                      p.number("live_history_s"))
    lf = LiveFilter(options, inputs, rows,
                    LiveSettings(p.number("live_max_master_wait_s"), p.number("live_hold_s")))
    bag = open_bag(bag_path)
    results: list[EpochResult] = []
    wanted = {topics.RAW_IMU, topics.REMOTE_OBS, topics.MASTER_OBS, topics.EPHEMERIS, topics.HEADING}
    for m in bag.messages(wanted & set(bag.topics)):
        msg = bag.deserialize(m)
        if m.topic == topics.RAW_IMU:
            t, x = convert.raw_imu_samples(msg)
            lf.add_samples(t, x, convert.raw_imu_is_volts(msg))
            results += lf.step()
        elif m.topic == topics.REMOTE_OBS:
            lf.add_remote(convert.observation_epoch_core(msg))
        elif m.topic == topics.MASTER_OBS:
            lf.add_master(convert.observation_epoch_core(msg))
        elif m.topic == topics.EPHEMERIS:
            lf.add_ephemeris(convert.gps_ephemeris_core(msg))
        else:
            h = convert.dual_antenna_heading_core(msg)
            lf.saw_heading(h.gps_ns)
            if (int(msg.flags) & int(msg.FLAG_HEADING_VALID) and math.isfinite(h.heading_sigma_rad)
                    and h.heading_sigma_rad > 0):
                lf.add_heading(pr.HeadingObservation(h.gps_ns, h.heading_rad, float(h.heading_sigma_rad)))
    return states_of_results(results), dict(lf.stats)
