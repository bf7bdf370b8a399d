"""``insgps gnss`` on the first epochs of the real static pair; the master position in both
argument forms (negative ECEF values), the header default, and refusals."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from insgps_ros.cli import main
from insgps_ros.cli.gnss import ecef_triplet
from insgps_ros.io.trajectory.csv import read_trajectory
from insgps_ros.nav import earth
from tests.nav.gnss import helpers

# base_position.txt converted to ECEF (m); its X is negative, as for most of the world
BASE_REF = "-3817681.1213,3562839.4311,3650159.1593"
EPOCHS = 12


def _head(src: Path, dst: Path, epochs: int) -> Path:
    """The header and the first ``epochs`` epochs of a RINEX 3 observation file."""
    out: list[str] = []
    seen = 0
    with open(src) as fh:
        for line in fh:
            if line.startswith(">"):
                seen += 1
                if seen > epochs:
                    break
            out.append(line)
    dst.write_text("".join(out))
    return dst


@pytest.fixture
def pair(tmp_path: Path) -> tuple[Path, Path, Path]:
    if not helpers.STATIC_PAIR.is_dir():
        pytest.skip(f"real data folder {helpers.STATIC_PAIR} is absent")
    return (_head(helpers.STATIC_PAIR / "rover.obs", tmp_path / "rover.obs", EPOCHS),
            _head(helpers.STATIC_PAIR / "base.obs", tmp_path / "base.obs", EPOCHS),
            helpers.STATIC_PAIR / "base.nav")


def _rover_ref() -> np.ndarray:
    lat, lon, h = (float(v) for v in (helpers.STATIC_PAIR / "rover_position.txt").read_text().split())
    return earth.geodetic_to_ecef(math.radians(lat), math.radians(lon), h)


def _errors(csv: Path) -> np.ndarray:
    traj = read_trajectory(csv)
    ref = _rover_ref()
    pos = [earth.geodetic_to_ecef(math.radians(a), math.radians(b), c) for a, b, c in zip(
        traj.column("lat_deg"), traj.column("lon_deg"), traj.column("height_m"), strict=True)]
    return np.array([helpers.enu(ref, p - ref) for p in pos])


@pytest.mark.parametrize("form", ["separate", "equals"])
def test_dgps_with_negative_master_position(pair, tmp_path: Path, form: str, capsys) -> None:  # type: ignore[no-untyped-def]
    rover, base, nav = pair
    out = tmp_path / f"sol_{form}.csv"
    position = ["--master-position", BASE_REF] if form == "separate" else [f"--master-position={BASE_REF}"]
    status = main(["gnss", "--remote", str(rover), "--nav", str(nav), "--master", str(base), *position,
                   "--out", str(out)])
    assert status == 0
    assert f"{EPOCHS} of {EPOCHS} epochs written" in capsys.readouterr().out
    traj = read_trajectory(out)
    assert len(traj) == EPOCHS
    assert np.all(np.isnan(traj.column("heading_deg"))) and np.all(np.isnan(traj.column("roll_deg")))
    assert np.all(np.abs(traj.column("vel_n_mps")) < 0.1)          # static: DD-Doppler velocity ~0
    header = next(line for line in out.read_text().splitlines() if not line.startswith("#")).split(",")
    assert header[11:] == ["solution", "num_sats", "sd_north_m", "sd_east_m", "sd_up_m", "sd_vel_e_mps",
                           "sd_vel_n_mps", "sd_vel_u_mps", "sd_roll_deg", "sd_pitch_deg",
                           "sd_heading_deg"]               # DESIGN.md output layout
    assert traj.solution == ["dgps"] * EPOCHS and np.all(traj.num_sats >= 4)
    assert np.all((traj.sd["north_m"] > 0.05) & (traj.sd["north_m"] < 1.0))
    assert np.all(np.linalg.norm(_errors(out), axis=1) < 2.0)
    assert "(given)" in out.read_text().splitlines()[1]


def test_master_position_defaults_to_the_header(pair, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    rover, base, nav = pair
    out = tmp_path / "sol.csv"
    assert main(["gnss", "--remote", str(rover), "--nav", str(nav), "--master", str(base),
                 "--out", str(out)]) == 0
    assert "(header of" in out.read_text().splitlines()[1]
    assert np.all(np.linalg.norm(_errors(out), axis=1) < 3.0)


def test_spp_mode(pair, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    rover, _, nav = pair
    out = tmp_path / "spp.csv"
    assert main(["gnss", "--remote", str(rover), "--nav", str(nav), "--out", str(out)]) == 0
    assert np.all(np.linalg.norm(_errors(out), axis=1) < 10.0)
    traj = read_trajectory(out)
    assert traj.solution == ["spp"] * EPOCHS
    assert np.all(np.abs(_errors(out)[:, 1]) < 2.0 * traj.sd["north_m"])   # was 0.35 m against 3.2 m


def test_refusals(pair, tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    rover, base, nav = pair
    assert main(["gnss", "--remote", str(rover), "--nav", str(nav), "--mode", "dgps",
                 "--out", str(tmp_path / "x.csv")]) == 2
    assert "needs --master" in capsys.readouterr().err
    assert main(["gnss", "--remote", str(rover), "--nav", str(rover), "--out", str(tmp_path / "x.csv")]) == 1
    assert str(rover) in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["gnss", "--remote", str(rover), "--nav", str(nav), "--master", str(base),
              "--master-position", "-1,2", "--out", str(tmp_path / "x.csv")])
    assert "X,Y,Z" in capsys.readouterr().err


def test_ecef_triplet() -> None:
    assert ecef_triplet("-1640159.96,-3667731.32,4938383.89") == (-1640159.96, -3667731.32, 4938383.89)
    assert ecef_triplet(" 1.6e6, -3.667e6 ,4.938e6") == (1.6e6, -3.667e6, 4.938e6)
    for bad in ("1,2,3", "a,b,c", "1e6,2e6", "nan,0,0"):
        with pytest.raises(Exception, match=r"X,Y,Z|not a number|ECEF"):
            ecef_triplet(bad)
