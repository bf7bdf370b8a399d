"""RINEX observation files (2.11 and 3.x) -> a stream of :class:`ObservationEpoch`.

The source (a path, or any binary stream with ``read(n)``) is read line by line as it is iterated
(constant memory for any file size): open it with :func:`read_obs`, iterate, and look at
:attr:`ObsReader.stats` for what was skipped and why.
The version in the header chooses the body reader (:mod:`.obs2` or :mod:`.obs3`).
Each epoch's ``gps_ns`` is the receiver's time tag converted to GPS time exactly
(:mod:`.timesys`); observations that are blank in the file are simply absent (or ``nan`` in a
signal that has other observables).
"""

from __future__ import annotations

from collections.abc import Generator, Iterable, Iterator, Mapping
from contextlib import ExitStack
from types import TracebackType

from insgps_ros.io.errors import DataError
from insgps_ros.io.rinex import obs2, obs3
from insgps_ros.io.rinex.cursor import LineCursor
from insgps_ros.io.rinex.header import HeaderParser, RinexHeader, parse_header
from insgps_ros.io.rinex.obs_layout import ObsContext, ObsEvent
from insgps_ros.io.rinex.source import Source, open_rinex_text, source_name
from insgps_ros.io.rinex.stats import ReadStats
from insgps_ros.nav.gnss.types import GnssSystem, ObservationEpoch, ReceiverRole

SUPPORTED_VERSIONS = (2.0, 4.0)   # [2.0, 4.0): RINEX 2.xx and 3.xx observation files


def read_obs_header(source: Source) -> RinexHeader:
    """The header of a RINEX observation file or stream. DataError for one that is not."""
    with open_rinex_text(source) as lines:
        header, _, _ = parse_header(lines, source_name(source))
    _check_obs_header(header)
    return header


def _check_obs_header(header: RinexHeader) -> None:
    if header.file_type != "O":
        raise DataError(f"{header.path}:1: not an observation file (RINEX file type "
                        f"{header.file_type!r})")
    if not SUPPORTED_VERSIONS[0] <= header.version < SUPPORTED_VERSIONS[1]:
        raise DataError(f"{header.path}:1: RINEX observation version {header.version} not supported "
                        "(2.xx and 3.xx are)")
    if not header.obs_types:
        raise DataError(f"{header.path}:{header.end_line}: header lists no observation types")


class ObsReader(Iterator[ObservationEpoch]):
    """Iterator over the epochs of one RINEX observation file or stream.

    The source is opened and its ``header`` read when the reader is made (DataError for a bad
    one); the body is read lazily as epochs are requested, and the source is released when the
    epochs are exhausted, on :meth:`close`, or on leaving a ``with`` block. ``stats`` counts what was
    skipped (``strict=True`` raises a DataError at the first bad record instead); ``events`` lists
    epoch-flag 2-5 events; ``header`` follows the header records such events carry. ``systems``
    limits the output to some constellations (others are read past without decoding); ``signals``
    (system -> signal codes such as ``"1C"``) to some signals of a system: of the others only the
    carrier phase is decoded (what TDCP takes: each satellite's first carrier, whatever its
    signal); a system not named keeps every observable.
    """

    def __init__(self, source: Source, role: ReceiverRole = ReceiverRole.REMOTE,
                 receiver_id: str = "", *, strict: bool = False,
                 systems: Iterable[GnssSystem] | None = None,
                 signals: Mapping[GnssSystem, Iterable[str]] | None = None) -> None:
        self.name = source_name(source)
        self._stack = ExitStack()
        try:
            lines = self._stack.enter_context(open_rinex_text(source))
            header, body, n_lines = parse_header(lines, self.name)
            _check_obs_header(header)
        except BaseException:
            self._stack.close()
            raise
        self.header = header
        self.stats = ReadStats(self.name, strict=strict)
        letters = None if systems is None else frozenset(s.rinex_letter for s in systems)
        wanted = None if signals is None else {s.rinex_letter: frozenset(v) for s, v in signals.items()}
        self._ctx = ObsContext(header, HeaderParser(header), self.stats, role, receiver_id, letters, wanted)
        self.events: list[ObsEvent] = self._ctx.events
        self._cursor = LineCursor(body, n_lines)
        self._epochs: Generator[ObservationEpoch, None, None] | None = None

    def __iter__(self) -> ObsReader:
        return self

    def __next__(self) -> ObservationEpoch:
        if self._epochs is None:
            self._epochs = self._read()
        return next(self._epochs)

    def _read(self) -> Generator[ObservationEpoch, None, None]:
        reader = obs3.read_epochs if self.header.is_rinex3 else obs2.read_epochs
        try:
            yield from reader(self._cursor, self._ctx)
        finally:
            self._stack.close()

    def close(self) -> None:
        """Stop reading and release the source."""
        if self._epochs is not None:
            self._epochs.close()
        self._stack.close()

    def __enter__(self) -> ObsReader:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    def __del__(self) -> None:
        # A reader dropped unread must not leave a file open or a crx2rnx child running.
        stack = getattr(self, "_stack", None)
        if stack is not None:
            stack.close()


def read_obs(source: Source, role: ReceiverRole = ReceiverRole.REMOTE, receiver_id: str = "", *,
             strict: bool = False, systems: Iterable[GnssSystem] | None = None,
             signals: Mapping[GnssSystem, Iterable[str]] | None = None) -> ObsReader:
    """Stream the epochs of a RINEX 2.11/3.x observation file (plain or compressed) or byte stream.

    Returns an :class:`ObsReader` (an iterator of :class:`ObservationEpoch`; see its ``header``,
    ``stats`` and ``events``).
    """
    return ObsReader(source, role, receiver_id, strict=strict, systems=systems, signals=signals)
