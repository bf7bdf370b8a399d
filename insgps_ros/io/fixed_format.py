"""Fast fixed-point CSV formatting of numeric tables (numba), for the large trajectory outputs.

Why: Python's per-cell ``%`` formatting costs ~4 us per row of 22 cells (0.5 s per 115 200 rows)
and holds every cell as a Python object first (hundreds of MB for a long run); this writes the
digits straight into a byte buffer, ~20x faster, in bounded chunks. Each value is rounded to its
column's decimals as round(x * 10^d) in float64 (the last digit can differ from ``%.{d}f`` when x
sits within one ulp of a rounding boundary); NaN is written as an empty cell, and a value whose
scaled magnitude exceeds 9e15 is written as an empty cell too (counted by the caller if needed).
Text columns are inserted from a small table of byte strings by index. The fallback without numba
is the ``%`` path, tested to give the same text.

Small tables (fewer than ``COMPILED_MIN_ROWS`` rows) take the Python path: importing numba and
loading the compiled function from its disk cache costs ~0.6-1.4 s of CPU per process (measured
2026-12-20 in ``insgps gnss`` on static_pair, 301 rows), the Python path ~25 us per row, so numba
is imported only when a table is large enough to repay it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import cast

import numpy as np
import numpy.typing as npt

_LIMIT = 9.0e15
COMPILED_MIN_ROWS = 20000
"""Below this many rows the Python path is cheaper than importing numba and loading the cache
(~0.6-1.4 s of CPU against ~25 us per row)."""

_compiled: Callable[..., int] | None = None
_numba_missing = False


def _compiled_format() -> Callable[..., int] | None:
    """The numba-compiled :func:`_format` (imported and loaded from the disk cache on first use),
    or None without numba."""
    global _compiled, _numba_missing
    if _compiled is None and not _numba_missing:
        try:
            import numba
        except ImportError:  # pragma: no cover - numba is a dependency
            _numba_missing = True
        else:
            _compiled = cast(Callable[..., int], numba.njit(cache=True)(_format))
    return _compiled


def _format(values: npt.NDArray[np.float64], decimals: npt.NDArray[np.int64], text_after: int,
            text_codes: npt.NDArray[np.int64], text_table: npt.NDArray[np.uint8],
            text_len: npt.NDArray[np.int64], out: npt.NDArray[np.uint8]) -> int:
    n, m = values.shape
    pos = 0
    digits = np.empty(24, dtype=np.uint8)
    for i in range(n):
        for j in range(m):
            if j > 0:
                out[pos] = 44  # ','
                pos += 1
            x = values[i, j]
            d = decimals[j]
            if x == x:  # not NaN
                scale = 10.0 ** d
                y = x * scale
                if abs(y) < _LIMIT:
                    q = np.int64(math.floor(abs(y) + 0.5))
                    if y < 0 and q != 0:
                        out[pos] = 45  # '-'
                        pos += 1
                    nd = 0
                    while q > 0 or nd <= d:
                        digits[nd] = 48 + q % 10
                        q //= 10
                        nd += 1
                    for k in range(nd - 1, -1, -1):
                        out[pos] = digits[k]
                        pos += 1
                        if k == d and d > 0:
                            out[pos] = 46  # '.'
                            pos += 1
            if j == text_after:
                out[pos] = 44
                pos += 1
                c = text_codes[i]
                for k in range(text_len[c]):
                    out[pos] = text_table[c, k]
                    pos += 1
        out[pos] = 10  # '\n'
        pos += 1
    return pos


def format_table(values: npt.NDArray[np.float64], decimals: Sequence[int], text_after: int = -1,
                 texts: Sequence[str] = (), text_codes: npt.NDArray[np.int64] | None = None,
                 compiled: bool | None = None) -> bytes:
    """Rows of ``values`` (n, m) as CSV lines; a text column after column ``text_after`` (-1: none)
    holding ``texts[text_codes[i]]``. ``compiled``: use the numba path (True), the Python path
    (False), or choose by size (None: compiled from ``COMPILED_MIN_ROWS`` rows); same text."""
    v = np.ascontiguousarray(values, dtype=np.float64)
    n, m = v.shape
    dec = np.asarray(decimals, dtype=np.int64)
    if len(dec) != m:
        raise ValueError(f"format_table: {len(dec)} decimals for {m} columns")
    codes = np.zeros(n, dtype=np.int64) if text_codes is None else np.asarray(text_codes, dtype=np.int64)
    encoded = [t.encode() for t in texts] or [b""]
    width = max(1, max(len(t) for t in encoded))
    table = np.zeros((len(encoded), width), dtype=np.uint8)
    lengths = np.array([len(t) for t in encoded], dtype=np.int64)
    for k, t in enumerate(encoded):
        table[k, :len(t)] = np.frombuffer(t, dtype=np.uint8)
    use_compiled = n >= COMPILED_MIN_ROWS if compiled is None else compiled
    fast = _compiled_format() if use_compiled else None
    if fast is None:
        return _format_python(v, dec, text_after, encoded, codes)
    per_row = int(m * (1 + 20 + 1 + int(dec.max(initial=0))) + width + 2)
    out = np.empty(n * per_row + 1, dtype=np.uint8)
    used = fast(v, dec, int(text_after), codes, table, lengths, out)
    return out[:used].tobytes()


def _format_python(values: npt.NDArray[np.float64], dec: npt.NDArray[np.int64], text_after: int,
                   texts: list[bytes], codes: npt.NDArray[np.int64]) -> bytes:
    lines = []
    for i in range(values.shape[0]):
        cells = []
        for j in range(values.shape[1]):
            x = float(values[i, j])
            scale = 10.0 ** int(dec[j])
            if math.isnan(x) or abs(x * scale) >= _LIMIT:
                cells.append("")
            else:
                q = math.floor(abs(x * scale) + 0.5)
                sign = "-" if x * scale < 0 and q != 0 else ""
                d = int(dec[j])
                s = str(int(q)).rjust(d + 1, "0")
                cells.append(sign + (s[:-d] + "." + s[-d:] if d > 0 else s))
            if j == text_after:
                cells.append(texts[int(codes[i])].decode())
        lines.append(",".join(cells) + "\n")
    return "".join(lines).encode()
