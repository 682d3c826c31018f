"""The robot as both engines see it (:class:`RobotSpec`) and the one set of joint limits."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

BASE_JOINTS: tuple[str, str, str] = ("base_x", "base_y", "base_yaw")
#: Sane planar-base limits (the URDFs have none): position (lo, hi) and max speed.
BASE_POSITION_LIMITS: dict[str, tuple[float, float]] = {
    "base_x": (-10.0, 10.0),
    "base_y": (-10.0, 10.0),
    "base_yaw": (-2 * math.pi, 2 * math.pi),
}
BASE_VELOCITY_LIMITS: dict[str, float] = {"base_x": 0.5, "base_y": 0.5, "base_yaw": 1.0}
#: Position limit of a controlled joint that is continuous in the source URDF (PR2 forearm and
#: wrist rolls). It is written into the processed URDF (as ``%.10g``, so 12.56637061), and every
#: side reads it from there: MuJoCo's ``jnt_range`` (``jnt_limited`` is true for every joint, margin
#: 0), pinocchio's position limits and the QP's position bounds (``RobotModel.q_lower/q_upper``).
#: This is the value the runs have always used: the controller's former second processor, with
#: its +-1e4, only rewrote joints still typed ``continuous``, and the processed URDF has none.
#: 4 pi leaves two full turns either way, more than any task turns a wrist, while keeping the
#: position bound finite (one coordinate per joint, ``nq == nv`` in both engines).
CONTINUOUS_LIMIT = 4 * math.pi


@dataclass(frozen=True)
class RobotSpec:
    """A robot as the sim and the controller see it; ``urdf_path`` is the processed URDF.

    ``controlled_joints`` is the order of every joint vector (base first, then the kinematic tree
    depth-first, siblings by name); the limits are read back from the processed URDF.
    """

    name: str
    urdf_path: Path
    base_joints: tuple[str, str, str]
    torso_joints: tuple[str, ...]
    arm_joints: dict[str, tuple[str, ...]]
    controlled_joints: tuple[str, ...]
    tool_frames: dict[str, str]
    position_limits: dict[str, tuple[float, float]]
    velocity_limits: dict[str, float]
    root_link: str = "world"
    #: Angles at which uncontrolled joints were frozen (e.g. the PR2 gripper opening).
    fixed_joint_values: dict[str, float] = field(default_factory=dict)
