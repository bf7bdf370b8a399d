"""Node ``imu_sampler`` (config/imu_sampler.yaml): the MotionPak channels through the DAQ.

What exists today: the channel calibration (volts -> deg/s, g, °C of one physical unit) and the
DAQ (range, resolution, gains, Table 2.3). The sampler node's own parameters (backend, device,
block size, PPS trigger) join this section with io/daq/.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from insgps_ros.nav.imu.compensation import ChannelCalibration
from insgps_ros.nav.imu.motionpak import DaqConfig
from insgps_ros.params.files import config_path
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
