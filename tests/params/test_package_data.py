"""A built wheel carries config/ and an installed package loads its defaults without the source tree.

Equivalent of ``pip install`` into a fresh venv: the wheel is built from a copy of the tree (no
build isolation: no network), unpacked into a folder that is first on ``sys.path``, and a child
Python run from elsewhere loads every node's shipped file through that copy.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from tests.conftest import ROOT
from tests.params.test_spec import LOADERS, NODE_MODULES

CHILD = r"""
import importlib, sys
import insgps_ros
from insgps_ros.params.files import config_dir
assert insgps_ros.__file__.startswith(sys.argv[1]), insgps_ros.__file__
print(config_dir())
for name, loader in zip(sys.argv[2].split(","), sys.argv[3].split(",")):
    getattr(importlib.import_module(f"insgps_ros.params.{name}"), loader)()
print("loaded", len(sys.argv[2].split(",")))
"""


@pytest.mark.slow
def test_wheel_ships_config_and_loads_it(tmp_path: Path) -> None:
    src = tmp_path / "src"
    src.mkdir()
    for name in ("pyproject.toml", "setup.py", "MANIFEST.in", "README.md"):
        shutil.copy2(ROOT / name, src / name)
    for name in ("insgps_ros", "config"):
        shutil.copytree(ROOT / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
    wheels = tmp_path / "wheels"
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
                            str(src), "-w", str(wheels)], capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stderr
    (wheel,) = wheels.glob("insgps_ros-*.whl")
    shipped = {n for n in zipfile.ZipFile(wheel).namelist() if n.startswith("insgps_ros/config/")}
    assert shipped == {f"insgps_ros/config/{p.name}" for p in (ROOT / "config").glob("*.yaml")}
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    child = subprocess.run(
        [sys.executable, "-c", f"import sys; sys.path.insert(0, {str(site)!r}); exec({CHILD!r})", str(site),
         ",".join(NODE_MODULES), ",".join(LOADERS[n] for n in NODE_MODULES)],
        cwd=elsewhere, capture_output=True, text=True, timeout=120)
    assert child.returncode == 0, child.stderr
    lines = child.stdout.splitlines()
    assert lines[0] == str(site / "insgps_ros" / "config")
    assert lines[-1] == f"loaded {len(NODE_MODULES)}"
