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
