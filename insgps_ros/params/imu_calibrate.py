"""Offline tool ``imu_calibrate`` (config/imu_calibrate.yaml): acceptance of a static record's fit.

``insgps imu-calibrate`` refuses to write a calibration from a record that moved (large fit
residual), whose gravity direction contradicts the stated attitude, or whose fitted biases are far
outside the sensor's specification (Table 2.2): a calibration file that looks right but is not
would be applied to every later run of the unit.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from insgps_ros.params.files import config_path
from insgps_ros.params.spec import Params, ParamSpec, load_node

NODE = "imu_calibrate"
FILE = "imu_calibrate.yaml"

SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("max_gyro_residual_dph", float, "deg/h", "largest gyro fit residual rms of a static record",
              1.0),
    ParamSpec("max_accel_residual_mg", float, "mg", "largest accelerometer fit residual rms", 0.01),
    ParamSpec("max_gravity_direction_error_deg", float, "deg",
              "largest angle between the mean specific force and the stated attitude's gravity", 0.01, 90.0),
    ParamSpec("max_gyro_bias_dps", float, "deg/s", "largest fitted gyro bias at temp_ref_C", 0.001),
    ParamSpec("max_accel_bias_mg", float, "mg", "largest fitted accelerometer bias at temp_ref_C", 0.01),
)


@dataclass(frozen=True)
class CalibrationAcceptance:
    max_gyro_residual_dph: float
    max_accel_residual_mg: float
    max_gravity_direction_error_deg: float
    max_gyro_bias_dps: float
    max_accel_bias_mg: float


def build(p: Params) -> CalibrationAcceptance:
    return CalibrationAcceptance(*(p.number(s.name) for s in SPECS))


def load_acceptance(path: Path | None = None,
                    overrides: Mapping[str, object] | None = None) -> CalibrationAcceptance:
    return build(load_node(path or config_path(FILE), NODE, SPECS, overrides))
