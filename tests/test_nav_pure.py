"""The navigation core imports where rclpy, the I/O libraries, the project's own outer layers
(io, params, flows, nodes, cli), YAML and sockets cannot be imported (DESIGN.md: nav/ is pure)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import insgps_ros.nav

BLOCKER = """
import importlib.abc, sys
BLOCKED = ("rclpy", "rosbags", "serial", "pyubx2", "pyrtcm", "pynmeagps", "insgps_msgs", "yaml",
           "nidaqmx", "rcl_interfaces")
# stdlib modules that scipy/numpy import themselves: blocked when the navigation core imports them
BLOCKED_FOR_NAV = ("socket", "ssl", "http", "urllib", "select", "selectors")
BLOCKED_PROJECT = ("insgps_ros.io", "insgps_ros.params", "insgps_ros.flows", "insgps_ros.nodes",
                   "insgps_ros.cli")


class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        top = name.split(".")[0]
        if top in BLOCKED or any(name == p or name.startswith(p + ".") for p in BLOCKED_PROJECT):
            raise ImportError(f"blocked for this test: {name}")
        return None


import builtins
_import = builtins.__import__


def guarded(name, globals=None, locals=None, fromlist=(), level=0):
    caller = (globals or {}).get("__name__") or ""
    if level == 0 and caller.startswith("insgps_ros.nav") and name.split(".")[0] in BLOCKED_FOR_NAV:
        raise ImportError(f"blocked for this test: {name} imported by {caller}")
    return _import(name, globals, locals, fromlist, level)


builtins.__import__ = guarded
sys.meta_path.insert(0, Block())
for probe in ("rclpy", "yaml", "insgps_ros.io"):
    try:
        importlib.import_module(probe)
    except ImportError:
        pass
    else:
        raise SystemExit(f"{probe} imported although blocked")
import pkgutil, importlib, insgps_ros.nav as nav
names = [m.name for m in pkgutil.walk_packages(nav.__path__, "insgps_ros.nav.")]
for name in names:
    importlib.import_module(name)
print(len(names))
"""


def test_nav_imports_without_rclpy() -> None:
    result = subprocess.run([sys.executable, "-c", BLOCKER], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    n_modules = sum(1 for p in Path(insgps_ros.nav.__file__).parent.rglob("*.py") if p.name != "__init__.py")
    assert int(result.stdout.strip().splitlines()[-1]) >= n_modules
