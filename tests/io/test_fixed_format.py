"""The compiled fixed-point formatter against Python's own formatting (and its fallback path)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from insgps_ros.io import fixed_format as ff


@pytest.mark.parametrize("compiled", [True, False, None])
def test_matches_percent_formatting_on_typical_values(compiled: bool | None) -> None:
    rng = np.random.default_rng(3)
    n = 2000
    values = np.column_stack([np.full(n, 1590), 417600 + np.arange(n) / 64.0, 51.08 + rng.normal(0, 0.01, n),
                              -114.13 + rng.normal(0, 0.01, n), rng.normal(1100, 30, n), rng.normal(0, 10, n),
                              rng.uniform(0, 360, n), rng.integers(0, 12, n)])
    decimals = [0, 7, 9, 9, 4, 4, 5, 0]
    codes = rng.integers(0, 2, n)
    got = ff.format_table(values, decimals, 5, ["ins-dgps", "ins-free"], codes,
                          compiled=compiled).decode().splitlines()
    for i in range(n):
        cells = [f"{values[i, j]:.{d}f}" for j, d in enumerate(decimals)]
        cells.insert(6, ["ins-dgps", "ins-free"][codes[i]])
        assert got[i] == ",".join(cells), (i, got[i])


def test_nan_and_overflow_are_empty_and_negative_zero_has_no_sign() -> None:
    values = np.array([[np.nan, 1e300, -0.0000001, -2.5]])
    for compiled in (True, False):
        assert ff.format_table(values, [3, 3, 3, 1], compiled=compiled) == b",,0.000,-2.5\n"


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(min_value=-1e6, max_value=1e6, allow_nan=False), min_size=1, max_size=20),
       st.integers(min_value=0, max_value=8))
def test_compiled_equals_fallback(xs: list[float], d: int) -> None:
    v = np.array(xs)[:, None]
    codes = np.zeros(len(xs), dtype=np.int64)
    dec = np.array([d])
    assert ff.format_table(v, [d], compiled=True) == ff._format_python(v, dec, -1, [b""], codes)
    assert ff.format_table(v, [d]) == ff.format_table(v, [d], compiled=True)
    # and the value round-trips to within half a unit of the last decimal
    back = np.array([float(x) for x in ff.format_table(v, [d]).decode().split()])
    assert np.all(np.abs(back - v[:, 0]) <= 0.5 * 10.0**-d * (1 + 1e-9) + 1e-9 * np.abs(v[:, 0]))


def test_size_rule_and_compiled_path_is_numba() -> None:
    """The compiled path really is numba's (the size rule cannot hide a broken compiled path)."""
    assert ff._compiled_format() is not None
    assert type(ff._compiled_format()).__module__.startswith("numba")
    assert ff.COMPILED_MIN_ROWS > 1000
