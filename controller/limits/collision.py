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
    """One velocity-damper row per pair (see the module docstring).

    For a point p on a body with origin o, n^T J(p) = n^T (J_v - [p - o]x J_w)
    = n^T J_v + ((p - o) x n)^T J_w: each row is a 6-vector w = (n, (p - o) x n) per body it
    involves (negated for the b side) times that body's 6 x nv Jacobian, so all rows are one
    product W J of the rows' weights (k x 6 per body) and the bodies' Jacobians stacked."""
    if not 0.0 <= safety < influence:
        raise ValueError(f"need 0 <= safety < influence, got {safety}, {influence}")
    nv = model.nv
    k = len(pairs)
    if not k:
        return InequalityRows(C=np.zeros((0, nv)), lower=np.zeros(0), slack_weight=np.zeros(0))
    # Python floats throughout (a handful of pairs: numpy's per-call cost would dominate)
    bodies: dict[str, int] = {}  # body -> its block of six columns in W
    origins: list[list[float]] = []
    terms: list[tuple[int, int, list[float]]] = []
    lower: list[float] = []
    for r, p in enumerate(pairs):
        nx, ny, nz = p.n.tolist()
        for body, point, s in ((p.body_a, p.p_a, 1.0), (p.body_b, p.p_b, -1.0)):
            if body is None:
                continue
            j = bodies.get(body)
            if j is None:
                j = bodies[body] = len(origins)
                origins.append(model.data.oMf[model.frame_id(body)].translation.tolist())
            px, py, pz = point.tolist()
            ox, oy, oz = origins[j]
            rx, ry, rz = px - ox, py - oy, pz - oz
            w = [nx, ny, nz, ry * nz - rz * ny, rz * nx - rx * nz, rx * ny - ry * nx]
            terms.append((r, j, w if s > 0 else [-v for v in w]))
        d_s = safety if math.isnan(p.safety) else p.safety
        d_i = influence if math.isnan(p.influence) else p.influence
        lower.append(-speed * (p.d - d_s) / (d_i - d_s))
    W = np.zeros((k, 6 * len(origins)))
    for r, j, w in terms:
        W[r, 6 * j : 6 * j + 6] = w
    J = np.concatenate([model.frame_jacobian(model.frame_id(b)) for b in bodies])
    return InequalityRows(C=W @ J, lower=np.array(lower), slack_weight=np.full(k, slack_weight))
