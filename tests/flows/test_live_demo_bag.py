"""bags/live_demo_150s: the sample bag the live demo recorded (``insgps run --simulate --record``,
bags/README.md), replayed offline: every raw input is there, the offline forward filter gives the
live run's corrections back, and forward and smoothed solutions meet the simulated truth."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import yaml

from insgps_ros.flows import live_replay as lr
from insgps_ros.flows.replay import replay
from insgps_ros.io.bags.reader import open_bag
from insgps_ros.nav.filter import evaluation as ev
from insgps_ros.nav.gpstime import NS_PER_S
from insgps_ros.nav.live import evaluate as live_ev
from insgps_ros.nodes import topics

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "bags" / "live_demo_150s"
BAG, RUN = SAMPLE / "bag", SAMPLE / "run"


@pytest.fixture(scope="module")
def replayed() -> object:
    assert (BAG / "metadata.yaml").is_file(), "bags/live_demo_150s is part of the repository"
    # today's shipped configuration (the run's own copy is kept for the truth: parameter files of an
    # older version may lack keys that today's nodes require)
    return replay(BAG, None)


def _run_config(tmp_path: Path) -> Path:
    """The run's parameter values over today's shipped files: a key main added since the recording
    takes today's value (bags/README.md lists them), a key main removed is dropped, every value the
    run had is kept."""
    folder = tmp_path / "config"
    shutil.copytree(ROOT / "config", folder)
    for path in sorted((RUN / "config").glob("*.yaml")):
        today = folder / path.name
        if not today.is_file():
            continue
        doc = yaml.safe_load(today.read_text())
        for node, body in yaml.safe_load(path.read_text()).items():
            shipped = doc.get(node, {}).get("ros__parameters")
            if shipped is None:
                continue
            shipped.update({k: v for k, v in body["ros__parameters"].items() if k in shipped})
        today.write_text(yaml.safe_dump(doc, sort_keys=False))
    return folder


def _truth(tmp_path: Path) -> object:
    """The simulated drive of the run (its simulation.yaml, pointed at the run's config values)."""
    from insgps_ros.params.simulation import load_drive, load_simulation

    # the run's values over today's shipped simulation.yaml, as _run_config does for the nodes' files
    # (report_settle_s came after the recording)
    doc = yaml.safe_load((ROOT / "config" / "simulation.yaml").read_text())
    shipped = doc["simulation"]["ros__parameters"]
    run = yaml.safe_load((RUN / "simulation.yaml").read_text())["simulation"]["ros__parameters"]
    shipped.update({k: v for k, v in run.items() if k in shipped})
    shipped["config_dir"] = str(_run_config(tmp_path))
    sim_file = tmp_path / "simulation.yaml"
    sim_file.write_text(yaml.safe_dump(doc))
    return load_drive(load_simulation(sim_file)).trajectory


def test_every_raw_input_is_in_the_sample_bag() -> None:
    bag = open_bag(BAG)
    for t in (topics.RAW_IMU, topics.REMOTE_OBS, topics.MASTER_OBS, topics.EPHEMERIS, topics.RECEIVER_FIX,
              topics.CLOCK_MODEL, topics.TIME_REFERENCE, topics.CORRECTION, topics.FIX):
        assert bag.count(t) > 0, t
    # 640 Hz for 150 s in blocks; no sample lost by the sampler
    samples = sum(int(bag.deserialize(m).num_samples) for m in bag.messages({topics.RAW_IMU}))
    assert samples > 640 * 140
    size = sum(f.stat().st_size for f in BAG.iterdir())
    assert size < 5e6


def test_the_sample_bag_starts_with_the_run(tmp_path: Path) -> None:
    """The recorder's subscriptions were matched before the sensor nodes' first message
    (nodes/recorder_wait.py): the run's first RawImuBlock (sequence 0, sample 0) and the
    simulation's first GNSS epoch of both receivers are in the bag."""
    from insgps_ros.params.gnss_sim import load_simulation_config

    bag = open_bag(BAG)
    blocks = [bag.deserialize(m) for m in bag.messages({topics.RAW_IMU})]
    assert min(int(b.sequence) for b in blocks) == 0 and min(int(b.first_sample_index) for b in blocks) == 0
    traj = _truth(tmp_path)
    interval_ns = round(load_simulation_config(_run_config(tmp_path / "c") / "gnss_sim.yaml").interval_s
                        * NS_PER_S)
    first_epoch_ns = traj.start_gps_ns + interval_ns  # type: ignore[attr-defined]
    for topic in (topics.REMOTE_OBS, topics.MASTER_OBS):
        first = min(int(bag.deserialize(m).gps_time_ns) for m in bag.messages({topic}))
        assert abs(first - first_epoch_ns) < interval_ns // 2, (topic, (first - first_epoch_ns) / 1e9)


def test_the_ekf_computation_on_the_bag_is_the_offline_forward_filter(replayed: object) -> None:
    """One initialization rule (nav.alignment.start_levelling) and the same rows: the ekf node's
    LiveFilter, fed the bag's raw topics in their arrival order, is the offline forward filter,
    epoch for epoch, from the same first epoch (today's code on both sides)."""
    res = replayed
    offline = lr.states_of_records(res.forward_epochs)  # type: ignore[attr-defined]
    live, _ = lr.live_filter_on_bag(BAG)
    a = lr.compare(live, offline)
    print(f"\nthe ekf's LiveFilter on the bag vs the offline forward filter: {a.line()}")
    assert a.first_gps_ns == int(offline.gps_ns[0]) and live.kind[0] == "start"
    assert a.matched == a.live_epochs == a.offline_epochs and a.only_live == 0 and a.only_offline == 0
    # float rounding only (the attitude figure is arccos near 1: its resolution is ~1e-6 deg)
    assert a.pos_max_m < 1e-6 and a.vel_max_mps < 1e-6 and a.att_max_deg < 1e-5


def test_offline_forward_gives_the_live_corrections_back(replayed: object) -> None:
    """What the recorded run's ekf published (bags/README.md: at the recording, on that day's code,
    0 m / 1.7e-6 deg at every published epoch). Today's code and configuration may have changed
    the filter since (the bag is not re-recorded for each change), so this checks the recording is
    the same navigation, every published epoch with its NavSatFix; the exact figure is printed."""
    res = replayed
    live = lr.corrections_from_bag(BAG)
    offline = lr.states_of_records(res.forward_epochs)  # type: ignore[attr-defined]
    a = lr.compare(live, offline)
    print(f"\nthe live run's corrections (recorded) vs the offline forward filter: {a.line()}")
    assert a.matched == a.live_epochs and a.only_live == 0 and a.first_gps_ns == int(offline.gps_ns[0])
    assert a.pos_rms_m < 0.1 and a.att_rms_deg < 0.1
    fix = lr.fixes_against(BAG, offline)
    print(fix.line())
    assert fix.compared == a.live_epochs and fix.pos_max_m < a.pos_max_m + 1e-6


def test_offline_solutions_meet_the_truth(replayed: object, tmp_path: Path) -> None:
    res = replayed
    traj = _truth(tmp_path)
    for name, sol in (("forward", res.forward), ("smoothed", res.smoothed)):  # type: ignore[attr-defined]
        start = int(sol.gps_ns[0]) + 30 * NS_PER_S
        keep = sol.gps_ns >= start
        ref = live_ev.reference_of(traj, sol.gps_ns[keep])
        tab = ev.table(ev.errors(sol, ref, start, int(sol.gps_ns[-1])))
        print(f"\n{name}: position RMS {tab.pos_rms}, attitude RMS {tab.att_rms}")
        assert max(tab.pos_rms) < 1.0 and max(tab.att_rms) < 0.3
