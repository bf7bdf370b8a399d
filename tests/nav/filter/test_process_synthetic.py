"""The post-mission flow on a short simulated drive (synthetic orbits, no real data needed):
accuracy and consistency, degraded GPS (outage, blunder, few satellites, base gap), the heading
alignment from 180 deg, single-receiver and loosely coupled modes.

Bounds are from the first runs, with margin (measured: DD + heading smoothed position RMS
0.07/0.05/0.13 m, attitude 0.011/0.010/0.026 deg; forward 0.11/0.12/0.24 m, 0.04/0.03/0.03 deg).
"""

from __future__ import annotations

import copy
import dataclasses
import math
from collections import Counter

import numpy as np
import pytest

from insgps_ros.nav import earth
from insgps_ros.nav.filter import evaluation as ev
from insgps_ros.nav.filter import process as pr
from insgps_ros.nav.filter.kalman import UpdateSummary
from insgps_ros.nav.gpstime import NS_PER_S

from . import helpers


@pytest.fixture(scope="module")
def run() -> helpers.Run:
    return helpers.make_run()


def _at(t_s: float) -> int:
    return helpers.START_NS + round(t_s * NS_PER_S)


def _inputs(
    run: helpers.Run,
    remote: list[object] | None = None,
    master: list[object] | None = None,
    no_master: bool = False,
) -> pr.GnssInputs:
    return dataclasses.replace(
        run.inputs,
        remote=run.inputs.remote if remote is None else remote,
        master=None if no_master else (run.inputs.master if master is None else master),
    )


def test_dd_and_heading_accuracy_and_consistency(run: helpers.Run) -> None:
    res = pr.process(run.rows, helpers.options(), run.inputs, headings=run.headings)
    for sol, pos, att in ((res.smoothed, 0.25, 0.05), (res.forward, 0.5, 0.08)):
        assert sol is not None
        err = ev.errors(sol, run.reference)
        tab = ev.table(err)
        assert np.all(tab.pos_rms < pos), tab.pos_rms
        assert np.all(tab.att_rms < att), tab.att_rms
        assert np.all(tab.vel_rms < 0.03), tab.vel_rms
        c = ev.nees(sol, err)
        assert c.share_below_upper > 0.85, c
    assert set(res.smoothed.mode.tolist()) == {"ins-dgps"}  # type: ignore[union-attr]
    # the sigmas say how good it is: errors inside 3 sigma almost everywhere
    err = ev.errors(res.forward, run.reference)
    sd = res.forward.sd_enu_m[err.rows]
    assert np.mean(np.abs(err.pos[:, [1, 0, 2]]) < 3 * sd) > 0.97
    _sd_columns_are_the_covariance(res.forward)


def _sd_columns_are_the_covariance(sol: object) -> None:
    """The sd_ columns equal the 9x9 covariance mapped by numerical Jacobians of the output."""
    from insgps_ros.nav.attitude import quat_mult, quat_normalize, rotvec_to_quat
    from insgps_ros.nav.strapdown import to_geodetic

    for k in (100, 200):
        i = sol.p_nav_rows[k]  # type: ignore[attr-defined]
        pos, vel, q = sol.pos_e[i], sol.vel_e[i], sol.q_e_b[i]  # type: ignore[attr-defined]
        base = to_geodetic(pos[None], vel[None], q[None])
        m_rad, n_rad = earth.radii_of_curvature(float(base.lat_rad[0]))
        jac = np.zeros((9, 9))
        for j in range(9):
            d = np.zeros(9)
            d[j] = 1e-6
            g = to_geodetic(
                (pos + d[0:3])[None],
                (vel + d[3:6])[None],
                quat_normalize(quat_mult(rotvec_to_quat(d[6:9]), q))[None],
            )
            h = float(base.height_m[0])
            jac[:, j] = (
                np.array(
                    [
                        (g.lon_rad[0] - base.lon_rad[0]) * (n_rad + h) * np.cos(base.lat_rad[0]),
                        (g.lat_rad[0] - base.lat_rad[0]) * (m_rad + h),
                        g.height_m[0] - base.height_m[0],
                        *(g.vel_l[0] - base.vel_l[0]),
                        g.roll_rad[0] - base.roll_rad[0],
                        g.pitch_rad[0] - base.pitch_rad[0],
                        (g.heading_rad[0] - base.heading_rad[0] + np.pi) % (2 * np.pi) - np.pi,
                    ]
                )
                / 1e-6
            )
        want = np.sqrt(np.diag(jac @ sol.p_nav[k] @ jac.T))  # type: ignore[attr-defined]
        got = np.concatenate([sol.sd_enu_m[i], sol.sd_vel_enu[i], sol.sd_att_rad[i]])  # type: ignore[attr-defined]
        np.testing.assert_allclose(got, want, rtol=2e-3)


def test_outage_coasts_then_recovers_without_a_jump(run: helpers.Run) -> None:
    remote = [e for e in run.gnss.remote if not _at(150.0) <= e.gps_ns < _at(180.0)]
    res = pr.process(run.rows, helpers.options(), _inputs(run, remote))
    fwd = res.forward
    inside = (fwd.gps_ns > _at(152.0)) & (fwd.gps_ns < _at(180.0))
    assert set(fwd.mode[inside].tolist()) == {"ins-free"}
    sd_h = np.hypot(fwd.sd_enu_m[:, 0], fwd.sd_enu_m[:, 1])
    assert sd_h[inside][-1] > 3 * sd_h[fwd.gps_ns < _at(150.0)][-1]  # the covariance grows
    err = ev.errors(fwd, run.reference)
    h_err = np.hypot(err.pos[:, 0], err.pos[:, 1])
    t = err.gps_ns
    during = (t > _at(150.0)) & (t < _at(180.0))
    assert np.all(h_err[during] < 3 * sd_h[err.rows][during] + 0.1)  # the drift stays inside its sigma
    # recovery: the first update after the outage moves the solution by less than 3 sigma, and
    # 20 s later the error is back at the DGPS level
    i = int(np.searchsorted(fwd.gps_ns, _at(180.5)))
    step = np.hypot(*(np.diff(fwd.pos_e[i - 40 : i + 40], axis=0) @ helpers.enu(fwd.pos_e[i])[:, :2]).T).max()
    assert step < 3 * sd_h[i - 40] + 0.05
    assert np.all(h_err[t > _at(200.0)] < 0.6)


def test_a_50_m_blunder_is_rejected_per_satellite(run: helpers.Run) -> None:
    remote = copy.deepcopy(list(run.gnss.remote))
    k = next(i for i, e in enumerate(remote) if e.gps_ns >= _at(120.0))
    obs = sorted(remote[k].observations, key=lambda o: o.prn)
    obs[2].pseudorange_m += 50.0
    res = pr.process(run.rows, helpers.options(second_pass=False), _inputs(run, remote))
    hit = [
        r
        for r in res.first.results
        if r.kind == "dd_pseudorange" and abs(r.gps_ns - _at(120.0)) < NS_PER_S // 2
    ]
    assert len(hit) == 1 and list(hit[0].rejected_sources) == [f"G{obs[2].prn:02d}"]
    assert hit[0].accepted_rows == hit[0].offered_rows - 1
    err = ev.errors(res.forward, run.reference)
    near = np.abs(err.gps_ns - _at(121.0)) < 2 * NS_PER_S
    assert np.all(np.abs(err.pos[near]) < 0.6)


def test_fewer_than_four_satellites_still_update(run: helpers.Run) -> None:
    remote = copy.deepcopy(list(run.gnss.remote))
    for e in remote:
        if _at(100.0) <= e.gps_ns < _at(160.0):
            e.observations = sorted(e.observations, key=lambda o: o.prn)[:3]  # 2 DDs
    res = pr.process(run.rows, helpers.options(second_pass=False), _inputs(run, remote))
    few = [r for r in res.first.results if r.kind == "dd_pseudorange" and _at(101.0) < r.gps_ns < _at(159.0)]
    assert few and all(r.offered_rows == 2 for r in few)
    assert sum(r.accepted_rows for r in few) > 0.9 * 2 * len(few)
    err = ev.errors(res.forward, run.reference)
    assert np.all(np.hypot(err.pos[:, 0], err.pos[:, 1]) < 3.0)


def test_base_data_gap_falls_back_to_single_receiver(run: helpers.Run) -> None:
    master = [e for e in run.gnss.master if not _at(200.0) <= e.gps_ns < _at(230.0)]
    res = pr.process(run.rows, helpers.options(second_pass=False), _inputs(run, master=master))
    fwd = res.forward
    gap = (fwd.gps_ns > _at(201.0)) & (fwd.gps_ns < _at(229.0))
    assert set(fwd.mode[gap].tolist()) == {"ins-spp"}
    assert res.first.stats["epochs: single receiver"] >= 28
    err = ev.errors(fwd, run.reference)
    assert np.all(np.hypot(err.pos[:, 0], err.pos[:, 1]) < 3.0)
    assert set(fwd.mode[fwd.gps_ns > _at(235.0)].tolist()) == {"ins-dgps"}


def test_heading_aligns_from_180_degrees_with_the_gsf(run: helpers.Run) -> None:
    start = _at(55.0)  # 5 s before the van moves off
    ts = run.traj.sample_gps(np.array([start]))
    wrong = (float(ts.heading_rad[0]) + math.pi) % (2 * math.pi)
    res = pr.process(
        run.rows,
        helpers.options(second_pass=False, smooth=False, start_ns=start, initial_heading_rad=wrong),
        run.inputs,
    )
    err = ev.errors(res.forward, run.reference)
    h = np.abs(err.att[:, 2])
    assert res.first.stats["gsf: heading reset"] >= 1
    assert np.all(h[err.gps_ns > _at(150.0)] < 1.0), h[err.gps_ns > _at(150.0)].max()
    assert np.all(np.hypot(err.pos[:, 0], err.pos[:, 1])[err.gps_ns > _at(150.0)] < 1.0)


def test_single_receiver_mode(run: helpers.Run) -> None:
    res = pr.process(run.rows, helpers.options(), _inputs(run, no_master=True), headings=run.headings)
    assert res.mode == "single"
    assert res.smoothed is not None and set(res.smoothed.mode.tolist()) == {"ins-spp"}
    tab = ev.table(ev.errors(res.smoothed, run.reference))
    # no atmosphere or clock error is left in the synthetic data but receiver noise; the sigmas
    # of the undifferenced model are those of broadcast orbits and clocks
    assert np.all(tab.pos_rms < 2.0) and np.all(tab.vel_rms < 0.05) and np.all(tab.att_rms < 0.1), tab


def test_loosely_coupled_mode(run: helpers.Run) -> None:
    rng = np.random.default_rng(2)
    fixes = []
    for k, t in enumerate(run.gnss.sim.truth.gps_ns):
        if _at(150.0) <= t < _at(160.0):
            continue  # a 10 s gap in the receiver's fixes
        true_t = t - round(run.gnss.sim.truth.remote_clock_bias_s[k] * NS_PER_S)
        pos = run.gnss.sim.truth.remote_pos_e[k] + rng.normal(0, 0.3, 3)
        vel = run.gnss.sim.truth.remote_vel_e[k] + rng.normal(0, 0.03, 3)
        fixes.append(pr.ReceiverFix(true_t, pos, np.eye(3) * 0.09, vel, np.eye(3) * 0.03**2, 8))
    res = pr.process(run.rows, helpers.options(), None, fixes=fixes, headings=run.headings)
    assert res.mode == "loose"
    tab = ev.table(ev.errors(res.smoothed, run.reference))  # type: ignore[arg-type]
    assert np.all(tab.pos_rms < 0.3) and np.all(tab.vel_rms < 0.03) and np.all(tab.att_rms < 0.1), tab
    lat, _, _ = earth.ecef_to_geodetic(run.gnss.master_pos_e)
    assert abs(lat) > 0.5  # a real place, not the Earth's centre


def test_released_observations_and_update_summaries_leave_the_solution_unchanged(run: helpers.Run) -> None:
    """insgps process hands its observation epochs over (GnssInputs.release_after_passes): they are
    dropped after the passes, before the smoother and the outputs; the solution is the same to the
    bit, the caller's own lists are untouched, and every update is kept as a summary."""
    kept = pr.process(run.rows, helpers.options(), _inputs(run))
    handed = _inputs(run)
    handed.release_after_passes = True
    res = pr.process(run.rows, helpers.options(), handed)
    assert handed.remote == () and handed.master == ()
    assert len(run.inputs.remote) > 100 and run.inputs.master is not None and len(run.inputs.master) > 100
    assert res.smoothed is not None and kept.smoothed is not None and res.final is not res.first
    for a, b in ((kept.forward, res.forward), (kept.smoothed, res.smoothed)):
        for f in dataclasses.fields(a):
            assert np.array_equal(getattr(a, f.name), getattr(b, f.name)), f.name
    for p in (res.first, res.final):
        assert p.results and all(isinstance(r, UpdateSummary) for r in p.results)
    assert res.first.nis == kept.first.nis and len(res.first.nis) == len(res.first.results)


def test_the_second_pass_cache_is_bounded_and_the_solution_unchanged(run: helpers.Run) -> None:
    """The first pass keeps its prepared GNSS epochs for the second pass only up to
    second_pass_cache_s after its alignment (ekf.yaml): the second pass joins well before, so the
    solution is the one with every epoch kept, to the bit; the later epochs are not kept."""
    base = helpers.options()
    every = dataclasses.replace(base, filter=dataclasses.replace(base.filter, second_pass_cache_s=1e6))
    short = dataclasses.replace(base, filter=dataclasses.replace(base.filter, second_pass_cache_s=120.0))
    kept = pr.process(run.rows, every, _inputs(run))
    res = pr.process(run.rows, short, _inputs(run))
    assert res.final.splice_at is not None and res.first.aligned_ns is not None
    joined_ns = int(res.final.record.epochs[res.final.splice_at[0]].gps_ns)
    assert res.first.aligned_ns < joined_ns <= res.first.aligned_ns + 120 * NS_PER_S
    assert res.smoothed is not None and kept.smoothed is not None
    for a, b in ((kept.forward, res.forward), (kept.smoothed, res.smoothed)):
        for f in dataclasses.fields(a):
            assert np.array_equal(getattr(a, f.name), getattr(b, f.name)), f.name
    # what the first pass kept: nothing prepared more than an epoch or two (1 Hz) after the bound
    source = pr.GnssSource(_inputs(run), Counter())
    first = pr.ForwardPass(run.rows, _inputs(run), None, (), short, source)
    p1 = first.run()
    assert p1.aligned_ns is not None and source.cache
    last_kept = max(source.pairs[i][0].gps_ns for i in source.cache)
    assert last_kept <= p1.aligned_ns + 122 * NS_PER_S < int(source.pairs[-1][0].gps_ns)
