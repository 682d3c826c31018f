"""The robot's kinematic model for the controller: pinocchio, built from the one processed URDF.

The URDF is ``robots.robot_spec(name).urdf_path``, the same file MuJoCo loads: it already holds
the planar base (``base_x, base_y, base_yaw``), every joint that is not controlled is fixed and
every controlled joint is a one-coordinate joint with finite limits, so the model's configuration
vector *is* the command vector (``nq == nv == len(controlled_joints)``). Position and velocity
limits are the spec's (read from that URDF): one set of limits for the sim and the controller.

Joint vectors handed to and returned by this module are in ``joint_names`` order (the order of
every command), whatever the order of the kinematic tree.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from robots import RobotSpec, robot_spec


class RobotModel:
    """Pinocchio model and data of the controlled joints, with forward kinematics per tick.

    Call :meth:`update` with the joint positions once per tick, then read placements and
    Jacobians of any frame without recomputing kinematics.
    """

    def __init__(self, spec: RobotSpec) -> None:
        self.model: pin.Model = pin.buildModelFromUrdf(str(spec.urdf_path))
        wanted = set(spec.controlled_joints)
        movable = set(self.model.names[1:])
        if movable != wanted:
            raise ValueError(
                f"the URDF's movable joints {sorted(movable)} are not the controlled joints"
                f" {sorted(wanted)}: build from robots.robot_spec(name).urdf_path"
            )
        self.data: pin.Data = self.model.createData()
        #: The robot's spec (limits may be overridden with ``dataclasses.replace``).
        self.description = spec
        self.joint_names: tuple[str, ...] = spec.controlled_joints
        n = len(self.joint_names)
        if self.model.nq != n or self.model.nv != n:
            raise ValueError(f"model has nq={self.model.nq}, nv={self.model.nv}, not {n}")
        #: ``q_model[index] = q_command``: command position i sits at model index ``index[i]``.
        self.index = np.array(
            [self.model.joints[self.model.getJointId(j)].idx_q for j in self.joint_names]
        )
        self.q_lower, self.q_upper, self.v_max = self._limits(spec)
        self.tool_frames = {arm: self.frame_id(f) for arm, f in spec.tool_frames.items()}
        self._q = np.zeros(n)
        self._jacobians_ready = False
        #: frame -> its 6 x nv Jacobian since the last :meth:`update` (tasks and dampers share it)
        self._frame_jacobians: dict[int, np.ndarray] = {}
        #: counts :meth:`update` calls: what is computed from the kinematics may be cached under it
        self.version = 0
        #: the model's columns already in command order (the PR2's and the TIAGo's are)
        self._in_order = bool(np.array_equal(self.index, np.arange(n)))

    @property
    def nv(self) -> int:
        """Number of controlled joints (= variables of the QP besides slacks)."""
        return len(self.joint_names)

    def _limits(self, d: RobotSpec) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position and velocity limits of the spec in command order."""
        lo = np.array([d.position_limits[j][0] for j in self.joint_names], dtype=float)
        hi = np.array([d.position_limits[j][1] for j in self.joint_names], dtype=float)
        vmax = np.array([d.velocity_limits[j] for j in self.joint_names], dtype=float)
        for name, v in zip(self.joint_names, vmax, strict=True):
            if not v > 0:
                raise ValueError(f"joint {name} has no positive velocity limit")
        return lo, hi, vmax

    def frame_id(self, name: str) -> int:
        """Pinocchio frame index of a frame (link or tool frame) by name; clear error if absent."""
        cache = self.__dict__.setdefault("_frame_ids", {})
        if name not in cache:
            if not self.model.existFrame(name):
                raise ValueError(f"frame {name!r} is not in the model of {self.description.name}")
            cache[name] = self.model.getFrameId(name)
        return cache[name]

    def update(self, q: np.ndarray) -> None:
        """Forward kinematics and all joint Jacobians for joint positions ``q`` (command order)."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.nv,):
            raise ValueError(f"expected {self.nv} joint positions, got shape {q.shape}")
        self._q[self.index] = q
        pin.computeJointJacobians(self.model, self.data, self._q)
        pin.updateFramePlacements(self.model, self.data)
        self._frame_jacobians.clear()
        self.version += 1

    def placement(self, frame: int) -> pin.SE3:
        """World placement of a frame after :meth:`update` (a copy: later updates leave it be)."""
        return pin.SE3(self.data.oMf[frame])

    def frame_jacobian(self, frame: int) -> np.ndarray:
        """The 6 x nv Jacobian of a frame's origin (world axes, command order) after
        :meth:`update`, computed once per update: read it, never write it."""
        J = self._frame_jacobians.get(frame)
        if J is None:
            J = pin.getFrameJacobian(self.model, self.data, frame, pin.LOCAL_WORLD_ALIGNED)
            if not self._in_order:  # (a new array either way)
                J = J[:, self.index]
            self._frame_jacobians[frame] = J
        return J

    def jacobian(self, frame: int, point: np.ndarray | None = None) -> np.ndarray:
        """6 x nv Jacobian of a frame (or of a point rigidly attached to it) in world axes.

        Rows are the linear velocity of ``point`` (default the frame origin) and the angular
        velocity, both in world coordinates; columns are in command order. For a point p fixed on
        the frame's body, v_p = v_o + w x (p - o), so J_p = [J_v - [p - o]x J_w ; J_w].
        """
        J = self.frame_jacobian(frame).copy()
        if point is not None:
            r = np.asarray(point, dtype=float) - self.data.oMf[frame].translation
            rx, ry, rz = r.tolist()
            skew = np.array([[0.0, -rz, ry], [rz, 0.0, -rx], [-ry, rx, 0.0]])
            J[:3] -= skew @ J[3:]
        return J


def load_robot(name: str) -> RobotModel:
    """Build the controller's model of robot ``name`` (``pr2`` or ``tiago``)."""
    return RobotModel(robot_spec(name))
