"""Node ``timebase`` (config/timebase.yaml): GPS time from the 1PPS edge and the receiver's time message.

The PPS source (``simulated``, ``kernel:/dev/ppsN``, ``dcd:/dev/ttyXX``: :mod:`insgps_ros.io.timing`),
the receiver port that labels the edges (UBX TIM-TP, NMEA ZDA/RMC), and the clock discipline's
tuning (:mod:`insgps_ros.nav.timing.discipline`, where each number's origin is given). GPS - UTC
comes from the leap-second table of :mod:`insgps_ros.nav.gpstime`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from insgps_ros.io.errors import DataError
from insgps_ros.io.receivers.sources import parse_source
from insgps_ros.io.timing.pps import parse_pps_spec
from insgps_ros.nav.timing import DisciplineSettings, TimebaseSettings
from insgps_ros.params.files import config_path
from insgps_ros.params.recording import RECORDER_WAIT_SPECS
from insgps_ros.params.spec import Params, ParamSpec, build_nav, load_node

NODE = "timebase"
FILE = "timebase.yaml"

SPECS: tuple[ParamSpec, ...] = (
    ParamSpec(
        "pps_source", str, "", "simulated, kernel:/dev/ppsN (Linux PPS API) or dcd:/dev/ttyXX (serial DCD)"
    ),
    ParamSpec(
        "pps_dcd_baud", int, "bit/s", "dcd: baud rate of the serial port (its data: see time_source)", 1200
    ),
    ParamSpec("pps_dcd_invert", bool, "", "dcd: the pulse is DCD going low (inverting level shifter)"),
    ParamSpec("pps_capture_clear", bool, "", "kernel: use the clear edge instead of the assert edge"),
    ParamSpec(
        "time_source",
        str,
        "",
        "receiver port labelling the edges: serial:PORT, tcp:HOST:PORT, file:PATH, or pps_port "
        "(the dcd: port's own data)",
    ),
    ParamSpec("time_source_baud", int, "bit/s", "baud rate of a serial time_source", 1200),
    ParamSpec(
        "pps_jitter_sigma_us",
        float,
        "us",
        "timestamp noise of one PPS edge (measurement sigma)",
        0.001,
        100000.0,
    ),
    ParamSpec(
        "white_frequency_noise_ns2_per_s", float, "ns^2/s", "oscillator white frequency noise q_wf", 0.0
    ),
    ParamSpec(
        "frequency_random_walk_ppb2_per_s", float, "ppb^2/s", "oscillator frequency random walk q_rwf", 0.0
    ),
    ParamSpec(
        "initial_drift_sigma_ppm",
        float,
        "ppm",
        "local clock rate uncertainty before the 2nd edge",
        0.001,
        10000.0,
    ),
    ParamSpec("gate_sigma", float, "", "refuse an edge whose innovation exceeds this many sigma", 1.0, 100.0),
    ParamSpec("holdover_after_s", float, "s", "no accepted edge for this long: holdover", 1.0, 3600.0),
    ParamSpec(
        "min_edge_interval_s", float, "s", "an edge closer to the last one is a doubled edge", 0.01, 0.99
    ),
    ParamSpec(
        "label_window_s", float, "s", "a time message labels an edge at most this far from it", 0.01, 1.0
    ),
    ParamSpec("message_latency_sigma_ms", float, "ms", "time-message arrival uncertainty (free run)", 0.001),
    ParamSpec(
        "max_prediction_sigma_ms",
        float,
        "ms",
        "label edges by prediction only below this sigma",
        0.001,
        249.0,
    ),
    ParamSpec("edges_to_lock", int, "", "accepted edges before the status is LOCKED", 2, 1000),
    ParamSpec(
        "max_consecutive_rejects", int, "", "gated edges or label mismatches in a row: re-acquire", 1, 1000
    ),
    ParamSpec(
        "publish_rate_hz", float, "Hz", "ClockModel rate without PPS (free run, holdover)", 0.01, 100.0
    ),
    ParamSpec(
        "simulation_file",
        str,
        "",
        "pps_source simulated: the run's simulation.yaml (insgps run --simulate writes it)",
    ),
    *RECORDER_WAIT_SPECS,
)


@dataclass(frozen=True)
class TimebaseNodeSettings:
    pps_source: str
    pps_dcd_baud: int
    pps_dcd_invert: bool
    pps_capture_clear: bool
    time_source: str
    time_source_baud: int
    timebase: TimebaseSettings
    publish_rate_hz: float
    simulation_file: str


def build(p: Params) -> TimebaseNodeSettings:
    pps = p.text("pps_source")
    try:
        kind, _ = parse_pps_spec(pps)
    except DataError as err:
        raise p.error("pps_source", str(err)) from err
    source = p.text("time_source")
    if source == "pps_port":
        if kind != "dcd":
            raise p.error("time_source", f"value 'pps_port' needs a dcd: pps_source, not {pps!r}")
    elif source:
        try:
            parse_source(source)
        except DataError as err:
            raise p.error("time_source", str(err)) from err
    if kind == "simulated" and not p.text("simulation_file"):
        raise p.error(
            "simulation_file",
            "value '' not allowed with pps_source simulated; run "
            "'insgps run --simulate' (it writes the run's simulation.yaml)",
        )
    discipline = build_nav(
        p,
        lambda: DisciplineSettings(
            pps_jitter_sigma_ns=p.number("pps_jitter_sigma_us") * 1e3,
            white_frequency_noise_ns2_per_s=p.number("white_frequency_noise_ns2_per_s"),
            frequency_random_walk_ppb2_per_s=p.number("frequency_random_walk_ppb2_per_s"),
            initial_drift_sigma_ppb=p.number("initial_drift_sigma_ppm") * 1e3,
            gate_sigma=p.number("gate_sigma"),
        ),
    )
    timebase = build_nav(
        p,
        lambda: TimebaseSettings(
            discipline=discipline,
            holdover_after_s=p.number("holdover_after_s"),
            min_edge_interval_s=p.number("min_edge_interval_s"),
            label_window_s=p.number("label_window_s"),
            message_latency_sigma_ms=p.number("message_latency_sigma_ms"),
            max_prediction_sigma_ms=p.number("max_prediction_sigma_ms"),
            edges_to_lock=p.integer("edges_to_lock"),
            max_consecutive_rejects=p.integer("max_consecutive_rejects"),
        ),
    )
    return TimebaseNodeSettings(
        pps,
        p.integer("pps_dcd_baud"),
        p.flag("pps_dcd_invert"),
        p.flag("pps_capture_clear"),
        source,
        p.integer("time_source_baud"),
        timebase,
        p.number("publish_rate_hz"),
        p.text("simulation_file"),
    )


def load_timebase(path: Path | None = None, overrides: Mapping[str, object] | None = None) -> Params:
    """The (checked) timebase section of ``path`` (default config/timebase.yaml)."""
    return load_node(path or config_path(FILE), NODE, SPECS, overrides)


def load_timebase_settings(
    path: Path | None = None, overrides: Mapping[str, object] | None = None
) -> TimebaseNodeSettings:
    return build(load_timebase(path, overrides))
