"""Kalman measurement update (eqs. 5.5-5.7 in Joseph form) with the innovation gate of eq. 5.20.

A :class:`MeasurementSet` holds the innovations z = observed - predicted (eqs. 5.14, 5.15), the
design matrix H (dz/d error state), the full measurement covariance R and, for measurements that
share error sources (double differences share the reference satellite), a fault matrix: column s
is the effect on the rows of a unit blunder of source s (satellite s). Gate, per measurement type:

1. eq. 5.20 on every row: |z_i| <= k sqrt(S_ii), S = H P H^T + R, k the type's gate (sigmas).
   When R is inflated for time-correlated errors (the DD pseudoranges: the update must not average
   correlated multipath as if it were white), the gate uses the epoch's own noise instead
   (``r_gate``): the inflation is about what many epochs together are worth, not about how far
   one epoch may spread, and an inflated gate would let 20 m reflections through;
1b. for a set flagged ``w_test`` (the undifferenced pseudoranges and range rates of the first
   single-receiver epoch after a mode switch or a receiver-clock reset) also Baarda's w-test below
   on every source: the fresh clock state has a loose prior (100 m) common to all rows, so the
   row test of 1. sees S_ii dominated by the clock and passes a 150 m satellite-clock error, which
   the update would then share out between clock and position. w_s uses the full S, so the common
   mode is taken out and the blunder stands out against the rows' own noise. It needs three
   sources at least (with two, a common-mode nuisance makes both w equal: not identifiable);
2. when a row fails, the blunder is attributed to one source with Baarda's w-test,
   w_s = f_s^T S^-1 z / sqrt(f_s^T S^-1 f_s), the largest |w_s| wins; that source is removed by
   projecting the rows onto the complement of f_s (for a satellite: its DD row is dropped; for
   the reference satellite: the set is re-referenced to another satellite, the other
   satellites' rows are kept), and the test is repeated. A 50 m blunder on the reference therefore
   costs one satellite, not the epoch. Rows without a fault matrix come from one source (a
   receiver's position or velocity fix, a heading) and are rejected together. At most
   ``max_rejected`` sources go per epoch; when more would have to, the state rather than the
   satellites is suspect and the whole set is rejected (counted; repeated whole rejections of the
   position measurements make the caller reset from GNSS).

The update is then one batch over the accepted rows with their full covariance (Joseph form,
P = (I - K H) P (I - K H)^T + K R K^T, symmetrized). Innovations, their covariance, the normalized
innovations and the normalized distance z^T S^-1 z are kept in the :class:`UpdateResult`.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from insgps_ros.nav.errors import NavError

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True)
class MeasurementSet:
    """Linearized measurements of one type at one epoch: z = H dx + v, v ~ N(0, R)."""

    kind: str
    gps_ns: int
    z: FloatArray
    h: FloatArray
    r: FloatArray
    labels: tuple[str, ...]
    faults: FloatArray | None = None  # (rows, sources)
    sources: tuple[str, ...] = ()
    r_gate: FloatArray | None = None  # the epoch's own noise for the gate when R is inflated
    # also gate on Baarda's w of every source (module docstring, 1b): the rows share a loosely known
    # state (a freshly reset receiver clock) in which one source's blunder hides from the row test
    w_test: bool = False

    def __post_init__(self) -> None:
        n = len(self.z)
        if self.h.shape[0] != n or self.r.shape != (n, n) or len(self.labels) != n:
            raise NavError(
                f"{self.kind} at GPS ns {self.gps_ns}: inconsistent shapes z {self.z.shape}, "
                f"H {self.h.shape}, R {self.r.shape}, {len(self.labels)} labels"
            )
        if self.faults is not None and self.faults.shape != (n, len(self.sources)):
            raise NavError(
                f"{self.kind}: fault matrix {self.faults.shape} does not match {n} rows and "
                f"{len(self.sources)} sources"
            )
        if not (np.all(np.isfinite(self.z)) and np.all(np.isfinite(self.h)) and np.all(np.isfinite(self.r))):
            raise NavError(f"{self.kind} at GPS ns {self.gps_ns}: non-finite innovation, H or R")

    def __len__(self) -> int:
        return len(self.z)

    def project(self, t: FloatArray, labels: tuple[str, ...], keep_sources: list[int]) -> MeasurementSet:
        faults = None if self.faults is None else (t @ self.faults)[:, keep_sources]
        return MeasurementSet(
            self.kind,
            self.gps_ns,
            t @ self.z,
            t @ self.h,
            t @ self.r @ t.T,
            labels,
            faults,
            tuple(self.sources[i] for i in keep_sources),
            None if self.r_gate is None else t @ self.r_gate @ t.T,
            self.w_test,
        )


@dataclass
class UpdateResult:
    """What one update did (diagnostics, tests, the report)."""

    kind: str
    gps_ns: int
    labels: tuple[str, ...]  # accepted rows
    z: FloatArray  # accepted innovations
    s: FloatArray  # their covariance H P H^T + R
    normalized: FloatArray  # z_i / sqrt(S_ii)
    nis: float  # z^T S^-1 z of the accepted rows
    rejected_sources: list[str] = field(default_factory=list)
    rejected_rows: list[str] = field(default_factory=list)
    offered_rows: int = 0
    dx: FloatArray | None = None

    @property
    def accepted_rows(self) -> int:
        return len(self.z)

    @property
    def sigma(self) -> FloatArray:
        """sqrt(S_ii) of the accepted rows (negative round-off clipped to 0)."""
        out: FloatArray = np.sqrt(np.maximum(np.diag(np.atleast_2d(self.s)), 0.0))
        return out


@dataclass(frozen=True, slots=True)
class UpdateSummary:
    """What a post-mission run keeps of an :class:`UpdateResult` for every update: the accepted
    rows' innovations, sigmas sqrt(S_ii) and normalized innovations (innovations.csv, the report,
    the tests), the normalized distance and the rejections; not S, dx or the per-update objects.

    ~0.5 kB per update against ~2 kB (S, five arrays, a dict per object, a string per label):
    0.2 MB per minute of a 1 Hz DD run (2026-12-20). The three row arrays are one (3, rows) array;
    the labels are interned (the same satellite pairs recur every epoch)."""

    kind: str
    gps_ns: int
    labels: tuple[str, ...]
    rows: FloatArray                    # (3, accepted rows): z, sigma, normalized
    nis: float
    rejected_sources: tuple[str, ...] = ()
    rejected_rows: tuple[str, ...] = ()
    offered_rows: int = 0

    @classmethod
    def of(cls, r: UpdateResult) -> UpdateSummary:
        rows = np.empty((3, len(r.z)))
        rows[0] = r.z
        rows[1] = r.sigma
        rows[2] = r.normalized
        return cls(sys.intern(r.kind), r.gps_ns, tuple(sys.intern(x) for x in r.labels), rows, r.nis,
                   tuple(r.rejected_sources), tuple(r.rejected_rows), r.offered_rows)

    @property
    def z(self) -> FloatArray:
        out: FloatArray = self.rows[0]
        return out

    @property
    def sigma(self) -> FloatArray:
        out: FloatArray = self.rows[1]
        return out

    @property
    def normalized(self) -> FloatArray:
        out: FloatArray = self.rows[2]
        return out

    @property
    def accepted_rows(self) -> int:
        return int(self.rows.shape[1])


def innovation_covariance(p: FloatArray, m: MeasurementSet, for_gate: bool = False) -> FloatArray:
    r = m.r_gate if for_gate and m.r_gate is not None else m.r
    s: FloatArray = m.h @ p @ m.h.T + r
    return 0.5 * (s + s.T)


def _without_source(m: MeasurementSet, s: int) -> MeasurementSet | None:
    """Project out source ``s`` (a column of the fault matrix); None when no row is left."""
    assert m.faults is not None
    f = m.faults[:, s]
    touched = np.flatnonzero(np.abs(f) > 0.0)
    keep = [i for i in range(len(m.sources)) if i != s]
    if len(touched) == 0:
        return m.project(np.eye(len(m)), m.labels, keep)
    if len(touched) == 1:
        rows = [i for i in range(len(m)) if i != touched[0]]
        if not rows:
            return None
        return m.project(np.eye(len(m))[rows], tuple(m.labels[i] for i in rows), keep)
    if len(touched) < 2:
        return None
    # a source in several rows (the reference satellite): difference the rows against one of them
    pivot = int(touched[0])
    rows = [i for i in range(len(m)) if i != pivot]
    t = np.zeros((len(rows), len(m)))
    for r, i in enumerate(rows):
        t[r, i] = 1.0
        t[r, pivot] = -f[i] / f[pivot]
    new_ref = m.labels[pivot].split("-")[0]
    labels = tuple(f"{m.labels[i].split('-')[0]}-{new_ref}" if abs(f[i]) > 0 else m.labels[i] for i in rows)
    if len(rows) == 0:
        return None
    return m.project(t, labels, keep)


def _w_statistics(s: FloatArray, z: FloatArray, faults: FloatArray) -> FloatArray:
    """|w_s| = |f_s^T S^-1 z| / sqrt(f_s^T S^-1 f_s) for every source s (Baarda's w-test)."""
    sinv_z = np.linalg.solve(s, z)
    sinv_f = np.linalg.solve(s, faults)
    num = faults.T @ sinv_z
    den = np.einsum("ij,ij->j", faults, sinv_f)
    with np.errstate(divide="ignore", invalid="ignore"):
        w: FloatArray = np.where(den > 0.0, np.abs(num) / np.sqrt(den), 0.0)
    return w


def gate(
    p: FloatArray, m: MeasurementSet, k_sigma: float, max_rejected: int = 1000
) -> tuple[MeasurementSet | None, list[str], list[str]]:
    """Eq. 5.20 with blunder attribution (module docstring).

    Returns (accepted set or None, rejected sources, rejected row labels).
    """
    rejected_sources: list[str] = []
    rejected_rows: list[str] = []
    cur: MeasurementSet | None = m
    while cur is not None and len(cur):
        if len(rejected_sources) + len(rejected_rows if cur.faults is None else []) > max_rejected:
            return None, rejected_sources, [*rejected_rows, *cur.labels]
        s = innovation_covariance(p, cur, for_gate=True)
        norm = cur.z / np.sqrt(np.diag(s))
        fails = bool(np.any(np.abs(norm) > k_sigma))
        w: FloatArray | None = None
        if cur.w_test and cur.faults is not None and cur.faults.shape[1] >= 3:
            w = _w_statistics(s, cur.z, cur.faults)
            fails = fails or bool(np.max(w) > k_sigma)
        if not fails:
            return cur, rejected_sources, rejected_rows
        if cur.faults is not None and cur.faults.shape[1] > 0:
            if w is None:
                w = _w_statistics(s, cur.z, cur.faults)
            worst = int(np.argmax(w))
            rejected_sources.append(cur.sources[worst])
            before = set(cur.labels)
            cur = _without_source(cur, worst)
            after = set() if cur is None else set(cur.labels)
            rejected_rows.extend(sorted(before - after))
        else:
            # one source for all rows (a receiver's position or velocity fix, a heading): a fix
            # that fails in one axis is not trusted in the others
            rejected_rows.extend(cur.labels)
            return None, rejected_sources, rejected_rows
    return None, rejected_sources, rejected_rows


def joseph_update(p: FloatArray, m: MeasurementSet) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(dx, P+, S) of the update from a zero prior error state (closed-loop filter)."""
    s = innovation_covariance(p, m)
    ph = m.h @ p
    try:
        k = np.linalg.solve(s, ph).T
    except np.linalg.LinAlgError as err:
        raise NavError(f"{m.kind} at GPS ns {m.gps_ns}: innovation covariance singular") from err
    dx = k @ m.z
    i_kh = np.eye(p.shape[0]) - k @ m.h
    p_new = i_kh @ p @ i_kh.T + k @ m.r @ k.T
    return dx, 0.5 * (p_new + p_new.T), s


def update(
    p: FloatArray, m: MeasurementSet, k_sigma: float, max_rejected: int = 1000
) -> tuple[FloatArray, FloatArray, UpdateResult]:
    """Gate then update. Returns (dx, P+, result); dx is zero and P unchanged when nothing passed."""
    accepted, bad_sources, bad_rows = gate(p, m, k_sigma, max_rejected)
    if accepted is None or len(accepted) == 0:
        res = UpdateResult(
            m.kind,
            m.gps_ns,
            (),
            np.empty(0),
            np.empty((0, 0)),
            np.empty(0),
            math.nan,
            bad_sources,
            bad_rows,
            len(m),
        )
        return np.zeros(p.shape[0]), p, res
    dx, p_new, s = joseph_update(p, accepted)
    norm = accepted.z / np.sqrt(np.diag(s))
    nis = float(accepted.z @ np.linalg.solve(s, accepted.z))
    res = UpdateResult(
        m.kind, m.gps_ns, accepted.labels, accepted.z, s, norm, nis, bad_sources, bad_rows, len(m), dx
    )
    return dx, p_new, res


def update_many(
    p: FloatArray, sets: list[tuple[MeasurementSet, float]], max_rejected: int = 1000
) -> tuple[FloatArray, FloatArray, list[UpdateResult]]:
    """Several measurement types of one epoch: each gated on its own (with its own gate, sigmas),
    then one joint Joseph update of everything accepted (their errors are independent, so R is
    block diagonal). Same result as updating one type after the other at the same nominal."""
    accepted: list[MeasurementSet] = []
    info: list[tuple[MeasurementSet, MeasurementSet | None, list[str], list[str]]] = []
    for m, k_sigma in sets:
        acc, bad_sources, bad_rows = gate(p, m, k_sigma, max_rejected)
        info.append((m, acc if acc is not None and len(acc) else None, bad_sources, bad_rows))
        if acc is not None and len(acc):
            accepted.append(acc)
    results: list[UpdateResult] = []
    if not accepted:
        for m, _, bs, br in info:
            results.append(
                UpdateResult(
                    m.kind, m.gps_ns, (), np.empty(0), np.empty((0, 0)), np.empty(0), math.nan, bs, br, len(m)
                )
            )
        return np.zeros(p.shape[0]), p, results
    n = [len(a) for a in accepted]
    r = np.zeros((sum(n), sum(n)))
    i = 0
    for a in accepted:
        r[i : i + len(a), i : i + len(a)] = a.r
        i += len(a)
    joint = MeasurementSet(
        "joint",
        accepted[0].gps_ns,
        np.concatenate([a.z for a in accepted]),
        np.vstack([a.h for a in accepted]),
        r,
        tuple(lb for a in accepted for lb in a.labels),
    )
    dx, p_new, s = joseph_update(p, joint)
    i = 0
    for m, acc, bs, br in info:
        if acc is None:
            results.append(
                UpdateResult(
                    m.kind, m.gps_ns, (), np.empty(0), np.empty((0, 0)), np.empty(0), math.nan, bs, br, len(m)
                )
            )
            continue
        blk = slice(i, i + len(acc))
        s_i = s[blk, blk]
        i += len(acc)
        nis = float(acc.z @ np.linalg.solve(s_i, acc.z))
        results.append(
            UpdateResult(
                m.kind,
                m.gps_ns,
                acc.labels,
                acc.z,
                s_i,
                acc.z / np.sqrt(np.diag(s_i)),
                nis,
                bs,
                br,
                len(m),
                dx,
            )
        )
    return dx, p_new, results
