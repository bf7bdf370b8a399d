"""The end-of-run report of ``insgps run --simulate``: what the graph produced against the truth.

- Navigation: the real-time INS output (InsState, 64 Hz) against the drive's trajectory, in the
  layout of the thesis tables (:mod:`insgps_ros.nav.filter.evaluation`: mean and RMS of the
  position, velocity and attitude errors, and the NEES of the navigation states), after
  ``settle_s`` (the filter's initialization and alignment).
- Time: the clock models the timebase published, used as the imu_sampler uses them (each from
  its reference until the next), against the simulated oscillator's truth: the error of a DAQ
  sample's GPS tag; separately inside PPS outages (holdover).
- Samples: every RawImuBlock's ``num_samples`` against the sample indices (nothing lost).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy import stats

from insgps_ros.nav import earth
from insgps_ros.nav.attitude import euler_from_dcm_l_b, heading_from_yaw, quat_to_dcm
from insgps_ros.nav.filter import states as ix
from insgps_ros.nav.filter.evaluation import ErrorTable, Reference, errors, table
from insgps_ros.nav.filter.output import Solution
from insgps_ros.nav.gpstime import NS_PER_S
from insgps_ros.nav.timing.discipline import ClockEstimate
from insgps_ros.nav.timing.oscillator import SimulatedOscillator
from insgps_ros.nav.trajectory import Trajectory

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


def solution_of(
    gps_ns: IntArray,
    pos_e: FloatArray,
    vel_e: FloatArray,
    q_e_b: FloatArray,
    cov: FloatArray,
    modes: list[str],
) -> Solution:
    """A :class:`Solution` from the real-time states (InsState): what :func:`nav_output` gives each
    row (geodetic position, ENU velocity, roll, pitch, heading, ENU sigmas), for all rows at once."""
    pos = np.asarray(pos_e, dtype=np.float64).reshape(-1, 3)
    n = len(pos)
    p = np.asarray(cov, dtype=np.float64)
    lat, lon, h = earth.ecef_to_geodetic_array(pos)
    dcm_e_l = earth.dcm_e_l_array(lat, lon)          # C_l^e per row
    dcm_l_e = np.swapaxes(dcm_e_l, -1, -2)
    dcm_l_b = dcm_l_e @ quat_to_dcm(np.asarray(q_e_b, dtype=np.float64).reshape(n, 4))
    roll, pitch, yaw = euler_from_dcm_l_b(dcm_l_b)
    vel_enu = np.einsum("nij,nj->ni", dcm_l_e, np.asarray(vel_e, dtype=np.float64).reshape(n, 3))

    def sd_enu_of(block: slice) -> FloatArray:
        cov_l = dcm_l_e @ p[:, block, block] @ dcm_e_l
        out: FloatArray = np.sqrt(np.maximum(np.diagonal(cov_l, axis1=1, axis2=2), 0.0))
        return out

    return Solution(
        np.asarray(gps_ns, dtype=np.int64),
        lat,
        lon,
        h,
        vel_enu,
        roll,
        pitch,
        heading_from_yaw(yaw),
        np.array(modes),
        np.zeros(n, np.int64),
        sd_enu_of(ix.POS),
        sd_enu_of(ix.VEL),
        sd_enu_of(ix.ATT),
        pos_e,
        vel_e,
        q_e_b,
        cov[:, : ix.ATT.stop, : ix.ATT.stop],
        np.arange(n, dtype=np.int64),
    )


def reference_of(traj: Trajectory, gps_ns: IntArray) -> Reference:
    t = traj.sample_gps(np.asarray(gps_ns, dtype=np.int64))
    return Reference(
        t.gps_ns, t.lat_rad, t.lon_rad, t.height_m, t.vel_l, t.roll_rad, t.pitch_rad, t.heading_rad
    )


@dataclass(frozen=True)
class NavReport:
    table: ErrorTable
    nees_in_band: float
    nees_below_upper: float
    epochs: int


def navigation_report(traj: Trajectory, sol: Solution, settle_s: float) -> NavReport:
    start = int(sol.gps_ns[0]) + round(settle_s * NS_PER_S)
    end = min(int(sol.gps_ns[-1]), traj.start_gps_ns + round(traj.duration_s * NS_PER_S))
    keep = (sol.gps_ns >= start) & (sol.gps_ns <= end)
    if not np.any(keep):
        raise ValueError(f"no real-time output after the {settle_s:g} s settling time")
    ref = reference_of(traj, sol.gps_ns[keep])
    err = errors(sol, ref, start, end)
    # NEES of the 9 navigation states once a second (the 64 Hz outputs are not on whole seconds)
    on = np.flatnonzero(np.diff(err.gps_ns // NS_PER_S, prepend=err.gps_ns[0] // NS_PER_S - 1) > 0)
    # p_nav holds the covariance of the rows p_nav_rows only (every row for solution_of, the whole
    # seconds for the offline filter): look the rows up, take the epochs that have one
    where = np.searchsorted(sol.p_nav_rows, err.rows[on])
    last = len(sol.p_nav_rows) - 1
    has = (where <= last) & (sol.p_nav_rows[np.minimum(where, last)] == err.rows[on])
    on, where = on[has], where[has]
    if len(on) == 0:
        raise ValueError("no output with a covariance after the settling time (NEES)")
    eps = err.eps_e[on]
    p = sol.p_nav[where]
    values = np.einsum("ni,ni->n", eps, np.linalg.solve(p, eps[:, :, None])[:, :, 0])
    lo, hi = float(stats.chi2.ppf(0.025, 9)), float(stats.chi2.ppf(0.975, 9))
    return NavReport(
        table(err),
        float(np.mean((values >= lo) & (values <= hi))),
        float(np.mean(values <= hi)),
        len(err.gps_ns),
    )


@dataclass(frozen=True)
class TimeReport:
    rms_us: float
    max_us: float
    holdover_max_us: float | None  # inside PPS outages
    holdover_end_us: float | None  # at the end of the longest outage
    models: int


def time_report(
    models: list[ClockEstimate],
    osc: SimulatedOscillator,
    outages_s: list[tuple[float, float]],
    settle_s: float = 20.0,
    per_interval: int = 8,
) -> TimeReport:
    """Tag errors when each model is used from its reference to the next one's."""
    models = sorted(models, key=lambda m: m.reference_local_ns)
    errs, hold = [], []
    end_err: float | None = None
    first_local = models[0].reference_local_ns if models else 0
    longest = max(outages_s, key=lambda o: o[1]) if outages_s else None
    for m, nxt in itertools.pairwise(models):
        if m.reference_local_ns - first_local < settle_s * NS_PER_S:
            continue
        local = np.linspace(m.reference_local_ns, nxt.reference_local_ns, per_interval + 1)[1:].astype(
            np.int64
        )
        truth = osc.gps_ns(local)
        tagged = m.gps_ns_array(local)
        e = (tagged - truth) / 1e3
        since = (truth - osc.epoch_gps_ns) / NS_PER_S
        inside = np.zeros(len(local), bool)
        for start, dur in outages_s:
            inside |= (since >= start + 1.5) & (since < start + dur)
        errs.append(e[~inside])
        hold.append(e[inside])
        if longest is not None and inside.any():
            at_end = inside & (since >= longest[0] + longest[1] - 2.0)
            if at_end.any():
                end_err = float(np.max(np.abs(e[at_end])))
    all_e = np.concatenate(errs) if errs else np.empty(0)
    all_h = np.concatenate(hold) if hold else np.empty(0)
    return TimeReport(
        float(np.sqrt(np.mean(all_e**2))) if len(all_e) else float("nan"),
        float(np.max(np.abs(all_e))) if len(all_e) else float("nan"),
        float(np.max(np.abs(all_h))) if len(all_h) else None,
        end_err,
        len(models),
    )


@dataclass(frozen=True)
class SampleReport:
    blocks: int
    samples: int
    index_span: int  # last index + n - first index: what the DAQ took
    lost: int
    sequence_gaps: int


def sample_report(sequence: IntArray, first_index: IntArray, num_samples: IntArray) -> SampleReport:
    order = np.argsort(sequence)
    seq, idx, n = sequence[order], first_index[order], num_samples[order]
    span = int(idx[-1] + n[-1] - idx[0]) if len(idx) else 0
    total = int(n.sum())
    return SampleReport(len(seq), total, span, span - total, int(np.count_nonzero(np.diff(seq) != 1)))
