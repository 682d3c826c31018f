"""Robot collisions in the sim (issue 20): the hulls touch the world, the grasp does not, the
contacts are reported with their depth, the run's totals are in the measures, and a rerun of
the same motion reports the very same numbers (bit for bit)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from protocol import State, decode
from sim.config import ObstacleConfig
from sim.scenes import build_scene, default_config, physics_for
from sim.service import make_state, scene_description, static_geoms


def _pour(**kw):
    cfg = default_config("pour", seed=2, **kw)
    return build_scene("pour", "pr2", cfg)


def _lower_the_arm(world, periods: int) -> list[list[dict]]:
    """Drive the right shoulder lift down (the gripper and the held cup sink) for ``periods``
    control periods; each period's contacts."""
    out = []
    world.set_command(["r_shoulder_lift_joint"], np.array([0.4]))
    for _ in range(periods):
        world.advance(0.02)
        out.append(world.contacts())
    return out


@pytest.fixture(scope="module")
def pour():
    return _pour()


def test_at_rest_the_robot_touches_nothing_and_the_grasp_is_no_contact(pour):
    for _ in range(5):
        pour.advance(0.02)
    assert pour.contacts() == []
    m = pour.measures()
    assert m["collisions"] == 0.0 and m["max_penetration_mm"] == 0.0
    assert pour.model.ngeom > 0 and int(pour._robot_geom.sum()) >= 32  # the hulls (+ held cup)


def test_an_arm_driven_down_hits_the_world_reported_with_depth_and_rerun_identical():
    runs = []
    for _ in range(2):
        w = _pour()
        contacts = _lower_the_arm(w, 150)
        state = make_state(w, 1, True, scene_description(w))
        runs.append((contacts, w.measures(), decode(state.encode(), State).contacts))
    (contacts, m, last), (contacts2, m2, last2) = runs
    assert contacts == contacts2 and m == m2 and last == last2  # bit for bit
    hit = [c for period in contacts for c in period]
    assert hit, "lowering the arm for 3 s touched nothing"
    assert all(c["kind"] in ("env", "self") and c["depth"] >= 0 for c in hit)
    assert {c["other"] for c in hit} & {"table", "bowl"}
    assert m["collisions"] >= 1 and m["max_penetration_mm"] > 1.0
    deepest = max(c["depth"] for c in hit)
    assert m["max_penetration_mm"] == pytest.approx(1000 * deepest, abs=1e-3)


def test_without_robot_collisions_the_same_motion_touches_nothing():
    cfg = default_config("pour", seed=2)
    ph = dataclasses.replace(physics_for("pour", cfg), robot_collisions=False)
    w = build_scene("pour", "pr2", cfg, ph)
    assert not any(_lower_the_arm(w, 150)) and w.measures()["collisions"] == 0.0


@pytest.mark.parametrize("kind", ["between", "shelf", "clutter"])
def test_obstacle_scenes_are_statics_and_the_theory_scene_is_unchanged(kind):
    w = _pour(obstacles=ObstacleConfig(kind=kind))
    names = {g["name"] for g in static_geoms(w)}
    assert any(n.startswith(("obstacle_", "clutter")) for n in names), names
    assert set(w.info.containers) == {"cup", "bowl"}  # no new role, no new container fact
    assert w.info.params["obstacles"] == kind


def test_the_bottle_slides_along_its_line_off_the_idle_arm():
    """At seed 9's start the PR2's left forearm, held forward, stands where ``bottle_at`` puts the
    bottle (17 mm deep before the bottle was placed against the start pose); it then stands
    further along the same line, ``bottle_clear`` from the robot, and the scene starts with no
    contact."""
    import mujoco

    from sim.scenes import obstacles

    cfg = default_config(
        "pour", seed=9, obstacles=ObstacleConfig(kind="between"), idle_arm="forward"
    )
    w = build_scene("pour", "pr2", cfg)
    m, d = w.model, w.data
    f, clear = w.info.params["bottle_at"], w.info.params["bottle_clear"]
    assert f != cfg.obstacles.bottle_at and clear >= cfg.obstacles.bottle_clear
    gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "obstacle_bottle")
    robot = obstacles.robot_geoms(m, ["cup"])
    fromto = np.zeros(6)
    least = min(mujoco.mj_geomDistance(m, d, gid, g, 1.0, fromto) for g in robot)
    assert least == pytest.approx(clear, abs=1e-4)  # the params are rounded to 0.1 mm
    # on the line from the destination to the source's start, at the fraction it reports
    dest = d.xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "bowl")][:2]
    to_src = d.xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "cup")][:2] - dest
    to_bottle = d.geom_xpos[gid][:2] - dest
    cross = to_src[0] * to_bottle[1] - to_src[1] * to_bottle[0]
    assert abs(cross) / np.linalg.norm(to_src) < 0.01  # within 1 cm of the line
    assert np.linalg.norm(to_bottle) / np.linalg.norm(to_src) == pytest.approx(f, abs=0.02)
    assert w.contacts() == [] and w.measures()["collisions"] == 0.0
    w.advance(0.5)
    assert w.contacts() == []


def test_line_fractions_start_at_bottle_at_and_go_outwards_within_bounds():
    from sim.scenes.obstacles import line_fractions

    fr = line_fractions(ObstacleConfig(kind="between", bottle_at=0.35, bottle_step=0.05))
    assert fr[:5] == pytest.approx([0.35, 0.30, 0.40, 0.25, 0.45])
    assert min(fr) >= 0.2 - 1e-9 and max(fr) <= 0.8 + 1e-9 and len(fr) == len(set(fr))


@pytest.mark.parametrize("kind", ["between", "shelf", "clutter"])
def test_with_obstacles_the_idle_arm_is_raised_clear_of_them(kind):
    """Held forward, the idle left arm stood inside the shelf (59 mm) and the bottle at the
    start of seeds 4, 6, 9 and 10; raised (``idle_arm`` auto), it starts 5 cm or more from the
    table and every obstacle, and no robot geom starts in one."""
    import mujoco

    from sim.scenes import obstacles

    for seed in (4, 9):
        w = build_scene(
            "pour", "pr2", default_config("pour", seed=seed, obstacles=ObstacleConfig(kind=kind))
        )
        m, d = w.model, w.data
        assert w.info.params["idle_arm"] == "raised"
        robot = obstacles.robot_geoms(m, ["cup"])
        body = [
            mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g]))
            for g in range(m.ngeom)
        ]
        left = [g for g in robot if body[g].startswith("l_")]
        statics = [
            g for g in range(m.ngeom) if body[g] == "table" or body[g].startswith("obstacle_")
        ]
        assert any(body[g].startswith("obstacle_") for g in statics)
        fromto = np.zeros(6)
        assert (
            min(mujoco.mj_geomDistance(m, d, a, b, 1.0, fromto) for a in left for b in statics)
            >= 0.05
        )
        blocks = [g for g in statics if body[g].startswith("obstacle_")]
        assert (
            min(mujoco.mj_geomDistance(m, d, a, b, 1.0, fromto) for a in robot for b in blocks)
            > 0.0
        )


def test_without_obstacles_the_idle_arm_stays_forward_as_the_tables_ran():
    w = build_scene("pour", "pr2", default_config("pour", seed=4))
    assert w.info.params["idle_arm"] == "forward"
