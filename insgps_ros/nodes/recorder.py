"""The recorder of ``insgps run --record BAG``: every raw input and every output into one bag.

Its own process (it must not slow a navigation node down, and a crash of it must not take one
with it). Raw subscriptions (rclpy gives the CDR bytes, no deserialization) to every topic of
:mod:`insgps_ros.nodes.topics`, written as they arrive with the receive time as log time, through
:class:`insgps_ros.io.bags.BagRecorder` (MCAP by default; flushed every second, so even a killed
recorder leaves a readable bag). Message definitions come from the project's typestore, so other
tools (rosbags, ros2 bag, Foxglove) read the custom messages. On SIGINT / SIGTERM the bag is closed
properly (metadata.yaml written). Counts per topic go to stdout at the end. ``--compress``: zstd
MCAP chunks (raw IMU volts compress to about 60 %, the 64 Hz outputs with their covariances to
about a third); ``--topics``: a subset (the launcher's ``--record-skip``); ``--storage``,
``--split-size-bytes``, ``--split-duration-s``: rosbag2 storage and rolling splits (``insgps run
--storage --split-size --split-duration``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from insgps_ros.nodes import qos, topics

# Messages a callback takes from its subscription's queue after the one the executor handed it.
# rclpy's executor costs ~300 us of CPU per message it dispatches (measured: 310-320 us per 64 Hz
# output in the recorder, against ~20 us to write one into the bag); a take is a few us. A
# recorder that fell behind (a loaded machine, a world faster than real time) thus catches up
# instead of losing the 64 Hz outputs past their queue depth; bounded so that one busy topic
# cannot hold the others back.
DRAIN_MAX = 200

QOS_OF = {
    topics.EPHEMERIS: qos.LATCHED,
    topics.KEPLER_EPHEMERIS: qos.LATCHED,
    topics.GLONASS_EPHEMERIS: qos.LATCHED,
    topics.RAW_IMU: qos.RAW,
    topics.CORRECTION: qos.EPOCH_OUTPUTS,
    topics.FIX: qos.EPOCH_OUTPUTS,
    topics.INS_STATE: qos.SENSOR,
    topics.IMU: qos.SENSOR,
    topics.ODOMETRY: qos.SENSOR,
}
def main(argv: list[str] | None = None) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions

    from insgps_ros.nodes.msgcheck import message_class
    from insgps_ros.nodes.recorder_wait import RECORDER_NODE
    from insgps_ros.nodes.skeleton import take_waiting

    parser = argparse.ArgumentParser(prog="python -m insgps_ros.nodes.recorder")
    parser.add_argument("--out", type=Path, required=True, help="bag folder to create")
    parser.add_argument("--storage", choices=("mcap", "sqlite3"), default="mcap")
    parser.add_argument("--topics", nargs="*", default=sorted(topics.TYPES), help="topics (default: all)")
    parser.add_argument("--compress", action="store_true", help="zstd-compressed MCAP chunks")
    parser.add_argument("--split-size-bytes", type=int, help="a new file of the bag after this many bytes")
    parser.add_argument("--split-duration-s", type=float, help="a new file of the bag every this many s")
    args, ros_args = parser.parse_known_args(argv)
    from insgps_ros.io.bags import BagError, BagRecorder, RecorderSettings, TopicQos

    try:
        writer = BagRecorder(args.out, RecorderSettings(storage=args.storage, compress=args.compress,
                                                        split_size_bytes=args.split_size_bytes,
                                                        split_duration_s=args.split_duration_s))
    except (BagError, OSError) as err:
        print(f"recorder: {err}", file=sys.stderr)
        return 2
    counts: dict[str, int] = {}
    rclpy.init(args=ros_args, signal_handler_options=SignalHandlerOptions.ALL)
    from insgps_ros.nodes.orphan import stop_when_orphaned

    stop_when_orphaned("recorder")
    node: Any = Node(RECORDER_NODE)  # the name the sensor nodes wait for (nodes/recorder_wait.py)
    subscriptions: dict[str, Any] = {}
    for topic in args.topics:
        msgtype = topics.TYPES[topic]
        cls = message_class(msgtype)
        profile = QOS_OF.get(topic, qos.EVENTS)
        writer.declare(
            topic,
            msgtype,
            TopicQos(reliable=True, transient_local=profile is qos.LATCHED, depth=int(profile.depth) or 1000),
        )

        def callback(data: bytes, topic: str = topic, msgtype: str = msgtype) -> None:
            writer.write(topic, msgtype, data, time.time_ns())
            counts[topic] = counts.get(topic, 0) + 1
            # what has queued up behind it: taken here, not one executor round each
            for queued in take_waiting(subscriptions[topic], DRAIN_MAX):
                writer.write(topic, msgtype, queued, time.time_ns())
                counts[topic] += 1

        subscriptions[topic] = node.create_subscription(cls, topic, callback,
                                                        qos.keep_all_reader(profile), raw=True)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        t_close = time.monotonic()
        status = 0
        try:
            writer.close()
            print(f"recorder: bag closed in {time.monotonic() - t_close:.1f} s", file=sys.stderr, flush=True)
        except BagError as err:  # e.g. the disk is full: say so; what was flushed stays readable
            print(f"recorder: {err}; {dict(writer.stats)}", file=sys.stderr, flush=True)
            status = 1
        node.destroy_node()
        rclpy.try_shutdown()  # type: ignore[attr-defined]
    print(json.dumps({"bag": str(args.out), "messages": counts}), flush=True)
    return status


if __name__ == "__main__":
    sys.exit(main())
