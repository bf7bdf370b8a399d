"""Receiver time messages as PPS edge labels: UBX TIM-TP, NMEA ZDA and RMC.

Reads any byte stream with the project's frame decoder (:mod:`insgps_ros.io.receivers.stream`) and the UBX /
NMEA mappers, and turns each time message into a :class:`TimeLabel` stamped with its arrival on the
local clock:

- TIM-TP -> ``kind="next_edge"``: the GPS time of the next pulse, with its quantization error;
- ZDA, RMC -> ``kind="previous_edge"``: the UTC time they carry, as GPS time (leap seconds from the
  config until the receiver says otherwise). :class:`~insgps_ros.nav.timing.Timebase` decides which
  edge each belongs to.

Everything else on the stream is ignored here (the gps_parser owns the receiver's data).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from typing import Literal

from insgps_ros.io.receivers.nmea import NmeaDecoder
from insgps_ros.io.receivers.stream import FrameDecoder, Protocol
from insgps_ros.io.receivers.ubx import UbxDecoder
from insgps_ros.io.timing.clocks import LocalClock
from insgps_ros.nav.gnss.types import ReceiverRole, TimePulse
from insgps_ros.nav.gpstime import DEFAULT_LEAP_SECONDS

LabelKind = Literal["next_edge", "previous_edge"]


@dataclass(frozen=True, slots=True)
class TimeLabel:
    arrival_local_ns: int
    gps_ns: int
    kind: LabelKind
    quantization_error_s: float = 0.0
    message: str = ""


class TimeMessageReader:
    """Push bytes (:meth:`feed`) as they arrive; get the time labels they complete."""

    def __init__(self, clock: LocalClock, *, leap_seconds: int = DEFAULT_LEAP_SECONDS,
                 reference_gps_ns: int | None = None, name: str = "time messages") -> None:
        self.clock = clock
        self.frames = FrameDecoder(name=name)
        self.ubx = UbxDecoder(ReceiverRole.REMOTE, name, reference_gps_ns, leap_seconds)
        self.nmea = NmeaDecoder(name, reference_gps_ns, leap_seconds)
        self.counts: Counter[str] = Counter()

    def feed(self, data: bytes, arrival_local_ns: int | None = None) -> list[TimeLabel]:
        """Labels of the messages completed by ``data``, stamped ``arrival_local_ns`` (default: now)."""
        arrival = self.clock.now_ns() if arrival_local_ns is None else int(arrival_local_ns)
        out: list[TimeLabel] = []
        for frame in self.frames.feed(data):
            if frame.message is None:
                continue
            if frame.protocol is Protocol.UBX and frame.identity == "TIM-TP":
                for record in self.ubx.decode(frame.message):
                    if isinstance(record, TimePulse):
                        out.append(TimeLabel(arrival, record.pulse_gps_ns, "next_edge",
                                             record.quantization_error_s, "TIM-TP"))
            elif frame.protocol is Protocol.NMEA and frame.identity.endswith(("ZDA", "RMC")):
                label = self._nmea(frame.message, arrival)
                if label is not None:
                    out.append(label)
        for label in out:
            self.counts[label.message] += 1
        return out

    def _nmea(self, message: object, arrival: int) -> TimeLabel | None:
        identity = str(getattr(message, "msgID", ""))
        before = self.nmea.time_stamps
        self.nmea.decode(message)
        gps = self.nmea.last_time_gps_ns
        if self.nmea.time_stamps == before or gps is None:
            self.counts[f"{identity}_no_time"] += 1
            return None
        return TimeLabel(arrival, gps, "previous_edge", 0.0, identity)
