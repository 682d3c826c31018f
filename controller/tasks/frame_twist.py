"""Frame twist task: a point rigidly attached to a robot frame moves with a desired twist.

For the grasped object's centre p (fixed in the gripper frame g, offset measured once from the
first state), the rows are

    J_p(q) qdot = xi_d,   J_p = [J_v - [p - o_g]x J_w ; J_w]   (world axes, from pinocchio)

with xi_d = (v_d, w_d) from eq. (1) or (3), rotated from the common frame into world axes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from controller.model import RobotModel


@dataclass(frozen=True)
class TaskRows:
    """Rows of one task: ``A qdot = b`` relaxed by slacks of weight ``slack_weight`` each."""

    A: np.ndarray
    b: np.ndarray
    slack_weight: np.ndarray


@dataclass
class FrameTwistTask:
    """Track a twist (world axes) of the point ``offset`` in the frame ``frame`` of the robot.

    ``offset`` is the controlled frame's placement in the robot frame (identity: the frame
    itself). ``weights`` are the slack weights of the linear and the angular rows.
    """

    frame: int
    offset: pin.SE3
    linear_weight: float = 1.0e4
    angular_weight: float = 1.0e4
    #: (model, its ``version``, the placement then): computed once per kinematics update
    _placed: tuple = field(default=(None, -1, None), init=False, repr=False, compare=False)

    def placement(self, model: RobotModel) -> pin.SE3:
        """World placement of the controlled frame after ``model.update`` (computed once per
        update: the twist, the rows and the trace all ask for it; read it, never write it)."""
        m, version, T = self._placed
        if m is not model or version != model.version:
            T = model.placement(self.frame) * self.offset
            self._placed = (model, model.version, T)
        return T

    def rows(self, model: RobotModel, twist_world: np.ndarray) -> TaskRows:
        """The six rows ``J_p qdot = xi_d`` for the current kinematics of ``model``."""
        xi = np.asarray(twist_world, dtype=float)
        if xi.shape != (6,):
            raise ValueError(f"twist must have 6 entries, got shape {xi.shape}")
        point = self.placement(model).translation
        J = model.jacobian(self.frame, point)
        w = np.array([self.linear_weight] * 3 + [self.angular_weight] * 3)
        return TaskRows(A=J, b=xi, slack_weight=w)
