"""The robot's kinematic model for the controller: pinocchio, reduced to the controlled joints.

Built from the robot's URDF (``robots.robot_spec(name).urdf_path``, the same file MuJoCo
loads). The model is prepared so that its
configuration vector *is* the command vector:

- a planar base ``base_x, base_y, base_yaw`` (slide x, slide y, hinge z in the world) is put in
  front of the URDF's root link unless the URDF already has it;
- continuous joints become revolute joints without position limits (``nq == nv``, one angle each);
- every joint that is not controlled (head, grippers, laser) is locked at zero.

Joint vectors handed to and returned by this module are in ``joint_names`` order (the order of
every command), whatever the order of the kinematic tree.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

BASE_JOINTS: tuple[str, str, str] = ("base_x", "base_y", "base_yaw")
#: Continuous joints keep this as their (never binding) position limit inside pinocchio.
_UNBOUNDED = 1.0e4


@dataclass(frozen=True)
class RobotDescription:
    """What the controller needs to know about a robot besides its URDF (mirrors ``RobotSpec``)."""

    name: str
    urdf_path: Path
    controlled_joints: tuple[str, ...]
    tool_frames: dict[str, str]
    position_limits: dict[str, tuple[float, float]] = field(default_factory=dict)
    velocity_limits: dict[str, float] = field(default_factory=dict)


def describe_robot(name: str) -> RobotDescription:
    """The robot's description from ``robots.robot_spec`` (the contract shared with the sim)."""
    from robots import robot_spec

    spec = robot_spec(name)
    return RobotDescription(
        name=name,
        urdf_path=Path(spec.urdf_path),
        controlled_joints=tuple(spec.controlled_joints),
        tool_frames=dict(spec.tool_frames),
        position_limits={k: (float(a), float(b)) for k, (a, b) in spec.position_limits.items()},
        velocity_limits={k: float(v) for k, v in spec.velocity_limits.items()},
    )


def prepare_urdf(text: str) -> tuple[str, set[str]]:
    """Add the planar base if missing and turn continuous joints into unlimited revolute ones.

    Returns the new URDF text and the names of the joints that were continuous.
    """
    root = ET.fromstring(text)
    continuous: set[str] = set()
    for joint in root.iter("joint"):
        if joint.get("type") == "continuous":
            continuous.add(joint.get("name", ""))
            joint.set("type", "revolute")
            limit = joint.find("limit")
            if limit is None:
                limit = ET.SubElement(joint, "limit", effort="100", velocity="10")
            limit.set("lower", str(-_UNBOUNDED))
            limit.set("upper", str(_UNBOUNDED))
    names = {j.get("name") for j in root.iter("joint")}
    if "base_x" not in names:
        children = {j.find("child").get("link") for j in root.findall("joint")}
        roots = [lk.get("name") for lk in root.findall("link") if lk.get("name") not in children]
        if len(roots) != 1:
            raise ValueError(f"URDF must have exactly one root link, found {roots}")
        chain = [("world", "base_x", "prismatic", "1 0 0")]
        chain += [("base_x_link", "base_y", "prismatic", "0 1 0")]
        chain += [("base_y_link", "base_yaw", "continuous", "0 0 1")]
        for link in ("world", "base_x_link", "base_y_link"):
            ET.SubElement(root, "link", name=link)
        for i, (parent, jname, jtype, axis) in enumerate(chain):
            child = chain[i + 1][0] if i + 1 < len(chain) else roots[0]
            joint = ET.SubElement(root, "joint", name=jname, type="revolute")
            if jtype == "prismatic":
                joint.set("type", "prismatic")
            ET.SubElement(joint, "parent", link=parent)
            ET.SubElement(joint, "child", link=child)
            ET.SubElement(joint, "axis", xyz=axis)
            ET.SubElement(joint, "origin", xyz="0 0 0", rpy="0 0 0")
            ET.SubElement(
                joint, "limit", lower=str(-_UNBOUNDED), upper=str(_UNBOUNDED), effort="1000"
            ).set("velocity", "0.5" if jtype == "prismatic" else "1.0")
            if jtype == "continuous":
                continuous.add(jname)
    return ET.tostring(root, encoding="unicode"), continuous


class RobotModel:
    """Pinocchio model and data of the controlled joints, with forward kinematics per tick.

    Call :meth:`update` with the joint positions once per tick, then read placements and
    Jacobians of any frame without recomputing kinematics.
    """

    def __init__(self, description: RobotDescription) -> None:
        text, continuous = prepare_urdf(Path(description.urdf_path).read_text())
        full = pin.buildModelFromXML(text)
        wanted = set(description.controlled_joints)
        missing = wanted - set(full.names)
        if missing:
            raise ValueError(f"controlled joints not in the URDF: {sorted(missing)}")
        lock = [full.getJointId(n) for n in full.names[1:] if n not in wanted]
        q_ref = pin.neutral(full)
        self.model: pin.Model = pin.buildReducedModel(full, lock, q_ref) if lock else full
        self.data: pin.Data = self.model.createData()
        self.description = description
        self.joint_names: tuple[str, ...] = description.controlled_joints
        n = len(self.joint_names)
        if self.model.nq != n or self.model.nv != n:
            raise ValueError(f"reduced model has nq={self.model.nq}, nv={self.model.nv}, not {n}")
        #: ``q_model[index] = q_command``: command position i sits at model index ``index[i]``.
        self.index = np.array(
            [self.model.joints[self.model.getJointId(j)].idx_q for j in self.joint_names]
        )
        self.continuous = frozenset(j for j in self.joint_names if j in continuous)
        self.q_lower, self.q_upper, self.v_max = self._limits(description)
        self.tool_frames = {arm: self.frame_id(f) for arm, f in description.tool_frames.items()}
        self._q = np.zeros(n)
        self._jacobians_ready = False

    @property
    def nv(self) -> int:
        """Number of controlled joints (= variables of the QP besides slacks)."""
        return len(self.joint_names)

    def _limits(self, d: RobotDescription) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position limits (inf for continuous joints) and velocity limits in command order."""
        lo = self.model.lowerPositionLimit[self.index].copy()
        hi = self.model.upperPositionLimit[self.index].copy()
        vmax = self.model.velocityLimit[self.index].copy()
        for i, name in enumerate(self.joint_names):
            if name in d.position_limits:
                lo[i], hi[i] = d.position_limits[name]
            if name in d.velocity_limits:
                vmax[i] = d.velocity_limits[name]
            if name in self.continuous and name not in d.position_limits:
                lo[i], hi[i] = -math.inf, math.inf
            if not vmax[i] > 0:
                raise ValueError(f"joint {name} has no positive velocity limit")
        return lo, hi, vmax

    def frame_id(self, name: str) -> int:
        """Pinocchio frame index of a frame (link or tool frame) by name; clear error if absent."""
        if not self.model.existFrame(name):
            raise ValueError(f"frame {name!r} is not in the model of {self.description.name}")
        return self.model.getFrameId(name)

    def update(self, q: np.ndarray) -> None:
        """Forward kinematics and all joint Jacobians for joint positions ``q`` (command order)."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.nv,):
            raise ValueError(f"expected {self.nv} joint positions, got shape {q.shape}")
        self._q[self.index] = q
        pin.computeJointJacobians(self.model, self.data, self._q)
        pin.updateFramePlacements(self.model, self.data)

    def placement(self, frame: int) -> pin.SE3:
        """World placement of a frame after :meth:`update` (a copy: later updates leave it be)."""
        return pin.SE3(self.data.oMf[frame])

    def jacobian(self, frame: int, point: np.ndarray | None = None) -> np.ndarray:
        """6 x nv Jacobian of a frame (or of a point rigidly attached to it) in world axes.

        Rows are the linear velocity of ``point`` (default the frame origin) and the angular
        velocity, both in world coordinates; columns are in command order. For a point p fixed on
        the frame's body, v_p = v_o + w x (p - o), so J_p = [J_v - [p - o]x J_w ; J_w].
        """
        J = pin.getFrameJacobian(self.model, self.data, frame, pin.LOCAL_WORLD_ALIGNED)
        J = J[:, self.index]
        if point is not None:
            r = np.asarray(point, dtype=float) - self.data.oMf[frame].translation
            skew = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
            J[:3] -= skew @ J[3:]
        return J


def load_robot(name: str) -> RobotModel:
    """Build the controller's model of robot ``name`` (``pr2`` or ``tiago``)."""
    return RobotModel(describe_robot(name))
