"""Every custom message crosses a real DDS graph between two OS processes intact."""

from __future__ import annotations

import json
import subprocess
import sys

from insgps_ros.nodes import msgcheck


def test_each_custom_message_arrives_intact_in_another_process(ros_domain_env: dict[str, str]) -> None:
    pub = subprocess.Popen([sys.executable, "-m", "insgps_ros.nodes.msgcheck", "pub", "--seconds", "40"],
                           env=ros_domain_env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        sub = subprocess.run(
            [sys.executable, "-m", "insgps_ros.nodes.msgcheck", "sub", "--seconds", "35"],
            env=ros_domain_env, capture_output=True, text=True, timeout=60)
    finally:
        pub.terminate()
        pub.wait(timeout=10)
    got = {}
    for line in sub.stdout.splitlines():
        record = json.loads(line)
        got[record["name"]] = record["msg"]
    assert sub.returncode == 0, sub.stderr
    expected = {name: msgcheck.message_to_dict(m) for name, m in msgcheck.samples().items()}
    assert set(got) == set(msgcheck.MESSAGE_NAMES)
    for name in msgcheck.MESSAGE_NAMES:
        assert got[name] == expected[name], name


def test_sample_messages_fill_every_field() -> None:
    """The round trip is only a proof if no field is left at its default."""
    for name, msg in msgcheck.samples().items():
        default = msgcheck.message_to_dict(type(msg)())
        filled = msgcheck.message_to_dict(msg)
        for field in default:
            assert filled[field] != default[field], f"{name}.{field} left at its default"
