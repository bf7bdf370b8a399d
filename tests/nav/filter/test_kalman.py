"""Joseph-form update and the eq. 5.20 gate with blunder attribution on double differences."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from insgps_ros.nav.filter import kalman


def _dd_set(
    n_sats: int, blunder: dict[int, float], rng: np.random.Generator, sigma: float = 1.0
) -> tuple[kalman.MeasurementSet, np.ndarray]:
    """DD rows against satellite 0 (the reference) of a 3-state position problem; blunders per satellite."""
    p = np.eye(3) * 0.5**2
    x = rng.normal(0.0, 0.5, 3)
    u = rng.normal(size=(n_sats, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    sd_noise = rng.normal(0.0, sigma / np.sqrt(2), n_sats)
    sd = u @ x + sd_noise
    for s, b in blunder.items():
        sd[s] += b
    d = np.hstack([-np.ones((n_sats - 1, 1)), np.eye(n_sats - 1)])
    z = d @ sd
    h = d @ u
    r = d @ (np.eye(n_sats) * sigma**2 / 2) @ d.T
    faults = d.copy()
    labels = tuple(f"G{j:02d}-G00" for j in range(1, n_sats))
    sources = tuple(f"G{j:02d}" for j in range(n_sats))
    return kalman.MeasurementSet("dd_pseudorange", 0, z, h, r, labels, faults, sources), p


def test_joseph_equals_the_textbook_update() -> None:
    rng = np.random.default_rng(1)
    m, p = _dd_set(7, {}, rng)
    dx, p_new, s = kalman.joseph_update(p, m)
    s_ref = m.h @ p @ m.h.T + m.r
    k = p @ m.h.T @ np.linalg.inv(s_ref)
    np.testing.assert_allclose(s, s_ref, atol=1e-12)
    np.testing.assert_allclose(dx, k @ m.z, atol=1e-12)
    np.testing.assert_allclose(p_new, (np.eye(3) - k @ m.h) @ p, atol=1e-12)
    assert np.all(np.linalg.eigvalsh(p_new) > 0)


@pytest.mark.parametrize("bad", [0, 3])
def test_a_50_m_blunder_costs_one_satellite_even_on_the_reference(bad: int) -> None:
    rng = np.random.default_rng(7)
    m, p = _dd_set(8, {bad: 50.0}, rng)
    dx, _, res = kalman.update(p, m, 3.0, max_rejected=2)
    assert res.rejected_sources == [f"G{bad:02d}"]
    assert res.accepted_rows == 6
    assert all(f"G{bad:02d}" not in lb for lb in res.labels)
    if bad == 0:  # re-referenced: the other satellites' rows survive, against a new reference
        assert all(lb.endswith(res.labels[0].split("-")[1]) for lb in res.labels)
    assert np.all(np.abs(res.normalized) <= 3.0)
    assert res.nis == pytest.approx(float(res.z @ np.linalg.solve(res.s, res.z)))
    assert np.linalg.norm(dx) < 1.0  # the update used the clean satellites only


def test_too_many_bad_satellites_reject_the_epoch() -> None:
    rng = np.random.default_rng(3)
    m, p = _dd_set(7, {1: 40.0, 2: -35.0, 4: 60.0}, rng)
    dx, p_new, res = kalman.update(p, m, 3.0, max_rejected=2)
    assert res.accepted_rows == 0 and np.all(dx == 0.0) and p_new is p
    assert len(res.rejected_sources) == 3


def test_the_gate_uses_the_epochs_own_noise_when_r_is_inflated() -> None:
    rng = np.random.default_rng(5)
    m, p = _dd_set(7, {3: 12.0}, rng)
    inflated = kalman.MeasurementSet(
        m.kind, m.gps_ns, m.z, m.h, m.r * 36.0, m.labels, m.faults, m.sources, m.r
    )
    _, _, res = kalman.update(p, inflated, 3.0)
    assert res.rejected_sources == ["G03"]  # 12 m is 17 sigma of the epoch's own noise
    no_gate_r = kalman.MeasurementSet(m.kind, m.gps_ns, m.z, m.h, m.r * 36.0, m.labels, m.faults, m.sources)
    _, _, res2 = kalman.update(p, no_gate_r, 3.0)
    assert res2.rejected_sources == []  # with the inflated R it would pass


def test_update_many_equals_sequential_updates() -> None:
    rng = np.random.default_rng(9)
    a, p = _dd_set(6, {}, rng)
    b, _ = _dd_set(5, {}, rng)
    b = kalman.MeasurementSet("dd_range_rate", 0, b.z, b.h, b.r, b.labels, b.faults, b.sources)
    dx, p_joint, res = kalman.update_many(p, [(a, 3.0), (b, 3.0)])
    dx1, p1, _ = kalman.update(p, a, 3.0)
    # the second update at the corrected state: the innovation loses the first correction
    b2 = kalman.MeasurementSet(b.kind, 0, b.z - b.h @ dx1, b.h, b.r, b.labels, b.faults, b.sources)
    dx2, p2, _ = kalman.update(p1, b2, 3.0)
    np.testing.assert_allclose(p_joint, p2, atol=1e-12)
    np.testing.assert_allclose(dx, dx1 + dx2, atol=1e-12)
    assert [r.kind for r in res] == ["dd_pseudorange", "dd_range_rate"]


def _undifferenced_set(
    n_sats: int, blunder: dict[int, float], rng: np.random.Generator, w_test: bool
) -> tuple[kalman.MeasurementSet, np.ndarray]:
    """Undifferenced pseudoranges of a 3-state position + receiver clock problem, the clock just
    reset (100 m prior, as process.py does on a mode switch), 3 m noise; blunders per satellite."""
    p = np.diag([0.5**2, 0.5**2, 0.5**2, 100.0**2])
    u = rng.normal(size=(n_sats, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    h = np.hstack([u, np.ones((n_sats, 1))])
    z = rng.normal(0.0, 3.0, n_sats) + h @ rng.normal(0.0, np.sqrt(np.diag(p)))
    for s, b in blunder.items():
        z[s] += b
    labels = tuple(f"G{j:02d}" for j in range(n_sats))
    return kalman.MeasurementSet("pseudorange", 0, z, h, np.eye(n_sats) * 9.0, labels, np.eye(n_sats), labels,
                                 w_test=w_test), p


def test_a_satellite_clock_error_hidden_in_a_fresh_receiver_clock_is_found_by_the_w_test() -> None:
    """150 m on one satellite against a clock known to 100 m: every row passes the row test of
    eq. 5.20 (S_ii is dominated by the clock), the w-test of the full S finds the satellite."""
    hits = 0
    for seed in range(20):
        m, p = _undifferenced_set(6, {2: 150.0}, np.random.default_rng(seed), w_test=False)
        blind = kalman.update(p, m, 3.0, max_rejected=2)[2]
        m_w, _ = _undifferenced_set(6, {2: 150.0}, np.random.default_rng(seed), w_test=True)
        dx, _, res = kalman.update(p, m_w, 3.0, max_rejected=2)
        hits += not blind.rejected_sources
        assert res.rejected_sources == ["G02"], (seed, res.rejected_sources)
        assert res.accepted_rows == 5
        assert np.linalg.norm(dx[:3]) < 3.0  # the position not dragged by the bad satellite
    assert hits >= 15  # the row test alone is blind to it (the bug the w-test fixes)


def test_the_w_test_passes_clean_data_and_needs_three_sources() -> None:
    false_alarms = 0
    for seed in range(200):
        m, p = _undifferenced_set(6, {}, np.random.default_rng(seed), w_test=True)
        false_alarms += bool(kalman.update(p, m, 3.0, max_rejected=2)[2].rejected_sources)
    assert false_alarms <= 4  # 3 sigma on 6 sources: ~1.6 % expected
    m, p = _undifferenced_set(2, {1: 150.0}, np.random.default_rng(0), w_test=True)
    res = kalman.update(p, m, 3.0, max_rejected=2)[2]
    assert res.accepted_rows == 2  # two sources with a common-mode clock: not identifiable, not guessed


def test_the_summary_keeps_what_innovations_csv_and_the_report_read(tmp_path: Path) -> None:
    """A post-mission run keeps UpdateSummary objects: the same innovations, sigmas, normalized
    innovations, rejections and counts as the full result (and innovations.csv byte-identical)."""
    from insgps_ros.io.innovations_csv import write_innovations

    rng = np.random.default_rng(7)
    m, p = _dd_set(8, {3: 50.0}, rng)
    _, _, res = kalman.update(p, m, 3.0, max_rejected=2)
    summary = kalman.UpdateSummary.of(res)
    assert (summary.kind, summary.gps_ns, summary.labels, summary.nis) == (res.kind, res.gps_ns, res.labels,
                                                                          res.nis)
    assert np.array_equal(summary.z, res.z) and np.array_equal(summary.normalized, res.normalized)
    assert np.array_equal(summary.sigma, np.sqrt(np.diag(res.s)))
    assert summary.accepted_rows == res.accepted_rows == 6 and summary.offered_rows == res.offered_rows == 7
    assert list(summary.rejected_sources) == res.rejected_sources == ["G03"]
    assert list(summary.rejected_rows) == res.rejected_rows
    write_innovations(tmp_path / "full.csv", [res])
    write_innovations(tmp_path / "summary.csv", [summary])
    assert (tmp_path / "full.csv").read_bytes() == (tmp_path / "summary.csv").read_bytes()
