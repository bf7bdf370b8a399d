"""Node ``gps_parser``: remote, master and heading receiver streams -> GNSS topics (issue 11 item 5).

One reader thread per configured role reads its source (``serial:`` via pyserial, a pty,
``tcp:HOST:PORT``, ``ntrip`` or ``file:``; :mod:`insgps_ros.io.receivers.sources`) and decodes it
with :class:`~insgps_ros.io.receivers.decoder.ReceiverDecoder` (UBX, RTCM 3, NMEA mixed; bad
frames skipped and counted, never fatal). Published:

- observation epochs of the remote and the master (the master's carry the station position of the
  latest RTCM 1005/1006);
- GPS ephemerides, each new (PRN, IODE, toe) once, on a latched topic (a restarted ekf gets them);
- dual-antenna headings (UBX NAV-RELPOSNED, NMEA HDT/THS) of the remote or heading receiver;
- the remote receiver's own fix as ``sensor_msgs/NavSatFix``.

A source that fails or ends (an unplugged receiver, a dropped TCP connection, a caster restart) is
reopened after ``reconnect_delay_s``; a ``file:`` source is read once. Diagnostics per role: bytes,
records by kind, what the decoders skipped, reconnections, the last error.

With ``wait_for_recorder`` (``insgps run --record``) the sources are read and decoded from the
start, and the records are held in memory, in order, until the recorder's subscriptions to every
topic above are matched (:mod:`.recorder_wait`); then they go out, and every later one at once.
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time
from collections import Counter
from typing import Any

from insgps_ros.io.errors import DataError
from insgps_ros.io.receivers.decoder import ReceiverDecoder
from insgps_ros.io.receivers.sources import open_source, parse_source
from insgps_ros.io.receivers.types import ReceiverFix, StationPosition
from insgps_ros.nav.gnss.types import (
    AntennaHeading,
    GlonassEphemeris,
    GnssSystem,
    GpsEphemeris,
    ObservationEpoch,
    ReceiverRole,
    TimePulse,
)
from insgps_ros.nodes import convert, qos, topics
from insgps_ros.nodes.recorder_wait import RecorderWait
from insgps_ros.nodes.skeleton import Diagnostics, NodeContext, publish, run_node
from insgps_ros.params import gps_parser as spec

NAME = "gps_parser"
ROLES = {"remote": ReceiverRole.REMOTE, "master": ReceiverRole.MASTER, "heading": ReceiverRole.HEADING}


class ParserApp:
    def __init__(self, ctx: NodeContext) -> None:
        from insgps_msgs.msg import ClockModel, DualAntennaHeading
        from insgps_msgs.msg import GlonassEphemeris as GloMsg
        from insgps_msgs.msg import GpsEphemeris as EphMsg
        from insgps_msgs.msg import KeplerEphemeris as KepMsg
        from insgps_msgs.msg import ObservationEpoch as ObsMsg
        from sensor_msgs.msg import NavSatFix

        self.ctx = ctx
        self.settings = spec.build(ctx.params)
        node = ctx.node
        self.pub_remote = node.create_publisher(ObsMsg, topics.REMOTE_OBS, qos.EVENTS)
        self.pub_master = node.create_publisher(ObsMsg, topics.MASTER_OBS, qos.EVENTS)
        self.pub_eph = node.create_publisher(EphMsg, topics.EPHEMERIS, qos.LATCHED)
        self.pub_kepler = node.create_publisher(KepMsg, topics.KEPLER_EPHEMERIS, qos.LATCHED)
        self.pub_glonass = node.create_publisher(GloMsg, topics.GLONASS_EPHEMERIS, qos.LATCHED)
        self.pub_heading = node.create_publisher(DualAntennaHeading, topics.HEADING, qos.EVENTS)
        self.pub_fix = node.create_publisher(NavSatFix, topics.RECEIVER_FIX, qos.EVENTS)
        self.stop = threading.Event()
        self.lock = threading.Lock()
        self.counts: dict[str, Counter[str]] = {}
        self.decoders: dict[str, ReceiverDecoder] = {}
        self.errors: dict[str, str] = {}
        self.sources: dict[str, Any] = {}
        self.ephemerides: set[tuple[GnssSystem, int, int, int, str]] = set()
        self.station: StationPosition | None = None
        # GPS time from the timebase (or the remote receiver's own epochs): the week of the base's
        # RTCM 3 time of week and of 10-bit LNAV weeks; the host clock can be far off (a replayed
        # or simulated mission, a machine without NTP)
        self.reference_ns: int | None = None
        node.create_subscription(ClockModel, topics.CLOCK_MODEL, self._on_clock, qos.EVENTS)
        # decoded records held, in order, until the recorder listens (insgps run --record)
        self.hold_lock = threading.Lock()
        self.first_epoch_logged: set[str] = set()
        self.held: list[tuple[str, Any]] | None = []
        self.recorder_wait = RecorderWait(
            ctx,
            {topics.REMOTE_OBS: self.pub_remote, topics.MASTER_OBS: self.pub_master,
             topics.EPHEMERIS: self.pub_eph, topics.KEPLER_EPHEMERIS: self.pub_kepler,
             topics.GLONASS_EPHEMERIS: self.pub_glonass, topics.HEADING: self.pub_heading,
             topics.RECEIVER_FIX: self.pub_fix},
            on_open=self._release_held,
        )
        self.threads = []
        for role in ROLES:
            port = self.settings.port(role)
            if not port.source:
                continue
            self.counts[role] = Counter()
            thread = threading.Thread(
                target=self._reader, args=(role, port.source, port.baud), name=role, daemon=True
            )
            self.threads.append(thread)
        if not self.threads:
            raise ctx.params.error("remote_source", "value '' not allowed: no receiver source is configured")
        for thread in self.threads:
            thread.start()
        self.diagnostics = Diagnostics(ctx, self._report)
        roles = ", ".join(f"{r} {self.settings.port(r).source}" for r in self.counts)
        ctx.log.info(f"receivers: {roles}")

    def _on_clock(self, msg: Any) -> None:
        self.reference_ns = convert.gps_ns_of(msg.header.stamp, int(msg.leap_seconds))
        # every clock model (1 Hz) re-anchors the decoders' weeks on the timebase's GPS time, so a
        # decoder that started on the host clock (no timebase within the wait) is corrected
        for decoder in list(self.decoders.values()):
            decoder.set_reference(self.reference_ns)

    def _wait_for_reference(self, role: str) -> int | None:
        """GPS time to resolve weeks with: the timebase's or the remote's; the host clock after 10 s."""
        deadline = time.monotonic() + 10.0
        while self.reference_ns is None and not self.stop.is_set() and time.monotonic() < deadline:
            time.sleep(0.05)
        if self.reference_ns is None and not self.stop.is_set():
            self.ctx.log.warning(
                f"{role}: no GPS time from the timebase or the remote receiver yet; "
                "resolving GPS weeks with the host clock"
            )
        return self.reference_ns

    # ----------------------------------------------------------------- reading
    def _reader(self, role: str, source_spec: str, baud: int) -> None:
        s = self.settings
        is_file = parse_source(source_spec)[0] == "file"
        counts = self.counts[role]
        while not self.stop.is_set():
            try:
                source = open_source(source_spec, baud, s.serial_timeout_s, s.connect_timeout_s, s.ntrip)
            except DataError as err:
                self._error(role, str(err))
                if self.stop.wait(s.reconnect_delay_s):
                    return
                continue
            self.sources[role] = source
            # the remote's UBX carries its own week: it does not wait, but takes the timebase's
            # time when there is one (and the decoder takes every later one: _on_clock)
            reference = self._wait_for_reference(role) if role != "remote" else self.reference_ns
            decoder = ReceiverDecoder(ROLES[role], role, reference_gps_ns=reference)
            self.decoders[role] = decoder
            counts["opened"] += 1
            try:
                while not self.stop.is_set():
                    data = source.read(s.read_chunk_bytes)
                    if not data:
                        break  # end of a file or of a connection
                    counts["bytes"] += len(data)
                    for record in decoder.feed(data):
                        self._publish(role, record)
                for record in decoder.flush():
                    self._publish(role, record)
            except DataError as err:
                self._error(role, str(err))
            finally:
                source.close()
                self.sources.pop(role, None)
            if is_file:
                self.ctx.log.info(f"{role}: end of {source_spec}")
                return
            if not self.stop.is_set():
                counts["reconnections"] += 1
                self.ctx.log.warning(f"{role}: {source_spec} ended; reopening in {s.reconnect_delay_s:g} s")
                if self.stop.wait(s.reconnect_delay_s):
                    return

    def _publish(self, role: str, record: Any) -> None:
        """Publish a decoded record, or hold it while the recorder wait lasts (:mod:`.recorder_wait`)."""
        if isinstance(record, ObservationEpoch):
            role_name = record.role.name.lower()
            if role_name not in self.first_epoch_logged:
                # what a bag's start is checked against: a receiver that streamed before this node
                # opened its port lost those epochs live, not only in the bag
                self.first_epoch_logged.add(role_name)
                self.ctx.log.info(f"first {role_name} observation epoch decoded: GPS ns {record.gps_ns}")
            if record.role is ReceiverRole.REMOTE:
                # the other roles' week resolution needs GPS time now, not when the held records go out
                self.reference_ns = self.reference_ns or record.gps_ns
        with self.hold_lock:
            if self.held is not None:
                self.held.append((role, record))
                return
        self._publish_now(role, record)

    def _release_held(self) -> None:
        """The recorder wait has ended: what was held goes out in the order it was decoded."""
        with self.hold_lock:
            held, self.held = self.held or [], None
            if held:
                self.ctx.log.info(f"publishing the {len(held)} records decoded during the recorder wait")
            for role, record in held:
                self._publish_now(role, record)

    def _publish_now(self, role: str, record: Any) -> None:
        counts = self.counts[role]
        if isinstance(record, ObservationEpoch):
            if record.role is ReceiverRole.MASTER:
                station = self.station
                if station is not None and record.station_position_e_m is None:
                    record.station_position_e_m = station.as_array()
                publish(
                    self.pub_master, convert.observation_epoch(record, convert.leap_seconds(record.gps_ns))
                )
            elif record.role is ReceiverRole.REMOTE:
                publish(
                    self.pub_remote, convert.observation_epoch(record, convert.leap_seconds(record.gps_ns))
                )
            counts["epochs"] += 1
        elif isinstance(record, GlonassEphemeris | GpsEphemeris):
            # GPS LNAV as GpsEphemeris, Galileo and BeiDou as KeplerEphemeris, GLONASS as
            # GlonassEphemeris; each data set once (system, PRN, toe, IODE, message)
            message = "" if isinstance(record, GlonassEphemeris) else record.nav_message
            key = (record.system, record.prn, record.toe_gps_ns, record.iode, message)
            with self.lock:
                new = key not in self.ephemerides
                self.ephemerides.add(key)
            if record.system in (GnssSystem.GPS, GnssSystem.GALILEO, GnssSystem.BEIDOU, GnssSystem.GLONASS):
                if new:
                    pub = (self.pub_glonass if isinstance(record, GlonassEphemeris) else
                           self.pub_eph if record.system is GnssSystem.GPS else self.pub_kepler)
                    publish(pub, convert.ephemeris_message(record, record.toe_gps_ns,
                                                           convert.leap_seconds(record.toe_gps_ns)))
                counts["ephemerides" if record.system is GnssSystem.GPS
                       else f"ephemerides_{record.system.name.lower()}"] += 1
            else:
                counts["ephemerides_other_systems"] += 1
        elif isinstance(record, AntennaHeading):
            publish(
                self.pub_heading, convert.dual_antenna_heading(record, convert.leap_seconds(record.gps_ns))
            )
            counts["headings"] += 1
        elif isinstance(record, ReceiverFix):
            if role == "remote":
                publish(
                    self.pub_fix,
                    convert.receiver_nav_sat_fix(record, convert.leap_seconds(record.gps_ns), "gps_antenna"),
                )
            counts["fixes"] += 1
        elif isinstance(record, StationPosition):
            self.station = record
            counts["station_positions"] += 1
        elif isinstance(record, TimePulse):
            counts["time_pulses (for the timebase)"] += 1
        else:
            counts[f"unused {type(record).__name__}"] += 1

    def _error(self, role: str, message: str) -> None:
        if self.errors.get(role) != message:
            self.ctx.log.error(f"{role}: {message}")
        self.errors[role] = message

    def _report(self) -> tuple[int, str, dict[str, Any]]:
        values: dict[str, Any] = {}
        for role, counts in self.counts.items():
            values.update({f"{role}.{k}": v for k, v in counts.items()})
            decoder = self.decoders.get(role)
            if decoder is not None:
                values.update({f"{role}.skipped.{k}": v for k, v in decoder.skipped().items()})
            if role in self.errors:
                values[f"{role}.last_error"] = self.errors[role]
        values["recorder_wait"] = self.recorder_wait.state
        connected = [r for r in self.counts if r in self.sources]
        missing = [r for r in self.counts if r not in self.sources]
        level = Diagnostics.OK if not missing else Diagnostics.WARN
        message = f"reading {', '.join(connected) or 'nothing'}" + (
            f"; not connected: {', '.join(missing)}" if missing else ""
        )
        return level, message, values

    def close(self) -> None:
        self.stop.set()
        self.recorder_wait.close()
        for source in list(self.sources.values()):
            with contextlib.suppress(OSError, DataError):  # a port that already failed
                source.close()
        for thread in self.threads:
            thread.join(timeout=3.0)


def main(argv: list[str] | None = None) -> int:
    return run_node(NAME, spec.SPECS, ParserApp, argv)


if __name__ == "__main__":
    sys.exit(main())
