"""Node ``timebase`` (config/timebase.yaml): GPS time from the 1PPS edge and the receiver.

No parameters yet: the node (PPS source, holdover, leap seconds) is being added with nav/timing/
and io/timing/. GPS - UTC today comes from the receiver or the leap-second table of
:mod:`insgps_ros.nav.gpstime`.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from insgps_ros.params.files import config_path
from insgps_ros.params.spec import Params, ParamSpec, load_node

NODE = "timebase"
FILE = "timebase.yaml"
SPECS: tuple[ParamSpec, ...] = ()


def load_timebase(path: Path | None = None, overrides: Mapping[str, object] | None = None) -> Params:
    """The (checked) timebase section of ``path`` (default config/timebase.yaml)."""
    return load_node(path or config_path(FILE), NODE, SPECS, overrides)
