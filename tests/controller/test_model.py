"""The controller's robot model: command order, limits, Jacobians.

(The raw URDF's kinematics are checked with the processing, in tests/robots/test_urdf.py.)
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from robots import BASE_JOINTS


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


def test_limits_are_the_specs_and_pinocchios(pr2):
    spec = pr2.description
    for i, j in enumerate(pr2.joint_names):
        assert (pr2.q_lower[i], pr2.q_upper[i]) == spec.position_limits[j]
        assert pr2.v_max[i] == spec.velocity_limits[j]
        k = pr2.index[i]
        assert (pr2.model.lowerPositionLimit[k], pr2.model.upperPositionLimit[k]) == (
            pr2.q_lower[i],
            pr2.q_upper[i],
        )
