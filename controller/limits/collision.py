"""Collision avoidance as velocity dampers (Faverjon and Tournassoud 1987, Kanoun et al. 2011,
as Giskard does): for each close pair of :class:`controller.collision.Proximity`,

    d_dot  >=  -xi (d - d_s) / (d_i - d_s)          when d < d_i

with d the signed distance, d_s the safety distance, d_i the influence distance and xi the
approach speed allowed at d_i (m/s). The distance may shrink no faster than in proportion to
its margin above d_s, so it tends to d_s and does not cross it (a pair already nearer than d_s
must move apart; a pair that starts nearer than d_s keeps its start distance less 5 mm, its
``Proximity.safety``; a pair may have its own d_s and d_i, ``Proximity.influence``). With n the
unit normal from p_b to p_a,

    d_dot = n^T (J_a(p_a) - J_b(p_b)) qdot

J_a(p_a) the linear Jacobian of the witness point on the robot side (``RobotModel.jacobian`` of
its link at that point), J_b(p_b) the other robot link's (zero for the scene). Each row has a
slack e >= 0 (``C qdot + e >= l``) of weight ``slack_weight``, far above the tasks' slack
weights: the QP stays feasible when the limits leave no room, and the task yields first.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from controller.collision import Proximity
from controller.model import RobotModel


@dataclass(frozen=True)
class InequalityRows:
    """``C qdot + e >= lower``, e >= 0 at cost ``slack_weight`` e^2 per row."""

    C: np.ndarray
    lower: np.ndarray
    slack_weight: np.ndarray


def collision_rows(
    model: RobotModel,
    pairs: Sequence[Proximity],
    safety: float,
    influence: float,
    speed: float,
    slack_weight: float,
) -> InequalityRows:
    """One velocity-damper row per pair (see the module docstring)."""
    if not 0.0 <= safety < influence:
        raise ValueError(f"need 0 <= safety < influence, got {safety}, {influence}")
    n = model.nv
    C = np.zeros((len(pairs), n))
    lower = np.zeros(len(pairs))
    frames: dict[str, tuple[np.ndarray, np.ndarray]] = {}  # one Jacobian per body and tick

    def point_rows(body: str, point: np.ndarray) -> np.ndarray:
        """n-free linear Jacobian of a point on ``body``: J_v - [p - o]x J_w."""
        if body not in frames:
            fid = model.frame_id(body)
            frames[body] = (model.jacobian(fid), model.data.oMf[fid].translation)
        J, o = frames[body]
        x, y, z = (point - o).tolist()  # floats: a list builds the matrix faster than scalars
        skew = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
        return J[:3] - skew @ J[3:]

    for k, p in enumerate(pairs):
        J = point_rows(p.body_a, p.p_a)
        if p.body_b is not None:
            J = J - point_rows(p.body_b, p.p_b)
        C[k] = p.n @ J
        d_s = safety if math.isnan(p.safety) else p.safety
        d_i = influence if math.isnan(p.influence) else p.influence
        lower[k] = -speed * (p.d - d_s) / (d_i - d_s)
    return InequalityRows(C=C, lower=lower, slack_weight=np.full(len(pairs), slack_weight))
