"""Raw samples at their own times onto the exact GPS grid."""

from __future__ import annotations

import numpy as np
import pytest

from insgps_ros.nav.errors import NavError
from insgps_ros.nav.live.resample import GridResampler

T = 1_562_500


def test_a_fast_clock_is_resampled_exactly_for_slow_signals_and_split_blocks_agree() -> None:
    """640.064 Hz samples (a 100 ppm fast clock) of a 1 Hz sine, in blocks of 10: the grid values
    equal the sine at the grid times to the interpolation error, and any block split gives the same."""
    period = T * (1 - 1e-4)
    t = (1_000_000_000_000 + 777 + np.arange(6400) * period).astype(np.int64)
    v = np.column_stack([np.sin(2 * np.pi * (t - t[0]) / 1e9), np.arange(6400.0)])
    outs = []
    for size in (10, 37, 6400):
        r = GridResampler(T)
        parts = [r.process(t[i : i + size], v[i : i + size]) for i in range(0, len(t), size)]
        grid = np.concatenate([g for p in parts for g, _ in p])
        vals = np.concatenate([x for p in parts for _, x in p])
        outs.append((grid, vals))
    grid, vals = outs[0]
    assert np.all(np.diff(grid) == T) and np.all(grid % T == 0)
    assert grid[0] >= t[0] and grid[-1] <= t[-1]
    np.testing.assert_allclose(vals[:, 0], np.sin(2 * np.pi * (grid - t[0]) / 1e9), atol=1e-4)
    for g, x in outs[1:]:
        np.testing.assert_array_equal(g, grid)
        np.testing.assert_allclose(x, vals, rtol=0, atol=1e-12)


def test_gaps_are_not_bridged() -> None:
    r = GridResampler(T)
    t = np.arange(0, 20) * T
    t = np.concatenate([t[:10], t[15:]]) + 100
    runs = r.process(t.astype(np.int64), np.ones((len(t), 2)))
    assert len(runs) == 2 and r.gaps == 1
    with pytest.raises(NavError, match="increase"):
        r.process(np.array([5], dtype=np.int64), np.ones((1, 2)))


def test_row_builder_survives_a_clock_jump_back() -> None:
    """The first PPS edge after a coarse-time start moves the tags back by up to a second: the rows
    start over instead of the node crashing (found in the two-namespace graph test)."""
    from insgps_ros.nav.imu.compensation import ImuCompensator
    from insgps_ros.nav.live.rows import RowBuilder
    from insgps_ros.params.imu_sampler import load_channels
    from insgps_ros.params.mechanization import load_mechanization

    mech = load_mechanization()
    channels, _ = load_channels()
    builder = RowBuilder(ImuCompensator(mech.design, mech.compensation, channels, mech.tolerance_ns), 60.0)
    volts = np.zeros((64, 7))
    volts[:, 6] = 2.98
    t0 = 1_400_000_000_000_000_000
    n1, joined1 = builder.add_samples(t0 + np.arange(64) * T, volts)
    n2, joined2 = builder.add_samples(t0 - 300_000_000 + np.arange(64) * T, volts)
    assert joined1 and not joined2 and builder.counts["time_jumps_back"] == 1
    assert builder.store.end_ns < t0                     # the rows restarted at the new times
    n3, joined3 = builder.add_samples(t0 - 300_000_000 + (64 + np.arange(64)) * T, volts)
    assert joined3 and n1 + n2 + n3 > 0
