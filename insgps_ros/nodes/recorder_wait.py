"""A sensor node's first message waits for the recorder (``insgps run --record``; README "Bags").

The raw topics are volatile (:mod:`.qos`): a message published before the recorder's subscription
is matched never reaches the bag, although the live nodes had it. Measured on a quiet machine
before this wait: a 150 s run's bag lacked its first 136 RawImuBlocks (2.1 s) and its first GNSS
epoch, so its offline replay started one epoch after the live ekf (0.31 m max between them).

With ``wait_for_recorder: true`` (params/recording.py; the launcher sets it with ``--record``) a
sensor node holds its first message until, for every topic it publishes, the ROS graph lists a
subscription of the recorder node (:data:`RECORDER_NODE`) and the node's publisher has matched at
least as many subscriptions as the graph lists on the topic (graph names and DDS matches come from
discovery in either order: both must hold, so the recorder's subscription is matched and not just
announced), at most ``recorder_wait_timeout_s``; then a warning names the topics without the
recorder and the node goes on (the bag lacks their start; the navigation is not held up). The
outcome is in the node's diagnostics (``recorder_wait``). Where each node waits, so that the
waiting loses nothing:

- imu_sampler: before the DAQ starts (``backend.start()``). The simulated DAQ's sample 0 is then
  the first sample after the wait (sequence 0, index 0: no gap, nothing counted lost); the
  nidaqmx task is configured and started after the wait, so no sample is taken before it and
  the DAQ buffer has nothing to absorb.
- timebase: its PPS thread takes no edge and its timer publishes nothing until the wait ends (the
  receiver's time messages are still read); the simulated PPS then delivers the edges since the
  node started, a kernel PPS device its latest.
- gps_parser: its sources are opened and read as usual (a serial port left unread overflows its
  few-kB kernel buffer; the simulated base serves a TCP client from when it connects) and the
  decoded records are held in memory, in order, and published when the wait ends.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Mapping
from typing import Any

from insgps_ros.nodes.skeleton import NodeContext

RECORDER_NODE = "recorder"  # the recorder's node name (nodes/recorder.py)
GRAPH_POLL_S = 0.02         # how often the graph is looked at while waiting (the start's latency)


class RecorderWait:
    """Opens once every publisher has the recorder matched, or at the timeout (module docstring).

    ``publishers``: topic -> rclpy publisher of the node. ``on_open`` runs once in the waiting
    thread when the wait ends (the gps_parser publishes what it held). Without
    ``wait_for_recorder`` it is open from the start and ``on_open`` runs at once.
    """

    def __init__(self, ctx: NodeContext, publishers: Mapping[str, Any],
                 on_open: Callable[[], None] | None = None) -> None:
        self._ctx = ctx
        self._publishers = dict(publishers)
        self._on_open = on_open
        self._open = threading.Event()
        self._stop = threading.Event()
        self.enabled = ctx.params.flag("wait_for_recorder")
        self.timeout_s = ctx.params.number("recorder_wait_timeout_s")
        self.state = "off"
        if not self.enabled:
            self._finish()
            return
        self.state = "waiting"
        self._thread = threading.Thread(target=self._wait, name="recorder wait", daemon=True)
        self._thread.start()

    @property
    def is_open(self) -> bool:
        return self._open.is_set()

    def wait(self, stop: threading.Event) -> bool:
        """Block until the wait has ended; False when ``stop`` is set first."""
        while not self._open.wait(GRAPH_POLL_S * 5):
            if stop.is_set() or self._stop.is_set():
                return False
        return True

    def unmatched(self) -> list[str]:
        """Topics whose subscriptions do not include a matched one of the recorder yet."""
        node = self._ctx.node
        out = []
        for topic, pub in self._publishers.items():
            infos = node.get_subscriptions_info_by_topic(topic)
            listed = any(i.node_name == RECORDER_NODE for i in infos)
            if not listed or pub.get_subscription_count() < len(infos):
                out.append(topic)
        return out

    def _wait(self) -> None:
        t0 = time.monotonic()
        missing = self.unmatched()
        while missing and not self._stop.is_set():
            if time.monotonic() - t0 > self.timeout_s:
                self.state = f"timed out after {self.timeout_s:g} s: {' '.join(missing)}"
                self._ctx.log.warning(
                    f"no matched recorder subscription on {', '.join(missing)} after "
                    f"{self.timeout_s:g} s (recorder_wait_timeout_s): publishing anyway, the bag lacks "
                    "the start of these topics"
                )
                break
            time.sleep(GRAPH_POLL_S)
            missing = self.unmatched()
        else:
            if self._stop.is_set():
                return
            self.state = f"matched after {time.monotonic() - t0:.2f} s"
            self._ctx.log.info(f"recorder subscribed to {', '.join(self._publishers)}: {self.state}")
        self._finish()

    def _finish(self) -> None:
        try:
            if self._on_open is not None:
                self._on_open()
        finally:
            self._open.set()

    def close(self) -> None:
        self._stop.set()
