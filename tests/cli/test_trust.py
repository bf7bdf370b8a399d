"""Issue 9, trust in every command: each case a new user met on the old main, one test each.

Silent wrong results are refused or warned about, ordinary mistakes give one line (no traceback)
with the exit status of the shared rules (insgps_ros/cli/_helpers.py: 1 failed run, 2 usage or
parameters, 130 Ctrl-C), failed runs leave no file, messages point at the real cause, and users
can bring their own data.
"""

from __future__ import annotations

import re
import shutil
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from insgps_ros.cli import main


def said(capsys: pytest.CaptureFixture[str], caplog: pytest.LogCaptureFixture) -> str:
    """What a command said on stderr and in its log (the CLI logs through logging to stderr)."""
    return capsys.readouterr().err + caplog.text


CONFIG = Path(__file__).resolve().parents[2] / "config"


def config_path(name: str) -> Path:
    return CONFIG / name


BINARY = b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\xff\xfe\x00"


@pytest.fixture(scope="module")
def static_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("static")
    assert main(["imu-sim", "--scenario", "static", "--minutes", "3", "--imu", str(d / "imu.csv"),
                 "--truth", str(d / "truth.csv"), "--truth-rate-hz", "1"]) == 0
    return d


@pytest.fixture(scope="module")
def van_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The van's first 10 minutes (shorter van runs are a single stop: van_segments)."""
    d = tmp_path_factory.mktemp("van")
    assert main(["imu-sim", "--scenario", "van", "--minutes", "10", "--imu", str(d / "imu.csv"),
                 "--truth", str(d / "truth.csv"), "--truth-rate-hz", "10"]) == 0
    return d


def _calibrate(run: Path, out: Path, *extra: str) -> int:
    return main(["imu-calibrate", "--imu", str(run / "imu.csv"), "--lat-deg", "51.08", "--height-m", "1100",
                 "--heading-deg", "30", "--degree", "1", "--out", str(out), *extra])


# -- 1. silent wrong results --------------------------------------------------------------------


@pytest.mark.parametrize("case", ["other_node", "empty", "misspelt"])
def test_ins_refuses_a_config_without_its_section(van_run: Path, tmp_path: Path, case: str,
                                                  capsys: pytest.CaptureFixture[str],
        caplog: pytest.LogCaptureFixture) -> None:
    if case == "other_node":
        cfg = config_path("gnss.yaml")
    else:
        cfg = tmp_path / "m.yaml"
        text = config_path("mechanization.yaml").read_text()
        cfg.write_text("" if case == "empty" else text.replace("mechanization:", "mechanisation:"))
    status = main(["ins", "--imu", str(van_run / "imu.csv"), "--initial", str(van_run / "truth.csv"),
                   "--seconds", "5", "--config", str(cfg), "--out", str(tmp_path / "sol.csv")])
    assert status == 2
    assert f"{cfg}: mechanization: missing" in said(capsys, caplog)
    assert not (tmp_path / "sol.csv").exists()


def test_imu_calibrate_refuses_another_nodes_config(static_run: Path, tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str],
        caplog: pytest.LogCaptureFixture) -> None:
    assert _calibrate(static_run, tmp_path / "c.yaml", "--config", str(config_path("ekf.yaml"))) == 2
    assert "ekf.yaml: mechanization: missing" in said(capsys, caplog)
    assert not (tmp_path / "c.yaml").exists()


def test_imu_calibrate_writes_from_a_static_record(static_run: Path, tmp_path: Path) -> None:
    out = tmp_path / "c.yaml"
    assert _calibrate(static_run, out) == 0
    from insgps_ros.params.mechanization import load_mechanization

    load_mechanization(out)                       # the written file is a complete mechanization file


def test_imu_calibrate_refuses_a_moving_record(van_run: Path, tmp_path: Path,
                                               caplog: pytest.LogCaptureFixture) -> None:
    assert _calibrate(van_run, tmp_path / "c.yaml") == 1
    assert "no calibration written" in caplog.text and "the record is not static" in caplog.text
    assert not (tmp_path / "c.yaml").exists()


def test_imu_calibrate_refuses_a_wrong_attitude(static_run: Path, tmp_path: Path,
                                                caplog: pytest.LogCaptureFixture) -> None:
    assert _calibrate(static_run, tmp_path / "c.yaml", "--roll-deg", "95") == 1
    assert re.search(r"gravity direction is 9\d\.\d deg from what --roll-deg/--pitch-deg give", caplog.text)
    assert not (tmp_path / "c.yaml").exists()


@pytest.mark.parametrize(("args", "message"), [
    (["--lat-deg", "200"], "argument --lat-deg: value '200' not allowed; expected a finite number >= -90"),
    (["--height-m", "-1e7"], "argument --height-m: value '-1e7' not allowed"),
    (["--roll-deg", "nan"], "argument --roll-deg: value 'nan' not allowed; expected a finite number"),
    (["--pitch-deg", "inf"], "argument --pitch-deg: value 'inf' not allowed"),
])
def test_imu_calibrate_refuses_impossible_sites_and_angles(static_run: Path, tmp_path: Path, args: list[str],
                                                           message: str, capsys: pytest.CaptureFixture[str],
        caplog: pytest.LogCaptureFixture) -> None:
    argv = ["imu-calibrate", "--imu", str(static_run / "imu.csv"), "--lat-deg", "51", "--height-m", "1100",
            "--heading-deg", "30", "--out", str(tmp_path / "c.yaml")]
    for k in range(0, len(args), 2):
        if args[k] in argv:
            argv[argv.index(args[k]) + 1] = args[k + 1]
        else:
            argv += args[k:k + 2]
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    assert message in said(capsys, caplog)


@pytest.fixture
def pair(shared_data: Path, tmp_path: Path) -> tuple[Path, Path, Path]:
    sp = shared_data / "static_pair"

    def head(src: Path, dst: Path, epochs: int) -> Path:
        out, n = [], 0
        for line in src.read_text().splitlines(keepends=True):
            if line.startswith(">"):
                n += 1
                if n > epochs:
                    break
            out.append(line)
        dst.write_text("".join(out))
        return dst

    rover = head(sp / "rover.obs", tmp_path / "rover.obs", 5)
    return rover, head(sp / "base.obs", tmp_path / "base.obs", 5), sp / "base.nav"


def test_gnss_warns_of_a_master_position_far_from_the_header(pair: tuple[Path, Path, Path], tmp_path: Path,
                                                             caplog: pytest.LogCaptureFixture) -> None:
    rover, base, nav = pair
    far = "-3817681.1213,3562839.4311,3660159.1593"        # 10 km from the header's
    assert main(["gnss", "--remote", str(rover), "--nav", str(nav), "--master", str(base),
                 "--master-position", far, "--out", str(tmp_path / "s.csv")]) == 0
    assert re.search(r"the master position given is \d{4,5} m from the position in the header of",
                     caplog.text)


def test_gnss_refuses_a_master_position_without_master(pair: tuple[Path, Path, Path], tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str],
        caplog: pytest.LogCaptureFixture) -> None:
    rover, _, nav = pair
    assert main(["gnss", "--remote", str(rover), "--nav", str(nav), "--master-position",
                 "-3817681.1,3562839.4,3650159.2", "--out", str(tmp_path / "s.csv")]) == 2
    assert "--master-position needs --master" in said(capsys, caplog)


def test_ins_refuses_an_impossible_initial_latitude(van_run: Path, tmp_path: Path,
                                                    caplog: pytest.LogCaptureFixture) -> None:
    lines = (van_run / "truth.csv").read_text().splitlines()
    header = next(i for i, line in enumerate(lines) if not line.startswith("#"))
    cells = lines[header + 1].split(",")
    cells[2] = "151.0"
    bad = tmp_path / "initial.csv"
    bad.write_text("\n".join([*lines[:header + 1], ",".join(cells)]) + "\n")
    assert main(["ins", "--imu", str(van_run / "imu.csv"), "--initial", str(bad), "--out",
                 str(tmp_path / "s.csv")]) == 2
    assert "lat_deg 151 not allowed; -90..90" in caplog.text
    assert not (tmp_path / "s.csv").exists()


# -- 3. tracebacks on ordinary mistakes ---------------------------------------------------------


@pytest.mark.parametrize("option", ["--imu", "--initial", "--config", "--channels"])
def test_binary_files_are_refused_by_name(van_run: Path, tmp_path: Path, option: str,
                                          capsys: pytest.CaptureFixture[str],
        caplog: pytest.LogCaptureFixture) -> None:
    blob = tmp_path / "blob.bin"
    blob.write_bytes(BINARY * 10)
    args = {"--imu": str(van_run / "imu.csv"), "--initial": str(van_run / "truth.csv")}
    args[option] = str(blob)
    with pytest.raises(SystemExit) as exit_:
        main(["ins", *(x for kv in args.items() for x in kv), "--out", str(tmp_path / "s.csv")])
    assert exit_.value.code == 2
    assert f"argument {option}: {blob}: binary data, expected a text file" in said(capsys, caplog)


@pytest.mark.parametrize(("argv", "message"), [
    (["--initial", "missing.csv"], "argument --initial: missing.csv: no such file"),
    (["--seconds", "nan"], "argument --seconds: value 'nan' not allowed; expected a finite number > 0"),
    (["--seconds", "-5"], "argument --seconds: value '-5' not allowed; expected a finite number > 0"),
])
def test_ins_argument_mistakes(van_run: Path, tmp_path: Path, argv: list[str], message: str,
                               capsys: pytest.CaptureFixture[str],
        caplog: pytest.LogCaptureFixture, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    args = {"--imu": str(van_run / "imu.csv"), "--initial": str(van_run / "truth.csv"), "--out": "s.csv"}
    args[argv[0]] = argv[1]
    with pytest.raises(SystemExit) as exit_:
        main(["ins", *(x for kv in args.items() for x in kv)])
    assert exit_.value.code == 2 and message in said(capsys, caplog)


@pytest.mark.parametrize("where", ["missing_folder", "a_folder"])
def test_imu_calibrate_checks_its_output_before_the_fit(static_run: Path, tmp_path: Path, where: str,
                                                        capsys: pytest.CaptureFixture[str],
        caplog: pytest.LogCaptureFixture) -> None:
    out = tmp_path / "nowhere" / "c.yaml" if where == "missing_folder" else tmp_path
    t0 = time.monotonic()
    with pytest.raises(SystemExit) as exit_:
        _calibrate(static_run, out)
    assert exit_.value.code == 2 and time.monotonic() - t0 < 5.0           # refused before the work
    err = said(capsys, caplog)
    assert ("does not exist" if where == "missing_folder" else "is a folder") in err


def test_receivers_refuses_a_negative_baud(capsys: pytest.CaptureFixture[str],
        caplog: pytest.LogCaptureFixture) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["receivers", "serial:/dev/null", "--baud", "-5"])
    assert exit_.value.code == 2
    assert "argument --baud: value '-5' not allowed; expected an integer >= 1200" in said(capsys, caplog)


def test_ctrl_c_is_one_line_exit_130_and_leaves_no_file(van_run: Path, tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch,
                                                        capsys: pytest.CaptureFixture[str]) -> None:
    from insgps_ros.io.trajectory import csv as trajectory_csv

    calls = {"n": 0}
    original = trajectory_csv.TrajectoryWriter.write

    def interrupted(self, rows):  # type: ignore[no-untyped-def]
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        original(self, rows)

    monkeypatch.setattr(trajectory_csv.TrajectoryWriter, "write", interrupted)
    out = tmp_path / "sol.csv"
    status = main(["ins", "--imu", str(van_run / "imu.csv"), "--initial", str(van_run / "truth.csv"),
                   "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 130 and err.strip() == "insgps ins: interrupted (no output written)"
    assert not out.exists() and not list(tmp_path.glob(".*partial"))


def test_ctrl_c_in_a_subprocess(van_run: Path, tmp_path: Path) -> None:
    """A real SIGINT to a running command: exit 130, one line, no traceback, no file."""
    out = tmp_path / "sol.csv"
    proc = subprocess.Popen([sys.executable, "-m", "insgps_ros.cli", "imu-sim", "--minutes", "30",
                             "--imu", str(tmp_path / "i.csv"), "--truth", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # interrupt while it writes (a fixed sleep raced the imports on a machine at load 20: CI 2026-12-20)
    writing = [tmp_path / ".i.csv.partial", tmp_path / ".sol.csv.partial"]
    deadline = time.monotonic() + 120.0
    while not any(p.exists() for p in writing) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert proc.poll() is None, "imu-sim ended before it was interrupted"
    assert any(p.exists() for p in writing), "imu-sim wrote nothing in 120 s"
    proc.send_signal(2)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and err.strip().endswith("insgps imu-sim: interrupted (no output written)")
    assert not out.exists() and not (tmp_path / "i.csv").exists()
    assert not any(p.exists() for p in writing)


def test_ctrl_c_while_importing() -> None:
    """Ctrl-C before the command's modules are imported: the same one line and exit 130."""
    proc = subprocess.Popen([sys.executable, "-c",
                             "import os, signal, sys\n"
                             "from insgps_ros import cli\n"
                             "real = cli.build_parser\n"
                             "def interrupted():\n"
                             "    os.kill(os.getpid(), signal.SIGINT)\n"
                             "    return real()\n"
                             "cli.build_parser = interrupted\n"
                             "sys.exit(cli.main(['imu-sim', '--minutes', '1']))\n"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and err.strip() == "insgps imu-sim: interrupted (no output written)"


def test_receivers_tcp_with_seconds_reports_instead_of_failing(receivers_dir: Path) -> None:
    """The timer closing the socket under a read is the end of the stream: the report is printed."""
    data = (receivers_dir / "ubx" / "pygpsdata-MIXED.log").read_bytes()
    server = socket.create_server(("127.0.0.1", 0))
    port = server.getsockname()[1]

    def serve() -> None:
        conn, _ = server.accept()
        with conn:
            for i in range(0, len(data), 512):
                conn.sendall(data[i:i + 512])
                time.sleep(0.05)
            time.sleep(10)                              # keeps the connection open: only the timer ends it

    threading.Thread(target=serve, daemon=True).start()
    result = subprocess.run([sys.executable, "-m", "insgps_ros.cli", "receivers", f"tcp:127.0.0.1:{port}",
                             "--seconds", "1.5"], capture_output=True, text=True, timeout=60)
    server.close()
    assert result.returncode == 0, result.stderr
    assert "closed file" not in result.stderr and "Traceback" not in result.stderr
    assert f"tcp:127.0.0.1:{port}: records" in result.stdout and "frames_ubx" in result.stdout


@pytest.fixture
def receivers_dir(shared_data: Path) -> Path:
    return shared_data / "receivers"


# -- 4. half-written outputs --------------------------------------------------------------------


def test_gnss_with_no_epoch_solved_leaves_no_file(pair: tuple[Path, Path, Path], tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str],
        caplog: pytest.LogCaptureFixture) -> None:
    rover, _, nav = pair
    out = tmp_path / "s.csv"
    assert main(["gnss", "--remote", str(rover), "--nav", str(nav), "--set", "gnss.elevation_mask_deg=60",
                 "--set", "gnss.max_exclusions=0", "--out", str(out), "--start", "116500",
                 "--end", "116600"]) == 1
    assert "no GPS observation epoch in the time window" in said(capsys, caplog)
    assert not out.exists()


# -- 5. messages that point the right way --------------------------------------------------------


def test_convert_names_the_input_that_holds_no_observations(shared_data: Path, tmp_path: Path,
                                                            capsys: pytest.CaptureFixture[str],
        caplog: pytest.LogCaptureFixture) -> None:
    log = shared_data / "receivers" / "ubx" / "pygpsdata-NAV.log"
    assert main(["convert", str(log), "--rinex-obs", str(tmp_path / "o.obs")]) == 1
    err = said(capsys, caplog)
    assert f"{log}: no observations of the systems GRECJSI to convert (it held" in err
    assert "frames ubx 28" in err and not (tmp_path / "o.obs").exists()


def test_gnss_names_both_date_ranges_for_a_nav_file_of_another_date(pair: tuple[Path, Path, Path],
                                                                   shared_data: Path, tmp_path: Path,
                                                                   capsys: pytest.CaptureFixture[str],
        caplog: pytest.LogCaptureFixture) -> None:
    rover, _, _ = pair
    other = shared_data / "rinex" / "ab422100.18n"
    assert main(["gnss", "--remote", str(rover), "--nav", str(other), "--out", str(tmp_path / "s.csv")]) == 1
    err = said(capsys, caplog)
    assert re.search(r"ab422100.18n: its ephemerides are valid 2018-\d\d-\d\d .* UTC, the observations of "
                     r".*rover.obs are 2024-06-24 08:19 .. 2024-06-24 08:19 UTC: a navigation file of "
                     r"another date",
                     err), err


def test_ins_start_between_rows_is_interpolated(van_run: Path, tmp_path: Path) -> None:
    from insgps_ros.io.trajectory.csv import read_trajectory

    out = tmp_path / "s.csv"
    assert main(["ins", "--imu", str(van_run / "imu.csv"), "--initial", str(van_run / "truth.csv"),
                 "--start-tow", "345610.0071", "--seconds", "2", "--out", str(out)]) == 0
    assert len(read_trajectory(out)) > 100


def test_gnss_summary_has_no_python_reprs(pair: tuple[Path, Path, Path], tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str],
        caplog: pytest.LogCaptureFixture) -> None:
    rover, base, nav = pair
    assert main(["gnss", "--remote", str(rover), "--nav", str(nav), "--master", str(base),
                 "--out", str(tmp_path / "s.csv")]) == 0
    out = capsys.readouterr().out
    assert "{" not in out and "Counter(" not in out and "(dgps 5;" in out


# -- 6. bring your own data ----------------------------------------------------------------------


def test_master_position_as_latitude_longitude_height(pair: tuple[Path, Path, Path], tmp_path: Path) -> None:
    rover, base, nav = pair
    ecef, llh = tmp_path / "ecef.csv", tmp_path / "llh.csv"
    assert main(["gnss", "--remote", str(rover), "--nav", str(nav), "--master", str(base),
                 "--master-position", "-3817681.1213,3562839.4311,3650159.1593", "--out", str(ecef)]) == 0
    from insgps_ros.nav import earth

    lat, lon, h = earth.ecef_to_geodetic(earth.np.array([-3817681.1213, 3562839.4311, 3650159.1593]))
    text = f"{earth.np.degrees(lat):.10f},{earth.np.degrees(lon):.10f},{h:.4f}"
    assert main(["gnss", "--remote", str(rover), "--nav", str(nav), "--master", str(base),
                 "--master-llh", text, "--out", str(llh)]) == 0
    def rows(path: Path) -> list[list[float]]:
        return [[float(v) for v in line.split(",")[2:5]] for line in path.read_text().splitlines()
                if line[:1].isdigit()]

    for a, b in zip(rows(ecef), rows(llh), strict=True):
        assert abs(a[0] - b[0]) < 1e-8 and abs(a[1] - b[1]) < 1e-8 and abs(a[2] - b[2]) < 1e-3


def test_time_window(pair: tuple[Path, Path, Path], tmp_path: Path) -> None:
    from insgps_ros.io.trajectory.csv import read_trajectory

    rover, base, nav = pair
    out = tmp_path / "s.csv"
    first = 116400.0                                   # static_pair starts at tow 116400 (08:20:00 GPST)
    assert main(["gnss", "--remote", str(rover), "--nav", str(nav), "--master", str(base), "--start",
                 f"{first + 1}", "--end", "2320:116403", "--out", str(out)]) == 0
    tows = sorted((read_trajectory(out).gps_ns % 604_800_000_000_000) / 1e9)
    assert tows == [first + 1, first + 2, first + 3]


def test_single_settings_from_the_command_line(van_run: Path, tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str],
        caplog: pytest.LogCaptureFixture) -> None:
    base = ["ins", "--imu", str(van_run / "imu.csv"), "--initial", str(van_run / "truth.csv"),
            "--seconds", "3"]
    assert main([*base, "--out", str(tmp_path / "a.csv")]) == 0
    assert main([*base, "--set", "mechanization.lowpass_cutoff_hz=10", "--out", str(tmp_path / "b.csv")]) == 0
    assert (tmp_path / "a.csv").read_text() != (tmp_path / "b.csv").read_text()
    assert main([*base, "--set", "mechanization.lowpas_cutoff_hz=10", "--out", str(tmp_path / "c.csv")]) == 2
    assert "unknown key 'lowpas_cutoff_hz'" in said(capsys, caplog)
    assert main([*base, "--set", "gnss.elevation_mask_deg=5", "--out", str(tmp_path / "c.csv")]) == 2
    assert "reads no node 'gnss'; its nodes: mechanization, imu_sampler" in said(capsys, caplog)


def test_receivers_config_and_recording(receivers_dir: Path, tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str],
        caplog: pytest.LogCaptureFixture) -> None:
    cfg = tmp_path / "gps_parser.yaml"
    cfg.write_text(config_path("gps_parser.yaml").read_text().replace('ntrip_mountpoint: ""',
                                                                       'ntrip_mountpoint: "BASE1"'))
    src = receivers_dir / "ubx" / "pygpsdata-MIXED.log"
    rec = tmp_path / "raw.ubx"
    assert main(["receivers", str(src), "--config", str(cfg), "--record", str(rec)]) == 0
    assert rec.read_bytes() == src.read_bytes()
    assert f"raw stream recorded: {src.stat().st_size} bytes" in capsys.readouterr().out
    from insgps_ros.params.gps_parser import load_gps_parser

    assert load_gps_parser(cfg).ntrip.mountpoint == "BASE1"


def test_real_imu_log_import(shared_data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str],
        caplog: pytest.LogCaptureFixture) -> None:
    log = shared_data / "imu_gnss" / "walk_0827" / "imu_1730.csv"
    out = tmp_path / "walk.csv"
    assert main(["imu-import", "--log", str(log), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "20455 of 20457 lines" in text and "skipped line 1: 6 cells, expected 7" in text
    m = re.search(r"first second, mean specific force in body axes: ([-+.\d]+), ([-+.\d]+), ([-+.\d]+) g",
                  text)
    assert m is not None and abs(float(m.group(3)) - 1.0) < 0.05        # z up at rest
    from insgps_ros.io.imu.csv import read_imu_csv
    from insgps_ros.nav.gpstime import to_week_tow

    blocks = list(read_imu_csv(out))
    week, tow = to_week_tow(int(blocks[0].gps_ns[0]))
    # 2025-08-28 17:30:40.961 GPST, the tag file's start (the author's conversion starts there too)
    assert week == 2381 and abs(tow - (4 * 86400 + 17 * 3600 + 30 * 60 + 40.961)) < 0.05


def test_one_imu_gap_is_reported_not_refused(shared_data: Path, tmp_path: Path,
                                             caplog: pytest.LogCaptureFixture) -> None:
    src = shared_data / "imu_gnss" / "walk_0827"
    lines = (src / "imu_1730.csv").read_bytes().split(b"\n")
    log = tmp_path / "imu.csv"
    log.write_bytes(b"\n".join(lines[:5000] + lines[5100:]))    # 100 samples (~0.65 s) lost
    shutil.copy(src / "imu_1730.csv.tag", tmp_path / "imu.csv.tag")
    out = tmp_path / "walk.csv"
    assert main(["imu-import", "--log", str(log), "--out", str(out)]) == 0
    assert re.search(r"imu.csv: gap of 0\.\d+ s before line 5001 \(left as a gap\)", caplog.text)
    assert "gap of" in out.read_text().split("gps_week")[0]


def test_version_and_verbose_after_the_subcommand(capsys: pytest.CaptureFixture[str],
        caplog: pytest.LogCaptureFixture) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0 and re.match(r"insgps \d+\.\d+", capsys.readouterr().out)
    parser_args = ["receivers", "file:/nonexistent", "-v"]
    assert main(parser_args) == 1                     # -v accepted after the subcommand


@pytest.mark.parametrize(("args", "message"), [
    (["--split-duration", "0", "--record", "B"], "--split-duration: value '0' not allowed; expected a finite "
     "number > 0 (s)"),
    (["--split-size", "-5", "--record", "B"],
     "--split-size: value '-5' not allowed; expected a finite number > 0 (MB)"),
    (["--storage", "sqlite3", "--compress", "--record", "B"],
     "--compress with --storage sqlite3: compression is for mcap only"),
    (["--split-size", "100"], "--split-size without --record: nothing is recorded"),
    (["--storage", "sqlite3", "--record-skip", "/insgps/imu"],
     "--storage --record-skip without --record: nothing is recorded"),
])
def test_run_refuses_recording_options_that_cannot_work(args: list[str], message: str, tmp_path: Path,
                                                        capsys: pytest.CaptureFixture[str],
                                                        caplog: pytest.LogCaptureFixture) -> None:
    """Refused before any node starts (no graph, no bag, exit 2), the option and its value named."""
    args = [str(tmp_path / a) if a == "B" else a for a in args]
    try:
        status = main(["run", "--simulate", "--duration", "5", *args])
    except SystemExit as err:                       # argparse's refusal of a value
        status = int(err.code or 0)
    assert status == 2
    assert message in said(capsys, caplog)
    assert not list(tmp_path.iterdir())
