"""The processing keeps the kinematics of example-robot-data's own URDF, and gives both engines
one set of limits (continuous joints at +-CONTINUOUS_LIMIT, as written in the processed file)."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from robots import BASE_JOINTS, robot_spec, robots_dir
from robots.poses import pose_vector
from robots.registry import SOURCES
from robots.spec import CONTINUOUS_LIMIT


def _raw_model(name: str) -> pin.Model:
    """Pinocchio's model of the untouched source URDF on a planar root joint (x, y, cos, sin)."""
    return pin.buildModelFromUrdf(str(robots_dir() / SOURCES[name].relpath), pin.JointModelPlanar())


def _raw_q(raw: pin.Model, names: tuple[str, ...], q: np.ndarray) -> np.ndarray:
    """The raw model's configuration for the processed joint vector ``q`` (others at neutral)."""
    out = pin.neutral(raw)
    x, y, yaw = q[:3]
    out[:4] = [x, y, math.cos(yaw), math.sin(yaw)]
    for name, value in zip(names[3:], q[3:], strict=True):
        joint = raw.joints[raw.getJointId(name)]
        if joint.nq == 2:  # continuous in the source: (cos, sin)
            out[joint.idx_q : joint.idx_q + 2] = [math.cos(value), math.sin(value)]
        else:
            out[joint.idx_q] = value
    return out


def _assert_same_tool_frames(spec, processed: pin.Model, raw: pin.Model, q: np.ndarray) -> None:
    """The tool frames of the processed and the raw model at ``q`` agree to 1e-9."""
    pd, rd = processed.createData(), raw.createData()
    pin.framesForwardKinematics(processed, pd, q)
    pin.framesForwardKinematics(raw, rd, _raw_q(raw, spec.controlled_joints, q))
    for frame in spec.tool_frames.values():
        a = pd.oMf[processed.getFrameId(frame)]
        b = rd.oMf[raw.getFrameId(frame)]
        np.testing.assert_allclose(a.translation, b.translation, atol=1e-9)
        np.testing.assert_allclose(a.rotation, b.rotation, atol=1e-9)


def test_the_raw_urdf_gets_the_planar_base_and_the_same_kinematics() -> None:
    # (formerly tests/controller/test_model.py, through the controller's second processor)
    spec = robot_spec("pr2")
    raw = _raw_model("pr2")
    assert spec.controlled_joints[:3] == BASE_JOINTS
    assert raw.joints[raw.getJointId("r_wrist_roll_joint")].nq == 2  # continuous in the source
    processed = pin.buildModelFromUrdf(str(spec.urdf_path))
    q = pose_vector(spec.controlled_joints)
    q[:3] = [0.3, -0.2, 0.7]
    _assert_same_tool_frames(spec, processed, raw, q)


@pytest.mark.parametrize("name", ["pr2", "tiago"])
def test_random_configurations_have_the_raw_kinematics(name: str) -> None:
    spec = robot_spec(name)
    raw = _raw_model(name)
    processed = pin.buildModelFromUrdf(str(spec.urdf_path))
    rng = np.random.default_rng(11)
    for _ in range(20):
        q = np.array([rng.uniform(*spec.position_limits[j]) for j in spec.controlled_joints])
        q[:2] = rng.uniform(-2.0, 2.0, 2)
        _assert_same_tool_frames(spec, processed, raw, q)


@pytest.mark.parametrize("name", ["pr2", "tiago"])
def test_one_set_of_limits_in_both_engines(name: str) -> None:
    spec = robot_spec(name)
    raw = _raw_model(name)
    written = float(f"{CONTINUOUS_LIMIT:.10g}")  # the value as it stands in the processed file
    continuous = [j for j in spec.controlled_joints[3:] if raw.joints[raw.getJointId(j)].nq == 2]
    if name == "pr2":
        assert {"r_wrist_roll_joint", "l_forearm_roll_joint"} <= set(continuous)
    for j in continuous:
        assert spec.position_limits[j] == (-written, written)
    assert spec.position_limits["base_yaw"] == (-2 * math.pi, 2 * math.pi)
    pm = pin.buildModelFromUrdf(str(spec.urdf_path))
    mm = mujoco.MjModel.from_xml_path(str(spec.urdf_path))
    for i, j in enumerate(spec.controlled_joints):
        lo, hi = spec.position_limits[j]
        jid = pm.getJointId(j)
        assert (pm.lowerPositionLimit[jid - 1], pm.upperPositionLimit[jid - 1]) == (lo, hi)
        assert pm.velocityLimit[jid - 1] == spec.velocity_limits[j]
        assert mm.jnt_limited[i] and mm.jnt_margin[i] == 0.0
        assert tuple(mm.jnt_range[i]) == (lo, hi)
