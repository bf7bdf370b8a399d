"""Writers of small synthetic RINEX texts for behaviour tests (what real files rarely contain)."""

from __future__ import annotations

import math
from collections.abc import Sequence


def hdr(content: str, label: str) -> str:
    return f"{content:<60}{label}"


def field(value: float, lli: int | None = None, ssi: int | None = None) -> str:
    if math.isnan(value):
        return " " * 16
    return f"{value:14.3f}{'' if lli is None else lli:1}{'' if ssi is None else ssi:1}"


def obs3_header(types: dict[str, Sequence[str]], extra: Sequence[str] = ()) -> list[str]:
    lines = [hdr("     3.04           OBSERVATION DATA    M", "RINEX VERSION / TYPE"),
             hdr("TEST", "MARKER NAME"),
             hdr("  1000000.0000  2000000.0000  3000000.0000", "APPROX POSITION XYZ")]
    for system, codes in types.items():
        codes = list(codes)
        first, rest = codes[:13], codes[13:]
        lines.append(hdr(f"{system}  {len(codes):3d} " + " ".join(first), "SYS / # / OBS TYPES"))
        while rest:
            lines.append(hdr("       " + " ".join(rest[:13]), "SYS / # / OBS TYPES"))
            rest = rest[13:]
    lines.append(hdr("  2024     6    24     8    20    0.0000000     GPS", "TIME OF FIRST OBS"))
    lines.extend(extra)
    lines.append(hdr("", "END OF HEADER"))
    return lines


def epoch3(sec: float, sats: int, flag: int = 0, minute: int = 20, clock: str = "") -> str:
    line = f"> 2024 06 24 08 {minute:02d}{sec:11.7f}  {flag}{sats:3d}"
    if clock:
        line += " " * 6 + clock
    return line


def obs2_header(types: Sequence[str], system: str = "G", extra: Sequence[str] = ()) -> list[str]:
    lines = [hdr(f"     2.11           OBSERVATION DATA    {system}", "RINEX VERSION / TYPE"),
             hdr("TEST2", "MARKER NAME"),
             hdr(f"{len(types):6d}" + "".join(f"{t:>6}" for t in types[:9]), "# / TYPES OF OBSERV")]
    rest = list(types[9:])
    while rest:
        lines.append(hdr("      " + "".join(f"{t:>6}" for t in rest[:9]), "# / TYPES OF OBSERV"))
        rest = rest[9:]
    lines.append(hdr("  2010     3     5     0     0    0.0000000     GPS", "TIME OF FIRST OBS"))
    lines.extend(extra)
    lines.append(hdr("", "END OF HEADER"))
    return lines


def epoch2(sec: float, sats: Sequence[str], flag: int = 0, minute: int = 0,
           clock: float | None = None) -> list[str]:
    head = f" 10  3  5  0 {minute:2d}{sec:11.7f}  {flag}{len(sats):3d}"
    lines = [head + "".join(sats[:12])]
    if clock is not None:
        lines[0] = lines[0].ljust(68) + f"{clock:12.9f}"
    for i in range(12, len(sats), 12):
        lines.append(" " * 32 + "".join(sats[i:i + 12]))
    return lines


def sat_lines2(fields: Sequence[str]) -> list[str]:
    return ["".join(fields[i:i + 5]) for i in range(0, len(fields), 5)] or [""]
