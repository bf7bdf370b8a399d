"""Turning one satellite's RINEX observation fields into :class:`SignalObservation` objects.

A RINEX observation field is 16 characters: the value (F14.3), the loss-of-lock indicator (LLI,
one digit) and the signal-strength indicator (one digit, unused here). Values are divided by the
header's SYS / SCALE FACTOR. Code types map to fields: C -> pseudorange_m, L -> carrier_phase_cycles,
D -> doppler_hz, S -> cn0_dbhz (as the file gives it: dB-Hz for RINEX 3 "SIGNAL STRENGTH UNIT DBHZ";
RINEX 2 S values are receiver-defined). Other types (X channel numbers) are ignored.

LLI on a carrier phase: bit 0 (loss of lock since the previous epoch) -> ``cycle_slip``. Half-cycle
flag: RINEX 3 bit 1 means "half-cycle ambiguity possible" -> ``half_cycle_resolved = False``;
RINEX 2 bit 1 means "wavelength factor opposite to the header's WAVELENGTH FACT L1/2", and a
wavelength factor of 2 (squaring receiver) -> ``half_cycle_resolved = False``.
An epoch flag 1 (power failure before this epoch) marks every carrier phase of the epoch as slipped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from insgps_ros.io.rinex.codes import OBSERVABLE_TYPES, carrier_frequency_hz
from insgps_ros.io.rinex.header import HeaderParser, RinexHeader
from insgps_ros.io.rinex.stats import ReadStats
from insgps_ros.nav.gnss.types import GnssSystem, ObservationEpoch, ReceiverRole, SignalObservation

FIELD_WIDTH = 16
_VALUE_WIDTH = 14
_ATTRIBUTE = {"C": "pseudorange_m", "L": "carrier_phase_cycles", "D": "doppler_hz", "S": "cn0_dbhz"}
# the SignalObservation fields decode fills, in the order of its positional arguments after the signal
_SLOTS = ("pseudorange_m", "carrier_phase_cycles", "doppler_hz", "cn0_dbhz")
_NAN = math.nan


@dataclass(frozen=True, slots=True)
class Column:
    index: int              # position of the field in the satellite's record
    type_letter: str        # C, L, D or S
    signal: str             # "1C"
    attribute: str          # SignalObservation field name
    scale: float            # divide the stored value by this


class SystemLayout:
    """The observation columns of one system, from the header; with ``signals`` only the
    columns of those signals and the carrier phases of every signal (the others are read past
    without decoding)."""

    def __init__(self, header: RinexHeader, letter: str, signals: frozenset[str] | None = None) -> None:
        self.letter = letter
        self.system = GnssSystem.from_rinex_letter(letter)
        codes = header.obs_types.get(letter, [])
        self.n_fields = len(codes)
        self.columns = [
            Column(i, code[0], code[1:], _ATTRIBUTE[code[0]], header.scale_factor(letter, code))
            for i, code in enumerate(codes)
            if code is not None and code[0] in OBSERVABLE_TYPES
            and (signals is None or code[1:] in signals or code[0] == "L")
        ]
        self.glonass_k = header.glonass_k
        self.rinex3 = header.is_rinex3
        self.wavelength_factors = header.wavelength_factors
        self.wavelength_factors_sat = header.wavelength_factors_sat
        self._freq: dict[tuple[str, int], float] = {}
        # per column, what decode needs, looked up once (decode runs per satellite and epoch):
        # (field start, value end, signal, slot of the value in _SLOTS, scale, is phase, column)
        self._fields = [(col.index * FIELD_WIDTH, col.index * FIELD_WIDTH + _VALUE_WIDTH, col.signal,
                         _SLOTS.index(col.attribute), col.scale, col.type_letter == "L", col)
                        for col in self.columns]

    def frequency_hz(self, signal: str, prn: int) -> float:
        key = (signal, prn)
        freq = self._freq.get(key)
        if freq is None:
            k = self.glonass_k.get(prn) if self.letter == "R" else None
            freq = self._freq[key] = carrier_frequency_hz(self.letter, signal, k)
        return freq

    def decode(self, prn: int, data: str, line_no: int, stats: ReadStats,
               power_failure: bool) -> list[SignalObservation]:
        """One satellite's fields (concatenated, 16 characters each) -> its signals, in the order of
        each signal's first readable field."""
        values: dict[str, list[float]] = {}       # signal -> _SLOTS values
        llis: dict[str, int] = {}                 # signal -> LLI of its carrier phase
        for start, end, signal, slot, scale, is_phase, col in self._fields:
            text = data[start:end]
            if not text or text.isspace():
                continue
            try:
                value = float(text) / scale
            except ValueError:
                stats.skip("unreadable observation value", line_no,
                           f"{self.letter}{prn:02d} {col.type_letter}{signal} = {text.strip()!r}")
                continue
            row = values.get(signal)
            if row is None:
                row = values[signal] = [_NAN, _NAN, _NAN, _NAN]
            row[slot] = value
            if is_phase:
                lli_char = data[end:end + 1]
                llis[signal] = int(lli_char) if lli_char.isdigit() else 0
        out = []
        system = self.system
        for signal, (pr, phase, doppler, cn0) in values.items():
            obs = SignalObservation(system, prn, signal, pr, phase, doppler, cn0, _NAN,
                                    self.frequency_hz(signal, prn))
            lli = llis.get(signal)
            if lli is not None:
                obs.cycle_slip = bool(lli & 1) or power_failure
                obs.half_cycle_resolved = self._half_cycle_resolved(prn, signal, lli)
            out.append(obs)
        return out

    def _half_cycle_resolved(self, prn: int, signal: str, lli: int) -> bool:
        if self.rinex3:
            return not lli & 2
        factors = self.wavelength_factors_sat.get(f"{self.letter}{prn:02d}", self.wavelength_factors)
        band = 0 if signal[0] == "1" else 1 if signal[0] == "2" else -1
        factor = factors[band] if band >= 0 else 1
        if lli & 2:
            factor = 1 if factor == 2 else 2
        return factor != 2


@dataclass
class ObsEvent:
    """An epoch-flag 2-5 event: 2 antenna starts moving, 3 new site occupation (header records
    follow), 4 header information follows, 5 external event (its time is significant)."""

    gps_ns: int | None                  # None when the file leaves the event time blank
    flag: int
    line_no: int
    records: list[str]


class ObsContext:
    """State shared by the RINEX 2 and 3 body readers: header, layouts, counters, output tags."""

    def __init__(self, header: RinexHeader, parser: HeaderParser, stats: ReadStats,
                 role: ReceiverRole, receiver_id: str, systems: frozenset[str] | None,
                 signals: dict[str, frozenset[str]] | None = None) -> None:
        self.header = header
        self.parser = parser
        self.stats = stats
        self.role = role
        self.receiver_id = receiver_id
        self.systems = systems
        self.signals = signals or {}          # letter -> the only signals decoded (absent: all)
        self.events: list[ObsEvent] = []
        self.layouts: dict[str, SystemLayout] = {}
        self.rebuild()

    def rebuild(self) -> None:
        """(Re)derive the column layouts after the header changed."""
        self.layouts = {}
        for letter in self.header.obs_types:
            try:
                self.layouts[letter] = SystemLayout(self.header, letter, self.signals.get(letter))
            except ValueError:
                self.stats.skip("observation types of an unknown system", self.header.end_line,
                                repr(letter))

    def wanted(self, letter: str) -> bool:
        return self.systems is None or letter in self.systems

    def special_records(self, flag: int, gps_ns: int | None, line_no: int,
                        records: list[tuple[int, str]]) -> None:
        """Apply the header records of an event epoch and remember the event."""
        for rec_line_no, rec in records:
            label = rec[60:80].strip()
            if label and label != "END OF HEADER":
                self.parser.apply(rec, rec_line_no)
        if records:
            self.parser.close_types(records[-1][0])
            self.rebuild()
        self.events.append(ObsEvent(gps_ns, flag, line_no, [r for _, r in records]))

    def satellite(self, sat_text: str, default_letter: str, fields: str, line_no: int,
                  power_failure: bool) -> list[SignalObservation]:
        """One satellite's observation fields (RINEX 2 or 3) -> its signals; bad ids skipped, counted."""
        try:
            letter, prn = parse_sat_id(sat_text, default_letter=default_letter)
        except ValueError as err:
            self.stats.skip("unreadable satellite id", line_no, str(err))
            return []
        if not self.wanted(letter):
            return []
        layout = self.layouts.get(letter)
        if layout is None:
            self.stats.skip("satellite of a system without observation types", line_no, sat_text)
            return []
        return layout.decode(prn, fields, line_no, self.stats, power_failure)

    def epoch(self, gps_ns: int, flag: int, clock_s: float,
              observations: list[SignalObservation]) -> ObservationEpoch:
        self.stats.records_read += 1
        return ObservationEpoch(
            gps_ns=gps_ns, observations=observations, receiver_id=self.receiver_id, role=self.role,
            epoch_flag=flag, receiver_clock_bias_s=clock_s,
            clock_bias_applied=self.header.rcv_clock_offset_applied)


def parse_sat_id(text: str, default_letter: str = "G") -> tuple[str, int]:
    """'G05', 'G 5', ' 5' (RINEX 2 blank = GPS) -> ('G', 5). ValueError if malformed."""
    letter = text[0:1] if text[0:1] not in ("", " ") else default_letter
    digits = text[1:3]
    if not letter.isalpha() or not digits.strip().isdigit():
        raise ValueError(f"bad satellite id {text!r}")
    return letter, int(digits)
