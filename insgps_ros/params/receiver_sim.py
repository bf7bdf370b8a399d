"""Offline tool ``receiver_sim`` (config/receiver_sim.yaml): the simulated receivers' output.

Builds :class:`insgps_ros.io.receivers.sim.SimReceiverConfig`; the epoch rate and the
observables' errors are the GPS simulator's (config/gnss_sim.yaml).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from insgps_ros.io.receivers.sim import SimReceiverConfig
from insgps_ros.params.files import config_path
from insgps_ros.params.spec import Params, ParamSpec, load_node

NODE = "receiver_sim"
FILE = "receiver_sim.yaml"

SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("realtime_factor", float, "", "1 = real-time pace; larger = faster", 1e-3),
    ParamSpec("msm_type", int, "", "RTCM MSM type of the base observations", choices=(4, 5, 6, 7)),
    ParamSpec("station_id", int, "", "RTCM reference station id", 0, 4095),
    ParamSpec("ephemeris_interval_s", float, "s", "repeat 1019 / SFRBX subframes every", 1.0),
    ParamSpec("station_interval_s", float, "s", "repeat 1005 every", 1.0),
    ParamSpec("time_pulse", bool, "", "send TIM-TP once a second"),
    ParamSpec("nav_pvt", bool, "", "send NAV-PVT with every epoch"),
    ParamSpec("relposned_baseline_m", float, "m", "moving-base antenna separation; 0: no RELPOSNED", 0.0),
    ParamSpec("relposned_sigma_deg", float, "deg", "white noise on the simulated heading", 0.0),
    ParamSpec(
        "relposned_min_speed_mps",
        float,
        "m/s",
        "without a heading source, heading = course over ground above this speed",
        0.0,
    ),
    ParamSpec(
        "output_latency_s", float, "s", "delay from the epoch to the bytes leaving the receiver", 0.0, 1.0
    ),
    ParamSpec("seed", int, "", "random seed of the heading noise"),
    ParamSpec("tcp_host", str, "", "address the TCP streamer listens on"),
    ParamSpec(
        "base_position_deg_deg_m",
        list,
        "deg, deg, m",
        "insgps receiver-sim: base antenna [lat, lon, ellipsoidal height]",
        length=3,
    ),
    ParamSpec(
        "vehicle_offset_enu_m",
        list,
        "m",
        "insgps receiver-sim: vehicle start relative to the base, East North Up",
        length=3,
    ),
    ParamSpec(
        "vehicle_velocity_enu_mps",
        list,
        "m/s",
        "insgps receiver-sim: constant vehicle velocity, East North Up",
        length=3,
    ),
)


def _v3(p: Params, name: str) -> tuple[float, float, float]:
    x, y, z = p.numbers(name)
    return x, y, z


def build(p: Params) -> SimReceiverConfig:
    return SimReceiverConfig(
        realtime_factor=p.number("realtime_factor"),
        msm_type=p.integer("msm_type"),
        station_id=p.integer("station_id"),
        ephemeris_interval_s=p.number("ephemeris_interval_s"),
        station_interval_s=p.number("station_interval_s"),
        output_latency_s=p.number("output_latency_s"),
        time_pulse=p.flag("time_pulse"),
        nav_pvt=p.flag("nav_pvt"),
        relposned_baseline_m=p.number("relposned_baseline_m"),
        relposned_sigma_deg=p.number("relposned_sigma_deg"),
        relposned_min_speed_mps=p.number("relposned_min_speed_mps"),
        seed=p.integer("seed"),
        tcp_host=p.text("tcp_host"),
        base_position_deg_deg_m=_v3(p, "base_position_deg_deg_m"),
        vehicle_offset_enu_m=_v3(p, "vehicle_offset_enu_m"),
        vehicle_velocity_enu_mps=_v3(p, "vehicle_velocity_enu_mps"),
    )


def load_sim_receiver_config(
    path: Path | None = None, overrides: Mapping[str, object] | None = None
) -> SimReceiverConfig:
    """Simulated receivers' settings of ``path`` (default config/receiver_sim.yaml)."""
    return build(load_node(path or config_path(FILE), NODE, SPECS, overrides))
