"""Scenario files -> :class:`insgps_ros.nav.scenarios.ScenarioConfig` (one section per scenario).

The simulated van tests of the benchmarks live in benchmarks/scenarios.yaml (they are test
cases, not a node's configuration). Every key is required; degrees in the file, radians in the
core.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from insgps_ros.nav.gpstime import from_week_tow
from insgps_ros.nav.scenarios import ScenarioConfig
from insgps_ros.params.spec import Params, ParamSpec, load_node
from insgps_ros.params.units import D2R


def _f(
    name: str, unit: str, description: str, minimum: float | None = None, maximum: float | None = None
) -> ParamSpec:
    return ParamSpec(name, float, unit, description, minimum, maximum)


SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("description", str, "", "what the scenario stands for"),
    _f("minutes", "min", "duration", 1.0, 1440.0),
    _f("static_minutes", "min", "static period at the start", 0.0, 1440.0),
    ParamSpec("start_week", int, "week", "GPS week of the start", 0, 10000),
    _f("start_tow_s", "s", "GPS time of week of the start", 0.0, 604800.0),
    _f("lat_deg", "deg", "start latitude", -89.0, 89.0),
    _f("lon_deg", "deg", "start longitude", -180.0, 360.0),
    _f("height_m", "m", "start ellipsoidal height", -500.0, 20000.0),
    _f("heading_deg", "deg", "start heading, clockwise from North", 0.0, 360.0),
    _f("master_north_m", "m", "master position north of the start", -1e6, 1e6),
    _f("master_east_m", "m", "master position east of the start", -1e6, 1e6),
    _f("master_up_m", "m", "master position above the start", -1e4, 1e4),
    ParamSpec("lever_arm_m", list, "m", "GPS antenna from the IMU, body x right, y forward, z up", length=3),
    _f("elevation_mask_deg", "deg", "remote tracking mask", 0.0, 60.0),
    _f("code_sigma_floor_m", "m", "code noise floor per receiver", 0.0, 100.0),
    _f("code_sigma_elevation_m", "m", "code noise / sin(el) term", 0.0, 100.0),
    _f("code_multipath_sigma_m", "m", "code multipath at the zenith, scaled by 1/sin(el)", 0.0, 100.0),
    _f("multipath_correlation_s", "s", "multipath correlation time", 0.1, 1e5),
    _f("doppler_sigma_floor_mps", "m/s", "Doppler noise floor", 0.0, 10.0),
    _f("doppler_sigma_elevation_mps", "m/s", "Doppler noise / sin(el) term", 0.0, 10.0),
    ParamSpec("building_mask_deg", list, "deg", "(azimuth from, azimuth to, minimum elevation) triples"),
    ParamSpec("outages_s", list, "s", "(start, end) pairs from the first epoch"),
    _f("nlos_rate_per_min", "1/min", "reflected-signal bursts per minute", 0.0, 60.0),
    ParamSpec("nlos_delay_m", list, "m", "extra delay of a reflected pseudorange, range", length=2),
    ParamSpec("nlos_duration_s", list, "s", "burst duration, range", length=2),
    ParamSpec("blunders_s_m", list, "s, m", "(time from start, size) pairs"),
    _f("heading_sigma_deg", "deg", "dual-antenna heading noise", 0.0, 90.0),
    ParamSpec("imu_seed", int, "", "MotionPak simulator seed", 0),
    ParamSpec("gnss_seed", int, "", "GPS simulator seed", 0),
    _f("power_on_before_start_min", "min", "IMU switched on this long before the start", 0.0, 1e4),
)


def _pairs(p: Params, key: str, width: int) -> list[tuple[float, ...]]:
    values = p.numbers(key)
    if len(values) % width:
        raise p.error(key, f"value {values!r} not allowed; expected groups of {width}")
    return [tuple(values[i : i + width]) for i in range(0, len(values), width)]


def load_scenario(name: str, path: Path, overrides: Mapping[str, object] | None = None) -> ScenarioConfig:
    """Scenario ``name``: a section of the scenario file ``path``."""
    p = load_node(path, name, SPECS, overrides)
    if p.number("static_minutes") >= p.number("minutes"):
        raise p.error("static_minutes", f"value {p.number('static_minutes')} must be below minutes")
    mask = _pairs(p, "building_mask_deg", 3)
    outages = _pairs(p, "outages_s", 2)
    if any(b <= a for a, b in outages):
        raise p.error("outages_s", f"value {p.numbers('outages_s')!r} not allowed; end > start")
    blunders = _pairs(p, "blunders_s_m", 2)
    delay, duration = p.numbers("nlos_delay_m"), p.numbers("nlos_duration_s")
    return ScenarioConfig(
        name=name,
        description=p.text("description"),
        minutes=p.number("minutes"),
        static_minutes=p.number("static_minutes"),
        start_gps_ns=from_week_tow(p.integer("start_week"), p.number("start_tow_s")),
        lat_rad=p.number("lat_deg") * D2R,
        lon_rad=p.number("lon_deg") * D2R,
        height_m=p.number("height_m"),
        heading_rad=p.number("heading_deg") * D2R,
        master_offset_enu_m=np.array([p.number("master_east_m"), p.number("master_north_m"),
                                      p.number("master_up_m")]),
        lever_arm_b_m=np.array(p.numbers("lever_arm_m")),
        elevation_mask_rad=p.number("elevation_mask_deg") * D2R,
        code_sigma_floor_m=p.number("code_sigma_floor_m"),
        code_sigma_elevation_m=p.number("code_sigma_elevation_m"),
        code_multipath_sigma_m=p.number("code_multipath_sigma_m"),
        multipath_correlation_s=p.number("multipath_correlation_s"),
        doppler_sigma_floor_mps=p.number("doppler_sigma_floor_mps"),
        doppler_sigma_elevation_mps=p.number("doppler_sigma_elevation_mps"),
        building_mask=tuple((a * D2R % (2 * math.pi), b * D2R % (2 * math.pi), c * D2R) for a, b, c in mask),
        outages_s=tuple((a, b) for a, b in outages),
        nlos_rate_per_s=p.number("nlos_rate_per_min") / 60.0,
        nlos_delay_m=(delay[0], delay[1]),
        nlos_duration_s=(duration[0], duration[1]),
        blunders=tuple((a, b) for a, b in blunders),
        heading_sigma_rad=p.number("heading_sigma_deg") * D2R,
        imu_seed=p.integer("imu_seed"),
        gnss_seed=p.integer("gnss_seed"),
        power_on_before_start_s=p.number("power_on_before_start_min") * 60.0,
    )
