"""The PR2 grippers' opening set on a MuJoCo spec (``robots/grip.py``) and the drain scene's
hands closed onto the pot's end walls, in the sim and in the controller's collision model."""

from __future__ import annotations

import numpy as np
import pytest

from robots import grip, robot_spec


def _tips_gap(theta: float | None) -> float:
    """MuJoCo's distance between the left gripper's two finger tips (their collision hulls)."""
    import mujoco

    s = mujoco.MjSpec.from_file(str(robot_spec("pr2").urdf_path))
    if theta is not None:
        grip.set_opening(s, "l_gripper", theta)
    m = s.compile()
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)

    def hulls(body: str) -> list[int]:
        b = m.body(body).id
        return [g for g in range(m.ngeom) if m.geom_bodyid[g] == b and m.geom_group[g] == 0]

    ft = np.zeros(6)
    a, b = hulls("l_gripper_l_finger_tip_link"), hulls("l_gripper_r_finger_tip_link")
    return min(mujoco.mj_geomDistance(m, d, x, y, 0.5, ft) for x in a for y in b)


@pytest.mark.parametrize("theta", [0.05, 0.1, 0.2, 0.3, 0.45])
def test_the_gap_formula_matches_the_fingers_hulls_within_a_millimetre(theta):
    assert abs(_tips_gap(theta) - grip.gap(theta)) < 1e-3
    assert grip.angle_for_gap(grip.gap(theta)) == pytest.approx(theta)


def test_the_frozen_opening_is_the_one_set_at_045_rad():
    assert _tips_gap(None) == pytest.approx(_tips_gap(0.45), abs=1e-9)


def test_bad_openings_and_grippers_are_refused():
    import mujoco

    with pytest.raises(ValueError, match="cannot open"):
        grip.angle_for_gap(0.5)
    with pytest.raises(ValueError, match="cannot open"):
        grip.angle_for_gap(-0.01)
    s = mujoco.MjSpec.from_file(str(robot_spec("pr2").urdf_path))
    with pytest.raises(ValueError, match="no body"):
        grip.set_opening(s, "x_gripper", 0.1)


def _fingers(m, d) -> dict[str, np.ndarray]:
    import mujoco

    out = {}
    for g in range(m.ngeom):
        body = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g])) or ""
        if "finger" in body and m.geom_group[g] in (0, 3) and body not in out:
            out[body] = d.geom_xpos[g].copy()
    return out


@pytest.mark.parametrize("inner", [(0.06, 0.09, 0.07), (0.05, 0.07, 0.06)])
def test_the_drain_hands_close_on_the_walls_and_the_controller_sees_the_same_fingers(inner):
    """At the start neither hand touches the other (the open fingers of a 14 cm pot overlapped
    16 mm), and the controller's collision model puts every finger where the sim has it."""
    import mujoco

    from controller.collision import CollisionScene
    from sim.scenes import build_scene, default_config
    from sim.service import scene_description

    cfg = default_config("drain", seed=301, pot_inner=inner, grip="wall")
    world = build_scene("drain", "pr2", cfg)
    for _ in range(3):
        world.advance(0.02)
    assert [c for c in world.contacts() if "gripper" in str(c)] == []
    scene = scene_description(world)
    theta = grip.angle_for_wall(0.0088)
    assert scene["params"]["grip_opening"] == {"r_gripper": theta, "l_gripper": theta}
    assert 0.0 < grip.gap(theta) - 0.0088 <= grip.WALL_MARGIN + 1e-9
    spec = robot_spec("pr2")
    q = np.asarray(world.q())
    names = list(world.joint_names)
    q0 = np.array([q[names.index(j)] for j in spec.controlled_joints])
    objects = {}  # no container shapes needed: only the robot's fingers are compared
    cs = CollisionScene(spec, {**scene, "containers": {}, "held": {}}, objects, q0, (), 0.1, 8)
    cs.data.qpos[cs._qadr] = q0
    mujoco.mj_kinematics(cs.model, cs.data)
    sim_f, ctl_f = _fingers(world.model, world.data), _fingers(cs.model, cs.data)
    assert len(ctl_f) == 8 and set(ctl_f) <= set(sim_f)
    for body, p in ctl_f.items():
        np.testing.assert_allclose(p, sim_f[body], atol=1e-6)


def test_by_default_the_drain_fingers_stay_as_the_urdf_froze_them():
    """``grip = "open"`` (the default, as every draining table ran): no opening published, and
    on the small pot the two hands' open fingers overlap, as the contacts report."""
    from sim.scenes import build_scene, default_config
    from sim.service import scene_description

    cfg = default_config("drain", seed=301, pot_inner=(0.05, 0.07, 0.06))
    world = build_scene("drain", "pr2", cfg)
    world.advance(0.02)
    assert scene_description(world)["params"]["grip_opening"] == {}
    assert any("finger" in str(c) for c in world.contacts())
