"""Offline file ``simulation`` (config/simulation.yaml): the simulated world of ``insgps run --simulate``.

The drive (a van along :func:`insgps_ros.nav.trajectory.van_segments` starting near the base of
config/receiver_sim.yaml), the broadcast ephemerides the simulated receivers use, the simulated
local oscillator and its PPS edges (:mod:`insgps_ros.nav.timing.oscillator`), and the pace.
``insgps run`` writes a copy into the run folder with ``epoch_gps_ns`` and ``start_monotonic_ns``
filled in; every simulated process (timebase, imu_sampler, the simulated receivers) reads that
copy, so they share one truth.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from insgps_ros.io.timing.clocks import SimWorld
from insgps_ros.nav.imu.motionpak import MotionPakSimulator
from insgps_ros.nav.live.drive import SimulatedDrive, build_drive
from insgps_ros.nav.timing.oscillator import OscillatorSettings, PpsFaults
from insgps_ros.params.files import config_path
from insgps_ros.params.spec import Params, ParamSpec, build_nav, load_node

NODE = "simulation"
FILE = "simulation.yaml"
# the checkout's shared data folder (../shared/data next to the repository)
DEFAULT_NAV = Path(__file__).resolve().parents[3] / "shared" / "data" / "static_pair" / "base.nav"

SPECS: tuple[ParamSpec, ...] = (
    ParamSpec(
        "nav_file", str, "", "broadcast ephemerides of the simulated receivers ('': the shared base.nav)"
    ),
    ParamSpec(
        "start_tow_s",
        float,
        "s",
        "start, GPS seconds of week (-1: the nav file's median toe)",
        -1.0,
        604800.0,
    ),
    ParamSpec("drive_minutes", float, "min", "length of the simulated drive (van cycle, §6.4)", 0.5, 600.0),
    ParamSpec(
        "vehicle_start_offset_enu_m",
        list,
        "m",
        "drive start relative to the base [E, N, U]",
        -50000.0,
        50000.0,
        length=3,
    ),
    ParamSpec("vehicle_heading_deg", float, "deg", "initial heading, clockwise from North", 0.0, 360.0),
    ParamSpec("realtime_factor", float, "", "1 = real time; larger runs the world faster", 0.01, 100.0),
    ParamSpec(
        "oscillator_frequency_error_ppm", float, "ppm", "local oscillator frequency error", -1000.0, 1000.0
    ),
    ParamSpec(
        "oscillator_frequency_random_walk_ppb_per_rts", float, "ppb/sqrt(s)", "its frequency wander", 0.0
    ),
    ParamSpec(
        "oscillator_white_frequency_noise_ns_per_rts", float, "ns/sqrt(s)", "its phase random walk", 0.0
    ),
    ParamSpec("pps_jitter_sigma_us", float, "us", "timestamp jitter of the simulated PPS edges", 0.0),
    ParamSpec("oscillator_seed", int, "", "seed of the oscillator noise and the PPS jitter"),
    ParamSpec("pps_outages_s", list, "s", "PPS outages as (start, duration) pairs after the epoch", 0.0),
    ParamSpec("pps_doubled_every_s", int, "s", "an extra (doubled) edge every n-th second (0: none)", 0),
    ParamSpec("imu_power_on_before_start_s", float, "s", "MotionPak warm-up before the drive starts", 0.0),
    ParamSpec(
        "report_settle_s",
        float,
        "s",
        "the error table after the run leaves out the real-time outputs of this first span "
        "(initialization, alignment); shorter than the drive",
        0.0,
        3600.0,
    ),
    ParamSpec("epoch_gps_ns", int, "ns", "GPS time of the simulation start (set by insgps run)", 0),
    ParamSpec("start_monotonic_ns", int, "ns", "host CLOCK_MONOTONIC at the start (set by insgps run)", 0),
    ParamSpec("config_dir", str, "", "the run's config folder (set by insgps run; '': the shipped config)"),
)


@dataclass(frozen=True)
class SimulationSettings:
    nav_file: Path
    start_tow_s: float
    drive_minutes: float
    vehicle_start_offset_enu_m: tuple[float, float, float]
    vehicle_heading_deg: float
    realtime_factor: float
    oscillator: OscillatorSettings
    pps_faults: PpsFaults
    imu_power_on_before_start_s: float
    report_settle_s: float
    epoch_gps_ns: int
    start_monotonic_ns: int
    config_dir: Path | None

    def config_file(self, name: str) -> Path:
        """A file of the run's config folder, else the shipped one."""
        if self.config_dir is not None and (self.config_dir / name).is_file():
            return self.config_dir / name
        return config_path(name)

    def world(self) -> SimWorld:
        return SimWorld(self.epoch_gps_ns, self.start_monotonic_ns, self.realtime_factor, self.oscillator)


def build(p: Params) -> SimulationSettings:
    outages = p.numbers("pps_outages_s")
    if len(outages) % 2:
        raise p.error("pps_outages_s", f"value {outages!r} not allowed; (start, duration) pairs")
    oscillator = build_nav(
        p,
        lambda: OscillatorSettings(
            frequency_error_ppm=p.number("oscillator_frequency_error_ppm"),
            frequency_random_walk_ppb_per_rts=p.number("oscillator_frequency_random_walk_ppb_per_rts"),
            white_frequency_noise_ns_per_rts=p.number("oscillator_white_frequency_noise_ns_per_rts"),
            pps_jitter_sigma_ns=p.number("pps_jitter_sigma_us") * 1e3,
            seed=p.integer("oscillator_seed"),
        ),
    )
    faults = PpsFaults(tuple(zip(outages[::2], outages[1::2], strict=True)), p.integer("pps_doubled_every_s"))
    nav = Path(p.text("nav_file")) if p.text("nav_file") else DEFAULT_NAV
    e, n, u = p.numbers("vehicle_start_offset_enu_m")
    settle_s, drive_s = p.number("report_settle_s"), p.number("drive_minutes") * 60.0
    if settle_s >= drive_s:
        raise p.error(
            "report_settle_s",
            f"value {settle_s:g} not allowed; shorter than the drive (drive_minutes "
            f"{p.number('drive_minutes'):g} = {drive_s:g} s), else the error table has no output to compare",
        )
    return SimulationSettings(
        nav,
        p.number("start_tow_s"),
        p.number("drive_minutes"),
        (e, n, u),
        p.number("vehicle_heading_deg"),
        p.number("realtime_factor"),
        oscillator,
        faults,
        p.number("imu_power_on_before_start_s"),
        settle_s,
        p.integer("epoch_gps_ns"),
        p.integer("start_monotonic_ns"),
        Path(p.text("config_dir")) if p.text("config_dir") else None,
    )


def load_simulation(
    path: Path | None = None, overrides: Mapping[str, object] | None = None
) -> SimulationSettings:
    """The simulated world of ``path`` (default config/simulation.yaml)."""
    return build(load_node(path or config_path(FILE), NODE, SPECS, overrides))


def load_drive(sim: SimulationSettings) -> SimulatedDrive:
    """The run's drive: the base of receiver_sim.yaml, the lever arm of ekf.yaml (the filter's)."""
    from insgps_ros.params import ekf as ekf_params
    from insgps_ros.params.receiver_sim import load_sim_receiver_config

    rcfg = load_sim_receiver_config(sim.config_file("receiver_sim.yaml"))
    ekf = ekf_params.load_ekf_settings(sim.config_file("ekf.yaml"))
    lat, lon, h = rcfg.base_position_deg_deg_m
    return build_drive(
        sim.epoch_gps_ns,
        lat,
        lon,
        h,
        sim.vehicle_start_offset_enu_m,
        sim.vehicle_heading_deg,
        sim.drive_minutes,
        ekf.filter.lever_arm_b_m,
    )


def load_motionpak(sim: SimulationSettings) -> MotionPakSimulator:
    """The simulated MotionPak of imu_sim.yaml behind the channels and DAQ of imu_sampler.yaml,
    powered on ``imu_power_on_before_start_s`` before the drive."""
    from insgps_ros.params.imu_sampler import load_channels
    from insgps_ros.params.imu_sim import load_motionpak_model

    channels, daq = load_channels(sim.config_file("imu_sampler.yaml"))
    model = load_motionpak_model(sim.config_file("imu_sim.yaml"))
    power_on = sim.epoch_gps_ns - round(sim.imu_power_on_before_start_s * 1e9)
    return MotionPakSimulator(model, channels, daq, power_on_gps_ns=power_on)
