"""Leak geometry of a container: a body pressed into a wall is no leak, one through it is."""

from __future__ import annotations

import numpy as np

from sim.containers import Container

POT = Container("pot", "pot", "box", height=0.09, wall=0.0088, half_x=0.06, half_y=0.09)
CUP = Container("cup", "cup", "cup", height=0.12, wall=0.006, radius=0.05, sides=12)
CLEAR = 0.02


def _track(c: Container, path: list[list[float]]) -> list[bool]:
    """Run one body along a path of local positions; whether it counted as a leak at each step."""
    entered = np.zeros(1, dtype=bool)
    out = []
    for p in path:
        local = np.array([p], dtype=float)
        crossed, in_wall = c.wall_crossings(local, entered | c.inside(local), CLEAR)
        # the next step sees what was inside or in the wall (sim/world.py keeps the same two)
        entered = in_wall | c.inside(local)
        out.append(bool(crossed[0]))
    return out


def test_a_body_pressed_into_a_side_wall_that_comes_back_is_no_leak() -> None:
    path = [[-0.05, y, 0.05] for y in (0.084, 0.087, 0.092, 0.095, 0.091, 0.086)]
    assert _track(POT, path) == [False] * 6


def test_a_body_crossing_a_side_wall_over_several_steps_is_a_leak() -> None:
    path = [[-0.05, y, 0.05] for y in (0.084, 0.092, 0.096, 0.098, 0.103)]
    assert _track(POT, path) == [False, False, False, False, True]


def test_a_body_through_in_one_step_and_one_through_the_bottom_are_leaks() -> None:
    assert _track(POT, [[0.0, 0.08, 0.05], [0.0, 0.11, 0.05]]) == [False, True]
    assert _track(POT, [[0.0, 0.0, 0.004], [0.0, 0.0, -0.003]]) == [False, True]
    assert _track(CUP, [[0.04, 0.0, 0.05], [0.055, 0.0, 0.05], [0.062, 0.0, 0.05]]) == [
        False,
        False,
        True,
    ]


def test_leaving_over_the_rim_or_coming_from_outside_is_no_leak() -> None:
    # over the rim: first seen outside near the rim, then falling beside the wall
    over = [[0.0, 0.085, 0.085], [0.0, 0.1, 0.095], [0.0, 0.11, 0.06], [0.0, 0.12, 0.02]]
    assert _track(POT, over) == [False] * 4
    # a body outside pressed against the outer face (a particle in the bowl under the pot)
    assert _track(POT, [[0.0, 0.12, 0.05], [0.0, 0.098, 0.05], [0.0, 0.11, 0.05]]) == [False] * 3
