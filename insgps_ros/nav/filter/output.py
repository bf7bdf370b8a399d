"""Forward / smoothed trajectories on the output grid, with standard deviations (DESIGN.md layout).

Output rows are on the exact 1/64 s GPS-time grid (what reference and truth files use), not at the
mechanization's own times: those are the ends of the compensation intervals minus the low-pass
delay (12.668 ms for the shipped filter), off the grid. Grid values are interpolated between the
two nominal states around each grid time: position by cubic Hermite with the velocities
(error ~ jerk dt^3 / 384, < 1e-6 m for a van), velocity linearly (~ jerk dt^2 / 8, < 1e-4 m/s),
attitude by slerp. At an update epoch the nominal exists before and after the correction at the
same time; a grid time before the epoch uses "before", at or after it "after".

Smoothed rows: the forward nominal corrected by the smoothed error interpolated within its segment
(:mod:`.smoother`). Standard deviations: the covariance interpolated linearly within the segment
(forward: from P+_k to P-_{k+1}; smoothed: Ps_k to Ps at the segment end), then rotated to ENU
for position and velocity and mapped to roll/pitch/heading with the Jacobians of eq. 3.3 (below).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from insgps_ros.nav import earth
from insgps_ros.nav.attitude import (
    quat_conj,
    quat_mult,
    quat_normalize,
    quat_to_dcm,
    quat_to_rotvec,
    rotvec_to_quat,
)
from insgps_ros.nav.errors import NavError
from insgps_ros.nav.filter import states as ix
from insgps_ros.nav.filter.record import EpochArrays, Trajectory
from insgps_ros.nav.filter.smoother import Smoothed
from insgps_ros.nav.filter.smoother import end_covariance_source as smoother_end_source
from insgps_ros.nav.gpstime import NS_PER_S
from insgps_ros.nav.strapdown import to_geodetic

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
GRID_NS = 15_625_000  # 1/64 s


@dataclass
class Solution:
    """Rows of the trajectory layout (SI / rad inside) with modes, satellite counts and sigmas."""

    gps_ns: IntArray
    lat_rad: FloatArray
    lon_rad: FloatArray
    height_m: FloatArray
    vel_enu: FloatArray
    roll_rad: FloatArray
    pitch_rad: FloatArray
    heading_rad: FloatArray
    mode: npt.NDArray[np.str_]
    num_sats: IntArray
    sd_enu_m: FloatArray  # east, north, up
    sd_vel_enu: FloatArray
    sd_att_rad: FloatArray  # roll, pitch, heading
    pos_e: FloatArray
    vel_e: FloatArray
    q_e_b: FloatArray
    p_nav: FloatArray  # 9 x 9 covariance of position, velocity, misalignment (e frame) at ...
    p_nav_rows: IntArray  # ... these rows (the whole seconds)

    def __len__(self) -> int:
        return len(self.gps_ns)


def grid_times(first_ns: int, last_ns: int, step_ns: int = GRID_NS) -> IntArray:
    start = -(-first_ns // step_ns) * step_ns
    stop = (last_ns // step_ns) * step_ns
    if stop < start:
        return np.empty(0, np.int64)
    return np.arange(start, stop + 1, step_ns, dtype=np.int64)


def corrected(
    traj: Trajectory, epochs: EpochArrays, smoothed: Smoothed | None
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The nominal corrected by the (interpolated) smoothed error; the nominal itself without it."""
    if smoothed is None:
        return traj.pos_e, traj.vel_e, traj.q_e_b
    err = segment_interpolate(traj.gps_ns, traj.segment, epochs.gps_ns, smoothed.s, smoothed.end)
    pos = traj.pos_e - err[:, ix.POS]
    vel = traj.vel_e - err[:, ix.VEL]
    q = quat_normalize(quat_mult(rotvec_to_quat(-err[:, ix.ATT]), traj.q_e_b))
    return pos, vel, q


def _fraction(t: IntArray, seg: IntArray, epoch_ns: IntArray) -> FloatArray:
    t0 = epoch_ns[seg]
    nxt = np.minimum(seg + 1, len(epoch_ns) - 1)
    span = (epoch_ns[nxt] - t0).astype(np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        a = np.where(span > 0, (t - t0) / span, 0.0)
    return np.clip(a, 0.0, 1.0)


def segment_interpolate(
    t: IntArray, seg: IntArray, epoch_ns: IntArray, start: FloatArray, end: FloatArray
) -> FloatArray:
    a = _fraction(t, seg, epoch_ns)
    shape = (-1,) + (1,) * (start.ndim - 1)
    out: FloatArray = (1.0 - a).reshape(shape) * start[seg] + a.reshape(shape) * end[seg]
    return out


def _attitude_jacobian(dcm_l_b: FloatArray) -> FloatArray:
    """d(roll, pitch, heading) / d psi_l for C_b^l(computed) = (I + [psi_l x]) C_b^l (eq. 3.3)."""
    c = dcm_l_b
    j = np.zeros((len(c), 3, 3))
    rp = c[:, 2, 0] ** 2 + c[:, 2, 2] ** 2
    j[:, 0, 0] = (-c[:, 2, 2] * c[:, 1, 0] + c[:, 2, 0] * c[:, 1, 2]) / rp
    j[:, 0, 1] = (c[:, 2, 2] * c[:, 0, 0] - c[:, 2, 0] * c[:, 0, 2]) / rp
    cos_pitch = np.sqrt(rp)
    j[:, 1, 0] = c[:, 1, 1] / cos_pitch
    j[:, 1, 1] = -c[:, 0, 1] / cos_pitch
    hh = c[:, 0, 1] ** 2 + c[:, 1, 1] ** 2
    j[:, 2, 0] = c[:, 0, 1] * c[:, 2, 1] / hh
    j[:, 2, 1] = c[:, 1, 1] * c[:, 2, 1] / hh
    j[:, 2, 2] = -1.0
    return j


CHUNK_ROWS = 20_000  # grid rows per step: the temporaries stay bounded for any run length
_BLOCKS = (ix.POS, ix.VEL, ix.ATT)
_NAV = np.r_[ix.POS, ix.VEL, ix.ATT]


def on_grid(
    traj: Trajectory, epochs: EpochArrays, smoothed: Smoothed | None = None, grid: IntArray | None = None
) -> Solution:
    """Interpolate the (smoothed) trajectory to the output grid (module docstring), in chunks."""
    return on_grid_spans([(traj, epochs, smoothed)], grid)


def on_grid_spans(
    spans: list[tuple[Trajectory, EpochArrays, Smoothed | None]], grid: IntArray | None = None
) -> Solution:
    """One solution from consecutive spans (each its own nominal, epochs and smoothing; a span ends
    where the next one's nominal starts), written chunk by chunk into arrays allocated once."""
    for traj, _, _ in spans:
        if len(traj) < 2:
            raise NavError("output: fewer than two navigation states")
    first, last = int(spans[0][0].gps_ns[0]), int(spans[-1][0].gps_ns[-1])
    g = grid_times(first, last) if grid is None else np.asarray(grid, dtype=np.int64)
    g = g[(g >= first) & (g <= last)]
    starts = [int(np.searchsorted(g, int(t.gps_ns[0]), side="left")) for t, _, _ in spans[1:]]
    bounds = [0, *starts, len(g)]
    whole = np.flatnonzero(g % NS_PER_S == 0)
    width = max(max((len(m) for m in e.mode), default=1) for _, e, _ in spans)
    n = len(g)
    out = Solution(
        g, np.empty(n), np.empty(n), np.empty(n), np.empty((n, 3)), np.empty(n), np.empty(n), np.empty(n),
        np.empty(n, dtype=f"<U{width}"), np.empty(n, dtype=np.int64), np.empty((n, 3)), np.empty((n, 3)),
        np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 4)),
        np.empty((len(whole), len(_NAV), len(_NAV))), whole,
    )
    for (traj, epochs, smoothed), lo_g, hi_g in zip(spans, bounds[:-1], bounds[1:], strict=True):
        cov = _SegmentCovariances(epochs, smoothed)
        t = traj.gps_ns
        for start in range(lo_g, hi_g, CHUNK_ROWS):
            stop = min(start + CHUNK_ROWS, hi_g)
            gc = g[start:stop]
            lo = max(int(np.searchsorted(t, gc[0], side="right")) - 2, 0)
            hi = min(int(np.searchsorted(t, gc[-1], side="right")) + 2, len(t))
            sub = Trajectory(
                t[lo:hi], traj.pos_e[lo:hi], traj.vel_e[lo:hi], traj.q_e_b[lo:hi], traj.segment[lo:hi]
            )
            _on_grid(sub, epochs, smoothed, cov, out, start, stop)
    return out


class _SegmentCovariances:
    """The covariance blocks the sigmas and the NEES need, at both ends of every segment (computed
    once per span, not per chunk): forward P+_k to P-_{k+1}; smoothed Ps_k to Ps_{k+1}, or to P-_{k+1}
    before a chain break (:func:`~insgps_ros.nav.filter.smoother.end_covariance_source`)."""

    def __init__(self, epochs: EpochArrays, smoothed: Smoothed | None) -> None:
        n = len(epochs)
        nxt = np.minimum(np.arange(n) + 1, n - 1)
        self.modes = np.array(epochs.mode, dtype=np.str_)
        p_start = epochs.p_post if smoothed is None else smoothed.p
        self.blocks_start = np.stack([p_start[:, b, b] for b in _BLOCKS], axis=1)
        self.nav_start = p_start[:, _NAV][:, :, _NAV]
        prior_blocks = np.stack([epochs.p_prior[:, b, b] for b in _BLOCKS], axis=1)[nxt]
        prior_nav = epochs.p_prior[:, _NAV][:, :, _NAV][nxt]
        if smoothed is None:
            from_prior = np.ones(n, dtype=bool)
            from_prior[-1] = False          # the last segment ends at P+_N
        else:
            from_prior = smoother_end_source(epochs)
        self.blocks_end = np.where(from_prior[:, None, None, None], prior_blocks, self.blocks_start[nxt])
        self.nav_end = np.where(from_prior[:, None, None], prior_nav, self.nav_start[nxt])


def _on_grid(traj: Trajectory, epochs: EpochArrays, smoothed: Smoothed | None, cov: _SegmentCovariances,
             out: Solution, start: int, stop: int) -> None:
    g = out.gps_ns[start:stop]
    pos, vel, q = corrected(traj, epochs, smoothed)
    t = traj.gps_ns
    j = np.clip(np.searchsorted(t, g, side="right") - 1, 0, len(t) - 2)
    j1 = j + 1
    h = (t[j1] - t[j]).astype(np.float64) / 1e9
    with np.errstate(invalid="ignore", divide="ignore"):
        a = np.where(h > 0, (g - t[j]) / 1e9 / np.where(h > 0, h, 1.0), 0.0)
    a = np.clip(a, 0.0, 1.0)
    a1 = a[:, None]
    h1 = h[:, None]
    # cubic Hermite for position (values and derivatives at both ends)
    h00 = 2 * a1**3 - 3 * a1**2 + 1
    h10 = a1**3 - 2 * a1**2 + a1
    h01 = -2 * a1**3 + 3 * a1**2
    h11 = a1**3 - a1**2
    pos_g = h00 * pos[j] + h10 * h1 * vel[j] + h01 * pos[j1] + h11 * h1 * vel[j1]
    vel_g = (1.0 - a1) * vel[j] + a1 * vel[j1]
    rel = quat_to_rotvec(quat_mult(quat_conj(q[j]), q[j1]))
    q_g = quat_normalize(quat_mult(q[j], rotvec_to_quat(rel * a1)))
    seg = traj.segment[j]
    seg = np.where(g >= t[j1], traj.segment[j1], seg)
    geo = to_geodetic(pos_g, vel_g, q_g)
    # the three 3x3 blocks the sigmas need, interpolated within each segment
    blocks = segment_interpolate(g, seg, epochs.gps_ns, cov.blocks_start, cov.blocks_end)
    r = earth.dcm_e_l_array(geo.lat_rad, geo.lon_rad)  # C_l^e per row
    pos_l = np.einsum("nji,njk,nki->ni", r, blocks[:, 0], r)  # diag(R^T P R)
    vel_l = np.einsum("nji,njk,nki->ni", r, blocks[:, 1], r)
    jac = _attitude_jacobian(np.swapaxes(r, 1, 2) @ quat_to_dcm(q_g)) @ np.swapaxes(r, 1, 2)
    att_e = np.einsum("nij,njk,nik->ni", jac, blocks[:, 2], jac)  # diag(J R^T P R J^T)
    # the full 9 x 9 navigation covariance on whole seconds only (for the NEES)
    w0, w1 = np.searchsorted(out.p_nav_rows, [start, stop])
    whole = out.p_nav_rows[w0:w1] - start
    out.p_nav[w0:w1] = segment_interpolate(g[whole], seg[whole], epochs.gps_ns, cov.nav_start, cov.nav_end)
    sl = slice(start, stop)
    out.lat_rad[sl], out.lon_rad[sl], out.height_m[sl] = geo.lat_rad, geo.lon_rad, geo.height_m
    out.vel_enu[sl] = geo.vel_l
    out.roll_rad[sl], out.pitch_rad[sl], out.heading_rad[sl] = geo.roll_rad, geo.pitch_rad, geo.heading_rad
    out.mode[sl] = cov.modes[seg]
    out.num_sats[sl] = epochs.num_sats[seg]
    out.sd_enu_m[sl] = np.sqrt(np.maximum(pos_l, 0.0))
    out.sd_vel_enu[sl] = np.sqrt(np.maximum(vel_l, 0.0))
    out.sd_att_rad[sl] = np.sqrt(np.maximum(att_e, 0.0))
    out.pos_e[sl], out.vel_e[sl], out.q_e_b[sl] = pos_g, vel_g, q_g


def concatenate(parts: list[Solution]) -> Solution:
    """Solutions of consecutive parts of a run (split at IMU gaps) as one, in time order."""
    if not parts:
        raise NavError("no solution to concatenate")
    if len(parts) == 1:
        return parts[0]
    from dataclasses import fields

    offsets = np.cumsum([0] + [len(p) for p in parts[:-1]])
    joined = {}
    for f in fields(Solution):
        shift = f.name == "p_nav_rows"      # row indices (covariance kept at some rows): offset per part
        joined[f.name] = np.concatenate([getattr(p, f.name) + o if shift else getattr(p, f.name)
                                         for p, o in zip(parts, offsets, strict=True)])
    return Solution(**joined)
