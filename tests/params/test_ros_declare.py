"""Each node's specs declare on a real rclpy node from its shipped params file, and read back the
same values as the offline loader; a value the file lacks or the range refuses stops the node."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

# the nodes of DESIGN.md's graph (the offline tools' files may hold empty lists, which a ROS params
# file cannot carry: rcl drops them)
ROS_NODES = ("timebase", "imu_sampler", "gps_parser", "mechanization", "ekf")

SCRIPT = r"""
import json, sys
import rclpy
from rclpy.node import Node
import importlib
from insgps_ros.params.files import config_path
from insgps_ros.params.spec import ConfigError, declare_node

names, extra = sys.argv[1].split(","), sys.argv[2:]
out = {}
for name in names:
    m = importlib.import_module(f"insgps_ros.params.{name}")
    context = rclpy.Context()
    rclpy.init(context=context, args=["--ros-args", "--params-file", str(config_path(m.FILE)), *extra])
    node = Node(name, context=context)
    try:
        out[name] = declare_node(node, m.SPECS).as_dict()
    except ConfigError as err:
        out[name] = {"error": str(err)}
    except Exception as err:
        out[name] = {"error": f"{type(err).__name__}: {err}"}
    node.destroy_node()
    rclpy.shutdown(context=context)
print(json.dumps(out))
"""


def _declare(names: list[str], env: dict[str, str], *extra: str) -> dict[str, dict[str, object]]:
    result = subprocess.run([sys.executable, "-c", SCRIPT, ",".join(names), *extra], env=env,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout.strip().splitlines()[-1])  # type: ignore[no-any-return]


def test_every_shipped_file_declares_on_rclpy(ros_domain_env: dict[str, str]) -> None:
    import importlib

    got = _declare(list(ROS_NODES), ros_domain_env)
    for name in ROS_NODES:
        m = importlib.import_module(f"insgps_ros.params.{name}")
        from insgps_ros.params.files import config_path
        from insgps_ros.params.spec import load_node

        offline = load_node(config_path(m.FILE), m.NODE, m.SPECS).as_dict()
        assert got[name] == offline, name


def test_range_and_missing_value_stop_the_node(ros_domain_env: dict[str, str]) -> None:
    got = _declare(["mechanization"], ros_domain_env, "-p", "lowpass_order:=0")
    assert "lowpass_order" in str(got["mechanization"]["error"])
    got = _declare(["mechanization"], ros_domain_env, "-p", "lowpass_order:=2.5")
    assert "lowpass_order" in str(got["mechanization"]["error"])


@pytest.mark.parametrize("key", ["coning_sculling"])
def test_missing_key_is_named(ros_domain_env: dict[str, str], key: str, tmp_path) -> None:  # type: ignore[no-untyped-def]
    import yaml

    from insgps_ros.params.files import config_path

    doc = yaml.safe_load(config_path("mechanization.yaml").read_text())
    del doc["mechanization"]["ros__parameters"][key]
    path = tmp_path / "m.yaml"
    path.write_text(yaml.safe_dump(doc))
    script = SCRIPT.replace("str(config_path(m.FILE))", repr(str(path)))
    result = subprocess.run([sys.executable, "-c", script, "mechanization"], env=ros_domain_env,
                            capture_output=True, text=True, timeout=120)
    out = json.loads(result.stdout.strip().splitlines()[-1])
    assert out["mechanization"]["error"] == f"node /mechanization parameters: key {key!r}: missing"
