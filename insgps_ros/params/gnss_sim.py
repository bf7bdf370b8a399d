"""Offline tool ``gnss_sim`` (config/gnss_sim.yaml): magnitudes of the GPS observable simulator.

Builds :class:`insgps_ros.nav.gnss.simulate.SimulationConfig`, and the receivers' injected faults
(:class:`insgps_ros.nav.gnss.faults.RankedFaults`, read by the simulated receivers of ``insgps run
--simulate``). Degrees in the file, radians in the core.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from pathlib import Path

from insgps_ros.nav.gnss.faults import RankedFaults
from insgps_ros.nav.gnss.propagation import StandardAtmosphere
from insgps_ros.nav.gnss.simulate import ClockConfig, SimulationConfig
from insgps_ros.params.files import config_path
from insgps_ros.params.spec import Params, ParamSpec, load_node

NODE = "gnss_sim"
FILE = "gnss_sim.yaml"


def _f(
    name: str, unit: str, description: str, minimum: float | None = None, maximum: float | None = None
) -> ParamSpec:
    return ParamSpec(name, float, unit, description, minimum, maximum)


SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("seed", int, "", "random seed", 0),
    _f("interval_s", "s", "epoch interval", 0.01, 60.0),
    _f("elevation_mask_deg", "deg", "tracking elevation mask", 0.0, 60.0),
    *(
        spec
        for who in ("remote", "master")
        for spec in (
            _f(f"{who}_clock_initial_bias_s", "s", f"{who} clock bias at start", -1.0, 1.0),
            _f(f"{who}_clock_initial_drift_sps", "s/s", f"{who} clock drift at start", -1e-4, 1e-4),
            _f(f"{who}_clock_bias_psd_s2ps", "s^2/s", f"{who} white frequency noise PSD", 0.0, 1e-10),
            _f(f"{who}_clock_drift_psd_s2ps3", "s^2/s^3", f"{who} random-walk frequency PSD", 0.0, 1e-10),
            ParamSpec(f"{who}_clock_ms_steering", bool, "", f"{who} clock stepped by 1 ms at 0.5 ms"),
        )
    ),
    _f("master_tag_offset_s", "s", "master time tags minus remote time tags", -1.0, 1.0),
    _f("iono_scale", "", "true ionosphere / broadcast Klobuchar", 0.0, 10.0),
    _f("true_pressure_sea_level_hpa", "hPa", "true sea-level pressure", 800.0, 1100.0),
    _f("true_temperature_sea_level_degc", "degC", "true sea-level temperature", -60.0, 60.0),
    _f("true_relative_humidity", "", "true relative humidity (0..1)", 0.0, 1.0),
    _f("true_lapse_rate_k_per_m", "K/m", "true lapse rate", 0.0, 0.02),
    _f("code_sigma_floor_m", "m", "code noise floor", 0.0, 100.0),
    _f("code_sigma_elevation_m", "m", "code noise / sin(el) term", 0.0, 100.0),
    _f("phase_sigma_floor_m", "m", "carrier noise floor", 0.0, 1.0),
    _f("phase_sigma_elevation_m", "m", "carrier noise / sin(el) term", 0.0, 1.0),
    _f("doppler_sigma_floor_mps", "m/s", "Doppler noise floor", 0.0, 10.0),
    _f("doppler_sigma_elevation_mps", "m/s", "Doppler noise / sin(el) term", 0.0, 10.0),
    _f("code_multipath_sigma_m", "m", "code multipath sigma at zenith", 0.0, 100.0),
    _f("phase_multipath_sigma_m", "m", "carrier multipath sigma at zenith", 0.0, 1.0),
    _f("multipath_correlation_s", "s", "multipath correlation time", 0.1, 1e5),
    _f("cn0_zenith_dbhz", "dB-Hz", "C/N0 at the zenith", 0.0, 70.0),
    _f("cn0_horizon_dbhz", "dB-Hz", "C/N0 at the horizon", 0.0, 70.0),
    ParamSpec("building_mask_deg", list, "deg", "(azimuth from, azimuth to, minimum elevation) triples"),
    ParamSpec("remote_outages_s", list, "s", "(start, end) pairs from the first epoch", 0.0),
    # injected faults (insgps run --simulate; nav/gnss/faults.py), seconds from the first epoch,
    # satellites by rank at that time (1 = the strongest the remote receives: the DD reference)
    ParamSpec("master_outages_s", list, "s", "base stream lost: (start, end) pairs", 0.0),
    ParamSpec("satellite_limit_s_s_n", list, "s, s, count",
              "remote tracks only its n strongest: (start, end, n) triples", 0.0),
    ParamSpec("pseudorange_blunders_s_rank_m", list, "s, rank, m",
              "a remote pseudorange blunder: (time, rank, metres) triples"),
    ParamSpec("satellite_sets_s_rank", list, "s, rank",
              "a satellite gone from both receivers from then on: (time, rank) pairs", 0.0),
    ParamSpec("bad_clocks_s_rank_m", list, "s, rank, m",
              "broadcast clock off by metres, flagged healthy, in every ephemeris relayed: "
              "(time the rank is taken, rank, metres) triples"),
    _f("nlos_probability_zenith", "", "remote: time share reflected only, at the zenith", 0.0, 0.99),
    _f("nlos_probability_horizon", "", "remote: the same at the horizon (linear in cos el)", 0.0, 0.99),
    _f("nlos_mean_duration_s", "s", "mean duration of a reflection episode", 0.01, 1e5),
    ParamSpec("nlos_delay_m", list, "m", "extra path of a reflection: (min, max), uniform",
              0.0, 1e4, length=2),
    ParamSpec("nlos_cn0_loss_dbhz", list, "dB-Hz", "C/N0 loss of a reflection: (min, max), uniform",
              0.0, 40.0, length=2),
)


def build(p: Params) -> SimulationConfig:
    def clock(who: str) -> ClockConfig:
        return ClockConfig(
            p.number(f"{who}_clock_initial_bias_s"),
            p.number(f"{who}_clock_initial_drift_sps"),
            p.number(f"{who}_clock_bias_psd_s2ps"),
            p.number(f"{who}_clock_drift_psd_s2ps3"),
            p.flag(f"{who}_clock_ms_steering"),
        )

    mask = p.numbers("building_mask_deg")
    if len(mask) % 3:
        raise p.error(
            "building_mask_deg",
            f"value {mask!r} not allowed; expected (azimuth from, azimuth to, minimum elevation) triples",
        )
    outages = p.numbers("remote_outages_s")
    if len(outages) % 2 or any(b <= a for a, b in zip(outages[::2], outages[1::2], strict=True)):
        raise p.error(
            "remote_outages_s", f"value {outages!r} not allowed; expected (start, end) pairs with end > start"
        )
    return SimulationConfig(
        seed=p.integer("seed"),
        interval_s=p.number("interval_s"),
        elevation_mask_rad=math.radians(p.number("elevation_mask_deg")),
        remote_clock=clock("remote"),
        master_clock=clock("master"),
        master_tag_offset_s=p.number("master_tag_offset_s"),
        iono_scale=p.number("iono_scale"),
        true_atmosphere=StandardAtmosphere(
            p.number("true_pressure_sea_level_hpa"),
            p.number("true_temperature_sea_level_degc"),
            p.number("true_relative_humidity"),
            p.number("true_lapse_rate_k_per_m"),
        ),
        code_sigma_floor_m=p.number("code_sigma_floor_m"),
        code_sigma_elevation_m=p.number("code_sigma_elevation_m"),
        phase_sigma_floor_m=p.number("phase_sigma_floor_m"),
        phase_sigma_elevation_m=p.number("phase_sigma_elevation_m"),
        doppler_sigma_floor_mps=p.number("doppler_sigma_floor_mps"),
        doppler_sigma_elevation_mps=p.number("doppler_sigma_elevation_mps"),
        code_multipath_sigma_m=p.number("code_multipath_sigma_m"),
        phase_multipath_sigma_m=p.number("phase_multipath_sigma_m"),
        multipath_correlation_s=p.number("multipath_correlation_s"),
        cn0_zenith_dbhz=p.number("cn0_zenith_dbhz"),
        cn0_horizon_dbhz=p.number("cn0_horizon_dbhz"),
        building_mask=tuple(
            (
                math.radians(mask[i]) % (2 * math.pi),
                math.radians(mask[i + 1]) % (2 * math.pi),
                math.radians(mask[i + 2]),
            )
            for i in range(0, len(mask), 3)
        ),
        remote_outages_s=tuple((outages[i], outages[i + 1]) for i in range(0, len(outages), 2)),
        nlos_probability_zenith=p.number("nlos_probability_zenith"),
        nlos_probability_horizon=p.number("nlos_probability_horizon"),
        nlos_mean_duration_s=p.number("nlos_mean_duration_s"),
        nlos_delay_m=_ordered(p, "nlos_delay_m"),
        nlos_cn0_loss_dbhz=_ordered(p, "nlos_cn0_loss_dbhz"),
    )


def _groups(p: Params, key: str, size: int, what: str) -> list[tuple[float, ...]]:
    values = p.numbers(key)
    if len(values) % size:
        raise p.error(key, f"value {values!r} not allowed; expected {what}")
    return [tuple(values[i:i + size]) for i in range(0, len(values), size)]


def build_faults(p: Params) -> RankedFaults:
    outages = _groups(p, "master_outages_s", 2, "(start, end) pairs with end > start")
    limits = _groups(p, "satellite_limit_s_s_n", 3, "(start, end, n) triples, end > start, whole n >= 1")
    blunders = _groups(p, "pseudorange_blunders_s_rank_m", 3, "(time >= 0, whole rank >= 1, metres) triples")
    sets = _groups(p, "satellite_sets_s_rank", 2, "(time, whole rank >= 1) pairs")
    clocks = _groups(p, "bad_clocks_s_rank_m", 3, "(time >= 0, whole rank >= 1, metres) triples")
    def whole(x: float) -> bool:
        return x >= 1 and x == int(x)

    checks: tuple[tuple[str, list[tuple[float, ...]], Callable[[tuple[float, ...]], bool], str], ...] = (
        ("master_outages_s", outages, lambda g: g[1] > g[0], "(start, end) pairs with end > start"),
        ("satellite_limit_s_s_n", limits, lambda g: g[1] > g[0] and whole(g[2]),
         "(start, end, n) triples, end > start, whole n >= 1"),
        ("pseudorange_blunders_s_rank_m", blunders, lambda g: g[0] >= 0 and whole(g[1]),
         "(time >= 0, whole rank >= 1, metres) triples"),
        ("satellite_sets_s_rank", sets, lambda g: whole(g[1]), "(time, whole rank >= 1) pairs"),
        ("bad_clocks_s_rank_m", clocks, lambda g: g[0] >= 0 and whole(g[1]),
         "(time >= 0, whole rank >= 1, metres) triples"),
    )
    for key, groups, ok, what in checks:
        if not all(ok(g) for g in groups):
            raise p.error(key, f"value {p.numbers(key)!r} not allowed; expected {what}")
    return RankedFaults(
        master_outages_s=tuple((a, b) for a, b in outages),
        satellite_limit=tuple((a, b, int(n)) for a, b, n in limits),
        pseudorange_blunders=tuple((t, int(r), m) for t, r, m in blunders),
        satellite_sets=tuple((t, int(r)) for t, r in sets),
        bad_clocks=tuple((t, int(r), m) for t, r, m in clocks),
    )


def load_receiver_faults(path: Path | None = None, overrides: Mapping[str, object] | None = None
                         ) -> RankedFaults:
    """The simulated receivers' injected faults of ``path`` (default config/gnss_sim.yaml)."""
    return build_faults(load_node(path or config_path(FILE), NODE, SPECS, overrides))


def _ordered(p: Params, key: str) -> tuple[float, float]:
    low, high = p.numbers(key)
    if high < low:
        raise p.error(key, f"value {[low, high]!r} not allowed; expected (min, max) with max >= min")
    return low, high


def load_simulation_config(
    path: Path | None = None, overrides: Mapping[str, object] | None = None
) -> SimulationConfig:
    """Simulator magnitudes of ``path`` (default config/gnss_sim.yaml)."""
    return build(load_node(path or config_path(FILE), NODE, SPECS, overrides))
