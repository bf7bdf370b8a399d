"""The sensor nodes' wait for the recorder (timebase, imu_sampler, gps_parser; README "Bags").

``wait_for_recorder``: false in the shipped files; ``insgps run --record`` sets it true for the
three sensor nodes, which then hold their first message until the recorder's subscription to each
of their topics is matched (:mod:`insgps_ros.nodes.recorder_wait`), so the bag has the run from
its first RawImuBlock and its first GNSS epoch. ``recorder_wait_timeout_s``: how long at most;
then the node logs a warning naming the topics without the recorder and goes on (a recorder that
never comes must not stop the navigation).
"""

from __future__ import annotations

from insgps_ros.params.spec import ParamSpec

RECORDER_WAIT_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec(
        "wait_for_recorder",
        bool,
        "",
        "sensor node: hold the first message of each topic until the recorder's subscription is matched "
        "(insgps run --record sets it)",
    ),
    ParamSpec(
        "recorder_wait_timeout_s",
        float,
        "s",
        "sensor node: longest wait for the recorder; then a warning naming the topics, and the node goes on",
        0.1,
        600.0,
    ),
)
