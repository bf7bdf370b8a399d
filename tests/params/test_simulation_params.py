"""config/simulation.yaml's ``report_settle_s``: the span of real-time outputs the error table after
``insgps run --simulate`` leaves out (launch.report), declared with its unit and range, and refused,
naming key and value, where no output would be left to compare (not shorter than the drive)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from insgps_ros.nodes.launch import RunOptions, prepare_simulation
from insgps_ros.params.files import config_path
from insgps_ros.params.simulation import SPECS, load_simulation
from insgps_ros.params.spec import ConfigError


def test_shipped_settle_and_its_spec() -> None:
    spec = next(s for s in SPECS if s.name == "report_settle_s")
    assert spec.type is float and spec.unit == "s" and spec.minimum == 0.0
    assert load_simulation().report_settle_s == 30.0
    assert load_simulation(overrides={"report_settle_s": 0.0}).report_settle_s == 0.0
    assert load_simulation(overrides={"report_settle_s": 599.0}).report_settle_s == 599.0


def test_refusals_name_key_and_value() -> None:
    with pytest.raises(ConfigError, match=r"key 'report_settle_s': value -1\.0 not allowed; minimum 0"):
        load_simulation(overrides={"report_settle_s": -1.0})
    with pytest.raises(ConfigError, match=r"key 'report_settle_s': value 600 not allowed; shorter than the "
                                          r"drive \(drive_minutes 10 = 600 s\)"):
        load_simulation(overrides={"report_settle_s": 600.0, "drive_minutes": 10.0})
    with pytest.raises(ConfigError, match=r"key 'report_settle_s': value 45 not allowed.*drive_minutes 0\.5"):
        load_simulation(overrides={"report_settle_s": 45.0, "drive_minutes": 0.5})


def test_insgps_run_refuses_before_it_starts(tmp_path: Path) -> None:
    folder = tmp_path / "config"
    folder.mkdir()
    doc = yaml.safe_load(config_path("simulation.yaml").read_text())
    doc["simulation"]["ros__parameters"]["report_settle_s"] = 900.0
    (folder / "simulation.yaml").write_text(yaml.safe_dump(doc))
    where = folder / "simulation.yaml"
    refused = rf"^{where}: simulation: key 'report_settle_s': value 900 not allowed"
    with pytest.raises(ConfigError, match=refused):
        prepare_simulation(RunOptions(config_dir=folder, simulate=True), tmp_path / "run")
    assert not (tmp_path / "run" / "simulation.yaml").exists()
