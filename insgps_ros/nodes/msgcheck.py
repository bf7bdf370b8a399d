"""Round trip of every custom message between two OS processes over DDS.

``python -m insgps_ros.nodes.msgcheck pub`` publishes one deterministic, fully populated sample of
each insgps_msgs message (every field non-default) until told to stop; ``... sub`` subscribes to all
of them and prints each first arrival as one JSON line. The test suite and ``insgps demo`` use it to
prove that the interface package, the middleware and the wheels work across processes.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from typing import Any

import numpy as np

MESSAGE_NAMES = [
    "RawImuBlock", "SatelliteObservation", "ObservationEpoch", "GpsEphemeris", "KeplerEphemeris",
    "GlonassEphemeris",
    "DualAntennaHeading", "InsState", "FilterCorrection", "ClockModel",
]
_INT_RANGES = {
    "uint8": 255, "int8": 127, "uint16": 65535, "int16": 32767, "uint32": 2**32 - 1,
    "int32": 2**31 - 1, "uint64": 2**63, "int64": 2**62, "octet": 255, "char": 127,
}


def message_class(type_name: str) -> Any:
    """'pkg/Name' or 'pkg/msg/Name' -> the generated Python class."""
    parts = type_name.split("/")
    module = importlib.import_module(f"{parts[0]}.msg")
    return getattr(module, parts[-1])


def _value(type_str: str, rng: np.random.Generator) -> Any:
    if type_str.startswith("sequence<"):
        inner = type_str[len("sequence<"):-1].split(",")[0]
        return [_value(inner, rng) for _ in range(3)]
    if type_str.endswith("]") and "[" in type_str:            # fixed-size array, e.g. double[3]
        inner, size = type_str[:-1].split("[")
        return [_value(inner, rng) for _ in range(int(size))]
    if type_str in ("double", "float"):
        value = float(rng.uniform(-1e3, 1e3))
        return float(np.float32(value)) if type_str == "float" else value
    if type_str in _INT_RANGES:
        top = _INT_RANGES[type_str]
        return int(rng.integers(1, top))
    if type_str == "boolean":
        return True
    if type_str == "string":
        return f"s{int(rng.integers(0, 10**6))}"
    if "/" in type_str:
        return sample_message(message_class(type_str), rng)
    raise ValueError(f"unhandled field type {type_str!r}")


def sample_message(cls: Any, rng: np.random.Generator) -> Any:
    """A message of class ``cls`` with every field set to a non-default random value."""
    msg = cls()
    for field, type_str in msg.get_fields_and_field_types().items():
        value = _value(type_str, rng)
        if type_str in ("sequence<double>", "sequence<float>") or type_str.startswith(("double[", "float[")):
            value = np.asarray(value, dtype=np.float64 if "double" in type_str else np.float32)
        setattr(msg, field, value)
    return msg


def message_to_dict(msg: Any) -> Any:
    """A message as plain JSON-able data, for comparing what was sent and what arrived."""
    if hasattr(msg, "get_fields_and_field_types"):
        return {f: message_to_dict(getattr(msg, f)) for f in msg.get_fields_and_field_types()}
    if isinstance(msg, (list, tuple)) or hasattr(msg, "tolist"):
        seq = msg.tolist() if hasattr(msg, "tolist") else list(msg)
        return [message_to_dict(v) for v in seq]
    return msg


def samples(seed: int = 7) -> dict[str, Any]:
    rng = np.random.default_rng(seed)
    return {name: sample_message(message_class(f"insgps_msgs/{name}"), rng) for name in MESSAGE_NAMES}


def _topic(name: str) -> str:
    return f"/insgps_msgcheck/{name}"


def _qos() -> Any:
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE,  # type: ignore[no-untyped-call]
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def _spin_until(node: Any, seconds: float, done: Any) -> None:
    """Spin ``node`` until ``done()``, the time is up, Ctrl-C or an external shutdown; then clean up."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.utilities import ok, try_shutdown

    end = node.get_clock().now().nanoseconds + int(seconds * 1e9)
    try:
        while ok() and not done() and node.get_clock().now().nanoseconds < end:
            rclpy.spin_once(node, timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass  # a requested stop: clean up below
    finally:
        node.destroy_node()
        try_shutdown()


def run_publisher(seconds: float) -> int:
    import rclpy

    rclpy.init()
    node = rclpy.create_node("insgps_msgcheck_pub")
    msgs = samples()
    pubs = {name: node.create_publisher(type(m), _topic(name), _qos()) for name, m in msgs.items()}

    def tick() -> None:
        for name, pub in pubs.items():
            pub.publish(msgs[name])

    node.create_timer(0.2, tick)
    _spin_until(node, seconds, lambda: False)
    return 0


def run_subscriber(seconds: float) -> int:
    import rclpy

    rclpy.init()
    node = rclpy.create_node("insgps_msgcheck_sub")
    received: dict[str, Any] = {}

    def make_cb(name: str) -> Any:
        def cb(msg: Any) -> None:
            if name not in received:
                received[name] = message_to_dict(msg)
                print(json.dumps({"name": name, "msg": received[name]}), flush=True)
        return cb

    for name in MESSAGE_NAMES:
        cls = message_class(f"insgps_msgs/{name}")
        node.create_subscription(cls, _topic(name), make_cb(name), _qos())
    _spin_until(node, seconds, lambda: len(received) == len(MESSAGE_NAMES))
    return 0 if len(received) == len(MESSAGE_NAMES) else 1


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m insgps_ros.nodes.msgcheck")
    parser.add_argument("role", choices=["pub", "sub", "expected"])
    parser.add_argument("--seconds", type=float, default=20.0)
    args = parser.parse_args(argv)
    if args.role == "pub":
        return run_publisher(args.seconds)
    if args.role == "sub":
        return run_subscriber(args.seconds)
    for name, msg in samples().items():
        print(json.dumps({"name": name, "msg": message_to_dict(msg)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
