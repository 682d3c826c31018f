"""The controller's robot model: command order, limits, Jacobians, and the raw URDF's kinematics."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from controller.model import BASE_JOINTS, RobotDescription, RobotModel, describe_robot
from robots import robots_dir


def test_base_first_and_limits_from_the_spec(pr2):
    assert pr2.joint_names[:3] == BASE_JOINTS
    assert pr2.nv == 18 and set(pr2.tool_frames) == {"right", "left"}
    torso = pr2.joint_names.index("torso_lift_joint")
    assert (pr2.q_lower[torso], pr2.q_upper[torso]) == (0.0, 0.31)
    assert np.all(pr2.v_max > 0)


def test_jacobian_of_a_shifted_point_matches_finite_differences(pr2, hold_q):
    rng = np.random.default_rng(3)
    q = hold_q(pr2)
    frame = pr2.tool_frames["right"]
    offset = pin.SE3(np.eye(3), np.array([0.1, 0.02, -0.05]))
    pr2.update(q)
    point = (pr2.placement(frame) * offset).translation
    J = pr2.jacobian(frame, point)
    dq = rng.normal(size=pr2.nv) * 1e-6
    pr2.update(q + dq)
    moved = pr2.placement(frame) * offset
    np.testing.assert_allclose(moved.translation - point, J[:3] @ dq, atol=1e-10)
    pr2.update(q)
    R0 = pr2.placement(frame).rotation
    pr2.update(q + dq)
    w = pin.log3(pr2.placement(frame).rotation @ R0.T)
    np.testing.assert_allclose(w, J[3:] @ dq, atol=1e-10)


def test_the_raw_urdf_gets_the_planar_base_and_the_same_kinematics(pr2, hold_q):
    # example-robot-data's own PR2 file, not the sim's processed one: prepare_urdf adds the base
    raw = RobotModel(
        RobotDescription(
            name="pr2",
            urdf_path=robots_dir() / "pr2_description/urdf/pr2.urdf",
            controlled_joints=pr2.joint_names,
            tool_frames=describe_robot("pr2").tool_frames,
        )
    )
    assert raw.joint_names[:3] == BASE_JOINTS
    assert {"base_yaw", "r_wrist_roll_joint"} <= raw.continuous
    q = hold_q(pr2)
    q[:3] = [0.3, -0.2, 0.7]
    qr = np.array([q[pr2.joint_names.index(j)] for j in raw.joint_names])
    pr2.update(q)
    raw.update(qr)
    a = pr2.placement(pr2.tool_frames["left"])
    b = raw.placement(raw.tool_frames["left"])
    np.testing.assert_allclose(a.translation, b.translation, atol=1e-9)
    np.testing.assert_allclose(a.rotation, b.rotation, atol=1e-9)
