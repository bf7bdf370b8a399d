"""Node ``imu_sampler`` (config/imu_sampler.yaml): the MotionPak channels through the DAQ.

The channel calibration (volts -> deg/s, g, °C of one physical unit) and the DAQ (range,
resolution, gains, Table 2.3), then the sampler itself (:mod:`insgps_ros.io.daq`): the backend
(``simulated`` or ``nidaqmx``), the block size, how samples are timed (``timing_mode``:
:mod:`insgps_ros.nav.timing.sample_timer`) and the NI-DAQmx task (device, channels, terminal
configuration, input ranges, PFI lines).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import cast

import numpy as np

from insgps_ros.io.daq.errors import DaqError
from insgps_ros.io.daq.nidaq import NidaqSettings
from insgps_ros.io.daq.tagger import TaggerSettings
from insgps_ros.nav.errors import NavError
from insgps_ros.nav.imu.compensation import ChannelCalibration
from insgps_ros.nav.imu.motionpak import DaqConfig
from insgps_ros.nav.timing.sample_timer import SampleTimerSettings, TimingMode
from insgps_ros.params.files import config_path
from insgps_ros.params.realtime import REALTIME_SPECS
from insgps_ros.params.recording import RECORDER_WAIT_SPECS
from insgps_ros.params.spec import Params, ParamSpec, build_nav, load_node
from insgps_ros.params.units import D2R

NODE = "imu_sampler"
FILE = "imu_sampler.yaml"


def _v3(name: str, unit: str, description: str) -> ParamSpec:
    return ParamSpec(name, list, unit, description, length=3)


SPECS: tuple[ParamSpec, ...] = (
    _v3("gyro_scale_V_per_dps", "V/(deg/s)", "gyro output scale"),
    _v3("gyro_offset_V", "V", "gyro null output"),
    _v3("accel_scale_V_per_g", "V/g", "accelerometer output scale"),
    _v3("accel_offset_V", "V", "accelerometer null output"),
    ParamSpec("g_mps2", float, "m/s^2", "the g of accel_scale_V_per_g", 9.7, 9.9),
    ParamSpec("temp_scale_V_per_C", float, "V/°C", "temperature channel scale"),
    ParamSpec("temp_offset_V", float, "V", "temperature channel volts at 0 °C"),
    ParamSpec("daq_range_V", float, "V", "DAQ bipolar input range at gain 1", 0.1, 100.0),
    ParamSpec("daq_bits", int, "bit", "DAQ resolution", 8, 24),
    ParamSpec(
        "daq_gains",
        list,
        "",
        "DAQ gain per channel (Table 2.3: 1, 2, 5, 10, 20, 50, 100)",
        1.0,
        100.0,
        length=7,
    ),
    ParamSpec("backend", str, "", "DAQ backend", choices=("simulated", "nidaqmx")),
    ParamSpec(
        "sample_rate_hz", float, "Hz", "sampling rate (§2.2: 640 Hz); a whole number of ns", 1.0, 100000.0
    ),
    ParamSpec("block_samples", int, "", "samples per RawImuBlock (latency: block_samples / rate)", 1, 100000),
    ParamSpec("buffer_s", float, "s", "DAQ buffer: a reader this far behind loses samples (overrun)", 0.1),
    ParamSpec(
        "timing_mode",
        str,
        "",
        "how samples are timed (local_clock: the simulated DAQ only)",
        choices=("local_clock", "pps_start_trigger", "gps_sample_clock", "software_start"),
    ),
    ParamSpec("read_latency_ms", float, "ms", "mean delay from a block's last sample to its read", 0.0),
    ParamSpec("read_latency_sigma_ms", float, "ms", "spread of that delay", 0.001),
    ParamSpec("rate_error_sigma_ppm", float, "ppm", "DAQ sample clock rate uncertainty (its crystal)", 0.0),
    ParamSpec("trigger_latency_sigma_ns", float, "ns", "PFI start trigger to first sample uncertainty", 0.1),
    ParamSpec(
        "uniform_tolerance_ns", float, "ns", "send per-sample times when the samples deviate more", 0.0
    ),
    ParamSpec("max_pending_blocks", int, "",
              "blocks held until the timebase locks to PPS (then: coarse time, or dropped without any)", 1),
    ParamSpec("nidaq_device", str, "", "nidaqmx: device name (NI MAX)"),
    ParamSpec(
        "nidaq_channels", str, "", "nidaqmx: 7 analogue inputs, comma separated (gyro xyz, accel xyz, temp)"
    ),
    ParamSpec(
        "nidaq_terminal_config",
        str,
        "",
        "nidaqmx: input terminal configuration",
        choices=("DIFF", "RSE", "NRSE", "PSEUDO_DIFF", "DEFAULT"),
    ),
    ParamSpec("nidaq_min_V", list, "V", "nidaqmx: lower end of each channel's input range", length=7),
    ParamSpec("nidaq_max_V", list, "V", "nidaqmx: upper end of each channel's input range", length=7),
    ParamSpec("nidaq_start_trigger_source", str, "", "nidaqmx: PFI line wired to the receiver's 1PPS"),
    ParamSpec(
        "nidaq_sample_clock_source", str, "", "nidaqmx gps_sample_clock: PFI line of the GPS-locked clock"
    ),
    ParamSpec(
        "nidaq_poll_interval_s", float, "s", "nidaqmx: how often to look for a full block", 0.0001, 1.0
    ),
    ParamSpec(
        "simulation_file", str, "", "backend simulated: the run's simulation.yaml (insgps run --simulate)"
    ),
    *REALTIME_SPECS,
    *RECORDER_WAIT_SPECS,
)


def build(p: Params) -> tuple[ChannelCalibration, DaqConfig]:
    scale = np.concatenate(
        [
            np.array(p.numbers("gyro_scale_V_per_dps")) / D2R,
            np.array(p.numbers("accel_scale_V_per_g")) / p.number("g_mps2"),
            [p.number("temp_scale_V_per_C")],
        ]
    )
    offset = np.concatenate(
        [p.numbers("gyro_offset_V"), p.numbers("accel_offset_V"), [p.number("temp_offset_V")]]
    )
    channels = build_nav(p, lambda: ChannelCalibration(scale, offset))
    daq = build_nav(
        p, lambda: DaqConfig(p.number("daq_range_V"), p.integer("daq_bits"), np.array(p.numbers("daq_gains")))
    )
    return channels, daq


def load_channels(
    path: Path | None = None, overrides: Mapping[str, object] | None = None
) -> tuple[ChannelCalibration, DaqConfig]:
    """Channel calibration and DAQ of ``path`` (default config/imu_sampler.yaml)."""
    return build(load_node(path or config_path(FILE), NODE, SPECS, overrides))


@dataclass(frozen=True)
class SamplerSettings:
    backend: str
    rate_hz: float
    block_samples: int
    buffer_s: float
    tagger: TaggerSettings
    nidaq: NidaqSettings | None
    simulation_file: str


def build_sampler(p: Params) -> SamplerSettings:
    """The sampler's settings; combinations the backends refuse name the file and the key."""
    backend = p.text("backend")
    rate = p.number("sample_rate_hz")
    mode = cast(TimingMode, p.text("timing_mode"))  # one of the spec's choices
    if backend == "simulated" and mode != "local_clock":
        raise p.error("timing_mode", f"value {mode!r} not allowed with backend simulated; local_clock")
    if backend == "nidaqmx" and mode == "local_clock":
        raise p.error(
            "timing_mode",
            "value 'local_clock' not allowed with backend nidaqmx: an NI board "
            "samples on its own clock; pps_start_trigger, gps_sample_clock or software_start",
        )
    if backend == "simulated" and not p.text("simulation_file"):
        raise p.error(
            "simulation_file",
            "value '' not allowed with backend simulated; run "
            "'insgps run --simulate' (it writes the run's simulation.yaml)",
        )
    try:
        timer = SampleTimerSettings(
            rate_hz=rate,
            mode=mode,
            rate_error_sigma_ppm=p.number("rate_error_sigma_ppm"),
            anchor_sigma_ns=p.number("trigger_latency_sigma_ns"),
            read_latency_ns=p.number("read_latency_ms") * 1e6,
            read_latency_sigma_ns=p.number("read_latency_sigma_ms") * 1e6,
        )
        tagger = TaggerSettings(
            rate,
            mode,
            p.number("uniform_tolerance_ns"),
            p.integer("max_pending_blocks"),
            None if mode == "local_clock" else timer,
        )
    except (NavError, DaqError) as err:
        raise p.error("sample_rate_hz", str(err)) from err
    nidaq = None
    if backend == "nidaqmx":
        channels = tuple(c.strip() for c in p.text("nidaq_channels").split(",") if c.strip())
        try:
            nidaq = NidaqSettings(
                device=p.text("nidaq_device"),
                channels=channels,
                terminal_config=p.text("nidaq_terminal_config"),
                min_V=tuple(p.numbers("nidaq_min_V")),
                max_V=tuple(p.numbers("nidaq_max_V")),
                rate_hz=rate,
                block_samples=p.integer("block_samples"),
                buffer_s=p.number("buffer_s"),
                timing_mode=mode,
                start_trigger_source=p.text("nidaq_start_trigger_source"),
                sample_clock_source=p.text("nidaq_sample_clock_source"),
                poll_interval_s=p.number("nidaq_poll_interval_s"),
            )
        except DaqError as err:
            raise p.error("nidaq_channels" if "channels" in str(err) else "timing_mode", str(err)) from err
    return SamplerSettings(
        backend,
        rate,
        p.integer("block_samples"),
        p.number("buffer_s"),
        tagger,
        nidaq,
        p.text("simulation_file"),
    )


def load_sampler(
    path: Path | None = None, overrides: Mapping[str, object] | None = None
) -> tuple[SamplerSettings, ChannelCalibration, DaqConfig]:
    """Sampler settings, channel calibration and DAQ of ``path`` (default config/imu_sampler.yaml)."""
    p = load_node(path or config_path(FILE), NODE, SPECS, overrides)
    channels, daq = build(p)
    return build_sampler(p), channels, daq
