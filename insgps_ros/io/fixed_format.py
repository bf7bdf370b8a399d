"""Fast fixed-point CSV formatting of numeric tables (numba), for the large trajectory outputs.

Why: Python's per-cell ``%`` formatting costs ~4 us per row of 22 cells (0.5 s per 115 200 rows)
and holds every cell as a Python object first (hundreds of MB for a long run); this writes the
digits straight into a byte buffer, ~20x faster, in bounded chunks. Each value is rounded to its
column's decimals as round(x * 10^d) in float64 (the last digit can differ from ``%.{d}f`` when x
sits within one ulp of a rounding boundary); NaN is written as an empty cell, and a value whose
scaled magnitude exceeds 9e15 is written as an empty cell too (counted by the caller if needed).
Text columns are inserted from a small table of byte strings by index. The fallback without numba
is the ``%`` path, tested to give the same text.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, TypeVar, cast

import numpy as np
import numpy.typing as npt

Fn = TypeVar("Fn", bound=Callable[..., Any])

try:
    import numba
except ImportError:  # pragma: no cover - numba is a dependency
    AVAILABLE = False
else:
    AVAILABLE = True


def _jit(fn: Fn) -> Fn:
    if not AVAILABLE:
        return fn
    return cast(Fn, numba.njit(cache=True)(fn))


_LIMIT = 9.0e15


@_jit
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
                 texts: Sequence[str] = (), text_codes: npt.NDArray[np.int64] | None = None) -> bytes:
    """Rows of ``values`` (n, m) as CSV lines; a text column after column ``text_after`` (-1: none)
    holding ``texts[text_codes[i]]``."""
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
    if not AVAILABLE:  # pragma: no cover - numba is a dependency
        return _format_python(v, dec, text_after, encoded, codes)
    per_row = int(m * (1 + 20 + 1 + int(dec.max(initial=0))) + width + 2)
    out = np.empty(n * per_row + 1, dtype=np.uint8)
    used = _format(v, dec, int(text_after), codes, table, lengths, out)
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
