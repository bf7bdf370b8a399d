"""What the forward filter keeps for the smoother and the output: per epoch and per mechanization step.

Per epoch k (a GPS/heading update, a reset, or a virtual epoch that only stores the covariance,
at most ``max_propagation_interval_s`` apart): the transition matrix from epoch k-1, the prior and
posterior covariance, the correction applied (the error of the prior nominal relative to the
posterior nominal), the mode and the satellites. Per mechanization step: the nominal state at its
end. At an epoch the nominal is stored twice at the same time: before the update ("pre", the end
of segment k-1) and after it ("post", the start of segment k). That is all the RTS smoother needs
(no per-step matrices): its memory is O(epochs x 17^2) plus the nominal trajectory itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from insgps_ros.nav.filter import states as ix

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@dataclass
class EpochRecord:
    gps_ns: int
    kind: str  # "gnss", "heading", "virtual", "reset", "start"
    phi: FloatArray  # from the previous epoch to this one (17 x 17)
    p_prior: FloatArray
    p_post: FloatArray
    dx: FloatArray  # prior nominal minus posterior nominal, error-state coordinates
    mode: str  # solution label from this epoch on
    num_sats: int
    chain_break: bool = False  # a reset: the smoother does not smooth across it
    post_nav: FloatArray | None = None  # posterior nominal: pos_e, vel_e, q_e_b (10,)


class _Rows:
    """Rows of fixed width in one preallocated array, doubled when full (amortized O(1) appends).

    ``np.empty`` of the capacity costs address space only: a page becomes resident when a row is
    written to it, so a generous capacity hint (the post-mission run knows its IMU rows and GNSS
    epochs) means no copy at all and no memory beyond the rows written."""

    def __init__(self, shape: tuple[int, ...], dtype: type, capacity: int) -> None:
        self.data: npt.NDArray[np.generic] = np.empty((max(capacity, 1), *shape), dtype=dtype)
        self.n = 0

    def reserve(self, extra: int) -> None:
        need = self.n + extra
        if need > len(self.data):
            grown = np.empty((max(need, 2 * len(self.data)), *self.data.shape[1:]), dtype=self.data.dtype)
            grown[: self.n] = self.data[: self.n]
            self.data = grown

    def add(self, a: npt.ArrayLike) -> None:
        a = np.asarray(a)
        k = 1 if a.ndim == self.data.ndim - 1 else len(a)
        self.reserve(k)
        self.data[self.n : self.n + k] = a
        self.n += k

    def view(self) -> npt.NDArray[np.generic]:
        return self.data[: self.n]


class ForwardRecord:
    """The forward pass: epochs and the nominal trajectory (see the module docstring).

    The per-epoch matrices (Phi, P-, P+) and dx are written into stacked arrays as the epochs are
    added, and the nominal samples into one array per quantity: :meth:`epoch_arrays` and
    :meth:`trajectory` are views, nothing is copied or kept twice. ``epochs`` keeps the small
    per-epoch facts (time, kind, mode, satellites, chain break, posterior nominal) whose
    ``phi``/``p_prior``/``p_post`` are views into the stacked arrays (valid until the next epoch
    is added; change them with :meth:`amend_last`)."""

    def __init__(self, epoch_capacity: int = 16, sample_capacity: int = 1024) -> None:
        self.epochs: list[EpochRecord] = []
        n = ix.N_STATES
        self._phi = _Rows((n, n), np.float64, epoch_capacity)
        self._p_prior = _Rows((n, n), np.float64, epoch_capacity)
        self._p_post = _Rows((n, n), np.float64, epoch_capacity)
        self._dx = _Rows((n,), np.float64, epoch_capacity)
        self._t = _Rows((), np.int64, sample_capacity)
        self._pos = _Rows((3,), np.float64, sample_capacity)
        self._vel = _Rows((3,), np.float64, sample_capacity)
        self._q = _Rows((4,), np.float64, sample_capacity)
        self._seg = _Rows((), np.int64, sample_capacity)

    def add_samples(
        self, gps_ns: IntArray, pos: FloatArray, vel: FloatArray, q: FloatArray, segment: int
    ) -> None:
        if len(gps_ns) == 0:
            return
        self._t.add(gps_ns)
        self._pos.add(pos)
        self._vel.add(vel)
        self._q.add(q)
        self._seg.reserve(len(gps_ns))
        self._seg.data[self._seg.n : self._seg.n + len(gps_ns)] = segment
        self._seg.n += len(gps_ns)

    def add_epoch(self, rec: EpochRecord) -> int:
        k = len(self.epochs)
        for rows, value in ((self._phi, rec.phi), (self._p_prior, rec.p_prior), (self._p_post, rec.p_post),
                            (self._dx, rec.dx)):
            rows.add(value)
        self.epochs.append(rec)
        self._point(k)
        return k

    def _point(self, k: int) -> None:
        rec = self.epochs[k]
        rec.phi, rec.p_prior, rec.p_post = self._phi.data[k], self._p_prior.data[k], self._p_post.data[k]

    def amend_last(self, p_prior: FloatArray | None = None, p_post: FloatArray | None = None,
                   chain_break: bool | None = None) -> None:
        """Change the last epoch's covariances or chain break after it was added."""
        k = len(self.epochs) - 1
        if p_prior is not None:
            self._p_prior.data[k] = p_prior
        if p_post is not None:
            self._p_post.data[k] = p_post
        if chain_break is not None:
            self.epochs[k].chain_break = chain_break
        self._point(k)

    def trajectory(self) -> Trajectory:
        return Trajectory(
            np.asarray(self._t.view(), dtype=np.int64),
            np.asarray(self._pos.view()),
            np.asarray(self._vel.view()),
            np.asarray(self._q.view()),
            np.asarray(self._seg.view(), dtype=np.int64),
        )

    def epoch_arrays(self) -> EpochArrays:
        """The epochs stacked (views of the stored arrays)."""
        return EpochArrays(
            np.array([e.gps_ns for e in self.epochs], dtype=np.int64),
            np.asarray(self._phi.view()),
            np.asarray(self._p_prior.view()),
            np.asarray(self._p_post.view()),
            np.asarray(self._dx.view()),
            [e.mode for e in self.epochs],
            np.array([e.num_sats for e in self.epochs], dtype=np.int64),
            np.array([e.chain_break for e in self.epochs], dtype=bool),
        )


@dataclass
class Trajectory:
    """Nominal states with the index of the epoch whose segment each belongs to."""

    gps_ns: IntArray
    pos_e: FloatArray
    vel_e: FloatArray
    q_e_b: FloatArray
    segment: IntArray

    def __len__(self) -> int:
        return len(self.gps_ns)


@dataclass
class EpochArrays:
    gps_ns: IntArray
    phi: FloatArray
    p_prior: FloatArray
    p_post: FloatArray
    dx: FloatArray
    mode: list[str]
    num_sats: IntArray
    chain_break: npt.NDArray[np.bool_]

    def __len__(self) -> int:
        return len(self.gps_ns)


def splice(second: ForwardRecord, first: ForwardRecord, k2: int, k1: int
           ) -> list[tuple[Trajectory, EpochArrays]]:
    """The second pass up to its epoch ``k2`` joined to the first pass from its epoch ``k1`` (same
    time), as two smoothing spans: the joint epoch is a chain break (the first pass's nominal is not
    the second's propagation), so the smoother never crosses it and each span is smoothed on its own,
    which is exactly the smoothing of the joined sequence. Span 1: the second pass's epochs 0..k2
    (k2 with the second pass's prior, marked as the break) and its nominal of segments < k2; span
    2: the first pass's epochs from k1 and its nominal of segments >= k1 (renumbered from 0). Views
    of the stored arrays: nothing of the two passes is copied but the segment numbers."""
    e2, e1 = second.epoch_arrays(), first.epoch_arrays()
    if e2.gps_ns[k2] != e1.gps_ns[k1]:
        raise ValueError(f"splice: epochs at {e2.gps_ns[k2]} and {e1.gps_ns[k1]} differ")
    t2, t1 = second.trajectory(), first.trajectory()
    brk2 = e2.chain_break[: k2 + 1].copy()
    brk2[k2] = True
    head = EpochArrays(e2.gps_ns[: k2 + 1], e2.phi[: k2 + 1], e2.p_prior[: k2 + 1], e2.p_post[: k2 + 1],
                       e2.dx[: k2 + 1], e2.mode[: k2 + 1], e2.num_sats[: k2 + 1], brk2)
    brk1 = e1.chain_break[k1:].copy()
    brk1[0] = True
    tail = EpochArrays(e1.gps_ns[k1:], e1.phi[k1:], e1.p_prior[k1:], e1.p_post[k1:], e1.dx[k1:],
                       e1.mode[k1:], e1.num_sats[k1:], brk1)
    n2 = int(np.searchsorted(t2.segment, k2, side="left"))      # segments are non-decreasing
    n1 = int(np.searchsorted(t1.segment, k1, side="left"))
    traj2 = Trajectory(t2.gps_ns[:n2], t2.pos_e[:n2], t2.vel_e[:n2], t2.q_e_b[:n2], t2.segment[:n2])
    traj1 = Trajectory(t1.gps_ns[n1:], t1.pos_e[n1:], t1.vel_e[n1:], t1.q_e_b[n1:], t1.segment[n1:] - k1)
    return [(traj2, head), (traj1, tail)]


def _nav_difference(a: FloatArray, b: FloatArray) -> FloatArray:
    from insgps_ros.nav.attitude import quat_conj, quat_mult, quat_to_rotvec

    dx = np.zeros(ix.N_STATES)
    dx[ix.POS] = a[0:3] - b[0:3]
    dx[ix.VEL] = a[3:6] - b[3:6]
    dx[ix.ATT] = quat_to_rotvec(quat_mult(a[6:10], quat_conj(b[6:10])))
    return dx
