"""Joint limits of the QP, one per file: each returns velocity bounds ``lo <= qdot <= hi``.

:func:`intersect` combines them; hard limits (velocity, position) win over soft ones
(acceleration) when they cannot all hold, so the QP is never infeasible. Collision avoidance
(``collision.py``) gives inequality rows on joint velocities instead, each with a slack.
"""

from controller.limits.acceleration import acceleration_bounds
from controller.limits.collision import InequalityRows, collision_rows
from controller.limits.combine import intersect
from controller.limits.position import position_bounds
from controller.limits.velocity import velocity_bounds

__all__ = [
    "InequalityRows",
    "acceleration_bounds",
    "collision_rows",
    "intersect",
    "position_bounds",
    "velocity_bounds",
]
