"""Intersection of velocity bounds, hard ones first, so the result is never empty.

Hard bounds (velocity, position) are intersected as given; each soft bound (acceleration) is then
intersected only as far as it does not empty the interval: where it does, the hard interval's
end nearest to the soft interval is kept (a joint brakes as hard as the limits demand).
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import reduce

import numpy as np

Bounds = tuple[np.ndarray, np.ndarray]


def intersect(hard: Sequence[Bounds], soft: Sequence[Bounds] = ()) -> Bounds:
    """``lo <= hi`` everywhere; hard limits win over soft ones when they conflict."""
    lo = reduce(np.maximum, [np.asarray(b[0], float) for b in hard])
    hi = reduce(np.minimum, [np.asarray(b[1], float) for b in hard])
    lo, hi = resolve_hard(lo, hi)
    for s_lo, s_hi in soft:
        lo, hi = soften(lo, hi, s_lo, s_hi)
    return lo, hi


def resolve_hard(lo: np.ndarray, hi: np.ndarray) -> Bounds:
    """Conflicting hard bounds (a joint beyond its position limit faster than it may move): keep
    the velocity-limited side, i.e. the interval collapses onto the reachable end."""
    bad = lo > hi
    if bad.any():
        mid = np.where(np.abs(lo) < np.abs(hi), lo, hi)
        lo = np.where(bad, mid, lo)
        hi = np.where(bad, mid, hi)
    return lo, hi


def soften(lo: np.ndarray, hi: np.ndarray, s_lo: np.ndarray, s_hi: np.ndarray) -> Bounds:
    """The hard interval ``[lo, hi]`` narrowed by the soft one as far as it stays non-empty."""
    new_lo = np.maximum(lo, s_lo)
    new_hi = np.minimum(hi, s_hi)
    empty = new_lo > new_hi
    if empty.any():
        # Soft interval entirely above the hard one: take hard's top; below: hard's bottom.
        above, below = empty & (s_lo > hi), empty & (s_hi < lo)
        new_lo = np.where(above, hi, new_lo)
        new_hi = np.where(above, hi, new_hi)
        new_lo = np.where(below, lo, new_lo)
        new_hi = np.where(below, lo, new_hi)
    return new_lo, new_hi
