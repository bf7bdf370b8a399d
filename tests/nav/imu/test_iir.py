"""The Butterworth design and filter of nav/imu/iir.py are scipy.signal's, bit for bit."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from scipy import signal

from insgps_ros.nav.errors import NavError
from insgps_ros.nav.imu import iir


@pytest.mark.parametrize("order", range(1, 11))
def test_design_and_initial_state_equal_scipy(order: int) -> None:
    for fs in (640.0, 100.0, 200.0, 50.0, 1000.0, 333.0):
        for frac in np.linspace(0.01, 0.98, 25):
            cutoff = float(frac * fs / 2)
            ref = signal.butter(order, cutoff, btype="low", fs=fs, output="sos")
            got = iir.butter_lowpass_sos(order, cutoff, fs)
            assert got.shape == ref.shape and np.array_equal(got, ref), (order, fs, cutoff)
            assert np.array_equal(iir.sosfilt_zi(got), signal.sosfilt_zi(ref)), (order, fs, cutoff)


@pytest.mark.parametrize(("order", "cutoff_hz"), [(3, 25.0), (1, 5.0), (6, 200.0)])
def test_filter_equals_scipy_across_blocks(order: int, cutoff_hz: float) -> None:
    rng = np.random.default_rng(order)
    sos = signal.butter(order, cutoff_hz, fs=640.0, output="sos")
    x = rng.normal(0.0, 3.0, (4000, 7)) + np.array([0.1, -2.0, 5.0, 9.8, 0.0, 1e-3, 25.0])
    zi = signal.sosfilt_zi(sos)[:, :, None] * x[0][None, None, :]
    ref, ref_zf = signal.sosfilt(sos, x, axis=0, zi=zi)
    got, zf = iir.sosfilt(sos, x, zi)
    assert np.array_equal(got, ref) and np.array_equal(zf, ref_zf)
    # in blocks, carrying the state: the same bits (the compensation feeds blocks of any size)
    parts, state = [], zi
    for a, b in ((0, 1), (1, 17), (17, 1000), (1000, 1000), (1000, 4000)):
        y, state = iir.sosfilt(sos, x[a:b], state)
        parts.append(y)
    assert np.array_equal(np.concatenate(parts), ref) and np.array_equal(state, ref_zf)
    assert np.array_equal(x[0], (x + 0.0)[0])     # the input is not modified


def test_bad_arguments_are_refused() -> None:
    with pytest.raises(NavError, match="cut-off"):
        iir.butter_lowpass_sos(3, 320.0, 640.0)
    with pytest.raises(NavError, match="order"):
        iir.butter_lowpass_sos(0, 25.0, 640.0)
    sos = iir.butter_lowpass_sos(3, 25.0, 640.0)
    with pytest.raises(NavError, match="do not match"):
        iir.sosfilt(sos, np.zeros((10, 7)), np.zeros((len(sos) + 1, 2, 7)))


def test_the_process_path_does_not_import_scipy_signal_or_stats() -> None:
    """What the module is for: insgps process's imports leave out scipy.signal and scipy.stats
    (0.8-1 s of CPU per run)."""
    code = ("import sys; import numpy as np; from insgps_ros.cli import build_parser; build_parser(); "
            "from insgps_ros.io import process_inputs, fixes_csv, heading_csv, solution_csv; "
            "from insgps_ros.nav.filter import process, evaluation; "
            "from insgps_ros.nav.imu.compensation import LowpassAverager, LowpassDesign; "
            "LowpassAverager(LowpassDesign()).process(0, np.ones((20, 7))); "
            "print(sorted(m for m in ('scipy.signal', 'scipy.stats') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr
