"""ROS 2 bags through rosbags (pure Python): a typestore that knows the project's messages.

The custom message definitions are read from the interface package's .msg files: first the
installed copy (``<prefix>/share/insgps_msgs/msg``), else the source tree (``msg_defs/``), so bags
can be written and read on a machine without the built interface package.
"""

from __future__ import annotations

import sys
from functools import lru_cache
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from insgps_ros.io.errors import DataError

INTERFACE_PACKAGE = "insgps_msgs"
_SOURCE_MSG_DIR = Path(__file__).resolve().parents[3] / "msg_defs" / INTERFACE_PACKAGE / "msg"


def custom_msg_dir() -> Path:
    """Directory holding the project's .msg files."""
    installed = Path(sys.prefix) / "share" / INTERFACE_PACKAGE / "msg"
    for candidate in (installed, _SOURCE_MSG_DIR):
        if any(candidate.glob("*.msg")):
            return candidate
    raise DataError(f"no {INTERFACE_PACKAGE} .msg files in {installed} or {_SOURCE_MSG_DIR}")


@lru_cache(maxsize=1)
def typestore() -> Typestore:
    """The ROS 2 Jazzy typestore extended with every message of the interface package."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict[str, object] = {}
    for path in sorted(custom_msg_dir().glob("*.msg")):
        name = f"{INTERFACE_PACKAGE}/msg/{path.stem}"
        try:
            types.update(get_types_from_msg(path.read_text(), name))
        except Exception as err:
            raise DataError(f"{path}: cannot parse message definition: {err}") from err
    store.register(types)  # type: ignore[arg-type]
    return store
