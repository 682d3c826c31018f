"""The tick's joint bounds in one pass: velocity, position and acceleration limits intersected.

The same numbers as ``intersect([velocity_bounds(v_max), position_bounds(q, q_min, q_max, dt,
k)], [acceleration_bounds(qdot_prev, a_max, dt)])``, with every constant (the speed limits, which
limits are finite, a_max dt) computed once per run instead of once per tick: the functions of
the other files stay the definitions (and the tests compare the two), this is their fast path
for the 50 Hz loop, where numpy's per-call cost on 18-vectors was ~90 us of a ~0.8 ms tick.
"""

from __future__ import annotations

import numpy as np

from controller.limits.combine import Bounds, resolve_hard, soften


class JointBounds:
    """``lo <= qdot <= hi`` at positions ``q`` after command ``qdot_prev``, never empty.

    Hard: -v_max <= qdot <= v_max and k (q_min - q) / dt <= qdot <= k (q_max - q) / dt
    (infinite limits give no bound); soft, as far as it leaves the hard interval non-empty:
    qdot_prev - a_max dt <= qdot <= qdot_prev + a_max dt (``combine.intersect``).
    """

    def __init__(
        self,
        v_max: np.ndarray,
        q_min: np.ndarray,
        q_max: np.ndarray,
        dt: float,
        gain: float,
        a_max: np.ndarray | float,
    ) -> None:
        if dt <= 0.0 or not 0.0 < gain <= 1.0:
            raise ValueError(f"need dt > 0 and gain in (0, 1], got dt={dt}, gain={gain}")
        v = np.asarray(v_max, dtype=float) * 1.0
        self._v_lo, self._v_hi = -v, v.copy()
        self._q_min = np.asarray(q_min, dtype=float)
        self._q_max = np.asarray(q_max, dtype=float)
        self._no_lo = ~np.isfinite(self._q_min)
        self._no_hi = ~np.isfinite(self._q_max)
        self._any_no_lo, self._any_no_hi = bool(self._no_lo.any()), bool(self._no_hi.any())
        self._gain, self._dt = gain, dt
        self._step = np.broadcast_to(np.asarray(a_max, dtype=float) * dt, v.shape).copy()

    def __call__(self, q: np.ndarray, qdot_prev: np.ndarray) -> Bounds:
        """The bounds for this tick (fresh arrays)."""
        with np.errstate(invalid="ignore"):
            p_lo = self._gain * (self._q_min - q) / self._dt
            p_hi = self._gain * (self._q_max - q) / self._dt
        if self._any_no_lo:
            p_lo[self._no_lo] = -np.inf
        if self._any_no_hi:
            p_hi[self._no_hi] = np.inf
        lo = np.maximum(self._v_lo, p_lo, out=p_lo)
        hi = np.minimum(self._v_hi, p_hi, out=p_hi)
        lo, hi = resolve_hard(lo, hi)
        return soften(lo, hi, qdot_prev - self._step, qdot_prev + self._step)
