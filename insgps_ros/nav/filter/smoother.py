"""Rauch-Tung-Striebel smoother over the forward filter's epochs (post-mission, issue 10 item 5).

Closed-loop bookkeeping. The forward filter resets its error state after every update, so each
epoch k has two nominals at the same time: the prior ("pre", the propagation of epoch k-1's
posterior nominal) and the posterior ("post" = pre corrected by dx_k). The forward estimate of the
error is zero relative to the post nominal at k and zero relative to the pre nominal at k+1, with
covariances P+_k and P-_{k+1}, and Phi_k links the two (the pre nominal at k+1 *is* the
propagation of the post nominal at k). The smoothed error s_k, relative to the post nominal at k:

    e_{k+1} = dx_{k+1} + s_{k+1}               (the smoothed error relative to the pre nominal at k+1)
    A_k     = P+_k Phi_k^T (P-_{k+1})^-1
    s_k     = A_k e_{k+1}                        (the forward prior at k+1 and posterior at k are 0)
    Ps_k    = P+_k + A_k (Ps_{k+1} - P-_{k+1}) A_k^T

starting from s_N = 0, Ps_N = P+_N (Rauch, Tung & Striebel 1965; Gelb 1974, §5.4). dx is additive
to first order (the nominal corrections are small). Between epochs k and k+1 the smoothed error
moves from s_k (post nominal at k) to e_{k+1} (pre nominal at k+1) along the same nominal segment;
it is interpolated linearly in time (epochs are at most ``max_propagation_interval_s`` apart, 1 s
by default: the curvature of the smoothed error over one second is far below its sigma), and so is
the smoothed covariance. An epoch marked as a chain break (a reset of the nominal that is not a
linear update, e.g. the heading alignment) ends one smoothing span and starts the next.

Numerics: the error state mixes scales from 1e-12 (gyro drift variance, rad^2/s^2) to 1e10 (an
unused clock bias, m^2); A_k is solved with P-_{k+1} scaled to a correlation matrix.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import scipy.linalg

from insgps_ros.nav.errors import NavError
from insgps_ros.nav.filter.record import EpochArrays

FloatArray = npt.NDArray[np.float64]


@dataclass
class Smoothed:
    """Per epoch k: ``s`` the smoothed error relative to the post nominal at k (segment k's start),
    ``end`` the smoothed error at the end of segment k relative to the pre nominal at k+1
    (= dx_{k+1} + s_{k+1}; zero for the last segment and before a chain break), and ``p`` the
    smoothed covariance Ps_k. The covariance at the end of segment k is Ps_{k+1}, or the forward
    prior P-_{k+1} before a chain break (not stored twice: :func:`end_covariance_source`)."""

    s: FloatArray
    end: FloatArray
    p: FloatArray


def _gain(p_post: FloatArray, phi: FloatArray, p_prior_next: FloatArray) -> FloatArray:
    d = np.sqrt(np.maximum(np.diag(p_prior_next), 1e-300))
    corr = p_prior_next / np.outer(d, d)
    rhs = (phi @ p_post) / d[:, None]  # scaled (P- A^T = Phi P+)
    try:
        cho = scipy.linalg.cho_factor(0.5 * (corr + corr.T))
        y = scipy.linalg.cho_solve(cho, rhs)
    except np.linalg.LinAlgError:
        y = np.linalg.lstsq(corr, rhs, rcond=None)[0]
    return np.asarray((y / d[:, None]).T, dtype=np.float64)


def rts(epochs: EpochArrays) -> Smoothed:
    """Backward pass over the stored epochs (module docstring)."""
    n = len(epochs)
    if n == 0:
        raise NavError("smoother: no epochs")
    nx = epochs.dx.shape[1]
    s = np.zeros((n, nx))
    end = np.zeros((n, nx))
    ps = np.empty((n, nx, nx))
    ps[-1] = epochs.p_post[-1]
    for k in range(n - 2, -1, -1):
        if epochs.chain_break[k + 1]:
            end[k] = 0.0
            s[k] = 0.0
            ps[k] = epochs.p_post[k]
            continue
        end[k] = epochs.dx[k + 1] + s[k + 1]
        a = _gain(epochs.p_post[k], epochs.phi[k + 1], epochs.p_prior[k + 1])
        s[k] = a @ end[k]
        p = epochs.p_post[k] + a @ (ps[k + 1] - epochs.p_prior[k + 1]) @ a.T
        ps[k] = 0.5 * (p + p.T)
    return Smoothed(s, end, ps)


def end_covariance_source(epochs: EpochArrays) -> npt.NDArray[np.bool_]:
    """Per epoch k: True where the smoothed covariance at the end of segment k is the forward prior
    P-_{k+1} (a chain break follows), False where it is Ps_{k+1} (Ps_N for the last segment)."""
    out = np.zeros(len(epochs), dtype=bool)
    out[:-1] = epochs.chain_break[1:]
    return out
