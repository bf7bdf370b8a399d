"""The Butterworth low-pass of the compensation (§3.2.1) without importing scipy.signal.

Why: ``import scipy.signal`` costs 0.8-1 s of CPU per process (it pulls in scipy.stats,
scipy.interpolate, scipy.optimize and scipy.spatial; measured with ``python -X importtime`` on
``insgps process``, 2026-12-20), about a tenth of a 30-minute ``insgps process`` run, for three
functions of which only one does real work. This module repeats them with the same operations in
the same order, so the results are bitwise scipy's (``tests/nav/imu/test_iir.py`` compares them
for orders 1-10 and a grid of cut-offs and rates, and the filter on random input):

- :func:`butter_lowpass_sos` = ``scipy.signal.butter(order, cutoff_hz, 'low', fs=fs, output='sos')``
  (``buttap``, ``lp2lp_zpk``, ``bilinear_zpk``, ``zpk2sos`` with the default 'nearest' pairing;
  adapted from SciPy 1.17, BSD-3-Clause, Copyright (c) 2001-2002 Enthought, Inc. and 2003-2024
  SciPy Developers);
- :func:`sosfilt_zi` = ``scipy.signal.sosfilt_zi`` (per section ``lfilter_zi``: the steady state of
  a unit step, ``(I - A) zi = B`` with A the transposed companion matrix);
- :func:`sosfilt` = ``scipy.signal.sosfilt(sos, x, axis=0, zi=zi)`` for (samples, channels) input:
  transposed direct form II per section, as scipy's compiled ``_sosfilt`` kernel does it, compiled
  by numba (no fastmath: IEEE semantics, no contraction to FMA); without numba it calls scipy.signal.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

import numpy as np
import numpy.typing as npt

from insgps_ros.nav.errors import NavError

FloatArray = npt.NDArray[np.float64]
ComplexArray = npt.NDArray[np.complex128]
Fn = TypeVar("Fn", bound=Callable[..., Any])

try:
    import numba
except ImportError:  # pragma: no cover - numba is a dependency; the fallback is scipy.signal
    AVAILABLE = False
else:
    AVAILABLE = True


def _jit(fn: Fn) -> Fn:
    if not AVAILABLE:  # pragma: no cover
        return fn
    return cast(Fn, numba.njit(cache=True)(fn))


# -- design ------------------------------------------------------------------------------------------


def _cplxreal(z: npt.NDArray[Any]) -> tuple[npt.NDArray[Any], npt.NDArray[Any]]:
    """scipy.signal._filter_design._cplxreal (default tolerance): complex-conjugate pairs (the
    positive-imaginary member, averaged with its conjugate) and the real values, sorted."""
    z = np.atleast_1d(z)
    if z.size == 0:
        return z, z
    tol = 100 * np.finfo((1.0 * z).dtype).eps
    z = z[np.lexsort((abs(z.imag), z.real))]
    real_indices = abs(z.imag) <= tol * abs(z)
    zr = z[real_indices].real
    if len(zr) == len(z):
        return np.array([]), zr
    z = z[~real_indices]
    zp = z[z.imag > 0]
    zn = z[z.imag < 0]
    if len(zp) != len(zn):
        raise NavError("Butterworth design: a complex value without its conjugate")
    same_real = np.diff(zp.real) <= tol * abs(zp[:-1])
    diffs = np.diff(np.concatenate(([0], same_real, [0])))
    run_starts = np.nonzero(diffs > 0)[0]
    run_stops = np.nonzero(diffs < 0)[0]
    for i in range(len(run_starts)):
        start = run_starts[i]
        stop = run_stops[i] + 1
        for chunk in (zp[start:stop], zn[start:stop]):
            chunk[...] = chunk[np.lexsort([abs(chunk.imag)])]
    if any(abs(zp - zn.conj()) > tol * abs(zn)):
        raise NavError("Butterworth design: a complex value without its conjugate")
    zc = (zp + zn.conj()) / 2
    return zc, zr


def _poly(zeros: npt.NDArray[Any]) -> npt.NDArray[Any]:
    """scipy.signal._polyutils.poly: the monic polynomial of the roots (real when they pair)."""
    seq = np.atleast_1d(np.asarray(zeros))
    if seq.shape[0] == 0:
        return np.asarray(1.0, dtype=np.real(seq).dtype)
    a = np.ones((1,), dtype=seq.dtype)
    one = np.ones_like(seq[0])
    for zero in seq:
        a = np.convolve(a, np.stack((one, -zero)), mode="full")
    if np.iscomplexobj(a):
        roots = np.asarray(seq, dtype=np.complex128)
        if np.all(np.sort(np.imag(roots)) == np.sort(np.imag(np.conj(roots)))):
            a = np.asarray(np.real(a), copy=True)
    return a


def _single_zpksos(z: list[Any], p: list[Any]) -> FloatArray:
    """One second-order section of up to two zeros and poles, gain 1 (scipy's _single_zpksos)."""
    sos = np.zeros(6)
    zz, pp = np.asarray(z), np.asarray(p)
    k = np.atleast_1d(np.asarray(1, dtype=np.result_type(np.real(zz), np.real(pp), 1)))
    b = np.multiply(k, _poly(zz))
    a = np.atleast_1d(np.asarray(_poly(pp)))
    sos[3 - len(b):3] = np.real(b)
    sos[6 - len(a):6] = np.real(a)
    return sos


def _nearest_real_complex_idx(fro: npt.NDArray[Any], to: Any, which: str) -> int:
    order = np.argsort(np.abs(fro - to))
    if which == "any":
        return int(order[0])
    mask = np.isreal(fro[order])
    if which == "complex":
        mask = ~mask
    return int(order[np.nonzero(mask)[0][0]])


def _zpk2sos(z: npt.NDArray[Any], p: npt.NDArray[Any], k: float) -> FloatArray:
    """scipy.signal.zpk2sos(z, p, k) for a digital filter, 'nearest' pairing."""
    p = np.concatenate((p, np.zeros(max(len(z) - len(p), 0))))
    z = np.concatenate((z, np.zeros(max(len(p) - len(z), 0))))
    n_sections = (max(len(p), len(z)) + 1) // 2
    if len(p) % 2 == 1:
        p = np.concatenate((p, [0.0]))
        z = np.concatenate((z, [0.0]))
    z = np.concatenate(_cplxreal(z))
    p = np.concatenate(_cplxreal(p))

    def idx_worst(q: npt.NDArray[Any]) -> int:
        return int(np.argmin(np.abs(1 - np.abs(q))))

    sos = np.zeros((n_sections, 6))
    for si in range(n_sections - 1, -1, -1):
        p1_idx = idx_worst(p)
        p1 = p[p1_idx]
        p = np.delete(p, p1_idx)
        if np.isreal(p1) and np.isreal(p).sum() == 0:
            z1_idx = _nearest_real_complex_idx(z, p1, "real")
            z1 = z[z1_idx]
            z = np.delete(z, z1_idx)
            sos[si] = _single_zpksos([z1, 0], [p1, 0])
        elif len(p) + 1 == len(z) and not np.isreal(p1) and np.isreal(p).sum() == 1 \
                and np.isreal(z).sum() == 1:
            z1_idx = _nearest_real_complex_idx(z, p1, "complex")
            z1 = z[z1_idx]
            z = np.delete(z, z1_idx)
            sos[si] = _single_zpksos([z1, z1.conj()], [p1, p1.conj()])
        else:
            if np.isreal(p1):
                prealidx = np.flatnonzero(np.isreal(p))
                p2_idx = prealidx[idx_worst(p[prealidx])]
                p2 = p[p2_idx]
                p = np.delete(p, p2_idx)
            else:
                p2 = p1.conj()
            if len(z) > 0:
                z1_idx = _nearest_real_complex_idx(z, p1, "any")
                z1 = z[z1_idx]
                z = np.delete(z, z1_idx)
                if not np.isreal(z1):
                    sos[si] = _single_zpksos([z1, z1.conj()], [p1, p2])
                elif len(z) > 0:
                    z2_idx = _nearest_real_complex_idx(z, p1, "real")
                    z2 = z[z2_idx]
                    z = np.delete(z, z2_idx)
                    sos[si] = _single_zpksos([z1, z2], [p1, p2])
                else:
                    sos[si] = _single_zpksos([z1], [p1, p2])
            else:
                sos[si] = _single_zpksos([], [p1, p2])
    if len(p) or len(z):  # pragma: no cover - every pole and zero is consumed
        raise NavError("Butterworth design: poles or zeros left over")
    sos[0][:3] *= k
    return sos


def butter_lowpass_sos(order: int, cutoff_hz: float, sample_rate_hz: float) -> FloatArray:
    """Digital Butterworth low-pass as second-order sections, (sections, 6) rows b0 b1 b2 1 a1 a2:
    ``scipy.signal.butter(order, cutoff_hz, btype='low', fs=sample_rate_hz, output='sos')``, bit
    for bit (bilinear transform with pre-warping of the analog prototype's poles)."""
    if int(order) != order or order < 1:
        raise NavError(f"Butterworth design: order {order} must be a positive integer")
    n = int(order)
    fs = float(sample_rate_hz)
    wn = np.asarray(cutoff_hz, dtype=np.float64) / (fs / 2)
    if not 0.0 < float(wn) < 1.0:
        raise NavError(f"Butterworth design: cut-off {cutoff_hz} Hz must be in (0, {fs / 2}) Hz")
    # analog prototype (buttap): no zeros, poles on the unit circle, gain 1
    m = np.arange(-n + 1, n, 2, dtype=np.float64)
    p: ComplexArray = -np.exp(1j * np.pi * m / (2 * n))
    z = np.asarray([], dtype=np.float64)
    k = 1.0
    # pre-warped cut-off of the bilinear transform at the normalized rate fs = 2
    fs_n = 2.0
    warped = 2 * fs_n * np.tan(np.pi * wn / fs_n)
    # lp2lp_zpk
    wo = float(warped)
    degree = p.shape[0] - z.shape[0]
    z = wo * z
    p = wo * p
    k = k * wo**degree
    # bilinear_zpk
    fs2 = 2.0 * fs_n
    z_z = (fs2 + z) / (fs2 - z)
    p_z = (fs2 + p) / (fs2 - p)
    z_z = np.concatenate((z_z, -np.ones(degree)))
    k_z = k * np.real(np.prod(fs2 - z) / np.prod(fs2 - p))
    return _zpk2sos(z_z, p_z, float(k_z))


def sosfilt_zi(sos: FloatArray) -> FloatArray:
    """``scipy.signal.sosfilt_zi``: (sections, 2) initial state for the steady state of a unit step."""
    sos = np.asarray(sos, dtype=np.float64)
    if sos.ndim != 2 or sos.shape[1] != 6:
        raise NavError(f"second-order sections must be (sections, 6), got {sos.shape}")
    zi = np.empty((sos.shape[0], 2), dtype=sos.dtype)
    scale = 1.0
    for section in range(sos.shape[0]):
        b = sos[section, :3]
        a = sos[section, 3:]
        zi[section, ...] = scale * _lfilter_zi(b, a)
        scale *= np.sum(b) / np.sum(a)
    return zi


def _lfilter_zi(b: FloatArray, a: FloatArray) -> FloatArray:
    """scipy.signal.lfilter_zi for one section."""
    while a.shape[0] > 1 and a[0] == 0.0:
        a = a[1:]
    if a.shape[0] < 1 or a[0] == 0.0:
        raise NavError("second-order section without a nonzero denominator coefficient")
    if a[0] != 1.0:
        b = b / a[0]
        a = a / a[0]
    n = max(a.shape[0], b.shape[0])
    if a.shape[0] < n:
        a = np.concatenate((a, np.zeros(n - a.shape[0], dtype=a.dtype)))
    elif b.shape[0] < n:
        b = np.concatenate((b, np.zeros(n - b.shape[0], dtype=b.dtype)))
    # scipy.linalg.companion(a): first row -a[1:] / a[0], ones on the subdiagonal
    first_row = -a[1:] / (1.0 * a[0:1])
    companion = np.zeros((n - 1, n - 1), dtype=first_row.dtype)
    companion[0, :] = first_row
    companion[np.arange(1, n - 1), np.arange(0, n - 2)] = 1
    i_minus_a = np.eye(n - 1) - companion.T
    i_minus_a = np.asarray(i_minus_a, dtype=np.result_type(a, b))
    rhs = b[1:] - a[1:] * b[0]
    out: FloatArray = np.linalg.solve(i_minus_a, rhs)
    return out


# -- filtering ---------------------------------------------------------------------------------------


@_jit
def _sosfilt_columns(sos: FloatArray, x: FloatArray, zi: FloatArray) -> None:
    """In place: x (samples, channels) filtered along the samples; zi (sections, 2, channels) the
    state, updated. The arithmetic of scipy's ``_sosfilt_float``, element by element."""
    n, channels = x.shape
    sections = sos.shape[0]
    for c in range(channels):
        for i in range(n):
            x_cur = x[i, c]
            for s in range(sections):
                x_new = sos[s, 0] * x_cur + zi[s, 0, c]
                zi[s, 0, c] = sos[s, 1] * x_cur - sos[s, 4] * x_new + zi[s, 1, c]
                zi[s, 1, c] = sos[s, 2] * x_cur - sos[s, 5] * x_new
                x_cur = x_new
            x[i, c] = x_cur


def sosfilt(sos: FloatArray, x: FloatArray, zi: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``scipy.signal.sosfilt(sos, x, axis=0, zi=zi)`` for x (samples, channels) and zi
    (sections, 2, channels): the filtered samples and the final state (new arrays)."""
    sos = np.ascontiguousarray(sos, dtype=np.float64)
    y = np.array(x, dtype=np.float64, order="C")
    state = np.array(zi, dtype=np.float64, order="C")
    if y.ndim != 2 or sos.ndim != 2 or sos.shape[1] != 6 or state.shape != (sos.shape[0], 2, y.shape[1]):
        raise NavError(f"sosfilt: x {y.shape}, sos {sos.shape} and zi {state.shape} do not match")
    if not np.all(sos[:, 3] == 1):
        raise NavError("sosfilt: sos[:, 3] must be all ones")
    if not AVAILABLE:  # pragma: no cover
        from scipy import signal

        out, zf = signal.sosfilt(sos, y, axis=0, zi=state)
        return np.asarray(out, dtype=np.float64), np.asarray(zf, dtype=np.float64)
    if len(y):
        _sosfilt_columns(sos, y, state)
    return y, state

