"""The carrier table against the ICDs' definitions as multiples of the 10.23 MHz fundamental."""

from __future__ import annotations

import math

import pytest

from insgps_ros.io.rinex.codes import carrier_frequency_hz as rinex_carrier
from insgps_ros.nav.gnss import signals
from insgps_ros.nav.gnss.types import GnssSystem, SignalObservation

F0 = 10.23e6
G, E, C, R, J, S, IRN = (GnssSystem.GPS, GnssSystem.GALILEO, GnssSystem.BEIDOU, GnssSystem.GLONASS,
                       GnssSystem.QZSS, GnssSystem.SBAS, GnssSystem.IRNSS)


@pytest.mark.parametrize(("system", "signal", "multiple"), [
    (G, "1C", 154), (G, "2W", 120), (G, "5Q", 115), (J, "6L", 125), (S, "5I", 115),
    (E, "1C", 154), (E, "5Q", 115), (E, "7Q", 118), (E, "8X", 116.5), (E, "6C", 125),
    (C, "2I", 152.6), (C, "7I", 118), (C, "6I", 124), (C, "1P", 154), (IRN, "5A", 115),
])
def test_fixed_carriers_are_multiples_of_10_23_mhz(system: GnssSystem, signal: str, multiple: float) -> None:
    assert signals.carrier_frequency_hz(system, signal) == pytest.approx(multiple * F0, abs=1e-3)


def test_glonass_fdma_channels() -> None:
    # ICD GLONASS: L1 1602 MHz + k 9/16 MHz, L2 1246 MHz + k 7/16 MHz, k = -7..+6
    for k in range(-7, 7):
        f1 = signals.carrier_frequency_hz(R, "1C", k)
        assert f1 == 1602e6 + k * 9e6 / 16
        assert signals.carrier_frequency_hz(R, "2P", k) == 1246e6 + k * 7e6 / 16
        assert signals.glonass_channel("1C", f1) == k
    assert math.isnan(signals.carrier_frequency_hz(R, "1C"))          # FDMA needs its channel
    assert signals.glonass_channel("4A", 1600.995e6) is None          # CDMA band
    assert signals.carrier_frequency_hz(R, "4A") == 1600.995e6


def test_unknown_band_is_nan_not_l1() -> None:
    assert math.isnan(signals.carrier_frequency_hz(G, "7X"))
    assert math.isnan(signals.carrier_frequency_hz(IRN, "1C"))
    l2 = SignalObservation(G, 5, "2W", doppler_hz=100.0)             # no frequency of its own
    assert signals.observation_frequency_hz(l2) == 120 * F0
    own = SignalObservation(R, 3, "1C", frequency_hz=1602.5625e6)
    assert signals.observation_frequency_hz(own) == 1602.5625e6


def test_rinex_letters_use_the_same_table() -> None:
    for system in GnssSystem:
        for band in "123456789":
            expected = signals.carrier_frequency_hz(system, band + "X", 2)
            got = rinex_carrier(system.rinex_letter, band + "X", 2)
            assert got == expected or (math.isnan(got) and math.isnan(expected))
    assert math.isnan(rinex_carrier("Z", "1C"))


def test_one_signal_per_system_from_the_preference_list() -> None:
    """SystemSignal.choose: the first preferred signal every given epoch observes (with a
    pseudorange) on some satellite of the system, the same for all of its satellites."""
    from insgps_ros.nav.gnss.types import ObservationEpoch, SystemSignal

    def epoch(*obs: tuple[int, str, float]) -> ObservationEpoch:
        other = SignalObservation(GnssSystem.GALILEO, 1, "6I", 2.2e7)   # another system's code
        return ObservationEpoch(0, [SignalObservation(GnssSystem.BEIDOU, prn, sig, pseudorange_m=p)
                                    for prn, sig, p in obs] + [other])

    bds = SystemSignal(GnssSystem.BEIDOU, "6I", 1.0, ("2I",))
    septentrio = epoch((1, "2I", 3.8e7), (1, "6I", 3.8e7), (23, "2I", 2.4e7))
    ublox_f9p = epoch((1, "2I", 3.8e7), (1, "7I", 3.8e7))
    assert bds.choose(septentrio) == "6I"                  # B3I although C23 has only B1I
    assert bds.choose(ublox_f9p) == "2I"
    assert bds.choose(septentrio, ublox_f9p) == "2I"       # DGPS: a signal both receivers track
    assert bds.choose(epoch((1, "6I", math.nan), (1, "2I", 3.8e7))) == "2I"   # B3I without code
    assert bds.choose(epoch()) == "6I"                     # nothing tracked: the first preference
    assert SystemSignal(GnssSystem.BEIDOU, "2I").choose(septentrio) == "2I"
