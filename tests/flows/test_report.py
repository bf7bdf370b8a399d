"""insgps report: injected errors come back in the thesis-style tables; sigmas' coverage; NEES; KML
that parses; PNGs; no reference -> sigma plots only; without matplotlib the tables and KML still come;
refusals name the file and line."""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from insgps_ros.cli import main
from insgps_ros.flows import report as rp
from insgps_ros.io.trajectory.csv import write_trajectory
from insgps_ros.io.trajectory.rows import TrajectoryRows
from insgps_ros.nav import earth

T0 = 1590 * 604800 * 10**9 + 417600 * 10**9
N = 64 * 120                       # two minutes at 64 Hz
LAT0, LON0, H0 = math.radians(51.08), math.radians(-114.13), 1100.0
# injected errors: north 0.5 m, east -0.2 m, up 1.0 m; Ve 0.05 m/s; heading 0.3 deg
D_N, D_E, D_U, D_VE, D_HDG = 0.5, -0.2, 1.0, 0.05, 0.3


def _circle() -> dict[str, np.ndarray]:
    t = np.arange(N) / 64.0
    w = 2 * math.pi / 120.0          # one circle of radius 100 m in two minutes
    e, n = 100 * np.sin(w * t), 100 * (1 - np.cos(w * t))
    m_rad, n_rad = earth.radii_of_curvature(LAT0)
    lat = LAT0 + n / (m_rad + H0)
    lon = LON0 + e / ((n_rad + H0) * math.cos(LAT0))
    vel = np.stack([100 * w * np.cos(w * t), 100 * w * np.sin(w * t), np.zeros(N)], axis=1)
    heading = np.mod(math.pi / 2 - w * t, 2 * math.pi)        # clockwise from north, along the track
    return {"gps_ns": T0 + np.arange(N, dtype=np.int64) * 15_625_000, "lat": lat, "lon": lon,
            "h": np.full(N, H0), "vel": vel, "roll": np.full(N, 0.01), "pitch": np.full(N, -0.02),
            "heading": heading, "m": np.full(N, m_rad), "nr": np.full(N, n_rad)}


def _write(tmp: Path) -> tuple[Path, Path]:
    c = _circle()
    ref = tmp / "truth.csv"
    write_trajectory(ref, TrajectoryRows.build(c["gps_ns"], c["lat"], c["lon"], c["h"], vel_enu=c["vel"],
                                               roll_rad=c["roll"], pitch_rad=c["pitch"],
                                               heading_rad=c["heading"]), output=False)
    rng = np.random.default_rng(1)
    noise = rng.normal(0.0, 0.1, N)                        # north noise, sigma 0.1 m on top of the bias
    lat = c["lat"] + (D_N + noise) / (c["m"] + H0)
    lon = c["lon"] + D_E / ((c["nr"] + H0) * math.cos(LAT0))
    vel = c["vel"] + np.array([D_VE, 0.0, 0.0])
    sd_enu = np.tile([0.3, 0.6, 2.0], (N, 1))              # east, north, up
    sd_vel = np.tile([0.02, 0.02, 0.05], (N, 1))           # Ve error 0.05 > 2 sigma: 0 % inside
    sd_att = np.tile(np.radians([0.05, 0.05, 0.5]), (N, 1))
    modes = np.where(np.arange(N) < N // 2, "ins-dgps", "ins-free")
    sats = np.where(np.arange(N) < N // 2, 8, 0)
    sol = tmp / "out" / "solution.csv"
    sol.parent.mkdir()
    write_trajectory(sol, TrajectoryRows.build(c["gps_ns"], lat, lon, c["h"] + D_U, vel_enu=vel,
                                               roll_rad=c["roll"], pitch_rad=c["pitch"],
                                               heading_rad=c["heading"] + math.radians(D_HDG),
                                               solution=list(modes), num_sats=sats, sd_enu_m=sd_enu,
                                               sd_vel_enu=sd_vel, sd_att_rad=sd_att))
    return sol, ref


def test_injected_errors_come_back_in_the_tables(tmp_path: Path) -> None:
    sol, ref = _write(tmp_path)
    res = rp.make_report(sol, tmp_path / "rep", ref)
    e = res.summary["errors"]
    assert e["epochs"] == N
    assert e["pos_mean"] == pytest.approx([D_N, D_E, D_U], abs=0.01)
    assert e["pos_rms"][0] == pytest.approx(math.hypot(D_N, 0.1), abs=0.01)
    assert e["vel_mean"] == pytest.approx([D_VE, 0.0, 0.0], abs=1e-4)
    assert e["att_mean"] == pytest.approx([0.0, 0.0, D_HDG], abs=1e-4)
    w = e["within_sigma"]
    assert w["vel"]["2sigma"][0] == 0.0 and w["vel"]["1sigma"][1] == 1.0     # 0.05 vs sigma 0.02; zero
    # north: 0.5 m bias + 0.1 m noise against a 0.6 m sigma
    north = D_N + np.random.default_rng(1).normal(0, 0.1, N)
    assert w["pos"]["1sigma"][0] == pytest.approx(float(np.mean(np.abs(north) <= 0.6)), abs=1e-9)
    assert 0 < res.summary["nees"]["epochs"] <= 121
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "| RMS (m) |" in md and "latitude error" in md and "NEES" in md
    assert json.loads((tmp_path / "rep" / "report.json").read_text())["rows"] == N
    names = {f.name for f in res.files}
    assert {"errors_velocity.png", "errors_position.png", "errors_attitude.png", "trajectory.png",
            "satellites.png", "nees.png", "trajectory.kml", "report.md", "report.json"} <= names
    for f in res.files:
        if f.suffix == ".png":
            assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f.stat().st_size > 10_000
    assert not list((tmp_path / "rep").glob(".*"))           # no temporary left


def test_kml_parses_with_a_line_per_mode(tmp_path: Path) -> None:
    sol, _ = _write(tmp_path)
    rp.make_report(sol, tmp_path / "rep", want_plots=False)
    root = ET.parse(tmp_path / "rep" / "trajectory.kml").getroot()
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    lines = root.findall(".//k:Placemark/k:LineString/k:coordinates", ns)
    assert [p.findtext("k:name", namespaces=ns) for p in root.findall(".//k:Placemark", ns)] == \
        ["ins-dgps", "ins-free", "start", "end"]
    coords = [tuple(map(float, c.split(","))) for line in lines for c in line.text.split()]
    # a 628 m circle thinned to 1 m: a few hundred points, all on the circle near (51.08, -114.13)
    assert 500 < len(coords) < 700
    assert all(abs(lat - 51.08) < 0.002 and abs(lon + 114.13) < 0.002 for lon, lat in coords)


def test_without_reference_sigma_plots_and_trajectory_only(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                                          ) -> None:
    sol, _ = _write(tmp_path)
    assert main(["report", str(sol)]) == 0
    names = {p.name for p in (sol.parent / "report").iterdir()}
    assert {"sigma_velocity.png", "sigma_position.png", "sigma_attitude.png", "trajectory.png"} <= names
    assert not any(n.startswith("errors_") for n in names) and "nees.png" not in names
    assert "No reference given" in capsys.readouterr().out


def test_without_matplotlib_tables_and_kml_still_written(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    sol, ref = _write(tmp_path)
    monkeypatch.setattr(rp.plots, "available", lambda: "matplotlib is not installed (test)")
    assert main(["report", str(sol), "--reference", str(ref), "--out", str(tmp_path / "r")]) == 0
    names = {p.name for p in (tmp_path / "r").iterdir()}
    assert names == {"report.md", "report.json", "trajectory.kml"}
    out = capsys.readouterr().out
    assert "plots skipped: matplotlib is not installed" in out and "| RMS (m/s) |" in out


def test_innovations_beside_the_solution_are_plotted(tmp_path: Path) -> None:
    sol, _ = _write(tmp_path)
    (sol.parent / "innovations.csv").write_text(
        "gps_week,gps_tow_s,kind,label,innovation,sigma,normalized,unit\n"
        + "".join(f"1590,{417600 + i},dd_pseudorange,G05-G12,{0.1 * (-1) ** i},0.2,{0.5 * (-1) ** i},m\n"
                  for i in range(100)))
    res = rp.make_report(sol, tmp_path / "rep")
    assert res.summary["innovations_by_kind"]["dd_pseudorange"] == {"rows": 100, "within_2sigma": 1.0,
                                                                     "rms_normalized": 0.5}
    assert (tmp_path / "rep" / "innovations.png").exists()


def test_refusals_name_the_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["report", str(tmp_path / "none.csv")]) == 1
    assert "none.csv: no such file" in capsys.readouterr().err
    bad = tmp_path / "bad.csv"
    bad.write_text("gps_week,gps_tow_s,lat_deg,lon_deg,height_m,vel_e_mps,vel_n_mps,vel_u_mps,roll_deg,"
                   "pitch_deg,heading_deg\n1590,1,51,-114,1,0,0,0,0,0,0\n1590,2,51,-114,1,0,0,0,0,0,0\n"
                   "1590,x,51,-114,1,0,0,0,0,0,0\n")
    assert main(["report", str(bad)]) == 1
    assert "bad.csv:4: column gps_tow_s: not a number" in capsys.readouterr().err
    back = tmp_path / "back.csv"
    back.write_text(bad.read_text().replace("1590,x", "1590,0.5"))
    assert main(["report", str(back)]) == 1
    assert "back.csv: data row 3: time does not increase" in capsys.readouterr().err
    assert not (tmp_path / "report").exists() or not any((tmp_path / "report").iterdir())
