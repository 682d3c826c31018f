"""Shared fixtures of the controller tests: the PR2 model and a holding pose (message builders
in ``pour_states``, importable from the tests)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from controller.model import RobotModel, load_robot
from robots.poses import pose_vector

sys.path.insert(0, str(Path(__file__).parent))


@pytest.fixture(scope="session")
def pr2() -> RobotModel:
    """The PR2 model (built once per session)."""
    return load_robot("pr2")


def _hold_q(model: RobotModel, **override: float) -> np.ndarray:
    """The holding pose as a joint vector in command order."""
    return pose_vector(model.joint_names, **override)


@pytest.fixture()
def hold_q():
    """``hold_q(model, **joint_overrides)``: the holding pose in command order."""
    return _hold_q
