"""rosbags writes bags (mcap and sqlite3) that rosbags and rclpy both read back."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from rclpy.serialization import deserialize_message
from rosbags.rosbag2 import Reader, StoragePlugin, Writer

from insgps_ros.io.bags.typestore import typestore
from insgps_ros.nodes import msgcheck


def _rosbags_msg(store: Any, rclpy_msg: Any, type_name: str) -> Any:
    """Convert an rclpy message into the rosbags dataclass through rclpy's own serialization."""
    from rclpy.serialization import serialize_message

    return store.deserialize_cdr(serialize_message(rclpy_msg), type_name)


def _standard_messages() -> dict[str, Any]:
    from sensor_msgs.msg import Imu, NavSatFix

    imu = Imu()
    imu.header.stamp.sec, imu.header.frame_id = 1_700_000_000, "base_link"
    imu.orientation.w, imu.orientation.z = 0.8, 0.6
    imu.angular_velocity.x, imu.linear_acceleration.z = 0.01, 9.81
    imu.orientation_covariance[0] = 1e-4
    fix = NavSatFix()
    fix.header.frame_id = "gps"
    fix.latitude, fix.longitude, fix.altitude = 51.08, -114.13, 1100.5
    fix.position_covariance[0] = 2.5
    fix.position_covariance_type = NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN
    return {"sensor_msgs/msg/Imu": imu, "sensor_msgs/msg/NavSatFix": fix}


@pytest.mark.parametrize("storage", [StoragePlugin.MCAP, StoragePlugin.SQLITE3])
def test_bag_roundtrip_rosbags_and_rclpy(tmp_path: Path, storage: StoragePlugin) -> None:
    store = typestore()
    originals: dict[str, Any] = _standard_messages()
    for name, msg in msgcheck.samples().items():
        originals[f"insgps_msgs/msg/{name}"] = msg
    bag = tmp_path / "bag"
    with Writer(bag, version=9, storage_plugin=storage) as writer:
        for i, (type_name, msg) in enumerate(originals.items()):
            conn = writer.add_connection(f"/t{i}", type_name, typestore=store)
            data = store.serialize_cdr(_rosbags_msg(store, msg, type_name), type_name)
            writer.write(conn, 1_000 + i, data)

    seen = 0
    with Reader(bag) as reader:
        by_topic = {c.topic: c.msgtype for c in reader.connections}
        assert len(by_topic) == len(originals)
        for conn, _, raw in reader.messages():
            type_name = conn.msgtype
            original = originals[type_name]
            # rclpy reads the very bytes rosbags wrote
            via_rclpy = deserialize_message(bytes(raw), type(original))
            assert msgcheck.message_to_dict(via_rclpy) == msgcheck.message_to_dict(original), type_name
            # and rosbags reads its own bytes back to the same values
            via_rosbags = store.deserialize_cdr(raw, type_name)
            again = store.serialize_cdr(via_rosbags, type_name)
            assert deserialize_message(bytes(again), type(original)) == via_rclpy
            seen += 1
    assert seen == len(originals)
