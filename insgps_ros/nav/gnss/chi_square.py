"""Chi-square test thresholds without importing scipy.stats.

``scipy.stats`` takes 0.6-0.9 s to import on this machine (measured with ``python -X importtime``):
more than RTKLIB needs for a whole DGPS run of static_pair, and every ``insgps gnss`` paid it for
one function, the chi-square quantile of the FDE global test. This module computes it from the
regularized incomplete gamma function (series below a + 1, Lentz's continued fraction above,
Numerical Recipes 3rd ed. section 6.2) with a safeguarded Newton iteration on the quantile; the
tests compare it with ``scipy.stats.chi2.isf`` to 1e-10 relative over dof 1..200.
"""

from __future__ import annotations

import math
from functools import lru_cache
from statistics import NormalDist

_EPS = 1.0e-15
_TINY = 1.0e-300
_MAX_TERMS = 10_000


def _lower_series(a: float, x: float) -> float:
    """P(a, x) by its series (x < a + 1)."""
    term = total = 1.0 / a
    ap = a
    for _ in range(_MAX_TERMS):
        ap += 1.0
        term *= x / ap
        total += term
        if abs(term) < abs(total) * _EPS:
            break
    return total * math.exp(-x + a * math.log(x) - math.lgamma(a))


def _upper_fraction(a: float, x: float) -> float:
    """Q(a, x) by its continued fraction (x >= a + 1), modified Lentz."""
    b = x + 1.0 - a
    c = 1.0 / _TINY
    d = 1.0 / b
    h = d
    for i in range(1, _MAX_TERMS):
        an = -i * (i - a)
        b += 2.0
        d = an * d + b
        d = _TINY if abs(d) < _TINY else d
        c = b + an / c
        c = _TINY if abs(c) < _TINY else c
        d = 1.0 / d
        delta = d * c
        h *= delta
        if abs(delta - 1.0) < _EPS:
            break
    return math.exp(-x + a * math.log(x) - math.lgamma(a)) * h


def chi2_sf(x: float, dof: int) -> float:
    """P(X > x) for X chi-square with ``dof`` degrees of freedom."""
    if x <= 0.0:
        return 1.0
    a, y = dof / 2.0, x / 2.0
    return 1.0 - _lower_series(a, y) if y < a + 1.0 else _upper_fraction(a, y)


def _pdf(x: float, dof: int) -> float:
    a = dof / 2.0
    return math.exp((a - 1.0) * math.log(x) - x / 2.0 - a * math.log(2.0) - math.lgamma(a))


@lru_cache(maxsize=4096)
def chi2_isf(probability: float, dof: int) -> float:
    """x with P(X > x) = ``probability`` (the chi-square test threshold at that false-alarm rate)."""
    if not 0.0 < probability < 1.0 or dof < 1:
        raise ValueError(f"chi2_isf needs 0 < probability < 1 and dof >= 1, got {probability!r}, {dof!r}")
    # Wilson-Hilferty start, then Newton on sf(x) = p inside a shrinking bracket
    z = NormalDist().inv_cdf(1.0 - probability)
    k = float(dof)
    x = max(k * (1.0 - 2.0 / (9.0 * k) + z * math.sqrt(2.0 / (9.0 * k))) ** 3, 1e-8)
    lo, hi = 0.0, math.inf
    for _ in range(200):
        f = chi2_sf(x, dof) - probability
        if f > 0.0:
            lo = x          # tail too heavy: x too small
        else:
            hi = x
        pdf = _pdf(x, dof)
        step = f / pdf if pdf > 0.0 else math.inf
        new = x + step
        if not lo < new < hi:
            new = (lo + hi) / 2.0 if math.isfinite(hi) else 2.0 * x + 1.0
        if abs(new - x) <= 1e-13 * max(x, 1.0):
            return new
        x = new
    return x
