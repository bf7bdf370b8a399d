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

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from insgps_ros.nav.filter import states as ix

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


_DROPPED = np.empty((0, 0))   # a stacked epoch's matrices live in EpochArrays only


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


class _Chunks:
    """Growable arrays in chunks (one concatenation at the end)."""

    def __init__(self, width: int, dtype: type = np.float64) -> None:
        self.parts: list[npt.NDArray[np.generic]] = []
        self.width = width
        self.dtype = dtype

    def add(self, a: npt.NDArray[np.generic]) -> None:
        self.parts.append(
            np.asarray(a, dtype=self.dtype).reshape(-1, self.width)
            if self.width
            else np.asarray(a, dtype=self.dtype).reshape(-1)
        )

    def array(self) -> npt.NDArray[np.generic]:
        if not self.parts:
            return np.empty((0, self.width) if self.width else 0, dtype=self.dtype)
        return np.concatenate(self.parts)


@dataclass
class ForwardRecord:
    """The forward pass: epochs and the nominal trajectory (see the module docstring)."""

    epochs: list[EpochRecord] = field(default_factory=list)
    _t: _Chunks = field(default_factory=lambda: _Chunks(0, np.int64))
    _pos: _Chunks = field(default_factory=lambda: _Chunks(3))
    _vel: _Chunks = field(default_factory=lambda: _Chunks(3))
    _q: _Chunks = field(default_factory=lambda: _Chunks(4))
    _seg: _Chunks = field(default_factory=lambda: _Chunks(0, np.int64))
    _arrays: EpochArrays | None = None

    def add_samples(
        self, gps_ns: IntArray, pos: FloatArray, vel: FloatArray, q: FloatArray, segment: int
    ) -> None:
        if len(gps_ns) == 0:
            return
        self._t.add(gps_ns)
        self._pos.add(pos)
        self._vel.add(vel)
        self._q.add(q)
        self._seg.add(np.full(len(gps_ns), segment, dtype=np.int64))

    def add_epoch(self, rec: EpochRecord) -> int:
        self.epochs.append(rec)
        return len(self.epochs) - 1

    def trajectory(self) -> Trajectory:
        return Trajectory(
            np.asarray(self._t.array(), dtype=np.int64),
            np.asarray(self._pos.array()),
            np.asarray(self._vel.array()),
            np.asarray(self._q.array()),
            np.asarray(self._seg.array(), dtype=np.int64),
        )

    def epoch_arrays(self) -> EpochArrays:
        """The epochs stacked (computed once; the per-epoch matrices are then dropped to save memory)."""
        if self._arrays is not None and len(self._arrays) == len(self.epochs):
            return self._arrays
        n = len(self.epochs)
        out = EpochArrays(
            np.array([e.gps_ns for e in self.epochs], dtype=np.int64),
            np.empty((n, ix.N_STATES, ix.N_STATES)),
            np.empty((n, ix.N_STATES, ix.N_STATES)),
            np.empty((n, ix.N_STATES, ix.N_STATES)),
            np.empty((n, ix.N_STATES)),
            [e.mode for e in self.epochs],
            np.array([e.num_sats for e in self.epochs]),
            np.array([e.chain_break for e in self.epochs], dtype=bool),
        )
        for i, e in enumerate(self.epochs):
            out.phi[i], out.p_prior[i], out.p_post[i], out.dx[i] = e.phi, e.p_prior, e.p_post, e.dx
            e.phi = e.p_prior = e.p_post = _DROPPED
        self._arrays = out
        return out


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


def splice(second: ForwardRecord, first: ForwardRecord, k2: int, k1: int) -> tuple[Trajectory, EpochArrays]:
    """The second pass up to its epoch ``k2`` joined to the first pass from its epoch ``k1`` (same
    time): the joint epoch keeps the second pass's prior and takes the first pass's posterior, a
    chain break for the smoother (the first pass's nominal is not the second's propagation)."""
    e2, e1 = second.epoch_arrays(), first.epoch_arrays()
    if e2.gps_ns[k2] != e1.gps_ns[k1]:
        raise ValueError(f"splice: epochs at {e2.gps_ns[k2]} and {e1.gps_ns[k1]} differ")
    t2, t1 = second.trajectory(), first.trajectory()
    post1 = first.epochs[k1].post_nav
    pre2 = _pre_nav(t2, k2)
    dx = e2.dx[k2].copy() if post1 is None or pre2 is None else _nav_difference(pre2, post1)

    def cat(a: npt.NDArray[np.float64], b: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        return np.concatenate([a[:k2], b[k1:]])

    phi = cat(e2.phi, e1.phi)
    p_prior = cat(e2.p_prior, e1.p_prior)
    phi[k2], p_prior[k2] = e2.phi[k2], e2.p_prior[k2]
    dxs = cat(e2.dx, e1.dx)
    dxs[k2] = dx
    brk = np.concatenate([e2.chain_break[:k2], e1.chain_break[k1:]])
    brk[k2] = True
    epochs = EpochArrays(
        np.concatenate([e2.gps_ns[:k2], e1.gps_ns[k1:]]),
        phi,
        p_prior,
        cat(e2.p_post, e1.p_post),
        dxs,
        [*e2.mode[:k2], *e1.mode[k1:]],
        np.concatenate([e2.num_sats[:k2], e1.num_sats[k1:]]),
        np.asarray(brk, dtype=bool),
    )
    m2 = t2.segment < k2
    m1 = t1.segment >= k1
    traj = Trajectory(
        np.concatenate([t2.gps_ns[m2], t1.gps_ns[m1]]),
        np.concatenate([t2.pos_e[m2], t1.pos_e[m1]]),
        np.concatenate([t2.vel_e[m2], t1.vel_e[m1]]),
        np.concatenate([t2.q_e_b[m2], t1.q_e_b[m1]]),
        np.concatenate([t2.segment[m2], t1.segment[m1] - k1 + k2]),
    )
    return traj, epochs


def _pre_nav(t: Trajectory, k: int) -> FloatArray | None:
    """The last nominal of segment k-1: the prior nominal at epoch k."""
    idx = np.flatnonzero(t.segment == k - 1)
    if len(idx) == 0:
        return None
    i = int(idx[-1])
    return np.concatenate([t.pos_e[i], t.vel_e[i], t.q_e_b[i]])


def _nav_difference(a: FloatArray, b: FloatArray) -> FloatArray:
    from insgps_ros.nav.attitude import quat_conj, quat_mult, quat_to_rotvec

    dx = np.zeros(ix.N_STATES)
    dx[ix.POS] = a[0:3] - b[0:3]
    dx[ix.VEL] = a[3:6] - b[3:6]
    dx[ix.ATT] = quat_to_rotvec(quat_mult(a[6:10], quat_conj(b[6:10])))
    return dx
