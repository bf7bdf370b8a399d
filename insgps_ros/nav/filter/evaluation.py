"""Accuracy against a reference in the layout of the thesis tables 6.1-6.6 / 7.2-7.4, and consistency.

Errors are solution minus reference at common times: velocity E/N/U (m/s); latitude, longitude and
height as metres (north, east, up: dlat (M + h), dlon (N + h) cos lat, dh); roll, pitch, heading
(deg, heading wrapped to +-180). Each table row is the mean and the RMS over the epochs, as the
thesis gives them.

Consistency: the normalized estimation error squared, NEES = eps^T P^-1 eps, of the 9 navigation
states (position, velocity and misalignment in e, eps from the reference) at 1 Hz; for a
consistent filter it is chi-square with 9 degrees of freedom, so about 95 % of the epochs lie in
its two-sided 95 % band [2.70, 19.02]. Reported: that share, and the shares of NEES below the upper
bound (the part that matters for a user: errors not larger than claimed).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from insgps_ros.nav import earth
from insgps_ros.nav.attitude import (
    dcm_l_b_from_euler,
    dcm_to_quat,
    quat_conj,
    quat_mult,
    quat_to_rotvec,
    yaw_from_heading,
)
from insgps_ros.nav.errors import NavError
from insgps_ros.nav.filter.output import Solution
from insgps_ros.nav.gpstime import NS_PER_S

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True)
class Reference:
    """Reference trajectory of the IMU point (the trajectory CSV layout, SI / rad)."""

    gps_ns: IntArray
    lat_rad: FloatArray
    lon_rad: FloatArray
    height_m: FloatArray
    vel_enu: FloatArray
    roll_rad: FloatArray
    pitch_rad: FloatArray
    heading_rad: FloatArray


@dataclass
class ErrorTable:
    """Mean and RMS per component (thesis layout) over ``n`` epochs."""

    n: int
    vel_mean: FloatArray  # E, N, U m/s
    vel_rms: FloatArray
    pos_mean: FloatArray  # latitude (north), longitude (east), height, m
    pos_rms: FloatArray
    att_mean: FloatArray  # roll, pitch, heading, deg
    att_rms: FloatArray
    pos_max: FloatArray
    att_max: FloatArray

    def as_dict(self) -> dict[str, object]:
        return {
            k: (v.round(6).tolist() if isinstance(v, np.ndarray) else v) for k, v in self.__dict__.items()
        }


@dataclass
class Errors:
    gps_ns: IntArray
    vel: FloatArray  # (n, 3) E N U
    pos: FloatArray  # (n, 3) north(lat), east(lon), up
    att: FloatArray  # (n, 3) roll, pitch, heading, deg
    eps_e: FloatArray  # (n, 9) e-frame navigation error: dr, dv, psi
    rows: IntArray  # index into the solution


def errors(sol: Solution, ref: Reference, start_ns: int | None = None, end_ns: int | None = None) -> Errors:
    """Errors at the solution times the reference has (exactly, or linearly interpolated inside it)."""
    t = sol.gps_ns
    keep = (t >= ref.gps_ns[0]) & (t <= ref.gps_ns[-1])
    if start_ns is not None:
        keep &= t >= start_ns
    if end_ns is not None:
        keep &= t <= end_ns
    rows = np.flatnonzero(keep)
    if len(rows) == 0:
        raise NavError("evaluation: the solution and the reference share no time")
    tq = t[rows]
    tr = ref.gps_ns

    def at(v: FloatArray) -> FloatArray:
        return np.interp(tq.astype(np.float64), tr.astype(np.float64), v)

    lat, lon, h = at(ref.lat_rad), at(ref.lon_rad), at(ref.height_m)
    vel = np.stack([at(ref.vel_enu[:, i]) for i in range(3)], axis=1)
    roll, pitch = at(ref.roll_rad), at(ref.pitch_rad)
    hs, hc = at(np.sin(ref.heading_rad)), at(np.cos(ref.heading_rad))
    heading = np.arctan2(hs, hc)
    m_rad = earth.A_M * (1 - earth.E2) / (1 - earth.E2 * np.sin(lat) ** 2) ** 1.5
    n_rad = earth.A_M / np.sqrt(1 - earth.E2 * np.sin(lat) ** 2)
    d_n = (sol.lat_rad[rows] - lat) * (m_rad + h)
    d_e = (sol.lon_rad[rows] - lon) * (n_rad + h) * np.cos(lat)
    d_u = sol.height_m[rows] - h
    dv = sol.vel_enu[rows] - vel
    deg = 180.0 / np.pi
    d_att = np.stack(
        [
            (sol.roll_rad[rows] - roll) * deg,
            (sol.pitch_rad[rows] - pitch) * deg,
            (np.mod(sol.heading_rad[rows] - heading + np.pi, 2 * np.pi) - np.pi) * deg,
        ],
        axis=1,
    )
    # e-frame navigation error for the NEES
    pos_ref = earth.geodetic_to_ecef_array(lat, lon, h)
    c_e_l = earth.dcm_e_l_array(lat, lon)
    vel_ref = np.einsum("nij,nj->ni", c_e_l, vel)
    q_ref = dcm_to_quat(c_e_l @ dcm_l_b_from_euler(roll, pitch, yaw_from_heading(heading)))
    psi = quat_to_rotvec(quat_mult(sol.q_e_b[rows], quat_conj(q_ref)))
    eps = np.concatenate([sol.pos_e[rows] - pos_ref, sol.vel_e[rows] - vel_ref, psi], axis=1)
    return Errors(tq, dv, np.stack([d_n, d_e, d_u], axis=1), d_att, eps, rows)


def table(err: Errors) -> ErrorTable:
    def ms(a: FloatArray) -> tuple[FloatArray, FloatArray]:
        return a.mean(axis=0), np.sqrt((a**2).mean(axis=0))

    vm, vr = ms(err.vel)
    pm, prm = ms(err.pos)
    am, ar = ms(err.att)
    return ErrorTable(
        len(err.vel), vm, vr, pm, prm, am, ar, np.abs(err.pos).max(axis=0), np.abs(err.att).max(axis=0)
    )


@dataclass
class Consistency:
    epochs: int
    share_in_band: float  # two-sided 95 % band of chi-square(dof)
    share_below_upper: float
    mean_nees: float
    band: tuple[float, float]
    dof: int
    share_in_band_by_block: dict[str, float]
    # per epoch, for plots (insgps report)
    gps_ns: IntArray = field(default_factory=lambda: np.zeros(0, np.int64))
    values: FloatArray = field(default_factory=lambda: np.zeros(0))


def nees(sol: Solution, err: Errors, interval_ns: int = NS_PER_S) -> Consistency:
    """NEES of the 9 navigation states at whole multiples of ``interval_ns`` (module docstring)."""
    on = np.flatnonzero(err.gps_ns % interval_ns == 0)
    where = np.searchsorted(sol.p_nav_rows, err.rows[on])
    last = len(sol.p_nav_rows) - 1
    ok = (where <= last) & (sol.p_nav_rows[np.minimum(where, last)] == err.rows[on])
    on, where = on[ok], where[ok]
    if len(on) == 0:
        raise NavError("NEES: no epochs on the evaluation interval")
    eps = err.eps_e[on]
    p = sol.p_nav[where]
    values = np.einsum("ni,ni->n", eps, np.linalg.solve(p, eps[:, :, None])[:, :, 0])
    # here only: its import costs ~0.5 s, and insgps process without a reference has no NEES
    from scipy import stats
    lo, hi = float(stats.chi2.ppf(0.025, 9)), float(stats.chi2.ppf(0.975, 9))
    blocks = {}
    lo3, hi3 = float(stats.chi2.ppf(0.025, 3)), float(stats.chi2.ppf(0.975, 3))
    for name, sl in (("position", slice(0, 3)), ("velocity", slice(3, 6)), ("attitude", slice(6, 9))):
        e3 = eps[:, sl]
        v3 = np.einsum("ni,ni->n", e3, np.linalg.solve(p[:, sl, sl], e3[:, :, None])[:, :, 0])
        blocks[name] = float(np.mean((v3 >= lo3) & (v3 <= hi3)))
    return Consistency(
        len(values),
        float(np.mean((values >= lo) & (values <= hi))),
        float(np.mean(values <= hi)),
        float(values.mean()),
        (lo, hi),
        9,
        blocks,
        err.gps_ns[on],
        values,
    )


THESIS = {
    # Tables 6.1-6.3 (van test #1), 6.4-6.6 (van test #2), 7.2-7.4 (van test #1 with heading)
    "van1": {
        "vel_mean": [-0.000, 0.004, 0.003],
        "vel_rms": [0.033, 0.038, 0.040],
        "pos_mean": [0.461, 0.091, -1.072],
        "pos_rms": [1.173, 0.705, 1.860],
        "att_mean": [-0.007, -0.029, -0.033],
        "att_rms": [0.054, 0.070, 0.736],
    },
    "van2": {
        "vel_mean": [0.002, -0.003, 0.003],
        "vel_rms": [0.082, 0.095, 0.067],
        "pos_mean": [0.826, -2.139, -2.554],
        "pos_rms": [4.483, 3.471, 5.121],
        "att_mean": [-0.177, 0.066, 0.112],
        "att_rms": [0.185, 0.088, 0.657],
    },
    "van1_heading": {
        "vel_mean": [-0.000, -0.005, -0.001],
        "vel_rms": [0.030, 0.031, 0.030],
        "pos_mean": [0.078, 0.008, 0.809],
        "pos_rms": [0.848, 0.459, 1.458],
        "att_mean": [-0.007, -0.028, -0.075],
        "att_rms": [0.047, 0.070, 0.189],
    },
}


def markdown_tables(tab: ErrorTable, thesis: dict[str, list[float]] | None = None, digits: int = 3) -> str:
    """The three thesis-style tables (velocity, position, attitude), optionally beside the thesis."""

    def block(
        title: str,
        names: tuple[str, str, str],
        unit: str,
        mean: FloatArray,
        rms: FloatArray,
        key: str,
        digits: int,
    ) -> str:
        head = f"| {title} | " + " | ".join(names) + " |"
        lines = [
            head,
            "|---|" + "---|" * 3,
            f"| mean ({unit}) | " + " | ".join(f"{v:.{digits}f}" for v in mean) + " |",
            f"| RMS ({unit}) | " + " | ".join(f"{v:.{digits}f}" for v in rms) + " |",
        ]
        if thesis is not None:
            lines.append(
                f"| thesis mean ({unit}) | "
                + " | ".join(f"{v:.{digits}f}" for v in thesis[f"{key}_mean"])
                + " |"
            )
            lines.append(
                f"| thesis RMS ({unit}) | "
                + " | ".join(f"{v:.{digits}f}" for v in thesis[f"{key}_rms"])
                + " |"
            )
        return "\n".join(lines)

    return "\n\n".join(
        [
            block(
                "velocity",
                ("Ve error", "Vn error", "Vu error"),
                "m/s",
                tab.vel_mean,
                tab.vel_rms,
                "vel",
                digits,
            ),
            block(
                "position",
                ("latitude error", "longitude error", "height error"),
                "m",
                tab.pos_mean,
                tab.pos_rms,
                "pos",
                digits,
            ),
            block(
                "attitude",
                ("roll error", "pitch error", "heading error"),
                "deg",
                tab.att_mean,
                tab.att_rms,
                "att",
                digits,
            ),
        ]
    )
