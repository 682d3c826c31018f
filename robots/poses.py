"""Named joint poses shared by the benchmarks and the tests: a holding pose clear of every limit.

One dictionary for every robot (joint names are the URDFs', so the PR2's and the TIAGo's do not
collide); :func:`pose_vector` keeps the joints a robot has and leaves the others at zero.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

#: Both PR2 arms bent in front of the robot, the TIAGo's elbow bent: away from every joint limit.
HOLD: Mapping[str, float] = {
    "torso_lift_joint": 0.15,
    "r_shoulder_pan_joint": -0.3,
    "r_shoulder_lift_joint": 0.2,
    "r_upper_arm_roll_joint": -0.5,
    "r_elbow_flex_joint": -1.2,
    "r_wrist_flex_joint": -0.8,
    "l_shoulder_pan_joint": 0.3,
    "l_shoulder_lift_joint": 0.2,
    "l_upper_arm_roll_joint": 0.5,
    "l_elbow_flex_joint": -1.2,
    "l_wrist_flex_joint": -0.8,
    "arm_4_joint": 1.2,
}


def pose_vector(
    joint_names: Sequence[str], pose: Mapping[str, float] = HOLD, **override: float
) -> np.ndarray:
    """``pose`` (with ``override`` on top) as a vector in ``joint_names`` order, zero elsewhere.

    Joints of ``pose`` the robot does not have are skipped; an ``override`` naming a joint it
    does not have is a ``KeyError`` (a typo in a test should fail, not pass silently).
    """
    names = list(joint_names)
    q = np.zeros(len(names))
    for name, value in pose.items():
        if name in names:
            q[names.index(name)] = value
    for name, value in override.items():
        q[names.index(name) if name in names else _missing(name)] = value
    return q


def _missing(name: str) -> int:
    raise KeyError(f"no joint {name!r} in this robot")
