"""Offline tool ``gnss`` (config/gnss.yaml): the GPS core's solver, DD and ephemeris settings.

Builds :class:`SolverConfig`, :class:`DdConfig` and :class:`SelectionPolicy` of
:mod:`insgps_ros.nav.gnss`. Degrees in the file, radians in the core.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from insgps_ros.nav.gnss.double_difference import DdConfig
from insgps_ros.nav.gnss.ephemeris import SelectionPolicy
from insgps_ros.nav.gnss.kinematic import KinematicConfig
from insgps_ros.nav.gnss.propagation import KlobucharCoefficients, StandardAtmosphere
from insgps_ros.nav.gnss.smoothing import HatchConfig
from insgps_ros.nav.gnss.solutions import SolverConfig
from insgps_ros.nav.gnss.tdcp import TdcpConfig
from insgps_ros.nav.gnss.types import GnssSystem, SystemSignal
from insgps_ros.params.files import config_path
from insgps_ros.params.spec import Params, ParamSpec, load_node

NODE = "gnss"
FILE = "gnss.yaml"
# receiver types with their own C/N0 weighting (cn0_*_<type> keys); "auto" picks one per file
RECEIVER_TYPES = ("generic", "ublox", "septentrio")


def _f(
    name: str, unit: str, description: str, minimum: float | None = None, maximum: float | None = None
) -> ParamSpec:
    return ParamSpec(name, float, unit, description, minimum, maximum)


SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("systems", str, "", "constellations the solvers use: letters G, E, C, R, comma-separated"),
    ParamSpec("signal", str, "", "GPS signal code (RINEX 3 without type letter)", choices=("1C",)),
    # Galileo, BeiDou, GLONASS: a signal or a preference list ("6I,2I"), checked in _constellations;
    # signal_* for SPP, dd_signal_* for the double differences (GPS: ``signal`` for both)
    ParamSpec("signal_galileo", str, "", "SPP: Galileo signal code(s), most preferred first"),
    ParamSpec("signal_beidou", str, "", "SPP: BeiDou signal code(s), most preferred first"),
    ParamSpec("signal_glonass", str, "", "SPP: GLONASS signal code(s) (FDMA), most preferred first"),
    ParamSpec("dd_signal_galileo", str, "", "DD: Galileo signal code(s), most preferred first"),
    ParamSpec("dd_signal_beidou", str, "", "DD: BeiDou signal code(s), most preferred first"),
    ParamSpec("dd_signal_glonass", str, "", "DD: GLONASS signal code(s) (FDMA), most preferred first"),
    _f("elevation_mask_deg", "deg", "elevation mask", 0.0, 60.0),
    _f("pseudorange_sigma_floor_m", "m", "DD: pseudorange sigma floor per receiver", 0.0, 100.0),
    _f("pseudorange_sigma_elevation_m", "m", "DD: pseudorange sigma / sin(el) term", 0.0, 100.0),
    _f("spp_pseudorange_sigma_floor_m", "m", "SPP: pseudorange sigma floor", 0.0, 100.0),
    _f("spp_pseudorange_sigma_elevation_m", "m", "SPP: pseudorange sigma / sin(el) term", 0.0, 100.0),
    _f("spp_broadcast_sigma_m", "m", "SPP: GPS broadcast orbit + clock error sigma", 0.0, 100.0),
    _f("spp_broadcast_sigma_galileo_m", "m", "SPP: Galileo broadcast orbit + clock error sigma", 0.0, 100.0),
    _f("spp_broadcast_sigma_beidou_m", "m", "SPP: BeiDou broadcast orbit + clock error sigma", 0.0, 100.0),
    _f("spp_broadcast_sigma_glonass_m", "m", "SPP: GLONASS broadcast orbit + clock error sigma", 0.0, 100.0),
    _f("spp_ura_scale", "", "SPP: broadcast sigma at least this times the URA", 0.0, 10.0),
    _f("spp_ionosphere_residual_fraction", "", "SPP: ionosphere model error / modelled delay", 0.0, 2.0),
    _f("spp_ionosphere_vertical_sigma_without_broadcast_m", "m",
       "SPP: vertical ionosphere sigma without broadcast coefficients", 0.0, 100.0),
    _f("spp_troposphere_residual_fraction", "", "SPP: troposphere model error / modelled delay", 0.0, 2.0),
    _f("spp_ionosphere_correlation_km", "km", "SPP: correlation length of the ionosphere error", 0.0, 1e5),
    _f("range_rate_sigma_floor_mps", "m/s", "Doppler range-rate sigma floor", 0.0, 10.0),
    _f("range_rate_sigma_elevation_mps", "m/s", "Doppler range-rate sigma / sin(el) term", 0.0, 10.0),
    ParamSpec("max_iterations", int, "", "least-squares iterations", 1, 100),
    _f("convergence_m", "m", "position update below which least squares stops", 1e-9, 10.0),
    _f("false_alarm_probability", "", "chi-square test false-alarm probability", 1e-12, 0.5),
    ParamSpec("max_exclusions", int, "", "satellites FDE may exclude per epoch", 0, 10),
    ParamSpec("apply_ionosphere", bool, "", "Klobuchar model in SPP"),
    ParamSpec("apply_troposphere", bool, "", "troposphere model in SPP"),
    ParamSpec("troposphere_mapping", str, "", "mapping function", choices=("niell", "cosecant")),
    ParamSpec("dd_apply_troposphere", bool, "", "model the DD tropospheric difference"),
    ParamSpec("dd_cn0_weighting", bool, "", "C/N0 weighting (receiver profiles) in the double differences"),
    _f("pressure_sea_level_hpa", "hPa", "sea-level pressure", 800.0, 1100.0),
    _f("temperature_sea_level_degc", "degC", "sea-level temperature", -60.0, 60.0),
    _f("relative_humidity", "", "relative humidity (0..1)", 0.0, 1.0),
    _f("lapse_rate_k_per_m", "K/m", "temperature lapse rate", 0.0, 0.02),
    ParamSpec("klobuchar_default_alpha", list, "s, s/sc, s/sc^2, s/sc^3", "Klobuchar alpha0..3", length=4),
    ParamSpec("klobuchar_default_beta", list, "s, s/sc, s/sc^2, s/sc^3", "Klobuchar beta0..3", length=4),
    ParamSpec("use_unhealthy", bool, "", "use satellites flagged unhealthy"),
    _f("fit_margin_s", "s", "accepted beyond half the fit interval", 0.0, 14400.0),
    ParamSpec("realtime_ephemeris", bool, "", "only ephemerides already broadcast"),
    _f("reference_min_elevation_deg", "deg", "keep the DD reference above", 0.0, 90.0),
    _f("reference_switch_margin_deg", "deg", "switch reference when another is higher by", 0.0, 90.0),
    _f("max_pair_dt_s", "s", "largest master/remote time-tag difference", 0.0, 10.0),
    ParamSpec("receiver_type", str, "", "C/N0 weighting profile of the remote receiver (auto: from the file)",
              choices=("auto", *RECEIVER_TYPES)),
    *(spec for kind in RECEIVER_TYPES for spec in (
        _f(f"cn0_sigma_m_{kind}", "m", f"{kind}: pseudorange sigma at the reference C/N0 (0: no C/N0 term)",
           0.0, 100.0),
        _f(f"cn0_reference_dbhz_{kind}", "dB-Hz", f"{kind}: reference C/N0 of the C/N0 term", 10.0, 70.0))),
    ParamSpec("robust_estimator", str, "", "SPP and DGPS outlier handling", choices=("fde", "m_estimator")),
    _f("robust_tukey_c", "", "Tukey biweight constant (normalised residual)", 1.0, 20.0),
    ParamSpec("robust_subsets", int, "", "MSAC start: most subsets tried per epoch", 1, 100000),
    _f("robust_negative_truncation", "", "MSAC: negative residuals truncated at this x c", 1.0, 1e6),
    ParamSpec("robust_max_iterations", int, "", "Tukey IRLS iterations", 1, 1000),
    ParamSpec("carrier_smoothing", bool, "", "Hatch carrier smoothing of the pseudoranges (insgps gnss)"),
    _f("hatch_window_s", "s", "Hatch filter time constant", 1.0, 3600.0),
    _f("hatch_max_gap_s", "s", "reset the Hatch filter after a gap longer than this", 0.0, 3600.0),
    _f("hatch_max_divergence_m", "m", "reset when code and carrier prediction differ by more", 0.1, 1e4),
    ParamSpec("tdcp_velocity", bool, "", "DGPS and SPP velocity from the time-differenced carrier"),
    _f("phase_sigma_floor_m", "m", "carrier phase sigma floor per receiver", 0.0, 1.0),
    _f("phase_sigma_elevation_m", "m", "carrier phase sigma / sin(el) term", 0.0, 1.0),
    _f("carrier_max_gap_s", "s", "a carrier unseen this long is a new lock (TDCP)", 0.0, 3600.0),
    _f("kinematic_accel_psd_horizontal_m2ps3", "m^2/s^3", "GNSS-only filter: horizontal acceleration PSD",
       1e-9, 1e4),
    _f("kinematic_accel_psd_vertical_m2ps3", "m^2/s^3", "GNSS-only filter: vertical acceleration PSD",
       1e-9, 1e4),
    _f("kinematic_clock_bias_psd_m2ps", "m^2/s", "GNSS-only filter: receiver clock bias PSD", 0.0, 1e6),
    _f("kinematic_clock_drift_psd_m2ps3", "m^2/s^3", "GNSS-only filter: receiver clock drift PSD", 0.0, 1e6),
    _f("kinematic_initial_velocity_sigma_mps", "m/s", "GNSS-only filter: velocity sigma without Doppler",
       0.0, 1e4),
    _f("kinematic_max_gap_s", "s", "GNSS-only filter: restart after a gap longer than this", 0.0, 1e5),
)


@dataclass(frozen=True)
class GnssSettings:
    solver: SolverConfig
    dd: DdConfig
    ephemeris: SelectionPolicy
    receiver_type: str = "generic"           # configured; "auto": for_receiver() picks per file
    cn0_profiles: Mapping[str, tuple[float, float]] = field(default_factory=dict)  # (sigma m, C0 dB-Hz)
    profile: str = "generic"                 # the C/N0 profile in force in ``solver``
    hatch: HatchConfig | None = None         # carrier smoothing, None: off
    tdcp: TdcpConfig | None = None           # TDCP velocity in DGPS, None: off
    kinematic: KinematicConfig | None = None  # GNSS-only filter of insgps process (no --imu)
    dd_cn0_weighting: bool = False           # the C/N0 profiles also weight the double differences

    def for_receiver(self, kind: str, master_kind: str | None = None) -> GnssSettings:
        """These settings with the C/N0 weighting of receiver type ``kind`` for the remote (SPP and
        its side of the double differences) and ``master_kind`` for the master (default: the
        remote's type), the configured type for both unless that is "auto"."""
        chosen = kind if self.receiver_type == "auto" else self.receiver_type
        master = (master_kind or kind) if self.receiver_type == "auto" else self.receiver_type
        sigma, reference = self.cn0_profiles[chosen]
        m_sigma, m_reference = self.cn0_profiles[master]
        solver = dataclasses.replace(self.solver, cn0_sigma_m=sigma, cn0_reference_dbhz=reference)
        if not self.dd_cn0_weighting:
            sigma_dd = m_sigma_dd = 0.0
        else:
            sigma_dd, m_sigma_dd = sigma, m_sigma
        dd = dataclasses.replace(self.dd, cn0_sigma_remote_m=sigma_dd, cn0_reference_remote_dbhz=reference,
                                 cn0_sigma_master_m=m_sigma_dd, cn0_reference_master_dbhz=m_reference)
        return dataclasses.replace(self, solver=solver, dd=dd, profile=chosen)


_SYSTEM_LETTERS = {"G": GnssSystem.GPS, "E": GnssSystem.GALILEO, "C": GnssSystem.BEIDOU,
                   "R": GnssSystem.GLONASS}


def _constellations(p: Params, prefix: str = "") -> tuple[SystemSignal, ...]:
    """The systems of ``systems`` with their signals: keys ``signal_*`` (SPP, prefix "") or
    ``dd_signal_*`` (double differences, prefix "dd_"); GPS ``signal`` for both."""
    letters = [x.strip() for x in p.text("systems").split(",") if x.strip()]
    bad = [x for x in letters if x not in _SYSTEM_LETTERS]
    if bad or not letters or len(set(letters)) != len(letters):
        raise p.error("systems", f"value {p.text('systems')!r} not allowed; expected distinct letters of "
                      "G (GPS), E (Galileo), C (BeiDou), R (GLONASS), comma-separated")
    signal = {x: _signal_preferences(p, key if x == "G" else prefix + key) for x, key in _SIGNAL_KEYS.items()}
    sigma = {"G": p.number("spp_broadcast_sigma_m"), "E": p.number("spp_broadcast_sigma_galileo_m"),
             "C": p.number("spp_broadcast_sigma_beidou_m"), "R": p.number("spp_broadcast_sigma_glonass_m")}
    return tuple(SystemSignal(_SYSTEM_LETTERS[x], signal[x][0], sigma[x], signal[x][1:]) for x in letters)


_SIGNAL_KEYS = {"G": "signal", "E": "signal_galileo", "C": "signal_beidou", "R": "signal_glonass"}
# the signals whose ephemeris clock reference and group delay (ephemeris.for_signal) the solvers know
_SIGNAL_CHOICES = {"signal": ("1C",), "signal_galileo": ("1C", "1X", "1B"),
                   "signal_beidou": ("2I", "2X", "6I"), "signal_glonass": ("1C", "1P")}
_SIGNAL_CHOICES.update({"dd_" + k: v for k, v in _SIGNAL_CHOICES.items() if k != "signal"})


def _signal_preferences(p: Params, key: str) -> tuple[str, ...]:
    """A signal key's codes, most preferred first ("6I,2I"); each one of ``_SIGNAL_CHOICES``."""
    codes = [c.strip() for c in p.text(key).split(",")]
    allowed = _SIGNAL_CHOICES[key]
    if not codes or any(c not in allowed for c in codes) or len(set(codes)) != len(codes):
        raise p.error(key, f"value {p.text(key)!r} not allowed; expected distinct codes of "
                      f"{', '.join(allowed)}, comma-separated, most preferred first")
    return tuple(codes)


def build(p: Params) -> GnssSettings:
    constellations = _constellations(p)
    atmosphere = StandardAtmosphere(
        p.number("pressure_sea_level_hpa"),
        p.number("temperature_sea_level_degc"),
        p.number("relative_humidity"),
        p.number("lapse_rate_k_per_m"),
    )
    solver = SolverConfig(
        elevation_mask_rad=math.radians(p.number("elevation_mask_deg")),
        pseudorange_sigma_floor_m=p.number("spp_pseudorange_sigma_floor_m"),
        pseudorange_sigma_elevation_m=p.number("spp_pseudorange_sigma_elevation_m"),
        range_rate_sigma_floor_mps=p.number("range_rate_sigma_floor_mps"),
        range_rate_sigma_elevation_mps=p.number("range_rate_sigma_elevation_mps"),
        max_iterations=p.integer("max_iterations"),
        convergence_m=p.number("convergence_m"),
        false_alarm_probability=p.number("false_alarm_probability"),
        max_exclusions=p.integer("max_exclusions"),
        apply_ionosphere=p.flag("apply_ionosphere"),
        apply_troposphere=p.flag("apply_troposphere"),
        atmosphere=atmosphere,
        tropo_mapping=p.text("troposphere_mapping"),
        klobuchar_default=KlobucharCoefficients.from_sequence(
            [*p.numbers("klobuchar_default_alpha"), *p.numbers("klobuchar_default_beta")]
        ),
        signal=p.text("signal"),
        broadcast_sigma_m=p.number("spp_broadcast_sigma_m"),
        ura_scale=p.number("spp_ura_scale"),
        ionosphere_residual_fraction=p.number("spp_ionosphere_residual_fraction"),
        ionosphere_vertical_sigma_without_broadcast_m=p.number("spp_ionosphere_vertical_sigma_without_broadcast_m"),
        troposphere_residual_fraction=p.number("spp_troposphere_residual_fraction"),
        ionosphere_correlation_m=1e3 * p.number("spp_ionosphere_correlation_km"),
        constellations=constellations,
        robust=p.text("robust_estimator"),
        robust_tukey_c=p.number("robust_tukey_c"),
        robust_subsets=p.integer("robust_subsets"),
        robust_negative_truncation=p.number("robust_negative_truncation"),
        robust_max_iterations=p.integer("robust_max_iterations"),
    )
    dd = DdConfig(
        elevation_mask_rad=solver.elevation_mask_rad,
        pseudorange_sigma_floor_m=p.number("pseudorange_sigma_floor_m"),
        pseudorange_sigma_elevation_m=p.number("pseudorange_sigma_elevation_m"),
        range_rate_sigma_floor_mps=solver.range_rate_sigma_floor_mps,
        range_rate_sigma_elevation_mps=solver.range_rate_sigma_elevation_mps,
        reference_min_elevation_rad=math.radians(p.number("reference_min_elevation_deg")),
        reference_switch_margin_rad=math.radians(p.number("reference_switch_margin_deg")),
        max_pair_dt_s=p.number("max_pair_dt_s"),
        apply_troposphere=p.flag("dd_apply_troposphere"),
        atmosphere=atmosphere,
        signal=p.text("signal"),
        constellations=_constellations(p, "dd_"),
    )
    policy = SelectionPolicy(
        use_unhealthy=p.flag("use_unhealthy"),
        fit_margin_s=p.number("fit_margin_s"),
        realtime=p.flag("realtime_ephemeris"),
    )
    profiles = {k: (p.number(f"cn0_sigma_m_{k}"), p.number(f"cn0_reference_dbhz_{k}"))
                for k in RECEIVER_TYPES}
    hatch = (HatchConfig(p.number("hatch_window_s"), p.number("hatch_max_gap_s"),
                         p.number("hatch_max_divergence_m")) if p.flag("carrier_smoothing") else None)
    tdcp = (TdcpConfig(p.number("phase_sigma_floor_m"), p.number("phase_sigma_elevation_m"),
                       p.number("carrier_max_gap_s"), solver.false_alarm_probability, solver.max_exclusions)
            if p.flag("tdcp_velocity") else None)
    kinematic = KinematicConfig(
        p.number("kinematic_accel_psd_horizontal_m2ps3"), p.number("kinematic_accel_psd_vertical_m2ps3"),
        p.number("kinematic_clock_bias_psd_m2ps"), p.number("kinematic_clock_drift_psd_m2ps3"),
        p.number("kinematic_initial_velocity_sigma_mps"), p.number("kinematic_max_gap_s"))
    settings = GnssSettings(solver, dd, policy, p.text("receiver_type"), profiles, hatch=hatch, tdcp=tdcp,
                            kinematic=kinematic, dd_cn0_weighting=p.flag("dd_cn0_weighting"))
    # a fixed type applies now; "auto" keeps the generic profile until a file names its receiver
    return settings.for_receiver("generic")


def load_gnss_settings(
    path: Path | None = None, overrides: Mapping[str, object] | None = None
) -> GnssSettings:
    """Solver, double-difference and ephemeris-selection settings of ``path`` (default config/gnss.yaml)."""
    return build(load_node(path or config_path(FILE), NODE, SPECS, overrides))
