"""Physics that holds: no leaks, an upright cup keeps its particles, tilting pours, friction
changes the flow, adhesion holds a cube on a tilted board until it is pushed. Short sims."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sim.config import ParticleConfig
from sim.scenes import build_scene, default_config
from sim.scripted import ScriptedPour, frame_velocity, tilt_joint, tilt_of


def pour_world(seed: int = 0, friction: float = 1.0, **kw):
    cfg = dataclasses.replace(
        default_config("pour", seed=seed), particles=ParticleConfig(friction=friction), **kw
    )
    return build_scene("pour", "pr2", cfg)


def counts_add_up(m: dict) -> bool:
    parts = m["in_source"] + m["in_destination"] + m["in_transit"] + m["spilled"]
    return parts == m["particles"]


def test_upright_cup_keeps_every_particle_while_the_base_moves() -> None:
    w = pour_world(seed=3)
    assert w.measures()["in_source"] == 140
    ScriptedPour(w, offset=0.2, max_tilt=0.0).run(2.0)  # approach only, the cup stays upright
    m = w.measures()
    assert tilt_of(w, "cup") < 0.01
    assert m["in_source"] == 140 and m["leaked"] == 0 and counts_add_up(m)


def test_tilting_pours_and_friction_slows_the_flow() -> None:
    seed = 1  # measured margins (friction 3 minus 1, particles kept): seeds 0/1/2 -> 15/31/9
    left = {}
    for friction in (1.0, 3.0):
        w = pour_world(seed=seed, friction=friction)
        pour = ScriptedPour(w, rate=0.8, max_tilt=1.75)
        pour.tilting = True  # tilt where it stands
        pour.run(3.0)
        m = w.measures()
        assert m["leaked"] == 0 and counts_add_up(m), w.leak_log
        left[friction] = m["in_source"]
    assert left[1.0] < 130, "a cup tilted to 100 degrees pours"
    assert left[3.0] >= left[1.0] + 5, f"friction 3 keeps more at the same tilt: {left}"


def test_a_pour_fills_the_destination_without_leaks() -> None:
    w = pour_world(seed=2)
    ScriptedPour(w, offset=0.2, rate=0.4, max_tilt=2.0).run(9.0)
    m = w.measures()
    assert m["leaked"] == 0, w.leak_log
    assert m["in_destination"] >= 50 and counts_add_up(m)


def test_drain_pot_holds_particles_and_ball_upright() -> None:
    w = build_scene("drain", "pr2")
    w.advance(1.0)
    m = w.measures()
    assert m["in_source"] == 100 and m["ball_retained"] == 1 and m["leaked"] == 0


def test_tiago_pours_too() -> None:
    w = build_scene("pour", "tiago")
    pour = ScriptedPour(w, rate=0.8, max_tilt=2.0)
    pour.tilting = True
    # The first particles reach the neck at about 3 s, when some 6 of 140 have left on one
    # machine and 10+ on another (the flow's onset is chaotic); by 4 s about 70 have.
    pour.run(4.0)
    m = w.measures()
    assert m["in_source"] < 130 and m["leaked"] == 0 and counts_add_up(m)


def _tilt_board(w, degrees: float, seconds: float) -> None:
    names = w.joint_names
    i = names.index(tilt_joint(w))
    end = w.time + seconds
    while w.time < end:
        _, rot = w.frame_pose("board")
        cmd = np.zeros(len(names))
        if np.degrees(np.arccos(rot[2, 2])) < degrees:
            cmd[i] = -0.4  # lowers the board's far end
        w.set_command(names, cmd)
        w.advance(0.02)


def _board_local(w) -> np.ndarray:
    pos, rot = w.frame_pose("board")
    return (w.positions("cubes") - pos) @ rot


@pytest.mark.parametrize("gain, sticks", [(0.3, True), (0.0, False)])
def test_adhesion_holds_cubes_on_a_tilted_board(gain: float, sticks: bool) -> None:
    cfg = dataclasses.replace(default_config("scrape"), adhesion_gain=gain)
    w = build_scene("scrape", "pr2", cfg)
    before = _board_local(w)[:3]  # the three cubes nearest the hand stay clear of the bowl
    _tilt_board(w, 40.0, 3.0)
    moved = np.linalg.norm(_board_local(w)[:3] - before, axis=1)
    if sticks:
        assert moved.max() < 0.005, moved
    else:
        assert moved.min() > 0.02, moved


def test_a_push_moves_stuck_cubes_into_the_bowl() -> None:
    w = build_scene("scrape", "pr2")
    left = list(w.info.robot.arm_joints["left"])
    start = w.positions("cubes").copy()
    push = np.array([0.0, 0.08, 0.0])  # along the board, towards the bowl
    for _ in range(int(4.0 / 0.02)):
        w.set_command(w.joint_names, frame_velocity(w, "l_gripper_tool_frame", left, push))
        w.advance(0.02)
    w.hold()
    w.advance(1.0)
    m = w.measures()
    assert np.linalg.norm(w.positions("cubes") - start, axis=1).min() > 0.05
    assert m["cubes_in_bowl"] >= 1 and m["leaked"] == 0


def test_bottle_pours_through_its_neck_without_leaks() -> None:
    w = pour_world(variant="bottle")
    assert w.info.roles == {"source": "bottle", "destination": "wineglass"}
    pour = ScriptedPour(w, rate=0.8, max_tilt=2.4)
    pour.tilting = True
    # The first particles reach the neck at about 3 s, when some 6 of 140 have left on one
    # machine and 10+ on another (the flow's onset is chaotic); by 4 s about 70 have.
    pour.run(4.0)
    m = w.measures()
    assert m["in_source"] < 130 and m["leaked"] == 0 and counts_add_up(m), w.leak_log


@pytest.mark.parametrize("scene", ["drain", "scrape"])
def test_one_armed_robot_is_refused_for_two_handed_scenes(scene: str) -> None:
    with pytest.raises(ValueError, match="needs two arms"):
        build_scene(scene, "tiago")
