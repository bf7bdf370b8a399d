"""Where the shipped parameter files are: the source tree's ``config/`` or the installed package.

``config/`` at the top of the repository is the source of truth (DESIGN.md's layout). A wheel
carries a copy as package data, ``insgps_ros/config/*.yaml`` (copied by ``setup.py``'s build
step), so an installed ``insgps`` finds its defaults without the source tree. A checkout is
recognised by its ``pyproject.toml`` next to ``config/``; a checkout always wins, so editing
``config/`` takes effect in an editable install at once.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from insgps_ros.params.spec import ConfigError

_CHECKOUT = Path(__file__).resolve().parents[2]


def config_dir() -> Path:
    """The folder of the shipped parameter files."""
    if (_CHECKOUT / "pyproject.toml").is_file() and (_CHECKOUT / "config").is_dir():
        return _CHECKOUT / "config"
    return Path(str(resources.files("insgps_ros"))) / "config"


def config_path(name: str) -> Path:
    """Path of one shipped file, e.g. ``config_path("mechanization.yaml")``."""
    path = config_dir() / name
    if not path.is_file():
        raise ConfigError(f"{path}: shipped parameter file missing (is the package installed whole?)")
    return path
