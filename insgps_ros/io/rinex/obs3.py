"""RINEX 3.x observation data records (RINEX 3.04 section 5.2 / table A3).

Epoch record ``> yyyy mm dd hh mm ss.sssssss  f nnn      clock-offset``, then one line per satellite
(``G05`` then 16-character fields in the order of the system's SYS / # / OBS TYPES).

Rules (decided here, tested in tests/io/rinex):

- Epoch flag 0 and 1 carry observations; flag 1 (power failure since the previous epoch) is
  yielded with every carrier phase marked as slipped.
- Flags 2-5 are events: the ``nnn`` lines after them are special records; header records among
  them are applied from then on (new observation types, new position...), and the event is kept in
  :attr:`ObsReader.events`. No epoch is yielded for them.
- Flag 6 (cycle slips detected and repaired by a program): its records are not new observations;
  they are read past and counted under ``stats.ignored``.
- An epoch line that cannot be read (bad time, flag or count) is skipped with everything up to the
  next ``>`` line, and counted; the reader re-synchronises on the next epoch line. Lines outside any
  epoch (not starting with ``>`` where an epoch must start) are counted and skipped the same way.
- An epoch with fewer satellite lines than announced (the next ``>`` or the end of file comes
  early) is yielded with the satellites it has, and counted.
"""

from __future__ import annotations

from collections.abc import Iterator

from insgps_ros.io.rinex import timesys
from insgps_ros.io.rinex.cursor import LineCursor
from insgps_ros.io.rinex.obs_layout import ObsContext
from insgps_ros.nav.gnss.types import ObservationEpoch, SignalObservation


def parse_epoch_line(line: str, time_system: str) -> tuple[int | None, int, int, float | None]:
    """'> 2024 06 24 08 20  0.0000000  0 57' -> (gps_ns or None, flag, count, clock_s or None).

    Raises ValueError naming what is wrong. The clock offset is None when present but unreadable.
    """
    flag_text = line[31:32]
    if not flag_text.isdigit() or int(flag_text) > 6:
        raise ValueError(f"epoch flag {flag_text!r} is not 0-6")
    flag = int(flag_text)
    count_text = line[32:35]
    if not count_text.strip().isdigit():
        raise ValueError(f"satellite/record count {count_text!r} is not a number")
    count = int(count_text)
    gps_ns: int | None = None
    if line[1:29].strip() or flag not in (2, 3, 4, 5):
        if line[1] != " " or line[6] != " ":
            raise ValueError(f"time tag {line[1:29]!r} is not in the RINEX 3 layout")
        sec_ns = timesys.seconds_text_to_ns(line[18:29])
        gps_ns = timesys.to_gps_ns(int(line[2:6]), int(line[7:9]), int(line[10:12]),
                                   int(line[13:15]), int(line[16:18]), sec_ns, time_system)
    clock_text = line[41:56]
    clock_s: float | None = 0.0
    if clock_text.strip():
        try:
            clock_s = float(clock_text)
        except ValueError:
            clock_s = None
    return gps_ns, flag, count, clock_s


def read_epochs(cur: LineCursor, ctx: ObsContext) -> Iterator[ObservationEpoch]:
    """Yield the epochs of a RINEX 3 observation body."""
    stats = ctx.stats
    while True:
        line = cur.next()
        if line is None:
            return
        if not line.startswith(">"):
            if line.strip():
                stats.skip("line outside an epoch record", cur.line_no, repr(line[:40]))
            else:
                stats.ignore("blank line")
            continue
        start = cur.line_no
        try:
            gps_ns, flag, count, clock_s = parse_epoch_line(line, ctx.header.time_system)
        except ValueError as err:
            stats.skip("unreadable epoch line", start, f"{line.rstrip()!r}: {err}")
            _skip_to_next_epoch(cur)
            continue
        if clock_s is None:
            stats.skip("unreadable receiver clock offset", start, repr(line[41:56]))
            clock_s = 0.0
        if flag in (2, 3, 4, 5):
            records = _take(cur, count, start, ctx)
            ctx.special_records(flag, gps_ns, start, records)
            continue
        if flag == 6:
            stats.ignore("epoch flag 6 cycle-slip records", len(_take(cur, count, start, ctx)))
            continue
        assert gps_ns is not None
        observations = _satellites(cur, count, start, ctx, power_failure=flag == 1)
        yield ctx.epoch(gps_ns, flag, clock_s, observations)


def _skip_to_next_epoch(cur: LineCursor) -> None:
    while (line := cur.next()) is not None:
        if line.startswith(">"):
            cur.push_back(line)
            return


def _take(cur: LineCursor, count: int, start: int, ctx: ObsContext) -> list[tuple[int, str]]:
    """The next ``count`` lines of a record, stopping early at an epoch line or end of file."""
    records: list[tuple[int, str]] = []
    for _ in range(count):
        line = cur.next()
        if line is None:
            ctx.stats.skip("file ends inside an epoch record", start)
            break
        if line.startswith(">"):
            cur.push_back(line)
            ctx.stats.skip("epoch record has fewer lines than announced", start,
                           f"{len(records)} of {count}")
            break
        records.append((cur.line_no, line))
    return records


def _satellites(cur: LineCursor, count: int, start: int, ctx: ObsContext,
                power_failure: bool) -> list[SignalObservation]:
    observations: list[SignalObservation] = []
    for line_no, line in _take(cur, count, start, ctx):
        observations.extend(ctx.satellite(line[0:3], "", line[3:], line_no, power_failure))
    return observations
