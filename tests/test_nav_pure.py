"""The navigation core imports where rclpy (and the I/O libraries) cannot be imported."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import insgps_ros.nav

BLOCKER = """
import importlib.abc, sys
BLOCKED = ("rclpy", "rosbags", "serial", "pyubx2", "pyrtcm", "pynmeagps", "insgps_msgs")
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ImportError(f"blocked for this test: {name}")
        return None
sys.meta_path.insert(0, Block())
try:
    import rclpy
except ImportError:
    pass
else:
    raise SystemExit("rclpy imported although blocked")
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
