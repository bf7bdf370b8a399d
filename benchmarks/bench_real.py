"""``insgps process`` on real data (../shared/data): static_pair, walk_0827, drive_0708.

- static_pair: real GPS of two static Septentrio receivers (base and rover, 5 min) with a
  simulated stationary MotionPak at the rover (raw volts, 640 Hz, the shipped calibration), run
  through ``insgps process`` as a user runs it; position errors against rover_position.txt,
  beside the DGPS-only figures of the GPS core (0.19 / 0.31 / 0.47 m RMS E / N / U).
- walk_0827: a real MEMS IMU (the author's GPS-timed conversion imu_1730_sf.csv, resampled to a
  uniform 100 Hz and written in the DESIGN.md engineering layout) with the real u-blox RAWX log,
  single-receiver tightly coupled (no master), against the receiver's own RTK (heights turned
  ellipsoidal with the receiver's geoid separation, as benchmarks/bench_receivers.py does). The
  IMU noise comes from the author's configuration (gyro 0.0038 deg/s/sqrt(Hz), accel 70
  ug/sqrt(Hz)); its residual biases are a consumer MEMS unit's (assumed 0.1 deg/s, 10 mg).
- drive_0708: the car's raw IMU (imu_1934.csv, ticks of the IMU's own ms clock) timed with the
  RTKLIB tag file (logging-computer time of each byte) and the receiver's RTK positions thinned to
  1 Hz, loosely coupled, with artificial 10 s and 30 s outages: the drift during the outages.

Run: ``.venv/bin/python benchmarks/run.py real``.
"""

from __future__ import annotations

import datetime as dt
import math
import struct
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from insgps_ros.io.imu.csv import ImuCsvWriter
from insgps_ros.io.trajectory.csv import read_trajectory
from insgps_ros.nav import earth
from insgps_ros.nav import trajectory as tr
from insgps_ros.nav.gpstime import GPS_EPOCH_UNIX_S, NS_PER_S
from insgps_ros.nav.imu import motionpak as mp
from insgps_ros.params import imu_sampler, imu_sim

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
PAIR = DATA / "static_pair"
WALK = DATA / "imu_gnss" / "walk_0827"
DRIVE = DATA / "imu_gnss" / "drive_0708"
G0 = 9.80665


def _insgps(args: list[str], cwd: Path) -> str:
    insgps = Path(sys.executable).parent / "insgps"
    proc = subprocess.run([str(insgps), *args], cwd=cwd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"insgps {' '.join(args[:1])} failed: {proc.stderr[-3000:]}")
    return proc.stdout.strip()


def _enu_stats(enu: np.ndarray) -> dict[str, Any]:
    return {
        "epochs": len(enu),
        "mean_enu_m": np.round(enu.mean(axis=0), 3).tolist(),
        "rms_enu_m": np.round(np.sqrt((enu**2).mean(axis=0)), 3).tolist(),
        "horizontal_rms_m": round(float(np.sqrt((enu[:, 0] ** 2 + enu[:, 1] ** 2).mean())), 3),
    }


def _solution_enu(path: Path, ref_at: Any) -> np.ndarray:
    """ENU errors of a solution file's rows against ``ref_at(gps_ns) -> ECEF or None``."""
    t = read_trajectory(path)
    v = t.values
    out = []
    for i, ns in enumerate(t.gps_ns):
        ref = ref_at(int(ns))
        if ref is None:
            continue
        p = earth.geodetic_to_ecef(
            math.radians(v["lat_deg"][i]), math.radians(v["lon_deg"][i]), v["height_m"][i]
        )
        lat, lon, _ = earth.ecef_to_geodetic(ref)
        out.append(earth.dcm_e_l(lat, lon).T @ (p - ref))
    return np.array(out)


def _latlonh(path: Path) -> np.ndarray:
    lat, lon, h = (float(x) for x in path.read_text().split()[:3])
    return earth.geodetic_to_ecef(math.radians(lat), math.radians(lon), h)


# -- static pair ---------------------------------------------------------------------------------


def static_pair(work: Path) -> dict[str, Any]:
    from insgps_ros.io.rinex import read_obs_header

    rover = _latlonh(PAIR / "rover_position.txt")
    base = _latlonh(PAIR / "base_position.txt")
    header = read_obs_header(PAIR / "rover.obs")
    first = header.first_obs_gps_ns
    assert first is not None
    lat, lon, h = earth.ecef_to_geodetic(rover)
    seconds = 320.0
    traj = tr.Trajectory(
        [tr.stop(seconds)], math.degrees(lat), math.degrees(lon), h, 30.0, start_gps_ns=first - 10 * NS_PER_S
    )
    channels, daq = imu_sampler.load_channels()
    sim = mp.MotionPakSimulator(
        imu_sim.load_motionpak_model(), channels, daq, traj.start_gps_ns - 1800 * NS_PER_S
    )
    with open(work / "imu.csv", "w") as fh:
        w = ImuCsvWriter(fh, "volts", ["simulated stationary MotionPak at static_pair's rover"])
        for ns, volts in mp.simulate(traj, sim):
            w.write(ns, volts)
    for name in ("rover.obs", "base.obs", "base.nav"):
        (work / name).symlink_to(PAIR / name)
    stdout = _insgps(
        [
            "process",
            "--remote",
            "rover.obs",
            "--master",
            "base.obs",
            f"--master-position={','.join(f'{v:.4f}' for v in base)}",
            "--nav",
            "base.nav",
            "--imu",
            "imu.csv",
            "--imu-calibration",
            str(ROOT / "config" / "mechanization.yaml"),
            "--out",
            "out",
        ],
        work,
    )
    out: dict[str, Any] = {"command_output": stdout}
    for name in ("solution.csv", "forward.csv"):
        enu = _solution_enu(work / "out" / name, lambda _t: rover)
        out[name] = _enu_stats(enu)
    out["dgps_only_gps_core_rms_enu_m"] = [0.19, 0.31, 0.47]
    return out


# -- walk ----------------------------------------------------------------------------------------


def _rtklib_pos(path: Path) -> dict[int, tuple[float, float, float, float, float, float]]:
    """RTKLIB .pos: GPS ns -> (lat rad, lon rad, height m, sd north, sd east, sd up)."""
    out = {}
    for line in path.read_text().splitlines():
        if not line.strip() or line.startswith("%"):
            continue
        f = line.split()
        t = dt.datetime.strptime(f"{f[0]} {f[1]}", "%Y/%m/%d %H:%M:%S.%f").replace(tzinfo=dt.UTC)
        ns = (round(t.timestamp() * 1000) - GPS_EPOCH_UNIX_S * 1000) * (NS_PER_S // 1000)
        out[ns] = (
            math.radians(float(f[2])),
            math.radians(float(f[3])),
            float(f[4]),
            float(f[7]),
            float(f[8]),
            float(f[9]),
        )
    return out


def _write_imu(
    path: Path, t_ns: np.ndarray, gyro_dps: np.ndarray, accel_mps2: np.ndarray, rate_hz: float, comment: str
) -> int:
    """Resample to a uniform grid (linear) and write the DESIGN.md engineering layout."""
    period = round(NS_PER_S / rate_hz)
    start = -(-int(t_ns[0]) // period) * period
    grid = np.arange(start, int(t_ns[-1]), period, dtype=np.int64)
    x = (t_ns - t_ns[0]).astype(np.float64)
    xg = (grid - t_ns[0]).astype(np.float64)
    cols = [np.interp(xg, x, gyro_dps[:, i]) for i in range(3)] + [
        np.interp(xg, x, accel_mps2[:, i]) for i in range(3)
    ]
    units = np.column_stack(
        [np.radians(np.column_stack(cols[:3])), np.column_stack(cols[3:]), np.full(len(grid), 25.0)]
    )
    with open(path, "w") as fh:
        ImuCsvWriter(fh, "engineering", [comment]).write(grid, units)
    return len(grid)


def _mems_config(
    work: Path,
    gyro_bias_dph: float,
    accel_bias_mg: float,
    position_floor_m: float = 0.02,
    gyro_noise_dps_rthz: float = 0.0038,
    accel_noise_ug_rthz: float = 70.0,
) -> Path:
    conf = work / "config"
    conf.mkdir(exist_ok=True)
    doc = yaml.safe_load((ROOT / "config" / "ekf.yaml").read_text())
    p = doc["ekf"]["ros__parameters"]
    p.update(
        {
            "gyro_noise_dps_per_rthz": gyro_noise_dps_rthz,
            "accel_noise_ug_per_rthz": accel_noise_ug_rthz,
            "gyro_drift_sigma_dph": gyro_bias_dph,
            "accel_bias_sigma_mg": accel_bias_mg,
            "gyro_drift_time_constant_s": 600.0,
            "accel_bias_time_constant_s": 600.0,
            "static_gyro_std_dps": 2.0,
            "position_sigma_floor_m": position_floor_m,
            "static_accel_std_mps2": 0.2,
        }
    )
    (conf / "ekf.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
    return conf


def walk(work: Path) -> dict[str, Any]:
    from insgps_ros.io.receivers.logs import log_records
    from insgps_ros.io.receivers.types import ReceiverFix
    from insgps_ros.nav.gnss.types import ReceiverRole

    a = np.loadtxt(WALK / "imu_1730_sf.csv", delimiter=",")
    t_ns = np.round((a[:, 0] - GPS_EPOCH_UNIX_S) * NS_PER_S).astype(np.int64)  # GPS time on the Unix count
    n = _write_imu(
        work / "imu.csv",
        t_ns,
        np.degrees(a[:, 4:7]),
        a[:, 1:4] * G0,
        100.0,
        "walk_0827 imu_1730_sf.csv resampled to 100 Hz (acc g -> m/s^2, gyro rad/s -> deg/s)",
    )
    (work / "gnss.ubx").symlink_to(WALK / "gnss_1730.ubx")
    conf = _mems_config(work, 360.0, 10.0)
    stdout = _insgps(
        [
            "process",
            "--remote",
            "gnss.ubx",
            "--nav",
            "gnss.ubx",
            "--imu",
            "imu.csv",
            "--config",
            str(conf),
            "--out",
            "out",
        ],
        work,
    )
    records = list(log_records(WALK / "gnss_1730.ubx", ReceiverRole.REMOTE, "walk"))
    pvt = {r.gps_ns: r for r in records if isinstance(r, ReceiverFix) and r.source == "NAV-PVT"}
    separation = {t: f.height_m - f.height_msl_m for t, f in pvt.items()}
    keys = np.array(sorted(separation))
    reference = {}
    for t, (lat, lon, h_msl, *_) in _rtklib_pos(WALK / "gnss_1730_sf.pos").items():
        near = int(keys[np.argmin(np.abs(keys - t))])
        reference[t] = earth.geodetic_to_ecef(lat, lon, h_msl + separation[near])
    ref_keys = np.array(sorted(reference))

    def ref_at(t: int) -> np.ndarray | None:
        i = int(np.searchsorted(ref_keys, t))
        for k in ref_keys[max(i - 1, 0) : i + 1]:
            if abs(int(k) - t) <= 2_000_000:
                return reference[int(k)]
        return None

    out: dict[str, Any] = {"imu_rows_100hz": n, "command_output": stdout}
    for name in ("solution.csv", "forward.csv"):
        out[name] = _enu_stats(_solution_enu(work / "out" / name, ref_at))
    out["spp_alone_vs_rtk (bench_receivers)"] = {"horizontal_rms_m": 8.50, "vertical_rms_m": 3.05}
    return out


# -- drive ---------------------------------------------------------------------------------------


def read_tag(path: Path) -> tuple[int, np.ndarray, np.ndarray]:
    """RTKLIB time-tag file: (start GPS ns, tick ms since start, file position bytes) per record.

    Layout (RTKLIB stream.c): a 60-byte text header "TIMETAG RTKLIB ...", the start tick (uint32),
    the start time as time_t (int32 here) and a double fraction; then (tick uint32, fpos uint32).
    """
    raw = path.read_bytes()
    if not raw.startswith(b"TIMETAG RTKLIB"):
        raise ValueError(f"{path}: not an RTKLIB tag file")
    _tick0, t0, frac = struct.unpack_from("<Iid", raw, 60)
    rec = np.frombuffer(raw[76 : 76 + (len(raw) - 76) // 8 * 8], dtype="<u4").reshape(-1, 2)
    start_ns = round((t0 - GPS_EPOCH_UNIX_S + frac) * NS_PER_S)
    return start_ns, rec[:, 0].astype(np.int64), rec[:, 1].astype(np.int64)


def drive(work: Path) -> dict[str, Any]:
    from insgps_ros.nav.filter import evaluation as ev
    from insgps_ros.nav.filter import process as pr
    from insgps_ros.params.ekf import load_alignment, load_ekf_settings

    text = (DRIVE / "imu_1934.csv").read_bytes()
    lines = text.split(b"\n")
    # the tagged stream had CR LF line ends (its last position is the file size plus one byte a line)
    ends = np.cumsum([len(x) + 2 for x in lines])
    rows, fpos = [], []
    for line, end in zip(lines, ends, strict=True):
        f = line.split(b",")
        if len(f) != 7:
            continue
        try:
            rows.append([float(x) for x in f])
        except ValueError:
            continue
        fpos.append(end)
    data = np.array(rows)
    start_ns, tick, pos = read_tag(DRIVE / "imu_1934.csv.tag")
    received_ns = (
        start_ns
        + np.interp(np.array(fpos, dtype=np.float64), pos.astype(np.float64), tick.astype(np.float64)) * 1e6
    )
    # the IMU's own ms counter against the logging computer's receipt time: the receipt lags by a
    # variable latency, so the timing is the lower envelope of a linear fit (1st percentile offset)
    t_imu = data[:, 6]
    b, a0 = np.polyfit(t_imu, received_ns, 1)
    offset = np.percentile(received_ns - (a0 + b * t_imu), 1.0)
    t_ns = np.round(a0 + offset + b * t_imu).astype(np.int64)
    keep = np.concatenate([[True], np.diff(t_ns) > 0])
    n = _write_imu(
        work / "imu.csv",
        t_ns[keep],
        data[keep, 3:6],
        data[keep, 0:3] * G0,
        100.0,
        "drive_0708 imu_1934.csv timed by its RTKLIB tag file, resampled to 100 Hz",
    )
    from insgps_ros.io.process_inputs import load_imu

    imu = load_imu(work / "imu.csv", None, None)
    pos_file = _rtklib_pos(DRIVE / "gnss_1934_sf.pos")
    times = np.array(sorted(pos_file))
    one_hz = times[::4]  # the 4 Hz RTK positions thinned to 1 Hz
    ref_pos = {t: earth.geodetic_to_ecef(*pos_file[t][:3]) for t in times}
    # outages while driving: 10 s and 30 s windows in the middle of the run
    t_mid = one_hz[len(one_hz) // 2]
    outages = [
        (t_mid - 150 * NS_PER_S, t_mid - 140 * NS_PER_S),
        (t_mid + 60 * NS_PER_S, t_mid + 90 * NS_PER_S),
    ]
    fixes = []
    for t in one_hz:
        if any(a <= t < b for a, b in outages):
            continue
        sdn, sde, sdu = pos_file[t][3:]
        lat, lon, _ = pos_file[t][:3]
        c = earth.dcm_e_l(lat, lon)
        cov = c @ np.diag([sde**2, sdn**2, sdu**2]) @ c.T
        fixes.append(pr.ReceiverFix(int(t), ref_pos[t], cov, None, None, 0))
    # the IMU's time tags come from the logging computer (latency unknown, tens of ms): at 15 m/s that
    # is decimetres between the RTK position and the INS, so the fixes get a 0.3 m floor. The noise
    # densities are measured on the standing car with the engine running (the vibration is far
    # above the chip's data-sheet density): std of the 100 Hz samples / sqrt(50 Hz).
    static = (t_ns[keep] - t_ns[0]) < 30 * NS_PER_S
    gyro_density = float(np.mean(np.std(data[keep][static, 3:6], axis=0))) / math.sqrt(50.0)
    accel_density = float(np.mean(np.std(data[keep][static, 0:3], axis=0))) * 1e6 / math.sqrt(50.0)
    ekf_file = _mems_config(work, 1000.0, 10.0, 0.3, gyro_density, accel_density) / "ekf.yaml"
    ekf = load_ekf_settings(ekf_file)
    opt = pr.ProcessOptions(
        filter=ekf.filter,
        alignment=load_alignment(ekf_file),
        moving_tilt_sigma_rad=ekf.moving_tilt_sigma_rad,
        levelling_max_s=ekf.levelling_max_s,
    )
    res = pr.process(imu.rows, opt, None, fixes=fixes)
    out: dict[str, Any] = {
        "imu_rows_100hz": n,
        "fixes_1hz": len(fixes),
        "tag_start_gps_ns": int(start_ns),
        "imu_clock_scale": round(float(b) / 1e6, 9),
        "measured_noise_gyro_dps_per_rthz": round(gyro_density, 4),
        "measured_noise_accel_ug_per_rthz": round(accel_density, 0),
        "outages_s_after_start": [round((a - int(one_hz[0])) / NS_PER_S) for a, _ in outages],
        "events": dict(res.first.stats),
    }
    for name, sol in (("forward", res.forward), ("smoothed", res.smoothed)):
        assert sol is not None
        # the reference times (x.249, x.499, ...) are off the 1/64 s grid: interpolate the solution
        keys = np.array(sorted(ref_pos))
        keys = keys[(keys >= sol.gps_ns[0]) & (keys <= sol.gps_ns[-1])]
        tf = (sol.gps_ns - sol.gps_ns[0]).astype(np.float64)
        kf = (keys - sol.gps_ns[0]).astype(np.float64)
        at = np.column_stack([np.interp(kf, tf, sol.pos_e[:, i]) for i in range(3)])
        enu = []
        for t, p in zip(keys, at, strict=True):
            ref = ref_pos[int(t)]
            lat, lon, _ = earth.ecef_to_geodetic(ref)
            enu.append((int(t), earth.dcm_e_l(lat, lon).T @ (p - ref)))
        tt = np.array([x[0] for x in enu])
        ee = np.array([x[1] for x in enu])
        horiz = np.hypot(ee[:, 0], ee[:, 1])
        entry: dict[str, Any] = {
            "outside_outages": _enu_stats(ee[~np.any([(tt >= a) & (tt < b) for a, b in outages], axis=0)])
        }
        for a, b in outages:
            m = (tt >= a) & (tt < b)
            entry[f"outage_{(b - a) // NS_PER_S}s"] = {
                "horizontal_error_at_end_m": round(float(horiz[m][-1]), 2) if np.any(m) else None,
                "max_horizontal_error_m": round(float(horiz[m].max()), 2) if np.any(m) else None,
            }
        out[name] = entry
    del ev
    return out


def run() -> dict[str, Any]:
    figures: dict[str, Any] = {}
    for name, fn in (("static_pair", static_pair), ("walk_0827", walk), ("drive_0708", drive)):
        with tempfile.TemporaryDirectory() as tmp:
            try:
                figures[name] = fn(Path(tmp))
            except Exception as err:  # report each data set on its own
                figures[name] = {"failed": f"{type(err).__name__}: {err}"}
    return figures
