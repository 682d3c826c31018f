"""Shared fixtures of the controller tests: the PR2 model and a holding pose (message builders
in ``pour_states``, importable from the tests)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from controller.model import RobotModel, load_robot

sys.path.insert(0, str(Path(__file__).parent))

#: A pose with both arms bent in front of the robot, away from every joint limit.
HOLD = {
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
}


@pytest.fixture(scope="session")
def pr2() -> RobotModel:
    """The PR2 model (built once per session)."""
    return load_robot("pr2")


def _hold_q(model: RobotModel, **override: float) -> np.ndarray:
    """The holding pose as a joint vector in command order."""
    q = np.zeros(model.nv)
    for name, value in {**HOLD, **override}.items():
        q[model.joint_names.index(name)] = value
    return q


@pytest.fixture()
def hold_q():
    """``hold_q(model, **joint_overrides)``: the holding pose in command order."""
    return _hold_q
