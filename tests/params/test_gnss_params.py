"""config/gnss.yaml and gnss_sim.yaml are complete and their loaders refuse what they cannot use."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from insgps_ros.params.files import config_path
from insgps_ros.params.gnss import load_gnss_settings
from insgps_ros.params.gnss_sim import load_simulation_config
from insgps_ros.params.spec import ConfigError


def test_shipped_file_loads() -> None:
    s = load_gnss_settings()
    assert s.solver.elevation_mask_rad == pytest.approx(math.radians(10.0))
    assert s.dd.range_rate_sigma_floor_mps == s.solver.range_rate_sigma_floor_mps
    sim = load_simulation_config()
    assert sim.interval_s > 0 and sim.building_mask == () and sim.remote_outages_s == ()


def _write(tmp_path: Path, name: str, edit) -> Path:  # type: ignore[no-untyped-def]
    doc = yaml.safe_load(config_path(name).read_text())
    edit(doc)
    path = tmp_path / name
    path.write_text(yaml.safe_dump(doc))
    return path


def test_missing_key_is_refused(tmp_path: Path) -> None:
    path = _write(tmp_path, "gnss.yaml", lambda d: d["gnss"]["ros__parameters"].pop("elevation_mask_deg"))
    with pytest.raises(ConfigError, match=rf"{path}: gnss: key 'elevation_mask_deg': missing"):
        load_gnss_settings(path)


def test_out_of_range_and_wrong_shape_are_refused() -> None:
    with pytest.raises(ConfigError, match=r"false_alarm_probability.*2.0.*maximum"):
        load_gnss_settings(overrides={"false_alarm_probability": 2.0})
    with pytest.raises(ConfigError, match=r"building_mask_deg.*triples"):
        load_simulation_config(overrides={"building_mask_deg": [0.0, 90.0]})
    with pytest.raises(ConfigError, match=r"remote_outages_s.*end > start"):
        load_simulation_config(overrides={"remote_outages_s": [10.0, 5.0]})


def test_masks_convert_to_radians() -> None:
    sim = load_simulation_config(overrides={"building_mask_deg": [350.0, 10.0, 40.0],
                                            "remote_outages_s": [1.0, 2.0]})
    assert sim.building_mask[0] == pytest.approx((math.radians(350), math.radians(10), math.radians(40)))
    assert sim.remote_outages_s == ((1.0, 2.0),)


def test_signal_preference_lists() -> None:
    """BeiDou as shipped: SPP "2I,6I" (B1I first: less ionosphere), DD "6I,2I" (B3I first: less code
    noise and multipath); a code the solvers cannot use, or a repeated one, is refused naming the
    key and value."""
    from insgps_ros.nav.gnss.types import GnssSystem
    shipped = load_gnss_settings()
    spp = {s.system: s for s in shipped.solver.systems()}
    dd = {s.system: s for s in shipped.dd.systems()}
    assert spp[GnssSystem.BEIDOU].preferences == ("2I", "6I")
    assert dd[GnssSystem.BEIDOU].preferences == ("6I", "2I")
    assert spp[GnssSystem.GPS].preferences == dd[GnssSystem.GPS].preferences == ("1C",)
    single = load_gnss_settings(overrides={"dd_signal_beidou": "2I"})
    assert {s.system: s for s in single.dd.systems()}[GnssSystem.BEIDOU].preferences == ("2I",)
    assert {s.system: s for s in single.solver.systems()}[GnssSystem.BEIDOU].preferences == ("2I", "6I")
    for key in ("signal_beidou", "dd_signal_beidou"):
        for bad in ("6I,7I", "2I,2I", "", "6I,"):
            with pytest.raises(ConfigError, match=rf"'{key}'.*{bad!r}.*not allowed"):
                load_gnss_settings(overrides={key: bad})
