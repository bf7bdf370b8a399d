"""config/gnss.yaml -> the GPS core's settings (:mod:`insgps_ros.nav.gnss`).

Node ``gnss``: :class:`SolverConfig`, :class:`DdConfig`, :class:`SelectionPolicy`; node
``gnss_simulation``: :class:`SimulationConfig`. Every key is required (``default=None``): the
file is the one place the numbers live, and a missing key is refused with a ConfigError naming
the file and the key. Degrees in the file, radians in the core.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from insgps_ros.nav.gnss.double_difference import DdConfig
from insgps_ros.nav.gnss.ephemeris import SelectionPolicy
from insgps_ros.nav.gnss.propagation import KlobucharCoefficients, StandardAtmosphere
from insgps_ros.nav.gnss.simulate import ClockConfig, SimulationConfig
from insgps_ros.nav.gnss.solutions import SolverConfig
from insgps_ros.params.spec import ConfigError, ParamSpec, default_config, load_params

SOLVER_NODE = "gnss"
SIMULATION_NODE = "gnss_simulation"


def _f(name: str, description: str, minimum: float | None = None, maximum: float | None = None) -> ParamSpec:
    return ParamSpec(name, float, None, description, minimum, maximum)


SOLVER_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("signal", str, None, "GPS signal code (RINEX 3 without type letter)", choices=("1C",)),
    _f("elevation_mask_deg", "elevation mask (deg)", 0.0, 60.0),
    _f("pseudorange_sigma_floor_m", "DD: pseudorange sigma floor per receiver (m)", 0.0, 100.0),
    _f("pseudorange_sigma_elevation_m", "DD: pseudorange sigma / sin(el) term (m)", 0.0, 100.0),
    _f("spp_pseudorange_sigma_floor_m", "SPP: pseudorange sigma floor (m)", 0.0, 100.0),
    _f("spp_pseudorange_sigma_elevation_m", "SPP: pseudorange sigma / sin(el) term (m)", 0.0, 100.0),
    _f("range_rate_sigma_floor_mps", "Doppler range-rate sigma floor (m/s)", 0.0, 10.0),
    _f("range_rate_sigma_elevation_mps", "Doppler range-rate sigma / sin(el) term (m/s)", 0.0, 10.0),
    ParamSpec("max_iterations", int, None, "least-squares iterations", 1, 100),
    _f("convergence_m", "position update below which LS stops (m)", 1e-9, 10.0),
    _f("false_alarm_probability", "chi-square test false-alarm probability", 1e-12, 0.5),
    ParamSpec("max_exclusions", int, None, "satellites FDE may exclude per epoch", 0, 10),
    ParamSpec("apply_ionosphere", bool, None, "Klobuchar model in SPP"),
    ParamSpec("apply_troposphere", bool, None, "troposphere model in SPP"),
    ParamSpec("troposphere_mapping", str, None, "mapping function", choices=("niell", "cosecant")),
    ParamSpec("dd_apply_troposphere", bool, None, "model the DD tropospheric difference"),
    _f("pressure_sea_level_hpa", "sea-level pressure (hPa)", 800.0, 1100.0),
    _f("temperature_sea_level_degc", "sea-level temperature (degC)", -60.0, 60.0),
    _f("relative_humidity", "relative humidity (0..1)", 0.0, 1.0),
    _f("lapse_rate_k_per_m", "temperature lapse rate (K/m)", 0.0, 0.02),
    ParamSpec("klobuchar_default_alpha", list, None, "Klobuchar alpha0..3 (s, s/sc, ...)", length=4),
    ParamSpec("klobuchar_default_beta", list, None, "Klobuchar beta0..3 (s, s/sc, ...)", length=4),
    ParamSpec("use_unhealthy", bool, None, "use satellites flagged unhealthy"),
    _f("fit_margin_s", "accepted beyond half the fit interval (s)", 0.0, 14400.0),
    ParamSpec("realtime_ephemeris", bool, None, "only ephemerides already broadcast"),
    _f("reference_min_elevation_deg", "keep the DD reference above (deg)", 0.0, 90.0),
    _f("reference_switch_margin_deg", "switch reference when another is higher by (deg)", 0.0, 90.0),
    _f("max_pair_dt_s", "largest master/remote time-tag difference (s)", 0.0, 10.0),
)

SIMULATION_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("seed", int, None, "random seed", 0),
    _f("interval_s", "epoch interval (s)", 0.01, 60.0),
    _f("elevation_mask_deg", "tracking elevation mask (deg)", 0.0, 60.0),
    *(spec for who in ("remote", "master") for spec in (
        _f(f"{who}_clock_initial_bias_s", f"{who} clock bias at start (s)", -1.0, 1.0),
        _f(f"{who}_clock_initial_drift_sps", f"{who} clock drift at start (s/s)", -1e-4, 1e-4),
        _f(f"{who}_clock_bias_psd_s2ps", f"{who} white frequency noise PSD (s^2/s)", 0.0, 1e-10),
        _f(f"{who}_clock_drift_psd_s2ps3", f"{who} random-walk frequency PSD (s^2/s^3)", 0.0, 1e-10),
        ParamSpec(f"{who}_clock_ms_steering", bool, None, f"{who} clock stepped by 1 ms at 0.5 ms"),
    )),
    _f("master_tag_offset_s", "master time tags minus remote time tags (s)", -1.0, 1.0),
    _f("iono_scale", "true ionosphere / broadcast Klobuchar", 0.0, 10.0),
    _f("true_pressure_sea_level_hpa", "true sea-level pressure (hPa)", 800.0, 1100.0),
    _f("true_temperature_sea_level_degc", "true sea-level temperature (degC)", -60.0, 60.0),
    _f("true_relative_humidity", "true relative humidity (0..1)", 0.0, 1.0),
    _f("true_lapse_rate_k_per_m", "true lapse rate (K/m)", 0.0, 0.02),
    _f("code_sigma_floor_m", "code noise floor (m)", 0.0, 100.0),
    _f("code_sigma_elevation_m", "code noise / sin(el) term (m)", 0.0, 100.0),
    _f("phase_sigma_floor_m", "carrier noise floor (m)", 0.0, 1.0),
    _f("phase_sigma_elevation_m", "carrier noise / sin(el) term (m)", 0.0, 1.0),
    _f("doppler_sigma_floor_mps", "Doppler noise floor (m/s)", 0.0, 10.0),
    _f("doppler_sigma_elevation_mps", "Doppler noise / sin(el) term (m/s)", 0.0, 10.0),
    _f("code_multipath_sigma_m", "code multipath sigma at zenith (m)", 0.0, 100.0),
    _f("phase_multipath_sigma_m", "carrier multipath sigma at zenith (m)", 0.0, 1.0),
    _f("multipath_correlation_s", "multipath correlation time (s)", 0.1, 1e5),
    _f("cn0_zenith_dbhz", "C/N0 at the zenith (dB-Hz)", 0.0, 70.0),
    _f("cn0_horizon_dbhz", "C/N0 at the horizon (dB-Hz)", 0.0, 70.0),
    ParamSpec("building_mask_deg", list, None, "(az from, az to, min el) triples (deg)"),
    ParamSpec("remote_outages_s", list, None, "(start, end) pairs from the first epoch (s)"),
)


@dataclass(frozen=True)
class GnssSettings:
    solver: SolverConfig
    dd: DdConfig
    ephemeris: SelectionPolicy


def _load(path: Path | None, node: str, specs: tuple[ParamSpec, ...],
          overrides: dict[str, Any] | None) -> tuple[Path, dict[str, Any]]:
    path = path or default_config("gnss.yaml")
    params = load_params(path, node, specs, overrides)
    return path, params


def load_gnss_settings(path: Path | None = None, overrides: dict[str, Any] | None = None) -> GnssSettings:
    """Solver, double-difference and ephemeris-selection settings (node ``gnss``)."""
    _, p = _load(path, SOLVER_NODE, SOLVER_SPECS, overrides)
    atmosphere = StandardAtmosphere(p["pressure_sea_level_hpa"], p["temperature_sea_level_degc"],
                                    p["relative_humidity"], p["lapse_rate_k_per_m"])
    solver = SolverConfig(
        elevation_mask_rad=math.radians(p["elevation_mask_deg"]),
        pseudorange_sigma_floor_m=p["spp_pseudorange_sigma_floor_m"],
        pseudorange_sigma_elevation_m=p["spp_pseudorange_sigma_elevation_m"],
        range_rate_sigma_floor_mps=p["range_rate_sigma_floor_mps"],
        range_rate_sigma_elevation_mps=p["range_rate_sigma_elevation_mps"],
        max_iterations=p["max_iterations"], convergence_m=p["convergence_m"],
        false_alarm_probability=p["false_alarm_probability"], max_exclusions=p["max_exclusions"],
        apply_ionosphere=p["apply_ionosphere"], apply_troposphere=p["apply_troposphere"],
        atmosphere=atmosphere, tropo_mapping=p["troposphere_mapping"],
        klobuchar_default=KlobucharCoefficients.from_sequence(
            [*p["klobuchar_default_alpha"], *p["klobuchar_default_beta"]]),
        signal=p["signal"])
    dd = DdConfig(
        elevation_mask_rad=solver.elevation_mask_rad,
        pseudorange_sigma_floor_m=p["pseudorange_sigma_floor_m"],
        pseudorange_sigma_elevation_m=p["pseudorange_sigma_elevation_m"],
        range_rate_sigma_floor_mps=solver.range_rate_sigma_floor_mps,
        range_rate_sigma_elevation_mps=solver.range_rate_sigma_elevation_mps,
        reference_min_elevation_rad=math.radians(p["reference_min_elevation_deg"]),
        reference_switch_margin_rad=math.radians(p["reference_switch_margin_deg"]),
        max_pair_dt_s=p["max_pair_dt_s"], apply_troposphere=p["dd_apply_troposphere"],
        atmosphere=atmosphere, signal=p["signal"])
    policy = SelectionPolicy(use_unhealthy=p["use_unhealthy"], fit_margin_s=p["fit_margin_s"],
                             realtime=p["realtime_ephemeris"])
    return GnssSettings(solver, dd, policy)


def load_simulation_config(path: Path | None = None,
                           overrides: dict[str, Any] | None = None) -> SimulationConfig:
    """Simulator magnitudes (node ``gnss_simulation``)."""
    path, p = _load(path, SIMULATION_NODE, SIMULATION_SPECS, overrides)

    def clock(who: str) -> ClockConfig:
        return ClockConfig(p[f"{who}_clock_initial_bias_s"], p[f"{who}_clock_initial_drift_sps"],
                           p[f"{who}_clock_bias_psd_s2ps"], p[f"{who}_clock_drift_psd_s2ps3"],
                           p[f"{who}_clock_ms_steering"])

    mask = p["building_mask_deg"]
    if len(mask) % 3:
        raise ConfigError(f"{path}: {SIMULATION_NODE}: key 'building_mask_deg': value {mask!r} not allowed; "
                          "expected (azimuth from, azimuth to, minimum elevation) triples")
    outages = p["remote_outages_s"]
    if len(outages) % 2 or any(b <= a for a, b in zip(outages[::2], outages[1::2], strict=True)):
        raise ConfigError(f"{path}: {SIMULATION_NODE}: key 'remote_outages_s': value {outages!r} not "
                          "allowed; expected (start, end) pairs with end > start")
    return SimulationConfig(
        seed=p["seed"], interval_s=p["interval_s"],
        elevation_mask_rad=math.radians(p["elevation_mask_deg"]),
        remote_clock=clock("remote"), master_clock=clock("master"),
        master_tag_offset_s=p["master_tag_offset_s"], iono_scale=p["iono_scale"],
        true_atmosphere=StandardAtmosphere(p["true_pressure_sea_level_hpa"],
                                           p["true_temperature_sea_level_degc"],
                                           p["true_relative_humidity"], p["true_lapse_rate_k_per_m"]),
        code_sigma_floor_m=p["code_sigma_floor_m"], code_sigma_elevation_m=p["code_sigma_elevation_m"],
        phase_sigma_floor_m=p["phase_sigma_floor_m"], phase_sigma_elevation_m=p["phase_sigma_elevation_m"],
        doppler_sigma_floor_mps=p["doppler_sigma_floor_mps"],
        doppler_sigma_elevation_mps=p["doppler_sigma_elevation_mps"],
        code_multipath_sigma_m=p["code_multipath_sigma_m"],
        phase_multipath_sigma_m=p["phase_multipath_sigma_m"],
        multipath_correlation_s=p["multipath_correlation_s"],
        cn0_zenith_dbhz=p["cn0_zenith_dbhz"], cn0_horizon_dbhz=p["cn0_horizon_dbhz"],
        building_mask=tuple((math.radians(mask[i]) % (2 * math.pi), math.radians(mask[i + 1]) % (2 * math.pi),
                             math.radians(mask[i + 2])) for i in range(0, len(mask), 3)),
        remote_outages_s=tuple((outages[i], outages[i + 1]) for i in range(0, len(outages), 2)))
