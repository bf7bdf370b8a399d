"""insgps replay: the sample bag of bags/ replays; a bag made from format_sample's files replays to
what insgps process gives on the files (same core); a bag without master, with an IMU gap, cut short,
or without IMU samples: the best solution the rest allows, or a clear refusal naming the topic."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from insgps_ros.cli import main
from insgps_ros.flows import replay as rp
from insgps_ros.io.bags import BagError
from insgps_ros.io.trajectory.csv import read_trajectory

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "bags" / "format_sample_3min"
DATA = ROOT.parent / "shared" / "data" / "format_sample"
MASTER = "-1640342.2869,-3667321.4890,4938626.0607"


def _files_args() -> list[str]:
    return ["--remote", str(DATA / "remote.obs"), "--master", str(DATA / "master.obs"),
            f"--master-position={MASTER}", "--nav", str(DATA / "nav.rnx"), "--imu", str(DATA / "imu.csv"),
            "--heading", str(DATA / "heading.csv")]


def test_sample_bag_replays(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """bags/README.md gives the command that made the bag."""
    assert SAMPLE.is_dir(), "bags/format_sample_3min is part of the repository"
    out = tmp_path / "out"
    args = ["replay", str(SAMPLE), "--out", str(out), "--lever-arm=0.25,1.10,1.35"]
    if DATA.is_dir():
        args += ["--reference", str(DATA / "truth.csv")]
    assert main(args) == 0
    assert "(dgps)" in capsys.readouterr().out
    sol = read_trajectory(out / "solution.csv")
    fwd = read_trajectory(out / "forward.csv")
    assert len(sol) > 64 * 170 and set(sol.solution) == {"ins-dgps"}
    assert len(fwd) == len(sol)
    assert (out / "outputs" / "metadata.yaml").exists() and (out / "innovations.csv").exists()
    report = (out / "report.md").read_text()
    if DATA.is_dir():
        # an error-free run: the smoothed solution reproduces the truth to centimetres
        assert "smoothed (solution.csv)" in report and "forward (forward.csv)" in report
        truth = read_trajectory(DATA / "truth.csv")
        common, i, j = np.intersect1d(sol.gps_ns, truth.gps_ns, return_indices=True)
        assert len(common) > 10_000
        dh = sol.values["height_m"][i] - truth.values["height_m"][j]
        assert np.sqrt(np.mean(dh**2)) < 0.05


@pytest.fixture(scope="module")
def files_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    if not DATA.is_dir():
        pytest.skip(f"{DATA} absent (../shared/data)")
    bag = tmp_path_factory.mktemp("fb") / "run"
    assert main(["make-bag", *_files_args(), "--out", str(bag)]) == 0
    return bag


def test_replay_equals_process_on_the_same_files(files_bag: Path, tmp_path: Path) -> None:
    assert main(["process", *_files_args(), "--lever-arm=0.25,1.10,1.35", "--out", str(tmp_path / "p")]) == 0
    assert main(["replay", str(files_bag), "--lever-arm=0.25,1.10,1.35", "--out", str(tmp_path / "r"),
                 "--no-output-bag"]) == 0
    for name in ("forward.csv", "solution.csv"):
        a = read_trajectory(tmp_path / "p" / name)
        b = read_trajectory(tmp_path / "r" / name)
        assert np.array_equal(a.gps_ns, b.gps_ns), name
        # equal to the last printed digit (the CSV rounds: 1e-9 deg, 1e-4 m and m/s, 1e-5 deg)
        for c, tol in (("lat_deg", 1.5e-9), ("lon_deg", 1.5e-9), ("height_m", 1.5e-4), ("vel_e_mps", 1.5e-4),
                       ("vel_u_mps", 1.5e-4), ("roll_deg", 1.5e-5), ("heading_deg", 1.5e-5)):
            assert np.allclose(a.values[c], b.values[c], atol=tol, rtol=0, equal_nan=True), (name, c)


def _copy_without(src: Path, dst: Path, drop_topic: str | None = None,
                  drop_blocks: range | None = None) -> Path:
    from insgps_ros.io.bags import BagRecorder
    from insgps_ros.io.bags.reader import open_bag

    bag = open_bag(src)
    k = 0
    with BagRecorder(dst) as rec:
        for m in bag.messages():
            if m.topic == drop_topic:
                continue
            if m.topic == "/insgps/imu/raw":
                k += 1
                if drop_blocks is not None and k in drop_blocks:
                    continue
            rec.write(m.topic, m.msgtype, m.data, m.log_time_ns)
    return dst


def test_bag_without_master_is_processed_single_receiver(files_bag: Path, tmp_path: Path) -> None:
    bag = _copy_without(files_bag, tmp_path / "nomaster", drop_topic="/insgps/gps/master/observations")
    res = rp.replay(bag, lever_arm_b_m=np.array([0.25, 1.10, 1.35]))
    assert res.mode == "single"
    assert any("single-receiver" in n for n in res.notes)
    assert len(res.forward) > 64 * 150


def test_bag_with_an_imu_gap_is_processed_in_parts(files_bag: Path, tmp_path: Path) -> None:
    bag = _copy_without(files_bag, tmp_path / "gap", drop_blocks=range(900, 950))     # 5 s lost
    res = rp.replay(bag, lever_arm_b_m=np.array([0.25, 1.10, 1.35]))
    assert res.inputs.counts["imu_gaps"] == 1 and len(res.inputs.segments) == 2
    assert any("gap" in n for n in res.notes)
    t = res.forward.gps_ns
    assert np.max(np.diff(t)) > 4e9                      # no rows inside the gap, rows on both sides
    assert len(t) > 64 * 150


def test_bag_cut_short_replays_to_its_last_message(files_bag: Path, tmp_path: Path) -> None:
    cut = tmp_path / "cut"
    cut.mkdir()
    data = (files_bag / "run_0.mcap").read_bytes()
    (cut / "cut_0.mcap").write_bytes(data[: len(data) * 2 // 3])
    res = rp.replay(cut, lever_arm_b_m=np.array([0.25, 1.10, 1.35]))
    assert any("not closed by its writer" in n for n in res.notes)
    assert 64 * 60 < len(res.forward) < 64 * 170


def test_bag_without_imu_is_refused_naming_the_topic(files_bag: Path, tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    bag = _copy_without(files_bag, tmp_path / "noimu", drop_topic="/insgps/imu/raw")
    with pytest.raises(BagError, match=r"no IMU samples \(/insgps/imu/raw"):
        rp.replay(bag)
    assert main(["replay", str(bag), "--out", str(tmp_path / "o")]) == 1
    assert "/insgps/imu/raw" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
    shutil.rmtree(bag)


def test_make_bag_writes_each_ephemeris_when_a_receiver_has_it(files_bag: Path) -> None:
    """Not all at the start: at its transmission time, clamped to the observation span (before it:
    the receiver has the set at its start; after it: written at the end, so the bag keeps every set
    of the file)."""
    from insgps_ros.flows.bag_from_files import ephemeris_log_ns
    from insgps_ros.io.bags.reader import open_bag
    from insgps_ros.io.rinex import read_nav_file
    from insgps_ros.nav.gpstime import NS_PER_S, from_unix_ns
    from insgps_ros.nodes import convert, topics

    bag = open_bag(files_bag)
    obs = [m.log_time_ns for m in bag.messages({topics.REMOTE_OBS, topics.MASTER_OBS})]
    first, last = min(obs), max(obs)
    eph_msgs = list(bag.messages({topics.EPHEMERIS}))
    file_sets = {(e.prn, e.iode, e.toe_s) for e in read_nav_file(DATA / "nav.rnx").ephemerides}
    assert len(eph_msgs) == len(file_sets)            # every set of the file, once
    times = np.array([m.log_time_ns for m in eph_msgs])
    assert times.min() >= first and times.max() <= last
    inside = 0
    for m in eph_msgs:
        e = convert.gps_ephemeris_core(bag.deserialize(m))
        gps_log = from_unix_ns(m.log_time_ns, convert.leap_seconds(e.toe_gps_ns))
        gps_first = from_unix_ns(first, convert.leap_seconds(e.toe_gps_ns))
        gps_last = from_unix_ns(last, convert.leap_seconds(e.toe_gps_ns))
        assert gps_log == ephemeris_log_ns(e, gps_first, gps_last)
        tx = e.toe_gps_ns + round((e.transmission_tow_s - e.toe_s) * NS_PER_S)   # same week here
        if gps_first < tx < gps_last:
            inside += 1
            assert gps_log == tx                       # broadcast during the data: at that time
        elif tx <= gps_first:
            assert gps_log == gps_first
        else:
            assert gps_log == gps_last
    assert inside > 0 and int((times == first).sum()) < len(eph_msgs)


def _copy_retagged(src: Path, dst: Path, blocks: int, shift_ns: int) -> Path:
    """The bag with its first ``blocks`` RawImuBlocks tagged ``shift_ns`` late on a coarse clock
    (STATUS_TIME_UNLOCKED, time sigma 204 ms), as the sampler tagged the first blocks on the
    timebase's first (TIM-TP only) clock model before the PPS one: the sample times step back there."""
    import dataclasses

    from insgps_ros.io.bags import BagRecorder
    from insgps_ros.io.bags.reader import open_bag
    from insgps_ros.io.bags.typestore import typestore

    store = typestore()
    bag = open_bag(src)
    k = 0
    with BagRecorder(dst) as rec:
        for m in bag.messages():
            data = m.data
            if m.topic == "/insgps/imu/raw" and k < blocks:
                k += 1
                msg = bag.deserialize(m)
                times = np.asarray(msg.sample_gps_time_ns, dtype=np.int64)
                msg = dataclasses.replace(
                    msg, first_sample_gps_time_ns=msg.first_sample_gps_time_ns + shift_ns,
                    sample_gps_time_ns=times + shift_ns if len(times) else times,
                    status=int(msg.status) | int(msg.STATUS_TIME_UNLOCKED), time_sigma_ns=204e6)
                data = store.serialize_cdr(msg, m.msgtype)
            rec.write(m.topic, m.msgtype, data, m.log_time_ns)
    return dst


def test_bag_whose_sample_times_step_back_replays_as_the_live_nodes_take_it(
        files_bag: Path, tmp_path: Path) -> None:
    """The sample times step back 0.475 s (re-tagged on a better clock model): a new part there, as
    the live RowBuilder does; the rows before the step that the samples after it cover again are
    superseded (counted, not used), the solution stays in time order and on the truth."""
    from insgps_ros.io.bags.reader import open_bag

    shift = 475_000_000
    bag = _copy_retagged(files_bag, tmp_path / "stepback", 200, shift)
    raw = [m for m in open_bag(bag).messages({"/insgps/imu/raw"})]
    first = open_bag(bag).deserialize(raw[0]).first_sample_gps_time_ns
    after = open_bag(bag).deserialize(raw[200]).first_sample_gps_time_ns
    res = rp.replay(bag, lever_arm_b_m=np.array([0.25, 1.10, 1.35]))
    c = res.inputs.counts
    assert c["imu_time_steps_back"] == 1 and c["imu_blocks_time_unlocked"] == 200
    assert len(res.inputs.segments) == 2 and c["imu_gaps"] == 0
    # the first part ends where the second starts: 0.475 s of its rows superseded (64 Hz)
    assert abs(c["imu_rows_superseded"] - 0.475 * 64) <= 2
    assert res.inputs.segments[0].end_ns <= res.inputs.segments[1].start_ns < after
    assert res.inputs.segments[0].start_ns >= first - 10**9 // 64
    assert any("stepped back 1 time(s)" in n for n in res.notes)
    assert any("not locked to PPS" in n for n in res.notes)
    t = res.forward.gps_ns
    assert np.all(np.diff(t) > 0) and len(t) > 64 * 150
    if res.smoothed is not None:
        assert np.all(np.diff(res.smoothed.gps_ns) > 0)
    truth = read_trajectory(DATA / "truth.csv")
    sol = res.smoothed if res.smoothed is not None else res.forward
    common, i, j = np.intersect1d(sol.gps_ns, truth.gps_ns, return_indices=True)
    keep = common > after + 30 * 10**9
    assert keep.sum() > 64 * 100
    dh = sol.height_m[i[keep]] - truth.values["height_m"][j[keep]]
    assert np.sqrt(np.mean(dh**2)) < 0.05
    # the CLI writes it into report.md and prints it
    out = tmp_path / "out"
    assert main(["replay", str(bag), "--out", str(out), "--lever-arm=0.25,1.10,1.35", "--no-output-bag"]) == 0
    report = (out / "report.md").read_text()
    assert "stepped back 1 time(s)" in report and '"imu_time_steps_back": 1' in report
