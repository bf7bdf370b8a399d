"""QoS profiles of the graph's topics (one place, so publishers and subscribers match).

- :data:`SENSOR` — high-rate streams (RawImuBlock, 64 Hz Imu and InsState): the sensor-data
  profile (keep last, volatile: a late joiner gets new data, not a backlog) but RELIABLE with a
  deep history, because a lost RawImuBlock is lost data and the samples must add up (issue 11).
  The depth (1000: 15 s of 64 Hz blocks) exceeds the burst the imu_sampler sends when its first
  clock model releases the blocks that waited for it (imu_sampler.yaml ``max_pending_blocks``);
  with 100 a reliable reader lost the middle of such a burst (measured). A best-effort subscriber
  (a viewer) still matches it.
- :data:`RAW` — the raw samples (RawImuBlock): reliable and KEEP_ALL, so DDS never drops an
  unacknowledged block, whatever the burst or a subscriber's stall; a reader that cannot keep up
  slows the sampler down, whose DAQ buffer then absorbs it or reports the overrun (flagged in the
  blocks, counted in diagnostics) rather than a silent loss. Measured: with KEEP_LAST the
  10-minute test lost a block on a loaded machine.
- :data:`EVENTS` — per-epoch messages (observations, clock models, headings): reliable, keep last 50.
- :data:`EPOCH_OUTPUTS` — the ekf's per-epoch outputs (FilterCorrection, NavSatFix): reliable, keep
  last 1000, because the ekf publishes its catch-up batch at once (every epoch of the levelling:
  60 at 1 Hz with the shipped ``levelling_max_s``); with 50 the recorder of a replay on a loaded
  machine lost epochs 1-10 of such a batch (measured in a fresh-clone CI run at load ~10).
- :data:`INPUTS` / :data:`LATCHED_INPUTS` — how the ekf *subscribes* to the per-epoch inputs
  (observations, headings) and the ephemerides: reliable and KEEP_ALL on the reader side, so
  messages that arrive while the node is busy (a burst after a stall; a bag played faster than
  the node keeps up) wait in its queue instead of being overwritten after 50 (measured: a bag
  played at 20x on a loaded machine lost 122 of 181 remote epochs and 99 of 421 ephemerides at
  the ekf with keep-last readers). They match the keep-last writers of :data:`EVENTS` /
  :data:`LATCHED`.
- :data:`LATCHED` — state that a (re)starting node needs at once: ephemerides and station
  positions, reliable and transient-local with room for two sets of 32 satellites, so a restarted
  ekf has every ephemeris without waiting 30 s for the next broadcast.
"""

from __future__ import annotations

from typing import Any

from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy
from rclpy.qos import QoSProfile as _QoSProfile

QoSProfile: Any = _QoSProfile  # its __init__ is not annotated


def _reliable(durability: DurabilityPolicy, depth: int | None) -> Any:
    """A RELIABLE profile: keep the last ``depth`` samples, or all of them when ``depth`` is None."""
    if depth is None:
        return QoSProfile(
            history=HistoryPolicy.KEEP_ALL,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=durability,
        )
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=durability,
    )


SENSOR = _reliable(DurabilityPolicy.VOLATILE, depth=1000)
RAW = _reliable(DurabilityPolicy.VOLATILE, depth=None)
EVENTS = _reliable(DurabilityPolicy.VOLATILE, depth=50)
EPOCH_OUTPUTS = _reliable(DurabilityPolicy.VOLATILE, depth=1000)
LATCHED = _reliable(DurabilityPolicy.TRANSIENT_LOCAL, depth=64)
# The ekf's readers of EVENTS / LATCHED writers: same reliability and durability, queue everything.
INPUTS = _reliable(DurabilityPolicy.VOLATILE, depth=None)
LATCHED_INPUTS = _reliable(DurabilityPolicy.TRANSIENT_LOCAL, depth=None)


def keep_all_reader(writer_profile: Any) -> Any:
    """The keep-all reader for a topic whose writers offer ``writer_profile``: :data:`INPUTS` for
    :data:`EVENTS`, :data:`LATCHED_INPUTS` for :data:`LATCHED`, else the profile itself. The
    recorder reads so: a burst (a navigation file's ephemerides played at once, 105 at a time)
    would otherwise overwrite a keep-last queue before its callback takes it (a live replay's bag
    held 199 of the 421 ephemerides played)."""
    if writer_profile is LATCHED:
        return LATCHED_INPUTS
    if writer_profile is EVENTS:
        return INPUTS
    return writer_profile
