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
