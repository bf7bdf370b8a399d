"""Build step that ships config/*.yaml inside the wheel as insgps_ros/config/ (package data).

config/ at the top of the repository is the source of truth (DESIGN.md's layout); an installed
package finds the copy through insgps_ros/params/files.py. Everything else is in pyproject.toml.
"""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent


class BuildPyWithConfig(build_py):
    def run(self) -> None:
        super().run()
        target = Path(self.build_lib) / "insgps_ros" / "config"
        target.mkdir(parents=True, exist_ok=True)
        for path in sorted((HERE / "config").glob("*.yaml")):
            shutil.copy2(path, target / path.name)


setup(cmdclass={"build_py": BuildPyWithConfig})
