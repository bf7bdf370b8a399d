"""GPS faults against the live filter (issue 14 item 2), faster than real time.

The ekf node's :class:`~insgps_ros.nav.live.filter.LiveFilter` and the mechanization node's
:class:`~insgps_ros.nav.live.realtime.RealtimeIns` (the objects the two nodes wrap, fed in time
order with the remote epochs 150 ms and the master's 400 ms late, as in tests/nav/live), on a
simulated 7-minute van drive (MotionPak model at 640 Hz, DGPS observables from the real broadcast
orbits of static_pair/base.nav), with faults injected into the observables by
:mod:`insgps_ros.nav.gnss.faults`:

- remote outages of 10, 30 and 60 s: the INS coasts, its covariance grows, at recovery the
  position error just before is inside 3 sigma on each axis (so is the jump), and after it the
  error is small again;
- fewer than 4 satellites (3, the strongest) for two minutes: the filter keeps using them (DD
  updates of 2 rows), the error stays inside 3 sigma;
- the base stream lost for 20 s and back: single-receiver updates meanwhile, DGPS after;
- a 50 m pseudorange blunder on one satellite: rejected by the innovation gate, no effect;
- one satellite's broadcast clock 150 m off while flagged healthy (the filter's ephemeris store is
  given it, the simulated receivers use the true one): the DDs cancel it (what DGPS is for), the
  single-receiver updates during the base loss reject it (the first one by Baarda's w-test: its
  receiver clock is fresh, see nav/filter/kalman.py);
- the reference satellite (the highest) removed from both receivers for good (it sets): the DDs go
  on with another reference, no jump.

This is the filter code the ekf node runs, driven without the DDS transport; the same faults in the
same order through the live graph's simulated receivers: tests/faults/test_graph_gnss_faults.py.
"""

from __future__ import annotations

import numpy as np
import pytest

from insgps_ros.nav import earth
from insgps_ros.nav.gnss import faults as gf
from insgps_ros.nav.gpstime import NS_PER_S
from insgps_ros.nav.live.filter import LiveFilter, LiveSettings
from insgps_ros.nav.live.realtime import RealtimeIns
from insgps_ros.nav.live.rows import RowBuilder
from tests.nav.live.helpers import feed, simulated_drive
from tests.nav.live.test_live import LEVER, _compensator, _gnss_inputs, _options

MINUTES = 7.0
OUTAGES = ((80.0, 90.0), (110.0, 140.0), (170.0, 230.0))
FEW_SATS = (250.0, 370.0, 3)
BASE_LOST = (375.0, 395.0)
BLUNDER = (400.0, 50.0)
SET_AT = 405.0
BAD_EPH_M = 150.0


@pytest.fixture(scope="module")
def run() -> dict[str, object]:
    sim = simulated_drive(MINUTES, LEVER)
    ephs, epoch, drive, settings, gnss = sim.ephs, sim.epoch, sim.drive, sim.settings, sim.gnss
    # the satellites: the highest at SET_AT (the DD reference) sets; another gets a bad clock
    at = next(e for e in gnss.remote if e.gps_ns >= epoch + SET_AT * NS_PER_S)
    by_cn0 = sorted(at.observations, key=lambda o: -o.cn0_dbhz)
    reference, bad_prn = by_cn0[0].prn, by_cn0[2].prn
    blunder_prn = by_cn0[1].prn
    faults = gf.GnssFaults(
        remote_outages_s=OUTAGES,
        master_outages_s=(BASE_LOST,),
        satellite_limit=(FEW_SATS,),
        pseudorange_blunders=((BLUNDER[0], blunder_prn, BLUNDER[1]),),
        removed_after=((SET_AT, reference),),
    )
    remote = gf.apply(gnss.remote, faults, epoch, remote=True)
    master = gf.apply(gnss.master, faults, epoch, remote=False)
    filter_ephs = [gf.bad_ephemeris(e, BAD_EPH_M) if e.prn == bad_prn else e for e in ephs]
    sc = {"ephs": filter_ephs, "drive": drive, "settings": settings}
    options = _options()
    lf = LiveFilter(options, _gnss_inputs(sc, [], []), RowBuilder(_compensator(), 120.0),
                    LiveSettings(max_master_wait_s=2.0, hold_s=0.2))
    rt = RealtimeIns(_compensator(), options.filter, options.strapdown, history_s=90.0, aided_timeout_s=3.0)
    results, outputs = feed(lf, rt, sim.blocks, remote, master)
    t = np.array([o.gps_ns for o in outputs])
    truth = drive.trajectory.sample_gps(t)
    rot = earth.dcm_e_l(truth.lat_rad[0], truth.lon_rad[0])
    err = np.einsum("ij,nj->ni", rot.T, np.array([o.pos_e for o in outputs]) - truth.pos_e)
    cov = np.array([rot.T @ o.covariance[:3, :3] @ rot for o in outputs])
    sig = np.sqrt(np.einsum("nii->ni", cov))
    return {"epoch": epoch, "t_s": (t - epoch) / 1e9, "err": err, "sig": sig, "results": results,
            "lf": lf, "rt": rt, "reference": reference, "bad": bad_prn, "blunder_prn": blunder_prn}


def _at(r: dict, s: float) -> int:  # type: ignore[type-arg]
    return int(np.searchsorted(r["t_s"], s))


def test_outages_covariance_grows_and_no_jump_beyond_3_sigma(run: dict) -> None:  # type: ignore[type-arg]
    err, sig = run["err"], run["sig"]
    lines = []
    growth: list[float] = []
    for a, b in OUTAGES:
        i0, i1 = _at(run, a + 1.0), _at(run, b + 0.1)  # b + 0.1 s: before the first epoch after it
        after = _at(run, b + 5.0)
        grown = float(np.linalg.norm(sig[i1]) / np.linalg.norm(sig[i0]))
        drift = np.abs(err[i1] - err[i0])               # what the INS drifted while coasting
        jump = np.abs(err[after] - err[i1])             # what the recovery moved
        lines.append(f"{b - a:.0f} s outage: sigma x{grown:.1f} (to {np.round(sig[i1], 2).tolist()} m), "
                     f"drift {np.round(drift, 2).tolist()} m, jump at recovery "
                     f"{np.round(jump, 2).tolist()} m "
                     f"= {np.round(jump / sig[i1], 2).tolist()} sigma")
        growth.append(grown)
        assert grown > 1.1, (a, b, grown)
        assert np.all(drift < 3.0 * sig[i1]), (a, b, drift, sig[i1])
        assert np.all(jump < 3.0 * sig[i1]), (a, b, jump, sig[i1])
        assert np.hypot(err[after, 0], err[after, 1]) < 2.5, (a, b, err[after])
    assert growth == sorted(growth), growth  # longer outage, larger sigma
    print("\n" + "; ".join(lines))


def _kinds(r: dict, a: float, b: float) -> set[str]:  # type: ignore[type-arg]
    """The update kinds that accepted rows between a and b (s)."""
    return {u.kind for q in r["results"] if q.kind == "gnss" and a <= (q.gps_ns - r["epoch"]) / 1e9 < b
            for u in q.updates if u.labels}


def test_few_satellites_base_loss_blunder_reference_set(run: dict) -> None:  # type: ignore[type-arg]
    err, sig, t = run["err"], run["sig"], run["t_s"]
    epoch = run["epoch"]
    results = [q for q in run["results"] if q.kind == "gnss"]
    # fewer than 4 satellites for two minutes: still used (2 DD rows), the drift covered
    a, b, n = FEW_SATS
    few = (t > a + 2) & (t < b)
    drift = np.abs(err[few] - err[_at(run, a)])
    assert np.all(drift < 3.0 * sig[few]), np.max(drift / sig[few], axis=0)
    epochs = [q for q in results if a + 2 < (q.gps_ns - epoch) / 1e9 < b - 0.5]
    assert epochs and all(q.num_sats <= n for q in epochs)
    assert sum(len(u.labels) == n - 1 for q in epochs for u in q.updates if u.kind == "dd_pseudorange") \
        > 0.8 * len(epochs)
    # the base lost and back: single-receiver updates meanwhile, DD again after
    assert "pseudorange" in _kinds(run, BASE_LOST[0], BASE_LOST[1]) | {
        u.kind for q in results if BASE_LOST[0] <= (q.gps_ns - epoch) / 1e9 < BASE_LOST[1] for u in q.updates}
    assert "dd_pseudorange" in _kinds(run, BASE_LOST[1] + 2, BLUNDER[0] - 1)
    i_back = _at(run, BASE_LOST[1] + 5.0)
    assert np.hypot(err[i_back, 0], err[i_back, 1]) < 2.5, err[i_back]
    # the blunder: its DD rejected by the gate, nothing moved
    at = [q for q in results if abs((q.gps_ns - epoch) / 1e9 - BLUNDER[0]) < 0.6]
    rejected = [x for q in at for u in q.updates for x in u.rejected_rows]
    assert any(f"G{run['blunder_prn']:02d}" in x for x in rejected), rejected
    moved = np.abs(err[_at(run, BLUNDER[0] + 2)] - err[_at(run, BLUNDER[0] - 1)])
    assert np.all(moved < 0.5), moved
    # the reference satellite sets: the DDs go on with another reference, no jump
    ref = f"G{run['reference']:02d}"
    before = {x.split("-")[1] for q in results if SET_AT - 5 < (q.gps_ns - epoch) / 1e9 < SET_AT
              for u in q.updates if u.kind == "dd_pseudorange" for x in u.labels}
    after = {x.split("-")[1] for q in results if (q.gps_ns - epoch) / 1e9 > SET_AT + 1
             for u in q.updates if u.kind == "dd_pseudorange" for x in u.labels}
    assert ref in before and after and ref not in after, (before, after)
    late = t > SET_AT
    step = np.abs(err[late] - err[_at(run, SET_AT - 1)])
    assert np.all(step < 3.0 * sig[late]), np.max(step / sig[late], axis=0)
    few_z = np.round(np.max(drift / sig[few], axis=0), 2).tolist()
    set_z = np.round(np.max(step / sig[late], axis=0), 2).tolist()
    print(f"\n{n} satellites for {b - a:.0f} s: drift / sigma max {few_z}; base lost "
          f"{BASE_LOST[1] - BASE_LOST[0]:.0f} s and back; 50 m blunder on G{run['blunder_prn']:02d} "
          f"rejected, moved {np.round(moved, 2).tolist()} m; reference {ref} set, new reference "
          f"{sorted(after)}, max step {set_z} sigma")


def test_bad_ephemeris_in_single_receiver_mode_is_rejected(run: dict) -> None:  # type: ignore[type-arg]
    """The first single-receiver update after the base is lost has a fresh receiver-clock state
    (100 m prior) in which a 150 m satellite-clock error hides from the row gate; the w-test of that
    update (kalman.py, 1b) finds it. Before the fix the update accepted it and the position moved
    ~7 m with a 0.5 m sigma, after which every single-receiver row was gated out."""
    err, sig, t = run["err"], run["sig"], run["t_s"]
    bad = f"G{run['bad']:02d}"
    epoch = run["epoch"]
    spp = [u for q in run["results"] if q.kind == "gnss" and BASE_LOST[0] <= (q.gps_ns - epoch) / 1e9
           < BASE_LOST[1] for u in q.updates if u.kind == "pseudorange"]
    assert spp and not any(bad in x for u in spp for x in u.labels)
    assert bad in spp[0].rejected_sources, spp[0].rejected_sources   # found by the first update
    # the other satellites keep being used: single-receiver updates all through the loss
    assert sum(bool(u.labels) for u in spp) > 0.8 * len(spp), [len(u.labels) for u in spp]
    # what the base loss moved, against the sigma (the DGPS error at the loss is the start: here
    # about 1.6 m East with a 0.5 m sigma, from the DD multipath, not the fault), and absolutely
    lost = (t > BASE_LOST[0]) & (t < BASE_LOST[1])
    moved = np.abs(err[lost] - err[_at(run, BASE_LOST[0])])
    assert np.all(moved < 3.0 * sig[lost]), np.max(moved / sig[lost], axis=0)
    assert np.all(np.hypot(err[lost, 0], err[lost, 1]) < 2.5), np.max(np.hypot(err[lost, 0], err[lost, 1]))
    print(f"\n150 m clock error on {bad}: rejected by the first single-receiver update's w-test; "
          f"{sum(bool(u.labels) for u in spp)}/{len(spp)} updates used; moved / sigma max "
          f"{np.round(np.max(moved / sig[lost], axis=0), 2).tolist()}")
