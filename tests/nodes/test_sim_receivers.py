"""The simulated receivers of ``insgps run --simulate`` (nodes/sim_receivers.py): the configured
times count from the drive's first epoch, not from each 60-epoch chunk the simulator makes, and the
injected faults (config/gnss_sim.yaml) are where and what they say, once."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import yaml

from insgps_ros.nav.gnss import faults as gf
from insgps_ros.nav.gpstime import NS_PER_S
from insgps_ros.nodes import sim_receivers
from insgps_ros.nodes.launch import RunOptions, _copy_config, prepare_simulation
from tests.conftest import SHARED_DATA

pytestmark = pytest.mark.skipif(
    not (SHARED_DATA / "static_pair" / "base.nav").is_file(),
    reason=f"real broadcast ephemerides {SHARED_DATA}/static_pair/base.nav absent",
)


def _streams(tmp_path: Path, **gnss_sim: object) -> sim_receivers.Streams:
    folder = tmp_path / "config_in"
    folder.mkdir()
    for f in _copy_config(RunOptions(), tmp_path / "shipped").iterdir():
        shutil.copy(f, folder / f.name)
    for name, values in (("simulation", {"drive_minutes": 4.0}), ("gnss_sim", gnss_sim)):
        doc = yaml.safe_load((folder / f"{name}.yaml").read_text())
        doc[name]["ros__parameters"].update(values)
        (folder / f"{name}.yaml").write_text(yaml.safe_dump(doc))
    run = tmp_path / "run"
    run.mkdir()
    sim_file = prepare_simulation(RunOptions(folder, True, 200.0), run)
    _copy_config(RunOptions(folder), run)
    return sim_receivers.Streams(sim_file)


def test_outages_and_faults_happen_once_at_their_time_not_in_every_chunk(tmp_path: Path) -> None:
    streams = _streams(tmp_path, remote_outages_s=[10.0, 20.0], master_outages_s=[30.0, 40.0],
                       satellite_limit_s_s_n=[45.0, 55.0, 3], pseudorange_blunders_s_rank_m=[90.0, 2, 50.0],
                       satellite_sets_s_rank=[100.0, 1], bad_clocks_s_rank_m=[0.0, 3, 150.0])
    first = streams.first_epoch_ns
    remote, master, clean = [], [], []
    for result, r, m in streams.epochs():
        remote += r
        master += m
        clean += result.remote
        if len(remote) >= 130:
            break
    assert len(remote) == len(clean) >= 130     # every remote epoch is there (an outage has no satellites)

    def t(e: object) -> float:
        return round((e.gps_ns - first) / NS_PER_S)  # type: ignore[attr-defined]

    # the remote outage: once, 10 s to 20 s after the first epoch (before the fix: also 70-80 s,
    # 130-140 s, ... in every 60-epoch chunk)
    empty = [t(e) for e in remote if not e.observations]
    assert empty == list(range(10, 20)), empty
    # the base stream lost once: no master epoch at all from 30 s to 40 s
    times = [t(e) for e in master]
    assert [s for s in range(130) if s not in times] == list(range(30, 40))
    # 3 satellites (the strongest) from 45 to 55 s, all of them elsewhere (until one sets at 100 s)
    for e, c in zip(remote, clean, strict=True):
        want = 3 if 45 <= t(e) < 55 else len(c.observations)
        assert len(e.observations) == min(want, len(c.observations)) or t(e) >= 100, t(e)
        if 45 <= t(e) < 55:
            strongest = sorted(c.observations, key=lambda o: -o.cn0_dbhz)[:3]
            assert {o.prn for o in e.observations} == {o.prn for o in strongest}
    # the blunder: one pseudorange of one epoch, +50 m, the second strongest at 90 s (before the fix:
    # the epoch nearest 90 s in every chunk)
    diffs = [(t(e), o.prn, o.pseudorange_m - co.pseudorange_m)
             for e, c in zip(remote, clean, strict=True) for o, co in zip(e.observations, c.observations,
                                                                            strict=False)
             if o.prn == co.prn and o.pseudorange_m != co.pseudorange_m]
    at90 = next(c for c in clean if t(c) == 90)
    by_cn0 = [o.prn for o in sorted(at90.observations, key=lambda o: -o.cn0_dbhz)]
    assert len(diffs) == 1 and diffs[0][:2] == (90, by_cn0[1]) and abs(diffs[0][2] - 50.0) < 1e-6, diffs
    # the highest at 100 s is gone from both receivers from then on (tracked by both before)
    at100 = next(c for c in clean if t(c) == 100)
    gone = max(at100.observations, key=lambda o: o.cn0_dbhz).prn
    for receiver, epochs in (("remote", remote), ("master", master)):
        with_it = [t(e) for e in epochs if gone in {o.prn for o in e.observations}]
        without = [t(e) for e in epochs if gone not in {o.prn for o in e.observations}]
        expected = [s for s in range(10, 20) if receiver == "remote"]
        assert max(with_it) == 99 and [s for s in without if s < 100] == expected, (receiver, without)
        assert min(without[len(expected):]) == 100 and len(with_it) + len(without) == len(epochs)
    # the bad clock: the relayed broadcast sets of one satellite, 150 m (healthy flag); the others true
    changed = [(a, b) for a, b in zip(streams.ephemerides, streams.relayed, strict=True) if a != b]
    assert changed and len({a.prn for a, _ in changed}) == 1
    assert all(abs((b.af0_s - a.af0_s) * gf.SPEED_OF_LIGHT_MPS - 150.0) < 1e-6 and b.health == 0
               for a, b in changed)
