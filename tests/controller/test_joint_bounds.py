"""The tick's one-pass joint bounds equal the limits' own functions, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from controller.limits import acceleration_bounds, intersect, position_bounds, velocity_bounds
from controller.limits.joint import JointBounds


def _reference(v_max, q_min, q_max, dt, gain, a_max, q, qdot_prev):
    return intersect(
        [velocity_bounds(v_max), position_bounds(q, q_min, q_max, dt, gain)],
        [acceleration_bounds(qdot_prev, a_max, dt)],
    )


@pytest.mark.parametrize("a_scalar", [True, False])
def test_joint_bounds_match_the_reference(a_scalar):
    """Random positions inside, at and beyond the limits (so hard bounds conflict and the soft
    interval lies beyond the hard one), infinite limits, scalar and per-joint accelerations."""
    rng = np.random.default_rng(11)
    n = 18
    for _ in range(400):
        v_max = rng.uniform(0.1, 2.0, n)
        q_min = rng.uniform(-3.0, -0.1, n)
        q_max = rng.uniform(0.1, 3.0, n)
        free = rng.random(n) < 0.2
        q_min[free], q_max[free] = -np.inf, np.inf
        q_min[rng.random(n) < 0.05] = -np.inf
        dt, gain = float(rng.choice([0.02, 0.01])), float(rng.uniform(0.1, 1.0))
        a_max = 4.0 if a_scalar else rng.uniform(0.5, 8.0, n)
        q = rng.uniform(-3.5, 3.5, n)
        at = rng.random(n) < 0.1
        q[at] = np.where(np.isfinite(q_max[at]), q_max[at], 0.0)
        qdot_prev = rng.uniform(-3.0, 3.0, n)
        fast = JointBounds(v_max, q_min, q_max, dt, gain, a_max)
        lo, hi = fast(q, qdot_prev)
        ref_lo, ref_hi = _reference(v_max, q_min, q_max, dt, gain, a_max, q, qdot_prev)
        assert lo.tobytes() == ref_lo.tobytes() and hi.tobytes() == ref_hi.tobytes()
        assert (lo <= hi).all()


def test_joint_bounds_check_their_constants():
    with pytest.raises(ValueError):
        JointBounds(np.ones(2), -np.ones(2), np.ones(2), 0.0, 0.5, 4.0)
    with pytest.raises(ValueError):
        JointBounds(np.ones(2), -np.ones(2), np.ones(2), 0.02, 1.5, 4.0)
