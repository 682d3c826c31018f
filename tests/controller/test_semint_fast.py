"""SEMINT's fast geometry gives the same bits as the straightforward numpy formulas it replaced.

The closed-loop episodes and the tables depend on every fact's truth and number being exactly
what they were, so each helper that now computes in Python floats, or shares a transform
across the cycle, is compared here with the numpy formula it stands for, bit for bit (the sign
of a zero included), on random scenes: tilted sources, rotations stored in C and in Fortran
order (pinocchio's), boards with room above them, and points exactly on the boxes' faces or one
ulp either side of them.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from controller.semint import Box, Interpreter, Scene, SemintConfig
from controller.semint.context import Context, Memory
from controller.semint.counts import Counts, count
from controller.semint.facts import Fact
from controller.semint.families import FAMILIES
from controller.semint.opening import lowest_rim_point, nearest, pouring_point
from controller.semint.scene import horizontal_distance

# --- the formulas as they were (numpy on every vector) ------------------------------------------


def ref_contains(box: Box, points: np.ndarray) -> np.ndarray:
    if len(points) == 0:
        return np.zeros(0, dtype=bool)
    local = (np.asarray(points, dtype=float) - box.pos) @ box.R
    if not box.room_above:
        return (np.abs(local) <= box.half).all(axis=1)
    inside_xy = (np.abs(local[:, :2]) <= box.half[:2]).all(axis=1)
    z = local[:, 2]
    return inside_xy & (z >= -box.half[2]) & (z <= box.half[2] + box.room_above)


# The 3-vector dots of the references are elementwise products summed left to right (numpy's
# sum of three), not ``@``: BLAS's ddot is that sum with some kernels and rounds the last bit
# otherwise (the SkylakeX kernel OpenBLAS picks on an AVX-512 CPU), while the Python-float
# sums of the code under test are the same bits on every machine.
def dot3(a: np.ndarray, b: np.ndarray) -> float:
    return float((a * b).sum())


def norm(v: np.ndarray) -> float:
    """The Euclidean norm as the square root of that sum (np.linalg.norm's is BLAS's dot)."""
    return float(np.sqrt((v * v).sum()))


def ref_top_z(box: Box) -> float:
    return float(box.pos[2] + dot3(np.abs(box.R[2]), box.half))


def ref_bottom_z(box: Box) -> float:
    return float(box.pos[2] - dot3(np.abs(box.R[2]), box.half))


def ref_rim(box: Box, fraction: float, corners: bool) -> np.ndarray:
    hx, hy, hz = box.half[0] * fraction, box.half[1] * fraction, box.half[2]
    if corners:
        local = np.array([[hx, hy, hz], [hx, -hy, hz], [-hx, hy, hz], [-hx, -hy, hz]])
    else:
        local = np.array([[hx, 0, hz], [-hx, 0, hz], [0, hy, hz], [0, -hy, hz]])
    return local @ box.R.T + box.pos


def ref_distance_to(box: Box, point: np.ndarray) -> float:
    local = ((np.asarray(point, dtype=float)[None] - box.pos) @ box.R)[0]
    return norm(np.maximum(np.abs(local) - box.half, 0.0))


def ref_count(scene: Scene) -> Counts:
    pts = scene.points
    if len(pts) == 0:
        return Counts(0, 0, 0, 0)
    in_dst = ref_contains(scene.destination, pts)
    in_src = ref_contains(scene.source, pts)
    if scene.source.room_above:
        in_src &= ~in_dst
    else:
        in_dst &= ~in_src
    below_rim = pts[:, 2] < ref_top_z(scene.destination)
    spilled = ~in_src & ~in_dst & below_rim
    return Counts(int(in_src.sum()), int(in_dst.sum()), int(spilled.sum()), len(pts))


def ref_opening_within(p: np.ndarray, dst: Box, fraction: float) -> tuple[bool, float]:
    local = ((p[None] - dst.pos) @ dst.R)[0]
    inside = bool((np.abs(local[:2]) < dst.half[:2] * fraction).all())
    return inside, norm(p[:2] - dst.pos[:2])


# --- random scenes ------------------------------------------------------------------------------


def bits(x) -> bytes:
    """The exact bits of a float or an array of them (so -0.0 differs from 0.0)."""
    return np.asarray(x, dtype=float).tobytes()


def rotation(rng: np.random.Generator, max_angle: float) -> np.ndarray:
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    a = rng.uniform(0.0, max_angle)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K


def random_box(rng: np.random.Generator, name: str, board: bool = False) -> Box:
    kind = rng.integers(0, 3)
    if kind == 0:  # upright, on a dyadic grid: points land exactly on its faces
        R = np.eye(3)
        pos = rng.integers(-8, 8, 3) / 16.0
        half = rng.integers(1, 4, 3) / 32.0
    else:
        R = rotation(rng, np.pi)
        if kind == 2:
            R = np.asfortranarray(R)  # pinocchio's rotations are column-major
        pos = rng.uniform(-0.3, 0.3, 3)
        half = rng.uniform(0.01, 0.1, 3)
    return Box(name, pos, R, half, 0.05 if board else 0.0)


def points_around(rng: np.random.Generator, box: Box, n: int) -> np.ndarray:
    """Points inside, outside, on the faces and an ulp off them (computed through the box)."""
    local = rng.uniform(-1.3, 1.3, (n, 3)) * box.half
    k = n // 3
    axis = rng.integers(0, 3, k)
    local[np.arange(k), axis] = rng.choice([-1.0, 1.0], k) * box.half[axis]
    pts = local @ box.R.T + box.pos
    j = rng.integers(0, n, n // 6)
    pts[j] = np.nextafter(pts[j], rng.choice([-np.inf, np.inf], (len(j), 3)))
    return pts


def random_scene(seed: int) -> Scene:
    rng = np.random.default_rng(seed)
    board = seed % 4 == 3
    src = random_box(rng, "cup", board=board)
    dst = random_box(rng, "bowl")
    n = int(rng.integers(0, 4)) if seed % 10 == 0 else 140
    pts = np.vstack([points_around(rng, src, n), points_around(rng, dst, n // 2)])
    ball = points_around(rng, src, 1)[0]
    return Scene(
        src,
        dst,
        points=pts,
        total=len(pts),
        goal=40.0,
        ball="ball",
        ball_pos=ball,
        has_edges=seed % 2 == 1,
        grippers={"gripper": points_around(rng, src, 1)[0]},
    )


SEEDS = range(300)
#: The placement and opening predicates (their families read the pouring point).
PLACEMENT = ["hasOpeningWithin", "leftOf", "rightOf", "behind", "inFrontOf", "near", "above"]


def test_containment_and_counts_are_the_formulas():
    for seed in SEEDS[::3]:
        s = random_scene(seed)
        for box in (s.source, s.destination):
            np.testing.assert_array_equal(box.contains(s.points), ref_contains(box, s.points))
        ctx = Context(s, SemintConfig(), Memory())
        np.testing.assert_array_equal(ctx.inside_source, ref_contains(s.source, s.points))
        assert bits(ctx.source_local) == bits((s.points - s.source.pos) @ s.source.R)
        mask = ctx.inside_source.copy()
        assert ctx.counts == ref_count(s) == count(s)
        assert all(type(v) is int for v in dataclasses.astuple(ctx.counts))
        np.testing.assert_array_equal(ctx.inside_source, mask)  # a board's count leaves it whole


def test_the_boundary_cases_are_really_there():
    """The random scenes hold points exactly on a face, inside and outside by an ulp."""
    on = near_in = near_out = 0
    for seed in SEEDS:
        s = random_scene(seed)
        if not (s.destination.R == np.eye(3)).all():
            continue
        gap = np.abs(s.points - s.destination.pos) - s.destination.half
        on += int((gap == 0).sum())
        near_in += int(((gap < 0) & (gap > -1e-15)).sum())
        near_out += int(((gap > 0) & (gap < 1e-15)).sum())
    assert on > 100 and near_in > 10 and near_out > 10


def test_box_heights_rims_and_distances_are_the_formulas():
    for seed in SEEDS:
        s = random_scene(seed)
        for box in (s.source, s.destination):
            assert bits(box.top_z()) == bits(ref_top_z(box))
            assert bits(box.bottom_z()) == bits(ref_bottom_z(box))
            assert bits(box.bottom_centre_z()) == bits(box.bottom_centre()[2])
            for fraction in (1.0, 0.85):
                for corners in (False, True):
                    assert bits(box.rim(fraction, corners)) == bits(ref_rim(box, fraction, corners))
            for p in (s.ball_pos, s.grippers["gripper"], box.pos):
                assert bits(box.distance_to(p)) == bits(ref_distance_to(box, p))
        a, b = s.source.pos, s.destination.pos
        assert bits(horizontal_distance(a, b)) == bits(norm(a[:2] - b[:2]))


def test_pouring_point_and_opening_are_the_formulas():
    for seed in SEEDS:
        s = random_scene(seed)
        cfg = SemintConfig()
        ctx = Context(s, cfg, Memory())
        rim = ref_rim(s.source, cfg.source_rim_fraction, s.has_edges)
        p = rim[int(np.argmin(((rim - s.destination.pos) ** 2).sum(axis=1)))]
        assert bits(pouring_point(ctx)) == bits(p)
        low = ref_rim(s.source, 1.0, s.has_edges)
        assert bits(lowest_rim_point(ctx)) == bits(low[int(np.argmin(low[:, 2]))])
        lits = Interpreter(cfg, always=PLACEMENT).step(s).literals
        inside, d = ref_opening_within(p, s.destination, cfg.dest_opening_fraction)
        atom = "hasOpeningWithin(cup,bowl)"
        assert bits(lits[atom if inside else "-" + atom]) == bits(d)
        dx, dy = (s.destination.pos[:2] - p[:2]).tolist()
        for name, v in (("inFrontOf", dx), ("behind", -dx), ("leftOf", dy), ("rightOf", -dy)):
            if v > cfg.placement_tolerance_m:
                assert bits(lits[f"{name}(bowl,cup)"]) == bits(v)
        near = norm(s.source.pos[:2] - s.destination.pos[:2])
        assert bits(lits.get("near(cup,bowl)", lits.get("-near(cup,bowl)"))) == bits(near)
        clearance = float(s.source.bottom_centre()[2] - ref_top_z(s.destination))
        assert bits(lits.get("above(cup,bowl)", lits.get("-above(cup,bowl)"))) == bits(clearance)


def test_nearest_is_argmin_with_its_ties_and_nans():
    rng = np.random.default_rng(7)
    for _ in range(2000):
        pts = rng.integers(-2, 3, (4, 3)) / 4.0  # many exact ties
        t = rng.integers(-2, 3, 3) / 4.0
        assert nearest(pts, t) == int(np.argmin(((pts - t) ** 2).sum(axis=1)))
    pts = np.array([[1.0, 0, 0], [np.nan, 0, 0], [0, 0, 0], [np.nan, 1, 0]])
    assert nearest(pts, np.zeros(3)) == int(np.argmin(((pts - 0.0) ** 2).sum(axis=1))) == 1


def test_fact_is_still_a_frozen_value():
    f = Fact("poursTo", ("cup", "bowl"), False, 3)
    assert f.atom == "poursTo(cup,bowl)" and f.literal == "-poursTo(cup,bowl)"
    assert f == Fact("poursTo", ("cup", "bowl"), False, 3) and hash(f) == hash(
        dataclasses.replace(f)
    )
    assert f != Fact("poursTo", ("cup", "bowl"), True, 3)
    assert Fact("near", ("a", "b"), False, negatable=False).literal is None
    assert dataclasses.replace(f, holds=True).literal == "poursTo(cup,bowl)"
    assert (
        repr(f)
        == "Fact(predicate='poursTo', args=('cup', 'bowl'), holds=False, value=3, negatable=True)"
    )
    with pytest.raises(dataclasses.FrozenInstanceError):
        f.holds = True  # type: ignore[misc]


def test_the_plan_follows_the_queries_of_each_cycle():
    s = random_scene(1)
    interp = Interpreter(always=["near"])
    first = interp.step(s, ["Q_poursTo(cup,bowl)", "Q_nope(x)"])
    assert first.families == ["near", "poursTo"] and first.unknown_queries == ["nope"]
    first.unknown_queries.append("mine")  # the caller's list, not the interpreter's
    again = interp.step(s, ("Q_poursTo(cup,bowl)", "Q_nope(x)"))
    assert again.unknown_queries == ["nope"]
    assert interp.step(s).families == ["near"]
    assert interp.step(s, iter(["Q_upright(cup)"])).families == ["near", "upright"]


def test_every_family_makes_only_its_own_predicates():
    """The interpreter filters a family's facts only when some of its predicates are unwanted."""
    for seed in SEEDS[::10]:
        s = random_scene(seed)
        for cfg in (SemintConfig(), SemintConfig(close_to_opening_from="rim")):
            ctx = Context(s, cfg, Memory())
            for preds, family in FAMILIES.values():
                assert {f.predicate for f in family(ctx)} <= preds
