"""Clearance task: a held object pressed sideways against a low scene shape rises over it.

Velocity dampers (``limits/collision.py``) only stop an approach; an obstacle standing right on
the path of a held object (the ``between`` bottle, on the line from the source to the
destination) then holds the robot still for good, the symmetric push having no side to slide
to. For each close pair of a held object and a scene shape whose normal is mostly horizontal
(|n_z| < ``horizontal``) and whose top is at most ``lift_max`` above the witness point on the
held object, this adds one row

    e_z^T J_p(p_a) qdot = v_up

(p_a the witness point on the held object, J_p its linear Jacobian) with a slack weight above
the twist task's, so the object rises at ``v_up`` while the damper blocks the approach; once
its lowest point is above the shape's top the pair's normal turns vertical and the row ends.
A heuristic, not a planner: a shape taller than ``lift_max`` (a wall), or one above (a shelf),
is left to the dampers alone.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from controller.collision import Proximity
from controller.model import RobotModel
from controller.tasks.frame_twist import TaskRows


def clearance_rows(
    model: RobotModel,
    pairs: Sequence[Proximity],
    v_up: float,
    lift_max: float,
    weight: float,
    horizontal: float = 0.7,
) -> TaskRows | None:
    """One rising row for the deepest such pair (see the module docstring), or None."""
    for p in pairs:  # closest first
        if p.group_a != "held" or p.body_b is not None:
            continue
        if abs(float(p.n[2])) >= horizontal or not p.top_b - p.p_a[2] <= lift_max:
            continue
        J = model.jacobian(model.frame_id(p.body_a), p.p_a)
        return TaskRows(A=J[2:3], b=np.array([v_up]), slack_weight=np.array([weight]))
    return None
