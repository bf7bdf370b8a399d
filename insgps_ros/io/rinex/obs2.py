"""RINEX 2.11 observation data records (RINEX 2.11 table A2).

Epoch line ``_yy_mm_dd_hh_mm_ss.sssssss__f_nn`` + up to 12 satellites (A1,I2; blank system = GPS)
+ receiver clock offset (F12.9, columns 69-80); more satellites continue on lines indented by 32
columns. Each satellite then has ceil(n_types / 5) lines of 16-character fields, in the order of
``# / TYPES OF OBSERV``.

Rules (decided here, tested in tests/io/rinex) — the same as for RINEX 3 (:mod:`.obs3`) where they
apply: flags 0/1 yield epochs (1 marks all carriers slipped), 2-5 are events whose header records
are applied, 6 records are read past and counted as ignored. RINEX 2 has no record marker, so:

- an epoch line whose time tag is unreadable but whose flag, satellite count and satellite list are
  readable is skipped together with its observation lines (the record length is known), counted;
- a line that is not an epoch line where one must start is skipped, and so is every following
  line until one that parses fully as an epoch line (strict layout check), counted once per run.
"""

from __future__ import annotations

import re
from collections.abc import Iterator

from insgps_ros.io.rinex import timesys
from insgps_ros.io.rinex.cursor import LineCursor
from insgps_ros.io.rinex.obs_layout import FIELD_WIDTH, ObsContext
from insgps_ros.nav.gnss.types import ObservationEpoch, SignalObservation

_FIELDS_PER_LINE = 5
_SATS_PER_LINE = 12
# Columns 1-15 of an epoch line with a time tag, and the flag/count columns 27-32.
_TIME_PART = re.compile(r" [ \d]\d [ \d]\d [ \d]\d [ \d]\d [ \d]\d$")
_SAT_LIST = re.compile(r"^(?:[A-Z ][ \d]\d)*$")


class _EpochLine:
    __slots__ = ("clock_s", "count", "flag", "gps_ns", "sats", "time_error")

    def __init__(self) -> None:
        self.gps_ns: int | None = None
        self.time_error = ""
        self.flag = 0
        self.count = 0
        self.sats: list[str] = []
        self.clock_s: float | None = 0.0


def parse_epoch_line(line: str, time_system: str) -> _EpochLine:
    """Parse the first line of an epoch record.

    Raises ValueError when the line is not laid out as an epoch line (flag, count, satellite list).
    A readable layout with an unreadable time tag returns ``gps_ns=None`` and ``time_error`` set.
    """
    ep = _EpochLine()
    line = line.ljust(32)
    if line[26:28] != "  " or not line[28].isdigit() or int(line[28]) > 6:
        raise ValueError(f"epoch flag {line[26:29]!r} is not 0-6 in columns 27-29")
    ep.flag = int(line[28])
    if not line[29:32].strip().isdigit():
        raise ValueError(f"satellite/record count {line[29:32]!r} is not a number")
    ep.count = int(line[29:32])
    if ep.flag not in (2, 3, 4, 5):
        sat_text = line[32:68].rstrip()
        if not _SAT_LIST.match(sat_text) or len(sat_text) % 3:
            raise ValueError(f"satellite list {sat_text!r} is not in the (A1,I2) layout")
        ep.sats = [sat_text[i:i + 3] for i in range(0, len(sat_text), 3)]
    time_text = line[0:26]
    if time_text.strip() or ep.flag not in (2, 3, 4, 5):
        if not _TIME_PART.match(line[0:15]):
            raise ValueError(f"time tag {time_text!r} is not in the RINEX 2 layout")
        try:
            sec_ns = timesys.seconds_text_to_ns(line[15:26])
            ep.gps_ns = timesys.to_gps_ns(timesys.full_year(int(line[1:3])), int(line[4:6]),
                                          int(line[7:9]), int(line[10:12]), int(line[13:15]),
                                          sec_ns, time_system)
        except ValueError as err:
            ep.time_error = str(err)
    clock_text = line[68:80]
    if clock_text.strip():
        try:
            ep.clock_s = float(clock_text)
        except ValueError:
            ep.clock_s = None
    return ep


def read_epochs(cur: LineCursor, ctx: ObsContext) -> Iterator[ObservationEpoch]:
    """Yield the epochs of a RINEX 2 observation body."""
    stats = ctx.stats
    in_junk = False
    while True:
        line = cur.next()
        if line is None:
            return
        if not line.strip():
            stats.ignore("blank line")
            continue
        start = cur.line_no
        try:
            ep = parse_epoch_line(line, ctx.header.time_system)
        except ValueError as err:
            if not in_junk:
                stats.skip("unreadable lines where an epoch record must start", start,
                           f"{line.rstrip()[:80]!r}: {err}")
            in_junk = True
            continue
        in_junk = False
        if ep.clock_s is None:
            stats.skip("unreadable receiver clock offset", start, repr(line[68:80]))
            ep.clock_s = 0.0
        if ep.flag in (2, 3, 4, 5):
            records = [(cur.line_no, r) for r in _lines(cur, ep.count)]
            ctx.special_records(ep.flag, ep.gps_ns, start, records)
            continue
        if not _continuation_sats(cur, ep, start, ctx):
            in_junk = True
            continue
        n_lines = -(-len(ctx.header.obs_types_rinex2) // _FIELDS_PER_LINE)
        if ep.gps_ns is None:
            stats.skip("unreadable epoch time", start, f"{line[0:26]!r}: {ep.time_error}")
            _lines(cur, n_lines * ep.count)
            continue
        if ep.flag == 6:
            stats.ignore("epoch flag 6 cycle-slip records", ep.count)
            _lines(cur, n_lines * ep.count)
            continue
        observations = _satellites(cur, ep, n_lines, ctx)
        if observations is None:
            in_junk = True
            continue
        yield ctx.epoch(ep.gps_ns, ep.flag, ep.clock_s, observations)


def _lines(cur: LineCursor, n: int) -> list[str]:
    out: list[str] = []
    for _ in range(n):
        line = cur.next()
        if line is None:
            break
        out.append(line)
    return out


def _continuation_sats(cur: LineCursor, ep: _EpochLine, start: int, ctx: ObsContext) -> bool:
    """Read the satellite-list continuation lines of an epoch with more than 12 satellites."""
    while len(ep.sats) < ep.count:
        line = cur.next()
        if line is None:
            ctx.stats.skip("file ends inside an epoch record", start)
            return False
        sat_text = line[32:68].rstrip()
        if line[0:32].strip() or not _SAT_LIST.match(sat_text) or not sat_text or len(sat_text) % 3:
            ctx.stats.skip("unreadable satellite-list continuation line", cur.line_no,
                           repr(line.rstrip()[:80]))
            return False
        ep.sats.extend(sat_text[i:i + 3] for i in range(0, len(sat_text), 3))
    if len(ep.sats) > ep.count:
        ctx.stats.skip("satellite list longer than the satellite count", start,
                       f"{len(ep.sats)} listed, {ep.count} counted; using the count")
        del ep.sats[ep.count:]
    return True


def _satellites(cur: LineCursor, ep: _EpochLine, n_lines: int,
                ctx: ObsContext) -> list[SignalObservation] | None:
    """Decode the observation lines of one epoch; None if the record is cut short."""
    observations: list[SignalObservation] = []
    power_failure = ep.flag == 1
    width = _FIELDS_PER_LINE * FIELD_WIDTH
    for sat in ep.sats:
        parts: list[str] = []
        line_no = cur.line_no + 1
        for _ in range(n_lines):
            line = cur.next()
            if line is None:
                ctx.stats.skip("file ends inside an epoch record", line_no)
                return observations or None
            parts.append(line[:width].ljust(width))
        observations.extend(ctx.satellite(sat, "G", "".join(parts), line_no, power_failure))
    return observations
