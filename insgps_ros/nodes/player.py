"""Play a bag onto the graph as if it were live: every topic at its recorded pace, with ``/clock``.

    insgps play BAG [--rate K] [--topics T ...] [--clock-hz 100] [--wait-s 1.0] [--subscribers TOPIC=N ...]

Its own process (what ``insgps replay --live`` builds on; the graph's nodes run with
``use_sim_time:=true`` and take the time from ``/clock``). Messages go out as the CDR bytes the bag
holds (rclpy ``publish(bytes)``: no deserialization, no re-encoding), in log-time order, at log
time / K on the wall clock (``--rate K``, default 1 = real time; a machine that cannot keep up plays
as fast as it can and says how far behind it fell). ``/clock`` (rosgraph_msgs/Clock) carries the
bag's log time at ``--clock-hz`` and before every message, so a subscriber never sees a message
stamped ahead of the clock. QoS per topic as the graph's publishers offer it (:mod:`.qos`, by
topic or type: latched for ephemerides, events for the per-epoch topics), with KEEP_ALL history
(:func:`_qos_of`); a writer whose history is full (the readers far behind) is retried until the
readers have taken enough (:func:`_publish`). The player
waits ``--wait-s`` for subscribers to match before the first message (with ``--subscribers TOPIC=N ...``:
until each named topic has N matched subscriptions, at most ``--wait-s``, else it ends with status 3
naming the topics: what ``insgps replay --live`` uses, so no block is published before the graph's
nodes listen), and stops cleanly on SIGINT / SIGTERM; at the end it prints one JSON line with the
counts, the span and the lag.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from insgps_ros.nodes import topics

CLOCK = "/clock"


def _qos_of(topic: str, msgtype: str) -> Any:
    """The graph's QoS for a topic (by name, else by type: a namespaced graph plays the same), with
    KEEP_ALL history: the player never overwrites a message a reader has not acknowledged (a
    keep-last writer does, when it runs ahead of a busy reader: measured at 20x, 35 of 181 remote
    epochs lost); a reader that falls behind slows the player down instead."""
    from rclpy.qos import HistoryPolicy

    from insgps_ros.nodes import qos

    latched = {topics.TYPES[topics.EPHEMERIS]}
    sensor = {topics.TYPES[t] for t in (topics.RAW_IMU, topics.INS_STATE, topics.IMU, topics.ODOMETRY)}
    if topic == topics.EPHEMERIS or msgtype in latched:
        profile = qos.LATCHED
    elif topic in (topics.RAW_IMU, topics.INS_STATE, topics.IMU, topics.ODOMETRY) or msgtype in sensor:
        profile = qos.SENSOR
    else:
        profile = qos.EVENTS
    return qos.QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=profile.reliability,
                          durability=profile.durability)


RETRY_S = 0.02


def _publish(pub: Any, data: bytes) -> int:
    """Publish; while the keep-all writer's history is full (a reader more than ~10 000 messages
    behind: the DDS refuses with an RCLError after blocking), wait and retry: the player slows down
    to the graph's pace, nothing is lost. Returns the number of retries."""
    import rclpy
    from rclpy._rclpy_pybind11 import RCLError

    retries = 0
    while True:
        try:
            pub.publish(data)
            return retries
        except RCLError:
            if not rclpy.ok():  # type: ignore[attr-defined]
                raise
            retries += 1
            time.sleep(RETRY_S)


def main(argv: list[str] | None = None) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions
    from rosgraph_msgs.msg import Clock

    from insgps_ros.io.bags.reader import open_bag
    from insgps_ros.io.errors import DataError
    from insgps_ros.nodes import qos
    from insgps_ros.nodes.msgcheck import message_class

    parser = argparse.ArgumentParser(prog="insgps play")
    parser.add_argument("bag", type=Path)
    parser.add_argument("--rate", type=float, default=1.0, help="K times real time (default 1)")
    parser.add_argument("--topics", nargs="*", help="topics to play (default: all in the bag)")
    parser.add_argument("--clock-hz", type=float, default=100.0, help="/clock rate on the wall clock")
    parser.add_argument("--wait-s", type=float, default=1.0, help="time for subscribers to match")
    parser.add_argument("--subscribers", nargs="*", default=[], metavar="TOPIC=N",
                        help="wait (at most --wait-s) until each topic has N matched subscribers")
    args, ros_args = parser.parse_known_args(argv)
    if not args.rate > 0 or not args.clock_hz > 0 or args.wait_s < 0:
        print(f"insgps play: --rate {args.rate}, --clock-hz {args.clock_hz} must be > 0, --wait-s >= 0",
              file=sys.stderr)
        return 2
    readers: dict[str, int] = {}
    for item in args.subscribers:
        topic, _, n = item.rpartition("=")
        if not topic or not n.isdigit():
            print(f"insgps play: --subscribers {item}: give TOPIC=N (N a whole number)", file=sys.stderr)
            return 2
        readers[topic] = int(n)
    try:
        bag = open_bag(args.bag)
        have = bag.topics
        wanted = sorted(have) if not args.topics else list(args.topics)
        missing = [t for t in [*wanted, *readers] if t not in have]
        if missing:
            raise DataError(f"{args.bag}: no topic {', '.join(missing)}; the bag holds {sorted(have)}")
        bag.check_types(wanted)
        classes = {t: message_class(have[t]) for t in wanted}
    except (DataError, ImportError, AttributeError) as err:
        print(f"insgps play: {err}", file=sys.stderr)
        return 2
    for note in bag.notes:
        print(f"insgps play: note: {note}", file=sys.stderr)
    rclpy.init(args=ros_args, signal_handler_options=SignalHandlerOptions.ALL)
    from insgps_ros.nodes.orphan import stop_when_orphaned

    stop_when_orphaned("player")
    node: Any = Node("player")
    pubs = {t: node.create_publisher(classes[t], t, _qos_of(t, have[t])) for t in wanted}
    clock_pub = node.create_publisher(Clock, CLOCK, qos.EVENTS)
    counts = {t: 0 for t in wanted}
    blocked = 0
    lag_max = 0.0
    first_log = last_log = None

    def clock(t_ns: int) -> None:
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(int(t_ns), 1_000_000_000)
        clock_pub.publish(msg)

    try:
        if readers:
            deadline = time.monotonic() + args.wait_s
            while True:
                short = {t: pubs[t].get_subscription_count() for t, n in readers.items()
                         if t in pubs and pubs[t].get_subscription_count() < n}
                if not short:
                    break
                if time.monotonic() > deadline:
                    print(f"insgps play: after {args.wait_s:g} s, too few subscribers: "
                          + ", ".join(f"{t} {c} of {readers[t]}" for t, c in short.items()), file=sys.stderr)
                    return 3
                time.sleep(0.05)
        else:
            time.sleep(args.wait_s)
        wall0 = time.monotonic()
        period = 1.0 / args.clock_hz
        next_clock = wall0
        for m in bag.messages(set(wanted)):
            if not rclpy.ok():  # type: ignore[attr-defined]
                break
            if first_log is None:
                first_log = m.log_time_ns
            due = wall0 + (m.log_time_ns - first_log) / 1e9 / args.rate
            while True:
                now = time.monotonic()
                if now >= due:
                    break
                if now >= next_clock:
                    clock(first_log + round((now - wall0) * args.rate * 1e9))
                    next_clock = now + period
                time.sleep(max(0.0, min(due, next_clock) - now))
            lag_max = max(lag_max, time.monotonic() - due)
            clock(m.log_time_ns)
            blocked += _publish(pubs[m.topic], bytes(m.data))
            counts[m.topic] += 1
            last_log = m.log_time_ns
        if last_log is not None:
            clock(last_log)
            time.sleep(min(1.0, args.wait_s))      # let reliable subscribers take the tail
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()  # type: ignore[attr-defined]
    span = 0.0 if first_log is None or last_log is None else (last_log - first_log) / 1e9
    print(json.dumps({"bag": str(args.bag), "messages": counts, "span_s": span, "rate": args.rate,
                      "max_lag_s": round(lag_max, 4), "publish_retries": blocked}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
