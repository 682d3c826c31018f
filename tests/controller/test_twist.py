"""Eq. (1) and (3): every primitive, combinations, signs, tilt direction and frames."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from controller.config import load_task, parse_task
from controller.twist import (
    Gains,
    boolean_set,
    eq1_twist,
    eq3_twist,
    n_t_tilt_back_rate,
    parse_axis,
    primitive_name,
    tilt_back_axis,
    tilt_back_choice,
    tilt_direction,
)

G = Gains()
N_T = np.array([-1.0, 0.0, 0.0])
N_Z = np.array([0.0, 0.0, 1.0])
TABLE = load_task("pour").frames[0].primitives

#: primitive -> expected twist (v, w) with n_t = -x, n_z = +z and the paper's gains.
EXPECTED = {
    "moveForward": [G.alpha, 0, 0, 0, 0, 0],
    "moveBack": [-G.alpha, 0, 0, 0, 0, 0],
    "moveLeft": [0, G.alpha, 0, 0, 0, 0],
    "moveRight": [0, -G.alpha, 0, 0, 0, 0],
    "moveUp": [0, 0, G.alpha, 0, 0, 0],
    "moveDown": [0, 0, -G.alpha, 0, 0, 0],
    "increaseTilting": [0, 0, 0, -G.beta, 0, 0],
    "decreaseTilting": [0, 0, 0, G.gamma, 0, 0],
    "rotateLeft": [0, 0, 0, 0, 0, G.beta],
    "rotateRight": [0, 0, 0, 0, 0, -G.beta],
}


def twist_of(prims, **kw):
    b, unknown = boolean_set(prims, TABLE)
    assert unknown == []
    return eq1_twist(b, G, N_T, N_Z, **kw)


def test_paper_gains_are_the_defaults():
    assert (G.alpha, G.beta, G.gamma) == (0.02, 0.03, 1.0)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_each_primitive_alone(name):
    np.testing.assert_allclose(twist_of([f"{name}(cup)"]), EXPECTED[name], atol=1e-12)


def test_every_pair_is_the_sum_of_its_parts():
    for a, b in itertools.combinations(sorted(EXPECTED), 2):
        expected = np.add(EXPECTED[a], EXPECTED[b])
        np.testing.assert_allclose(twist_of([f"{a}(cup)", f"{b}(cup)"]), expected, atol=1e-12)


def test_opposite_primitives_cancel_and_duplicates_do_not_add():
    np.testing.assert_allclose(twist_of(["moveLeft(cup)", "moveRight(cup)"]), np.zeros(6))
    np.testing.assert_allclose(twist_of(["moveUp(cup)", "moveUp(cup)"]), EXPECTED["moveUp"])


def test_no_primitive_is_zero_twist():
    np.testing.assert_array_equal(twist_of([]), np.zeros(6))


def test_unknown_primitives_are_reported_not_mapped():
    b, unknown = boolean_set(["dance(cup)", "moveUp(cup)", "not a literal ("], TABLE)
    assert unknown == ["dance(cup)", "not a literal ("]
    assert b["z+"] == 1.0 and sum(b.values()) == 1.0


def test_primitive_names_accept_perform_prefix_and_arguments():
    assert primitive_name("P_increaseTilting(cup)") == "increaseTilting"
    assert primitive_name("moveLeft") == "moveLeft"
    assert primitive_name(" rotateTowards(corner, bowl) ") == "rotateTowards"
    with pytest.raises(ValueError):
        primitive_name("(x)")


def test_tilt_direction_tips_the_opening_towards_the_destination():
    left = tilt_direction(np.array([0.0, 0.0]), np.array([0.1, 0.5]))
    right = tilt_direction(np.array([0.0, 0.0]), np.array([0.1, -0.5]))
    np.testing.assert_allclose(left, [-1, 0, 0])
    np.testing.assert_allclose(right, [1, 0, 0])
    up = np.array([0.0, 0.0, 1.0])
    # A small positive rotation about n_t moves the up axis towards the destination's side.
    assert np.cross(left, up)[1] > 0 and np.cross(right, up)[1] < 0


def test_rotation_axis_and_special_tokens():
    tilted_z = np.array([0.0, -np.sin(0.5), np.cos(0.5)])
    b, _ = boolean_set(["rotateLeft(cup)"], TABLE)
    np.testing.assert_allclose(eq1_twist(b, G, N_T, tilted_z)[3:], G.beta * tilted_z)
    b, _ = boolean_set(["rotateTowards(corner,bowl)"], TABLE)
    np.testing.assert_allclose(eq1_twist(b, G, N_T, N_Z, rotate_sign=-2.0)[3:], [0, 0, -G.beta])
    np.testing.assert_allclose(eq1_twist(b, G, N_T, N_Z, rotate_sign=0.0), np.zeros(6))
    b, _ = boolean_set(["moveTowards(bowl)"], TABLE)
    towards = np.array([0.6, 0.8, 0.0])
    np.testing.assert_allclose(eq1_twist(b, G, N_T, N_Z, towards=towards)[:3], G.alpha * towards)


def test_eq3_pushes_along_its_axis_without_rotation():
    table = load_task("scrape").frames[1].primitives
    n_p = np.array([0.0, 1.0, 0.0])
    for prims, sign in ((["pushMore(board)"], 1), (["pushLess(board)"], -1), ([], 0)):
        b, unknown = boolean_set(prims, table)
        assert not unknown
        np.testing.assert_allclose(eq3_twist(b, G, n_p), [0, sign * G.push, 0, 0, 0, 0])


def test_scaled_entries_set_their_scale_and_the_largest_wins():
    """A token at a fraction or multiple of its gain; shared tokens take the largest value."""
    table = {**TABLE, "decreaseTiltingGently": "t-*0.15", "increaseTiltingFast": "t+*3"}
    b, unknown = boolean_set(["decreaseTiltingGently(cup)"], table)
    assert not unknown and b["t-"] == pytest.approx(0.15)
    np.testing.assert_allclose(eq1_twist(b, G, N_T, N_Z)[3:], -0.15 * G.gamma * N_T)
    b, _ = boolean_set(["decreaseTiltingGently(cup)", "decreaseTilting(cup)"], table)
    assert b["t-"] == 1.0  # the paper's primitive at full speed is never slowed by a gentle one
    b, _ = boolean_set(["increaseTilting(cup)", "increaseTiltingFast(cup)"], table)
    np.testing.assert_allclose(eq1_twist(b, G, N_T, N_Z)[3:], 3 * G.beta * N_T)


def test_drain_table_tilts_fast_at_three_beta():
    b, unknown = boolean_set(["increaseTiltingFast(pot)"], load_task("drain").frames[0].primitives)
    assert not unknown and b["t+"] == 3.0


@pytest.mark.parametrize(
    "entry, expected",
    [("t-", ("t-", 1.0)), ("t-*0.2", ("t-", 0.2)), (" t+ * 3 ", ("t+", 3.0)), ("r~", ("r~", 1.0))],
)
def test_parse_axis_reads_tokens_and_scales(entry, expected):
    assert parse_axis(entry) == expected


@pytest.mark.parametrize("entry", ["q+", "t-*0", "t-*-1", "t-*x", "t", ""])
def test_parse_axis_rejects_bad_entries(entry):
    with pytest.raises(ValueError):
        parse_axis(entry)


def test_a_task_table_with_a_bad_entry_is_refused_with_the_entry_named():
    raw = {"frames": [{"name": "source", "arms": ["right"], "primitives": {"tip": "t-*fast"}}]}
    with pytest.raises(ValueError, match="tip"):
        parse_task(raw)


def _eq1_vectors(b, gains, n_t, n_z, towards=None, rotate_sign=0.0):
    """Eq. (1) written as numpy vector expressions (the reference of the float version)."""
    v = gains.alpha * np.array([b["x+"] - b["x-"], b["y+"] - b["y-"], b["z+"] - b["z-"]])
    if towards is not None:
        v = v + gains.alpha * (b["w+"] - b["w-"]) * np.asarray(towards, dtype=float)
    r = b["r+"] - b["r-"] + b["r~"] * float(np.sign(rotate_sign))
    w = np.asarray(n_t, float) * (gains.beta * b["t+"] - gains.gamma * b["t-"])
    w = w + np.asarray(n_z, float) * gains.beta * r
    return np.concatenate([v, w])


def test_eq1_is_bit_identical_to_its_vector_form():
    """The tick's eq. (1) on Python floats gives exactly the bits of the vector expressions
    (closed-loop reruns of a seed depend on it), for random token values, axes and gains."""
    rng = np.random.default_rng(3)
    tokens = sorted({t for t in TABLE.values()} | {"w+", "w-", "r~"})
    for _ in range(500):
        b = dict.fromkeys(tokens, 0.0)
        for t in rng.choice(tokens, size=rng.integers(0, 5), replace=False):
            b[t] = float(rng.choice([1.0, 0.2, 3.0, rng.uniform(0, 4)]))
        b = {
            **dict.fromkeys(("x+", "x-", "y+", "y-", "z+", "z-", "t+", "t-", "r+", "r-"), 0.0),
            **b,
        }
        g = Gains(*rng.uniform(0.001, 2.0, 4))
        n_t, n_z = rng.normal(size=3), rng.normal(size=3)
        towards = rng.normal(size=3) if rng.random() < 0.5 else None
        sign = float(rng.choice([-2.0, 0.0, 0.5]))
        got = eq1_twist(b, g, n_t, n_z, towards, sign)
        want = _eq1_vectors(b, g, n_t, n_z, towards, sign)
        assert got.dtype == want.dtype and got.shape == (6,)
        assert got.tobytes() == want.tobytes()


def _rotate(v: np.ndarray, w: np.ndarray, dt: float) -> np.ndarray:
    """``v`` turned by the angular velocity ``w`` for ``dt`` (Rodrigues)."""
    angle = float(np.linalg.norm(w)) * dt
    if angle == 0.0:
        return v
    k = w / np.linalg.norm(w)
    return v * np.cos(angle) + np.cross(k, v) * np.sin(angle) + k * (k @ v) * (1 - np.cos(angle))


def _least_tilt_deg(n_back_of, z0: np.ndarray, steps: int = 150, dt: float = 0.01) -> float:
    """Drive decreaseTilting for ``steps`` ticks from height axis ``z0``; the least tilt met."""
    b, _ = boolean_set(["decreaseTilting(pot)"], load_task("drain").frames[0].primitives)
    z, least = z0, 180.0
    for _ in range(steps):
        w = eq1_twist(b, G, N_T, z, n_back=n_back_of(z))[3:]
        z = _rotate(z, w, dt)
        least = min(least, float(np.degrees(np.arccos(np.clip(z[2], -1, 1)))))
    return least


def test_tilt_back_axis_turns_the_height_axis_straight_up():
    for z in ([0.0, -0.6, 0.8], [0.3, 0.4, -0.5], [-0.2, 0.1, 0.97]):
        z = np.array(z) / np.linalg.norm(z)
        n_b = tilt_back_axis(z)
        assert n_b is not None and n_b[2] == 0.0
        np.testing.assert_allclose(np.linalg.norm(n_b), 1.0)
        dz = np.cross(n_b, z)  # d z / dt for a unit positive rotation about n_b
        # all of it goes up the great circle to the vertical: along z's projection off z
        up_tangent = np.array([0.0, 0.0, 1.0]) - z[2] * z
        np.testing.assert_allclose(dz, up_tangent / np.linalg.norm(up_tangent), atol=1e-12)
    assert tilt_back_axis(np.array([0.0, 0.001, 1.0])) is None  # within 0.6 degrees: n_t serves


def test_decrease_tilting_comes_upright_about_n_t_then_straight_up_where_n_t_alone_cannot():
    """A pot leaning 14 degrees off the plane n_t tilts in (faithful drain, goal 40, seed 331):
    about n_t it never gets nearer than 14 degrees and tips over; about n_t and then n_b it
    comes upright, and in n_t's plane it keeps the paper's n_t all the way."""
    lean = np.radians(14.0)
    tilt = np.radians(70.0)
    # tilted 70 degrees about n_t (= -x: towards +y), then leaning 14 degrees along x, out of
    # the plane n_t tilts in; turning about n_t keeps that x component
    z0 = np.array([np.sin(lean), np.cos(lean) * np.sin(tilt), np.cos(lean) * np.cos(tilt)])
    assert _least_tilt_deg(lambda z: None, z0) > 13.0
    assert _least_tilt_deg(lambda z: tilt_back_choice(z, N_T), z0) < 1.0
    assert _least_tilt_deg(tilt_back_axis, z0) < 1.0
    in_plane = np.array([0.0, np.sin(tilt), np.cos(tilt)])
    assert n_t_tilt_back_rate(in_plane, N_T) == pytest.approx(1.0)
    assert n_t_tilt_back_rate(-in_plane * [1, 1, -1], N_T) == pytest.approx(-1.0)  # past it
    assert tilt_back_choice(in_plane, N_T) is None  # n_t serves: the paper's eq. (1) exactly
    # out of the plane, n_t lowers the tilt at the cosine of the angle between the two paths
    assert n_t_tilt_back_rate(z0, N_T) == pytest.approx(
        np.cos(lean) * np.sin(tilt) / np.hypot(np.sin(lean), np.cos(lean) * np.sin(tilt))
    )
    # a negative net tilt only: increaseTilting still tips about n_t
    b, _ = boolean_set(["increaseTilting(pot)"], TABLE)
    np.testing.assert_allclose(
        eq1_twist(b, G, N_T, N_Z, n_back=tilt_back_axis(z0))[3:], G.beta * N_T
    )


def test_a_frame_names_its_tilt_back_axis_or_is_refused():
    assert load_task("drain").frames[0].tilt_back_axis == "n_t_then_upright"
    assert load_task("pour").frames[0].tilt_back_axis == "n_t"
    raw = {
        "name": "t",
        "frames": [
            {
                "name": "f",
                "equation": "eq1",
                "arms": ["right"],
                "primitives": {},
                "tilt_back_axis": "sideways",
            }
        ],
    }
    with pytest.raises(ValueError, match="tilt_back_axis must be one of"):
        parse_task(raw)
