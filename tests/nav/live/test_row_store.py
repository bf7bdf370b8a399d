"""RowStore: appended in place, the same rows as concatenating the window every time; views kept."""

from __future__ import annotations

import numpy as np

from insgps_ros.nav.live.rows import RowStore

DT = 15_625_000


def _reference(keep_ns: int, blocks: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> list[tuple[
        np.ndarray, np.ndarray, np.ndarray, bool]]:
    """The store as it was: concatenate the whole window for each block, trim at 1.25 x keep."""
    t, w, f = np.empty(0, np.int64), np.empty((0, 3)), np.empty((0, 3))
    out = []
    for bt, bw, bf in blocks:
        joined = True
        if len(t) and len(bt) and int(bt[0]) - int(t[-1]) != DT:
            t, w, f = np.empty(0, np.int64), np.empty((0, 3)), np.empty((0, 3))
            joined = False
        t, w, f = np.concatenate([t, bt]), np.vstack([w, bw]), np.vstack([f, bf])
        if len(t) and int(t[-1]) - int(t[0]) > 1.25 * keep_ns:
            cut = int(np.searchsorted(t, int(t[-1]) - keep_ns))
            t, w, f = t[cut:], w[cut:], f[cut:]
        out.append((t, w, f, joined))
    return out


def test_row_store_equals_the_concatenated_window_and_keeps_old_views() -> None:
    rng = np.random.default_rng(7)
    keep_ns = 300 * DT
    blocks, t0 = [], 10 * DT
    for k in range(3000):
        m = int(rng.choice([0, 1, 1, 1, 2, 7]))
        if k % 700 == 699:
            t0 += 5 * DT   # a gap: the store restarts
        bt = t0 + DT * np.arange(m, dtype=np.int64)
        t0 += m * DT
        blocks.append((bt, rng.normal(size=(m, 3)), rng.normal(size=(m, 3))))
    store = RowStore(DT, keep_ns)
    views = []
    for (bt, bw, bf), (rt, rw, rf, rjoined) in zip(blocks, _reference(keep_ns, blocks), strict=True):
        assert store.add(bt, bw, bf) == rjoined
        rows = store.rows()
        np.testing.assert_array_equal(rows.gps_ns_end, rt)
        np.testing.assert_array_equal(rows.omega_ib_b, rw)
        np.testing.assert_array_equal(rows.f_b, rf)
        assert store.end_ns == (int(rt[-1]) if len(rt) else 0)
        views.append((rows, rt.copy(), rw.copy()))
    for rows, rt, rw in views[::37]:   # rows handed out earlier are not overwritten by later appends
        np.testing.assert_array_equal(rows.gps_ns_end, rt)
        np.testing.assert_array_equal(rows.omega_ib_b, rw)
