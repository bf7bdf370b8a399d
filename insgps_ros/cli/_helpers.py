"""The rules every ``insgps`` command follows, in one place (issue 9: trust in every command).

What :func:`insgps_ros.cli.main` does for every subcommand, so a new one (``process``, ``run``,
``replay``, ``report`` ...) gets it by existing:

- ``--version``; ``-v/--verbose`` before or after the subcommand; ``--set NODE.KEY=VALUE``
  (repeatable) overrides single parameters on top of the command's parameter files, checked like
  the files (unknown node or key, bad value: refused, named). Declare the nodes a command reads in
  its module as ``NODES = ("mechanization", ...)``; get a node's overrides with
  ``overrides(args, "mechanization")`` and pass them to the loader.
- Exit status: 0 success, 1 a run that failed (bad input data, nothing to compute), 2 a usage
  error (argparse, impossible arguments, bad parameters), 130 interrupted by Ctrl-C (one line, no
  traceback). Errors are one line on stderr, ``insgps <command>: <message>``, naming the file,
  line, key or value at fault; a DataError/ConfigError/NavError a command does not catch itself
  is reported the same way instead of a traceback.
- Outputs: write them with :func:`insgps_ros.io.atomic.atomic_output` (or the trajectory writer,
  which uses it): a failed or interrupted run leaves no file that looks like a result. Declare
  output arguments with ``type=output_file`` so a missing folder or a folder given as the file is
  refused before any work.

Argument types for ``add_argument(type=...)`` (each refuses with the allowed range, as argparse
usage errors): :func:`input_file` (exists, is a file), :func:`text_file` (also not binary),
:func:`output_file`, :func:`number` (``number(minimum=0, above=True)`` ...), :func:`integer`,
:func:`latitude_deg`, :func:`longitude_deg`, :func:`height_m`, :func:`gps_time` (``--start`` /
``--end``: ``WEEK:TOW``, seconds of week, or ISO 8601 UTC). :func:`add_time_window` adds
``--start``/``--end`` and :class:`TimeWindow` filters epochs by them.
"""

from __future__ import annotations

import argparse
import datetime as dt
import math
import os
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

from insgps_ros.nav.gpstime import GPS_EPOCH_UNIX_S, NS_PER_S, NS_PER_WEEK, from_unix_ns, from_week_tow

T = TypeVar("T")
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130
_BINARY_PROBE_BYTES = 8192


class UsageError(Exception):
    """An impossible argument combination found by a command (exit status 2, one line)."""


# -- files --------------------------------------------------------------------------------------


def input_file(text: str) -> Path:
    """An existing, readable file (argparse type)."""
    path = Path(text)
    if not path.exists():
        raise argparse.ArgumentTypeError(f"{path}: no such file")
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{path}: is a folder, not a file")
    if not os.access(path, os.R_OK):
        raise argparse.ArgumentTypeError(f"{path}: not readable")
    return path


def text_file(text: str) -> Path:
    """:func:`input_file` that must hold text (CSV, YAML), not binary data (argparse type)."""
    path = input_file(text)
    with path.open("rb") as fh:
        head = fh.read(_BINARY_PROBE_BYTES)
    if b"\0" in head:
        raise argparse.ArgumentTypeError(f"{path}: binary data, expected a text file")
    try:
        head.decode("utf-8")
    except UnicodeDecodeError as err:
        if err.start < len(head) - 4:            # not just a character cut at the probe's end
            raise argparse.ArgumentTypeError(f"{path}: not UTF-8 text (byte {err.start}), expected a "
                                             "text file") from err
    return path


def output_file(text: str) -> Path:
    """A file that can be created: its folder exists and it is not a folder (argparse type)."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{path}: is a folder; give a file name")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise argparse.ArgumentTypeError(f"{path}: folder {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise argparse.ArgumentTypeError(f"{path}: folder {parent} is not writable")
    return path


def output_folder(text: str) -> Path:
    """A folder for several outputs: created if missing, but its parent must exist (argparse type)."""
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{path}: is a file; give a folder")
    if not path.exists() and not (path.parent if str(path.parent) else Path(".")).is_dir():
        raise argparse.ArgumentTypeError(f"{path}: folder {path.parent} does not exist")
    return path


# -- numbers ------------------------------------------------------------------------------------


def _describe(minimum: float | None, maximum: float | None, above: bool, below: bool) -> str:
    parts = []
    if minimum is not None:
        parts.append(f"{'>' if above else '>='} {minimum:g}")
    if maximum is not None:
        parts.append(f"{'<' if below else '<='} {maximum:g}")
    return "a finite number" + (" " + " and ".join(parts) if parts else "")


def number(minimum: float | None = None, maximum: float | None = None, *, above: bool = False,
           below: bool = False, unit: str = "") -> Callable[[str], float]:
    """A finite float in a range (``above``/``below``: strict bounds), as an argparse type."""
    allowed = _describe(minimum, maximum, above, below) + (f" ({unit})" if unit else "")

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError as err:
            raise argparse.ArgumentTypeError(f"value {text!r} not allowed; expected {allowed}") from err
        ok = math.isfinite(value)
        if ok and minimum is not None:
            ok = value > minimum if above else value >= minimum
        if ok and maximum is not None:
            ok = value < maximum if below else value <= maximum
        if not ok:
            raise argparse.ArgumentTypeError(f"value {text!r} not allowed; expected {allowed}")
        return value

    parse.__name__ = "number"
    return parse


def integer(minimum: int | None = None, maximum: int | None = None) -> Callable[[str], int]:
    """An int in a range, as an argparse type."""
    allowed = "an integer" + (f" >= {minimum}" if minimum is not None else "") + (
        f"{' and' if minimum is not None else ''} <= {maximum}" if maximum is not None else "")

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError as err:
            raise argparse.ArgumentTypeError(f"value {text!r} not allowed; expected {allowed}") from err
        if (minimum is not None and value < minimum) or (maximum is not None and value > maximum):
            raise argparse.ArgumentTypeError(f"value {text!r} not allowed; expected {allowed}")
        return value

    parse.__name__ = "integer"
    return parse


latitude_deg = number(-90.0, 90.0, unit="degrees")
longitude_deg = number(-180.0, 360.0, unit="degrees")
# Heights a land vehicle or an aircraft can have (ellipsoidal; the Dead Sea shore is -430 m MSL,
# geoid undulations reach -106 m; airliners cruise below 13 km).
height_m = number(-1000.0, 20000.0, unit="metres above the WGS-84 ellipsoid")


@dataclass(frozen=True)
class TimeSpec:
    """A time on the command line: a full GPS time, or a time of week to resolve against the data."""

    gps_ns: int | None = None
    tow_ns: int | None = None

    def resolve(self, reference_ns: int) -> int:
        if self.gps_ns is not None:
            return self.gps_ns
        assert self.tow_ns is not None
        week = reference_ns // NS_PER_WEEK
        t = week * NS_PER_WEEK + self.tow_ns
        # the time of week nearest the data (a window may start just before a week boundary)
        if t - reference_ns > NS_PER_WEEK // 2:
            t -= NS_PER_WEEK
        elif reference_ns - t > NS_PER_WEEK // 2:
            t += NS_PER_WEEK
        return t

    def __str__(self) -> str:
        from insgps_ros.nav.gpstime import to_week_tow

        if self.gps_ns is None:
            return f"tow {(self.tow_ns or 0) / NS_PER_S:g} s"
        week, tow = to_week_tow(self.gps_ns)
        return f"{week}:{tow:g}"


def gps_time(text: str) -> TimeSpec:
    """``WEEK:TOW`` (``2320:116400``), a GPS time of week in seconds (resolved against the data's
    week), or an ISO 8601 UTC time (``2024-06-24T08:20:00Z``) (argparse type)."""
    text = text.strip()
    bad = (f"value {text!r} not allowed; expected WEEK:TOW, seconds of week (0..604800), or an ISO "
           "8601 UTC time (2024-06-24T08:20:00Z)")
    try:
        if ":" in text and "T" not in text and "-" not in text:
            week, tow = text.split(":", 1)
            tow_s = float(tow)
            if not (int(week) >= 0 and math.isfinite(tow_s) and 0.0 <= tow_s < NS_PER_WEEK / NS_PER_S):
                raise ValueError(text)
            return TimeSpec(gps_ns=from_week_tow(int(week), tow_s))
        if "T" in text or "-" in text[1:]:
            when = dt.datetime.fromisoformat(text.replace("Z", "+00:00"))
            if when.tzinfo is None:
                when = when.replace(tzinfo=dt.UTC)
            unix_ns = round(when.timestamp() * NS_PER_S)
            if unix_ns < GPS_EPOCH_UNIX_S * NS_PER_S:
                raise ValueError("before the GPS epoch")
            return TimeSpec(gps_ns=from_unix_ns(unix_ns))
        tow_s = float(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(bad) from err
    if not (math.isfinite(tow_s) and 0.0 <= tow_s < NS_PER_WEEK / NS_PER_S):
        raise argparse.ArgumentTypeError(bad)
    return TimeSpec(tow_ns=round(tow_s * NS_PER_S))


@dataclass(frozen=True)
class TimeWindow:
    """``--start`` / ``--end`` (either may be None)."""

    start: TimeSpec | None = None
    end: TimeSpec | None = None

    def bounds(self, reference_ns: int) -> tuple[int | None, int | None]:
        return (None if self.start is None else self.start.resolve(reference_ns),
                None if self.end is None else self.end.resolve(reference_ns))

    def select(self, items: Iterable[T], time_of: Callable[[T], int]) -> Iterator[T]:
        """The items inside the window (times of week resolved against the first item), in order."""
        bounds: tuple[int | None, int | None] | None = None
        for item in items:
            t = time_of(item)
            if bounds is None:
                bounds = self.bounds(t)
            start, end = bounds
            if end is not None and t > end:
                break
            if start is None or t >= start:
                yield item

    def __str__(self) -> str:
        return f"{self.start or 'start'} .. {self.end or 'end'}"

    @property
    def is_open(self) -> bool:
        return self.start is None and self.end is None


def add_time_window(parser: argparse.ArgumentParser, what: str = "epochs") -> None:
    parser.add_argument("--start", type=gps_time, metavar="TIME",
                        help=f"first of the {what} used: WEEK:TOW, seconds of week, or ISO 8601 UTC")
    parser.add_argument("--end", type=gps_time, metavar="TIME", help=f"last of the {what} used (same forms)")


def time_window(args: argparse.Namespace) -> TimeWindow:
    window = TimeWindow(getattr(args, "start", None), getattr(args, "end", None))
    s, e = window.start, window.end
    if s is not None and e is not None:
        both_full = s.gps_ns is not None and e.gps_ns is not None and e.gps_ns < s.gps_ns
        both_tow = s.tow_ns is not None and e.tow_ns is not None and e.tow_ns < s.tow_ns
        if both_full or both_tow:
            raise UsageError(f"--end {e} is before --start {s}")
    return window


# -- parameters ---------------------------------------------------------------------------------


def parse_set(text: str) -> tuple[str, str, object]:
    """``--set NODE.KEY=VALUE`` (argparse type)."""
    from insgps_ros.params.spec import ConfigError, parse_override

    try:
        return parse_override(text)
    except ConfigError as err:
        raise argparse.ArgumentTypeError(str(err)) from err


def check_sets(args: argparse.Namespace, nodes: tuple[str, ...]) -> None:
    """Every ``--set`` names a node the command reads (others would be silently ignored)."""
    for node, key, _ in getattr(args, "set", None) or []:
        if node not in nodes:
            readable = ", ".join(nodes) if nodes else "none (this command reads no parameter file)"
            raise UsageError(f"--set {node}.{key}: this command reads no node {node!r}; "
                             f"its nodes: {readable}")


def overrides(args: argparse.Namespace, node: str) -> dict[str, object]:
    """The ``--set`` values of ``node``, for the node's loader."""
    return {key: value for n, key, value in getattr(args, "set", None) or [] if n == node}
