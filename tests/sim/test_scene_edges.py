"""Physics at the edges of the scene ranges (sim/config.py): the smallest, lightest, most slippery
particles, the thinnest walls, the most particles. With the solver settings the scene derives
(sim.scenes.physics_for) nothing goes through a wall while the source is tilted to pour, turned
back at gamma (1 rad/s) and tilted past vertical; sim only, real MuJoCo."""

from __future__ import annotations

import pytest

from sim.scene_file import load_scene
from sim.scenes import build_scene, default_config
from sim.scripted import tilt_program

#: Pour: to 80 degrees at about beta's pace, back at gamma, past vertical, back again.
POUR = ((1.4, 0.4), (0.05, -1.0), (1.9, 0.8), (0.05, -1.0))
#: Drain: the pot about its centre to 92 degrees (its corner over the bowl).
DRAIN = ((1.6, 0.4),)

THIN = ["source.wall=0.004", "destination.wall=0.004"]
SMALL = ["particles.radius=0.0035", "particles.mass=0.0005", "particles.friction=0.5"]


def leaks(task: str, sets: list[str], program) -> tuple[dict, list]:
    cfg = load_scene(task, None, sets).apply(default_config(task, seed=0))
    world = build_scene(task, "pr2", cfg)
    start = world.measures()
    tilt_program(world, program)
    end = world.measures()
    assert start.get("in_source") == end["particles"], "every particle settled in the source"
    parts = end["in_source"] + end["in_destination"] + end["in_transit"] + end["spilled"]
    assert parts == end["particles"]
    return end, world.leak_log


def test_the_smallest_lightest_most_slippery_particles_in_the_thinnest_cup() -> None:
    m, log = leaks("pour", SMALL + THIN, POUR)
    assert m["leaked"] == 0, log
    assert m["in_destination"] > 0


def test_the_draining_pot_at_its_edges_keeps_what_is_not_poured() -> None:
    sets = [*SMALL, "particles.count=200", "ball_mass=0.1", "wall=0.004"]
    m, log = leaks("drain", sets, DRAIN)
    assert m["leaked"] == 0 and m["ball_leaked"] == 0, log


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_300_particles_of_3_5_mm_do_not_leak_as_they_did_with_30_iterations() -> None:
    m, log = leaks("pour", ["particles.count=300", "particles.radius=0.0035"], POUR)
    assert m["leaked"] == 0, log


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_the_most_particles_at_every_other_edge() -> None:
    m, log = leaks("pour", [*SMALL, *THIN, "particles.count=400"], POUR)
    assert m["leaked"] == 0, log
