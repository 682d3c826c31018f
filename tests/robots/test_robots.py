"""The processed robot descriptions: contract of ``robot_spec`` and kinematic agreement of
MuJoCo and pinocchio, both built from ``spec.urdf_path``."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from robots import BASE_JOINTS, robot_spec


@pytest.mark.parametrize("name", ["pr2", "tiago"])
def test_spec_contract(name: str) -> None:
    spec = robot_spec(name)
    assert spec.urdf_path.is_file()
    assert spec.base_joints == BASE_JOINTS
    assert spec.controlled_joints[:3] == BASE_JOINTS
    arms = [j for arm in spec.arm_joints.values() for j in arm]
    assert set(spec.controlled_joints) == set(BASE_JOINTS) | set(spec.torso_joints) | set(arms)
    for j in spec.controlled_joints:
        lo, hi = spec.position_limits[j]
        assert lo < hi
        assert spec.velocity_limits[j] > 0
    assert set(spec.tool_frames) == ({"right", "left"} if name == "pr2" else {"right"})


@pytest.mark.parametrize("name", ["pr2", "tiago"])
def test_both_engines_number_joints_like_the_spec(name: str) -> None:
    spec = robot_spec(name)
    pm = pin.buildModelFromUrdf(str(spec.urdf_path))
    mm = mujoco.MjModel.from_xml_path(str(spec.urdf_path))
    assert list(pm.names)[1:] == list(spec.controlled_joints)
    assert [mm.joint(i).name for i in range(mm.njnt)] == list(spec.controlled_joints)
    assert pm.nq == pm.nv == mm.nq == mm.nv == len(spec.controlled_joints)


@pytest.mark.parametrize("name", ["pr2", "tiago"])
def test_gripper_pose_agrees_for_random_configurations(name: str) -> None:
    spec = robot_spec(name)
    pm = pin.buildModelFromUrdf(str(spec.urdf_path))
    pd = pm.createData()
    mm = mujoco.MjModel.from_xml_path(str(spec.urdf_path))
    md = mujoco.MjData(mm)
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = np.array([rng.uniform(*spec.position_limits[j]) for j in spec.controlled_joints])
        q[:2] = rng.uniform(-2.0, 2.0, 2)
        md.qpos[:] = q
        mujoco.mj_kinematics(mm, md)
        pin.framesForwardKinematics(pm, pd, q)
        for frame in spec.tool_frames.values():
            oMf = pd.oMf[pm.getFrameId(frame)]
            bid = mm.body(frame).id
            np.testing.assert_allclose(oMf.translation, md.xpos[bid], atol=1e-9)
            np.testing.assert_allclose(oMf.rotation, md.xmat[bid].reshape(3, 3), atol=1e-9)


def test_unknown_robot_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="unknown robot"):
        robot_spec("hsr")
