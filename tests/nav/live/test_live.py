"""The live filter and the real-time INS against the offline forward filter and the truth.

A simulated drive (60 s static, then the van cycle) with the MotionPak model at 640 Hz and DGPS
observables from real broadcast orbits; the live objects get the data in time order, with the GNSS
epochs arriving 150 ms (remote) and 400 ms (master) late, as the nodes would.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from insgps_ros.nav import earth
from insgps_ros.nav.filter import measurements as meas
from insgps_ros.nav.filter import process as pr
from insgps_ros.nav.gnss.ephemeris import EphemerisStore
from insgps_ros.nav.gpstime import NS_PER_S
from insgps_ros.nav.imu.compensation import ImuCompensator
from insgps_ros.nav.live.filter import LiveFilter, LiveSettings
from insgps_ros.nav.live.realtime import RealtimeIns
from insgps_ros.nav.live.rows import RowBuilder
from insgps_ros.params import ekf as ekf_params
from insgps_ros.params.imu_sampler import load_channels
from insgps_ros.params.mechanization import load_mechanization
from tests.nav.live.helpers import feed, simulated_drive

LEVER = np.array([0.3, 1.2, 1.4])
MINUTES = 3.0


@pytest.fixture(scope="module")
def scenario() -> dict[str, object]:
    sim = simulated_drive(MINUTES, LEVER)
    epoch, n, drive = sim.epoch, sim.n_epochs, sim.drive
    # dual-antenna headings at 1 Hz: the body heading plus 0.2 deg white noise (Table 7.1's 3DF)
    t_h = epoch + NS_PER_S * np.arange(1, n + 1, dtype=np.int64)
    rng = np.random.default_rng(3)
    sigma = math.radians(0.2)
    truth = drive.trajectory.sample_gps(t_h)
    headings = [
        pr.HeadingObservation(int(t), float(h + rng.normal(0.0, sigma)) % (2 * math.pi), sigma)
        for t, h in zip(t_h, truth.heading_rad, strict=True)
    ]
    return {
        "ephs": sim.ephs,
        "drive": drive,
        "gnss": sim.gnss,
        "blocks": sim.blocks,
        "settings": sim.settings,
        "headings": headings,
    }


def _options() -> pr.ProcessOptions:
    ekf = ekf_params.load_ekf_settings()
    mech = load_mechanization()
    return pr.ProcessOptions(
        filter=replace(ekf.filter, lever_arm_b_m=LEVER),
        alignment=ekf_params.load_alignment(),
        strapdown=mech.strapdown,
        levelling_max_s=ekf.levelling_max_s,
        moving_tilt_sigma_rad=ekf.moving_tilt_sigma_rad,
        use_gsf=ekf.gsf_enabled,
        second_pass=False,
        smooth=False,
    )


def _compensator() -> ImuCompensator:
    mech = load_mechanization()
    channels, _ = load_channels()
    return ImuCompensator(mech.design, mech.compensation, channels, mech.tolerance_ns)


def _gnss_inputs(sc: dict[str, object], remote: list, master: list) -> pr.GnssInputs:  # type: ignore[type-arg]
    from insgps_ros.nav.filter.measurements import UndifferencedSettings

    s = sc["settings"]
    store = EphemerisStore(s.ephemeris, sc["ephs"])  # type: ignore[attr-defined]
    ud = UndifferencedSettings(
        s.solver.signal,
        s.solver.elevation_mask_rad,
        s.solver.atmosphere,  # type: ignore[attr-defined]
        s.solver.tropo_mapping,
        s.solver.klobuchar_default,
        s.solver.apply_ionosphere,  # type: ignore[attr-defined]
        s.solver.apply_troposphere,
    )  # type: ignore[attr-defined]
    return pr.GnssInputs(store, s.solver, s.dd, ud, remote, master, sc["drive"].base_pos_e)  # type: ignore[attr-defined]


def test_live_matches_the_offline_forward_filter_and_the_truth(scenario: dict[str, object]) -> None:
    sc = scenario
    gnss = sc["gnss"]
    drive = sc["drive"]
    options = _options()
    lf = LiveFilter(
        options,
        _gnss_inputs(sc, [], []),
        RowBuilder(_compensator(), 120.0),
        LiveSettings(max_master_wait_s=2.0, hold_s=0.2),
    )
    rt = RealtimeIns(_compensator(), options.filter, options.strapdown, history_s=30.0, aided_timeout_s=3.0)
    remote = list(gnss.remote)  # type: ignore[attr-defined]
    master = list(gnss.master)  # type: ignore[attr-defined]
    headings = list(sc["headings"])  # type: ignore[call-overload]
    results, outputs = feed(lf, rt, sc["blocks"], remote, master, headings)  # type: ignore[arg-type]
    assert results and results[0].kind == "start"
    assert sum(r.kind == "gnss" for r in results) > 0.9 * (len(remote) - options.levelling_max_s)
    assert rt.counts["corrections_too_old"] == 0
    # the real-time output against the truth, after the filter has settled (last minute)
    t = np.array([o.gps_ns for o in outputs])
    late = t > drive.end_gps_ns - 60 * NS_PER_S
    truth = drive.trajectory.sample_gps(t[late])
    pos = np.array([o.pos_e for o in outputs])[late]
    err_l = np.einsum("ij,nj->ni", earth.dcm_e_l(truth.lat_rad[0], truth.lon_rad[0]).T, pos - truth.pos_e)
    rms_h = float(np.sqrt(np.mean(err_l[:, 0] ** 2 + err_l[:, 1] ** 2)))
    rms_v = float(np.sqrt(np.mean(err_l[:, 2] ** 2)))
    sig = np.array([np.sqrt(np.diag(o.covariance)[:3]) for o in outputs])[late]
    print(
        f"\nreal-time INS vs truth (last 60 s): horizontal RMS {rms_h:.2f} m, vertical RMS {rms_v:.2f} m, "
        f"mean sigma {sig.mean(axis=0).round(2).tolist()} m"
    )
    assert rms_h < 3.0 and rms_v < 5.0
    # the offline forward filter (insgps process) on the same data
    processed = pr.process(_rows_offline(sc), options, _gnss_inputs(sc, remote, master), headings=headings)
    offline = processed.forward
    # one initialization rule (nav.alignment.start_levelling): the live filter starts where the
    # post-mission one does and gives its epochs back to numerical noise (issue 12 item 2)
    from insgps_ros.flows import live_replay as lr

    a = lr.compare(lr.states_of_results(results), lr.states_of_records(processed.first.record.epochs))
    print(f"\nlive filter vs offline forward: {a.line()}")
    assert results[0].gps_ns == processed.first.start_ns
    assert a.only_live == 0 and a.only_offline == 0 and a.matched == len(results)
    # (the attitude figure is arccos near 1: its own resolution is ~1e-6 deg)
    assert a.pos_max_m < 1e-6 and a.vel_max_mps < 1e-8 and a.att_max_deg < 1e-5
    keep = offline.gps_ns > drive.end_gps_ns - 60 * NS_PER_S
    tr = drive.trajectory.sample_gps(offline.gps_ns[keep])
    off_l = np.einsum(
        "ij,nj->ni", earth.dcm_e_l(tr.lat_rad[0], tr.lon_rad[0]).T, offline.pos_e[keep] - tr.pos_e
    )
    off_h = float(np.sqrt(np.mean(off_l[:, 0] ** 2 + off_l[:, 1] ** 2)))
    head = np.degrees(
        np.angle(np.exp(1j * (np.array([heading(o) for o in outputs])[late] - truth.heading_rad)))
    )
    off_head = np.degrees(np.angle(np.exp(1j * (offline.heading_rad[keep] - tr.heading_rad))))
    print(
        f"offline forward: horizontal RMS {off_h:.2f} m; heading error live {np.abs(head).max():.2f} deg, "
        f"offline {np.abs(off_head).max():.2f} deg"
    )
    assert abs(rms_h - off_h) < 0.05  # the same filter, fed live
    assert rms_h < 1.0 and np.abs(head).max() < 1.0


def test_a_master_stream_that_starts_late_still_starts_the_filter_dgps(scenario: dict[str, object]) -> None:
    """The base's first 5 epochs reach the ekf 6 s late (more than ``max_master_wait_s``: their
    remote epochs are paired single-receiver first): the late master epochs are re-paired before the
    start, which waits for the levelling, so the live filter is still the offline forward filter
    (without the re-pairing: a single-receiver start, metres off; seen in a live replay under load)."""
    sc = scenario
    gnss = sc["gnss"]
    options = _options()
    lf = LiveFilter(options, _gnss_inputs(sc, [], []), RowBuilder(_compensator(), 120.0),
                    LiveSettings(max_master_wait_s=2.0, hold_s=0.2))
    rt = RealtimeIns(_compensator(), options.filter, options.strapdown, history_s=30.0, aided_timeout_s=3.0)
    remote = list(gnss.remote)  # type: ignore[attr-defined]
    master = list(gnss.master)  # type: ignore[attr-defined]
    headings = list(sc["headings"])  # type: ignore[call-overload]
    late = [(6 - k) * NS_PER_S for k in range(5)]   # all five arrive together, 7.4 s after the first
    results, _ = feed(lf, rt, sc["blocks"], remote, master, headings, master_late_ns=late)  # type: ignore[arg-type]
    assert lf.stats["master epoch: late, re-paired before its epoch was processed"] == 5
    assert results[0].kind == "start" and results[0].mode == "ins-dgps"
    processed = pr.process(_rows_offline(sc), options, _gnss_inputs(sc, remote, master), headings=headings)
    from insgps_ros.flows import live_replay as lr

    a = lr.compare(lr.states_of_results(results), lr.states_of_records(processed.first.record.epochs))
    print(f"\nlive filter (base 6 s late at the start) vs offline forward: {a.line()}")
    assert results[0].gps_ns == processed.first.start_ns and a.matched == len(results)
    assert a.pos_max_m < 1e-6 and a.att_max_deg < 1e-5


def heading(o: object) -> float:
    from insgps_ros.nav.strapdown import StrapdownState

    st = StrapdownState(o.gps_ns, o.pos_e, o.vel_e, o.q_e_b)  # type: ignore[attr-defined]
    return meas.heading_of(st)[0]


def _rows_offline(sc: dict[str, object]):  # type: ignore[no-untyped-def]
    builder = RowBuilder(_compensator(), 1e6)
    for times, volts in sc["blocks"]:  # type: ignore[attr-defined]
        builder.add_samples(times, volts)
    return builder.store.rows()
