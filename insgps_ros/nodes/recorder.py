"""The recorder of ``insgps run --record BAG``: every raw input and every output into one bag.

Its own process (it must not slow a navigation node down, and a crash of it must not take one
with it). Raw subscriptions (rclpy gives the CDR bytes, no deserialization) to every topic of
:mod:`insgps_ros.nodes.topics`, written as they arrive with the receive time as log time, through
rosbags (MCAP by default; sqlite3 on request). Message definitions come from the project's
typestore, so other tools (rosbags, ros2 bag, Foxglove) read the custom messages. On SIGINT /
SIGTERM the bag is closed properly (metadata.yaml written). Counts per topic go to stdout at the
end. (The bags issue extends recording: splits, kill-safe flushing, replay.)
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from pathlib import Path
from typing import Any

from insgps_ros.nodes import qos, topics

QOS_OF = {
    topics.EPHEMERIS: qos.LATCHED,
    topics.RAW_IMU: qos.SENSOR,
    topics.INS_STATE: qos.SENSOR,
    topics.IMU: qos.SENSOR,
    topics.ODOMETRY: qos.SENSOR,
}


class BagWriter:
    """rosbags Writer behind ``write(topic, msgtype, data, log_time_ns)``; thread-safe."""

    def __init__(self, path: Path, storage: str = "mcap") -> None:
        from rosbags.rosbag2 import StoragePlugin, Writer

        from insgps_ros.io.bags.typestore import typestore

        if path.exists():
            raise FileExistsError(f"{path}: bag exists already (give another --record path)")
        plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
        self._writer = Writer(path, version=9, storage_plugin=plugin)
        self._writer.open()
        self._store = typestore()
        self._connections: dict[str, Any] = {}
        self._lock = threading.Lock()
        self._closed = False
        self.counts: dict[str, int] = {}

    def write(self, topic: str, msgtype: str, data: bytes, log_time_ns: int) -> None:
        with self._lock:
            if self._closed:
                return
            conn = self._connections.get(topic)
            if conn is None:
                conn = self._writer.add_connection(topic, msgtype, typestore=self._store)
                self._connections[topic] = conn
            self._writer.write(conn, log_time_ns, bytes(data))
            self.counts[topic] = self.counts.get(topic, 0) + 1

    def close(self) -> None:
        with self._lock:
            if not self._closed:
                self._closed = True
                self._writer.close()


def main(argv: list[str] | None = None) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions

    from insgps_ros.nodes.msgcheck import message_class

    parser = argparse.ArgumentParser(prog="python -m insgps_ros.nodes.recorder")
    parser.add_argument("--out", type=Path, required=True, help="bag folder to create")
    parser.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    parser.add_argument("--topics", nargs="*", default=sorted(topics.TYPES), help="topics (default: all)")
    args, ros_args = parser.parse_known_args(argv)
    try:
        writer = BagWriter(args.out, args.storage)
    except (OSError, ValueError) as err:
        print(f"recorder: {err}", file=sys.stderr)
        return 2
    rclpy.init(args=ros_args, signal_handler_options=SignalHandlerOptions.ALL)
    node: Any = Node("recorder")
    for topic in args.topics:
        msgtype = topics.TYPES[topic]
        cls = message_class(msgtype)

        def callback(data: bytes, topic: str = topic, msgtype: str = msgtype) -> None:
            writer.write(topic, msgtype, data, time.time_ns())

        node.create_subscription(cls, topic, callback, QOS_OF.get(topic, qos.EVENTS), raw=True)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        t_close = time.monotonic()
        writer.close()
        print(f"recorder: bag closed in {time.monotonic() - t_close:.1f} s", file=sys.stderr, flush=True)
        node.destroy_node()
        rclpy.try_shutdown()  # type: ignore[attr-defined]
    print(json.dumps({"bag": str(args.out), "messages": writer.counts}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
