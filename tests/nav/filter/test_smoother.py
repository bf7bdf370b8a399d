"""The closed-loop RTS smoother against the batch solution of the same linear-Gaussian problem.

A constant-velocity model observed in position: the forward filter is run in the closed-loop
form the integration filter uses (the estimate lives in the nominal, the error state is reset to
zero after each update, the stored correction dx is prior nominal minus posterior nominal). The
smoothed estimate (posterior nominal minus the smoothed error) must equal the minimum of the batch
least-squares problem over all epochs, which is the fixed-interval smoother's definition.
"""

from __future__ import annotations

import numpy as np

from insgps_ros.nav.filter.record import EpochArrays
from insgps_ros.nav.filter.smoother import rts


def _problem(n: int, seed: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    phi = np.array([[1.0, 1.0], [0.0, 1.0]])
    q = np.array([[1 / 3, 1 / 2], [1 / 2, 1.0]]) * 0.05
    h = np.array([[1.0, 0.0]])
    r = np.array([[0.4]])
    x = np.zeros((n, 2))
    x[0] = [0.0, 1.0]
    for k in range(1, n):
        x[k] = phi @ x[k - 1] + rng.multivariate_normal(np.zeros(2), q)
    z = x[:, 0] + rng.normal(0, np.sqrt(r[0, 0]), n)
    return phi, q, h, r, x, z


def _closed_loop(
    phi: np.ndarray,
    q: np.ndarray,
    h: np.ndarray,
    r: np.ndarray,
    z: np.ndarray,
    m0: np.ndarray,
    p0: np.ndarray,
    skip: set[int],
) -> tuple[EpochArrays, np.ndarray]:
    n = len(z)
    post = np.zeros((n, 2))
    ep = EpochArrays(
        np.arange(n, dtype=np.int64),
        np.zeros((n, 2, 2)),
        np.zeros((n, 2, 2)),
        np.zeros((n, 2, 2)),
        np.zeros((n, 2)),
        ["x"] * n,
        np.zeros(n, dtype=np.int64),
        np.zeros(n, dtype=bool),
    )
    nominal, p = m0.copy(), p0.copy()
    for k in range(n):
        if k > 0:
            nominal = phi @ nominal
            p = phi @ p @ phi.T + q
        ep.phi[k] = phi if k > 0 else np.eye(2)
        ep.p_prior[k] = p
        pre = nominal.copy()
        if k not in skip:
            s = h @ p @ h.T + r
            kk = p @ h.T @ np.linalg.inv(s)
            nominal = nominal + kk @ (z[k : k + 1] - h @ nominal)
            p = (np.eye(2) - kk @ h) @ p
        ep.p_post[k] = p
        ep.dx[k] = pre - nominal
        post[k] = nominal
    return ep, post


def _batch(
    phi: np.ndarray,
    q: np.ndarray,
    h: np.ndarray,
    r: np.ndarray,
    z: np.ndarray,
    m0: np.ndarray,
    p0: np.ndarray,
    skip: set[int],
) -> np.ndarray:
    n = len(z)
    info = np.zeros((2 * n, 2 * n))
    vec = np.zeros(2 * n)
    pi = np.linalg.inv(p0)
    info[0:2, 0:2] += pi
    vec[0:2] += pi @ m0
    qi = np.linalg.inv(q)
    for k in range(1, n):
        a = np.zeros((2, 2 * n))
        a[:, 2 * k : 2 * k + 2] = np.eye(2)
        a[:, 2 * k - 2 : 2 * k] = -phi
        info += a.T @ qi @ a
    for k in range(n):
        if k in skip:
            continue
        a = np.zeros((1, 2 * n))
        a[:, 2 * k : 2 * k + 2] = h
        info += a.T @ np.linalg.inv(r) @ a
        vec += (a.T @ np.linalg.inv(r) @ z[k : k + 1]).ravel()
    return np.linalg.solve(info, vec).reshape(n, 2)


def test_closed_loop_rts_equals_the_batch_solution() -> None:
    phi, q, h, r, x, z = _problem(60, 4)
    m0, p0 = np.array([0.5, 0.5]), np.eye(2) * 4.0
    skip = set(range(20, 30))  # an outage: epochs that only propagate
    ep, post = _closed_loop(phi, q, h, r, z, m0, p0, skip)
    sm = rts(ep)
    smoothed = post - sm.s
    batch = _batch(phi, q, h, r, z, m0, p0, skip)
    np.testing.assert_allclose(smoothed, batch, atol=1e-8)
    # the segment end values are the next epoch's smoothed error against its prior nominal
    pre_next = post[:-1] @ phi.T
    np.testing.assert_allclose(pre_next - sm.end[:-1], batch[1:], atol=1e-8)
    # and the smoothed covariance is below the filter's
    assert np.all(np.trace(sm.p, axis1=1, axis2=2) <= np.trace(ep.p_post, axis1=1, axis2=2) + 1e-12)
    assert float(np.sqrt(((smoothed - x) ** 2).mean())) < float(np.sqrt(((post - x) ** 2).mean()))


def test_a_chain_break_smooths_each_span_on_its_own() -> None:
    phi, q, h, r, _, z = _problem(40, 8)
    m0, p0 = np.array([0.0, 1.0]), np.eye(2)
    ep, post = _closed_loop(phi, q, h, r, z, m0, p0, set())
    ep.chain_break[20] = True
    sm = rts(ep)
    first = _batch(phi, q, h, r, z[:20], m0, p0, set())
    np.testing.assert_allclose(post[:20] - sm.s[:20], first, atol=1e-8)
    assert np.all(sm.end[19] == 0.0)
