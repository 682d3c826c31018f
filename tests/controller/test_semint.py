"""SEMINT fact families on hand-made scenes: each predicate, its threshold and its number."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from controller.semint import Box, Interpreter, Scene, SemintConfig

CUP_HALF = np.array([0.04, 0.04, 0.08])
BOWL_HALF = np.array([0.06, 0.06, 0.06])


def rot_x(angle: float) -> np.ndarray:
    return pin.utils.rotate("x", angle)


def cup(pos=(0.0, 0.0, 0.3), R=None) -> Box:
    return Box("cup", np.array(pos, float), np.eye(3) if R is None else R, CUP_HALF)


def bowl(pos=(0.0, 0.0, 0.06)) -> Box:
    return Box("bowl", np.array(pos, float), np.eye(3), BOWL_HALF)


def points_in(box: Box, n: int, rng=None) -> np.ndarray:
    rng = rng or np.random.default_rng(1)
    local = rng.uniform(-0.9, 0.9, (n, 3)) * box.half
    return local @ box.R.T + box.pos


def scene(source=None, dest=None, points=None, **kw) -> Scene:
    s, d = source or cup(), dest or bowl()
    pts = np.zeros((0, 3)) if points is None else points
    return Scene(source=s, destination=d, points=pts, total=kw.pop("total", len(pts)), **kw)


def facts(sc: Scene, wanted, interp: Interpreter | None = None, queries=()):
    interp = interp or Interpreter(always=wanted)
    return interp.step(sc, queries).literals


def test_near_carries_the_distance():
    lits = facts(scene(source=cup((0.2, 0.1, 0.3))), ["near"])
    assert lits == {"near(cup,bowl)": pytest.approx(np.hypot(0.2, 0.1))}
    lits = facts(scene(source=cup((0.5, 0.1, 0.3))), ["near"])
    assert "-near(cup,bowl)" in lits


def test_above_and_far_above():
    # cup bottom at 0.3 - 0.08 = 0.22, bowl rim at 0.12: clearance 0.10 -> above, not farAbove
    lits = facts(scene(source=cup((0, 0, 0.3))), ["above", "farAbove"])
    assert lits["above(cup,bowl)"] == pytest.approx(0.10)
    assert "-farAbove(cup,bowl)" in lits
    lits = facts(scene(source=cup((0, 0, 0.45))), ["above", "farAbove"])
    assert "farAbove(cup,bowl)" in lits
    lits = facts(scene(source=cup((0, 0, 0.15))), ["above"])
    assert "-above(cup,bowl)" in lits


def test_clears_rim_measures_from_the_lowest_corner_of_a_tilted_source():
    upright = facts(scene(source=cup((0, 0, 0.3))), ["clearsRim", "above"])
    assert upright["clearsRim(cup,bowl)"] == pytest.approx(upright["above(cup,bowl)"])
    tipped = cup((0, 0, 0.3), R=rot_x(np.radians(90)))  # on its side: the lowest corner is a rim's
    lits = facts(scene(source=tipped), ["clearsRim", "above"])
    lowest = 0.3 - CUP_HALF[1]
    assert lits["above(cup,bowl)"] == pytest.approx(0.3 - 0.12)  # the bottom's centre: level
    assert lits["clearsRim(cup,bowl)"] == pytest.approx(lowest - 0.12)
    low = facts(scene(source=cup((0, 0, 0.15), R=rot_x(np.radians(90)))), ["clearsRim", "above"])
    assert "above(cup,bowl)" in low and "-clearsRim(cup,bowl)" in low


def test_directions_name_the_destination_first():
    # Destination left (+y) and in front (+x) of the source by more than 5 mm.
    lits = facts(scene(source=cup((-0.3, -0.2, 0.3))), ["leftOf", "rightOf", "behind", "inFrontOf"])
    assert set(lits) == {"leftOf(bowl,cup)", "inFrontOf(bowl,cup)"}
    assert lits["leftOf(bowl,cup)"] > 0.1
    lits = facts(scene(source=cup((0.3, 0.2, 0.3))), ["leftOf", "rightOf", "behind", "inFrontOf"])
    assert set(lits) == {"rightOf(bowl,cup)", "behind(bowl,cup)"}
    # Aligned within the tolerance on x: no x relation at all.
    lits = facts(scene(source=cup((0.0, 0.2 + 0.04 * 0.85, 0.3))), ["behind", "inFrontOf"])
    assert lits == {}


def test_opening_within():
    lits = facts(scene(source=cup((0.01, 0.0, 0.3))), ["hasOpeningWithin"])
    assert "hasOpeningWithin(cup,bowl)" in lits
    lits = facts(scene(source=cup((0.2, 0.0, 0.3))), ["hasOpeningWithin"])
    assert "-hasOpeningWithin(cup,bowl)" in lits


def test_tilted_and_upright_with_the_angle():
    lits = facts(scene(source=cup(R=rot_x(np.radians(5)))), ["isTilted", "upright"])
    assert lits["upright(cup)"] == pytest.approx(5.0) and "-isTilted(cup)" in lits
    lits = facts(scene(source=cup(R=rot_x(np.radians(60)))), ["isTilted", "upright"])
    assert lits["isTilted(cup)"] == pytest.approx(60.0) and "-upright(cup)" in lits
    lits = facts(scene(source=cup(R=rot_x(np.radians(30)))), ["isTilted", "upright"])
    assert set(lits) == {"-isTilted(cup)", "-upright(cup)"}


def test_past_vertical_from_90_degrees():
    lits = facts(scene(source=cup(R=rot_x(np.radians(85)))), ["pastVertical"])
    assert lits == {"-pastVertical(cup)": pytest.approx(85.0)}
    lits = facts(scene(source=cup(R=rot_x(np.radians(92)))), ["pastVertical"])
    assert lits == {"pastVertical(cup)": pytest.approx(92.0)}


def test_over_tilted_from_100_degrees():
    lits = facts(scene(source=cup(R=rot_x(np.radians(95)))), ["overTilted"])
    assert lits == {"-overTilted(cup)": pytest.approx(95.0)}
    lits = facts(scene(source=cup(R=rot_x(np.radians(105)))), ["overTilted"])
    assert lits == {"overTilted(cup)": pytest.approx(105.0)}


def test_contains_counts():
    src = cup()
    lits = facts(scene(source=src, points=points_in(src, 12)), ["contains"])
    assert lits["contains(cup,particles)"] == 12 and lits["-contains(bowl,particles)"] == 0


def pour_cycles(
    counts_per_cycle, tilt_deg=60.0, spilled_per_cycle=0, total=140, config=None, extra=()
):
    """Run SEMINT over cycles in which ``k`` particles move from the cup to the bowl."""
    src, dst = cup((0, 0, 0.3), rot_x(np.radians(tilt_deg))), bowl()
    flow = ["poursTo", "slowFlowFrom", "fastFlowFrom", "isSpilling", "movesUpIn", *extra]
    interp = Interpreter(config, always=flow)
    in_src, in_dst, spilled = total, 0, 0
    out = []
    for k in counts_per_cycle:
        in_src -= k + spilled_per_cycle
        in_dst += k
        spilled += spilled_per_cycle
        pts = np.vstack(
            [
                points_in(src, in_src),
                points_in(dst, in_dst),
                np.tile([1.0, 1.0, 0.01], (spilled, 1)),
            ]
        )
        out.append(interp.step(scene(source=src, dest=dst, points=pts, total=total)).literals)
    return out


def test_pours_to_and_flow_speed():
    cycles = pour_cycles([0, 3, 3, 3, 30, 30, 30])
    assert "-poursTo(cup,bowl)" in cycles[0]
    assert cycles[1]["poursTo(cup,bowl)"] == 3
    assert "slowFlowFrom(cup,bowl)" in cycles[3] and "fastFlowFrom(cup,bowl)" not in cycles[3]
    assert "fastFlowFrom(cup,bowl)" in cycles[6]
    assert cycles[6]["fastFlowFrom(cup,bowl)"] == pytest.approx(30.0)
    assert cycles[2]["movesUpIn(particles,bowl)"] == 3


def test_no_pouring_while_upright():
    cycles = pour_cycles([0, 5], tilt_deg=0.0)
    assert "-poursTo(cup,bowl)" in cycles[1] and "slowFlowFrom(cup,bowl)" not in cycles[1]


def test_flowed_recently_holds_through_the_gaps_of_a_trickle():
    short = SemintConfig().with_overrides({"flowed_recently_cycles": 3})
    cycles = pour_cycles([0, 1, 0, 0, 0, 2, 0], config=short, extra=["flowedRecently"])
    held = [c.get("flowedRecently(cup,bowl)") for c in cycles]
    assert "-flowedRecently(cup,bowl)" in cycles[0]  # nothing has flowed yet
    assert held[1:4] == [0, 1, 2]  # cycles since the last outflow, within the window
    assert cycles[4]["-flowedRecently(cup,bowl)"] == 3  # three quiet cycles: it has stopped
    assert held[5:] == [0, 1]
    default = pour_cycles([0, 1] + [0] * 10, extra=["flowedRecently"])  # 10 cycles, 1 s
    assert default[10]["flowedRecently(cup,bowl)"] == 9
    assert "-flowedRecently(cup,bowl)" in default[11]


def test_spilling_over_twenty_percent_in_one_cycle():
    few = pour_cycles([0, 1, 1], spilled_per_cycle=20)  # 20 of 140 = 14 %
    assert "-isSpilling(particles)" in few[2]
    many = pour_cycles([0, 1, 1], spilled_per_cycle=30)  # 21 %
    assert many[2]["isSpilling(particles)"] == 30


def test_spilling_as_a_trickle_in_five_of_ten_cycles_when_configured():
    trickle = SemintConfig().with_overrides({"spilling_cycles": 5})
    cycles = pour_cycles([1] * 8, spilled_per_cycle=1, config=trickle)  # one more each cycle
    assert "-isSpilling(particles)" in cycles[4]  # 4 growing cycles so far
    assert cycles[5]["isSpilling(particles)"] == 1  # the 5th
    default = pour_cycles([1] * 8, spilled_per_cycle=1)
    assert all("-isSpilling(particles)" in c for c in default)


def test_goal_almost_reached_and_few_left():
    src, dst = cup(), bowl()
    wanted = ["goalReached", "almostGoalReached", "fewLeft"]
    cases = (
        (31, {"-goalReached(bowl)", "-almostGoalReached(bowl)"}),  # 31 < 0.8 * 40
        (32, {"-goalReached(bowl)", "almostGoalReached(bowl)"}),
        (40, {"goalReached(bowl)", "almostGoalReached(bowl)"}),
    )
    for in_dst, expect in cases:
        pts = np.vstack([points_in(src, 3), points_in(dst, in_dst)])
        lits = facts(scene(source=src, dest=dst, points=pts, goal=40), wanted)
        assert set(lits) == expect | {"fewLeft(cup)"}
        assert all(lits[e] == in_dst for e in expect)
        assert lits["fewLeft(cup)"] == 3
    pts = points_in(src, 6)
    assert "-fewLeft(cup)" in facts(scene(source=src, dest=dst, points=pts, goal=40), wanted)


def test_close_to_opening_of_the_pouring_edge():
    src = Box("pot", np.array([0, 0, 0.3]), rot_x(np.radians(40)), np.array([0.1, 0.1, 0.05]))
    low = src.rim(1.0, corners=True)
    edge = low[np.argmin(low[:, 2])]
    interp = Interpreter(always=["closeToOpening"])
    near_ball = scene(source=src, ball="ball", ball_pos=edge + [0, 0.02, 0.01], has_edges=True)
    assert interp.step(near_ball).literals["closeToOpening(ball,pot)"] < 0.03
    far_ball = scene(source=src, ball="ball", ball_pos=src.pos, has_edges=True)
    assert "-closeToOpening(ball,pot)" in interp.step(far_ball).literals


def test_close_to_opening_from_the_rim_measures_to_the_rim_edges_at_the_pouring_corner():
    # the 12 x 18 cm pot tilted 60 degrees about its x axis, a little about its y axis so that
    # one corner of the low end is the lowest rim point
    R = rot_x(np.radians(60)) @ pin.utils.rotate("y", np.radians(5))
    src = Box("pot", np.array([0, 0, 0.3]), R, np.array([0.06, 0.09, 0.045]))
    rim = src.rim(1.0, corners=True)
    cx, cy, cz = src.to_local(rim[np.argmin(rim[:, 2])][None])[0]
    assert cy == pytest.approx(-0.09) and cz == pytest.approx(0.045)
    sx = np.sign(cx)  # the corner's side of x; inward is -sx in x and +y in y
    by_rim = Interpreter(SemintConfig(close_to_opening_from="rim"), always=["closeToOpening"])
    by_corner = Interpreter(SemintConfig(close_to_opening_m=0.04), always=["closeToOpening"])

    def at(interp, along_x, in_y, depth, has_edges=True):
        local = np.array([cx - sx * along_x, cy + in_y, cz - depth])
        sc = scene(source=src, ball="ball", ball_pos=src.pos + R @ local, has_edges=has_edges)
        return interp.step(sc).literals

    # on the pile in the corner's valley, against the low end wall, 2.5 cm below the rim: the
    # corner's 4 cm holds (3.9 cm), the rim's edge is 2.9 cm away, and it cannot leave
    assert at(by_corner, 0.025, 0.015, 0.025)["closeToOpening(ball,pot)"] == pytest.approx(
        np.sqrt(0.025**2 + 0.015**2 + 0.025**2)
    )
    assert at(by_rim, 0.025, 0.015, 0.025)["-closeToOpening(ball,pot)"] == pytest.approx(
        np.hypot(0.015, 0.025)
    )
    # up at the lip half-way along the low edge, 1.2 cm below the rim: close to the rim, though
    # 6 cm from the corner
    assert "-closeToOpening(ball,pot)" in at(by_corner, 0.06, 0.015, 0.012)
    assert at(by_rim, 0.06, 0.015, 0.012)["closeToOpening(ball,pot)"] == pytest.approx(
        np.hypot(0.015, 0.012)
    )
    # at the other rim edge through the corner (along y), 1 cm below it: close
    lits = at(by_rim, 0.015, 0.05, 0.01)
    assert lits["closeToOpening(ball,pot)"] == pytest.approx(np.hypot(0.015, 0.01))
    # deep on the floor under the middle of the low edge: far from either edge
    assert "-closeToOpening(ball,pot)" in at(by_rim, 0.06, 0.015, 0.075)
    # a source without edges: the distance to its lowest rim point, as "corner" measures it
    pt = src.rim(1.0)[np.argmin(src.rim(1.0)[:, 2])]
    sc = scene(source=src, ball="ball", ball_pos=pt + np.array([0.0, 0.0, -0.02]))
    assert by_rim.step(sc).literals["closeToOpening(ball,pot)"] == pytest.approx(0.02)
    with pytest.raises(ValueError, match="close_to_opening_from"):
        SemintConfig(close_to_opening_from="edge")


def test_close_to_opening_from_the_rim_holds_until_the_ball_is_away_from_it_or_upright():
    by_rim = Interpreter(SemintConfig(close_to_opening_from="rim"), always=["closeToOpening"])

    def at(tilt_deg, depth, t):
        R = rot_x(np.radians(tilt_deg)) @ pin.utils.rotate("y", np.radians(5))
        src = Box("pot", np.array([0, 0, 0.3]), R, np.array([0.06, 0.09, 0.045]))
        rim = src.rim(1.0, corners=True)
        cx, cy, cz = src.to_local(rim[np.argmin(rim[:, 2])][None])[0]
        local = np.array([cx - np.sign(cx) * 0.03, cy + 0.015, cz - depth])  # at the low wall
        sc = scene(source=src, ball="ball", ball_pos=src.pos + R @ local, has_edges=True, t=t)
        return by_rim.step(sc).literals

    assert "-closeToOpening(ball,pot)" in at(60, 0.025, 0.0)  # on the pile: 2.9 cm from the rim
    assert "closeToOpening(ball,pot)" in at(73, 0.018, 0.1)  # lifted by the flow: 2.3 cm
    # tilting back: it holds while the ball is still on the pile (3.0, 4.2 cm from the rim) ...
    assert "closeToOpening(ball,pot)" in at(50, 0.026, 0.2)
    assert at(30, 0.039, 0.3)["closeToOpening(ball,pot)"] == pytest.approx(np.hypot(0.015, 0.039))
    # ... and lets go once it is down near the floor (4.8 cm) ...
    assert "-closeToOpening(ball,pot)" in at(25, 0.045, 0.4)
    assert "-closeToOpening(ball,pot)" in at(30, 0.039, 0.5)  # and stays off until close again
    # ... or once the pot is upright, wherever the ball is
    assert "closeToOpening(ball,pot)" in at(73, 0.018, 0.6)
    assert "closeToOpening(ball,pot)" in at(20, 0.03, 0.7)
    assert "-closeToOpening(ball,pot)" in at(8, 0.03, 0.8)


def test_corner_alignment_sign():
    tilted = pin.utils.rotate("z", np.radians(45)) @ rot_x(np.radians(40))
    src = Box("pot", np.array([0, 0, 0.3]), tilted, np.array([0.1, 0.1, 0.05]))
    interp = Interpreter(always=["aligned"])
    lits = interp.step(scene(source=src, dest=bowl((0.0, 0.5, 0.06)), has_edges=True)).literals
    ((lit, angle),) = lits.items()
    assert lit == "-aligned(corner,bowl)" and abs(angle) > 3


def test_corner_alignment_stays_defined_past_90_degrees_of_tilt():
    # The default pot (7 cm deep) turned so that one corner points along -y, tilted about x so
    # that this corner is the lowest, the destination 1.1 degrees off its direction, tilted on
    # past 90 degrees as it is for its last particles. Seen from the opening's centre the
    # corner turns round at 90 (the angle jumps to 180 and rotateTowards spun the pot, tilted);
    # from the bottom's centre it stays where it is, and upright both read the same.
    half = np.array([0.06, 0.09, 0.035])
    yaw = pin.utils.rotate("z", np.arctan2(0.06, 0.09))
    dst = bowl((0.01, -0.5, 0.06))

    def angle(tilt_deg, from_opening=False):
        src = Box("pot", np.array([0, 0, 0.3]), rot_x(np.radians(tilt_deg)) @ yaw, half)
        if from_opening:  # the measure before, for the comparison
            rim = src.rim(1.0, corners=True)
            a = (rim[np.argmin(rim[:, 2])] - src.opening_centre())[:2]
            b = (dst.pos - src.opening_centre())[:2]
            return float(np.degrees(np.arctan2(a[0] * b[1] - a[1] * b[0], a @ b)))
        sc = scene(source=src, dest=dst, has_edges=True)
        ((lit, value),) = Interpreter(always=["aligned"]).step(sc).literals.items()
        assert lit == ("-aligned(corner,bowl)" if abs(value) > 3 else "aligned(corner,bowl)")
        return value

    tilts = [60, 75, 85, 89, 91, 95, 105, 115]
    assert [angle(t) for t in tilts] == pytest.approx([1.15] * len(tilts), abs=0.1)
    before = [angle(t, from_opening=True) for t in tilts]
    assert before[:4] == pytest.approx([1.15] * 4, abs=0.1)
    assert before[4:] == pytest.approx([-178.8] * 4, abs=0.1)  # what this measure ends
    assert angle(0.0) == pytest.approx(angle(0.0, from_opening=True), abs=1e-9)


def test_contact_and_moves_towards():
    board = Box("board", np.array([0, 0, 0.3]), np.eye(3), np.array([0.15, 0.1, 0.01]))
    dst = bowl((0.5, 0.0, 0.06))
    interp = Interpreter(always=["contact", "movesTowards"])
    cubes = np.array([[0.0, 0.0, 0.32], [0.05, 0.0, 0.32]])
    sc = scene(
        source=board,
        dest=dst,
        points=cubes,
        substance="cubes",
        grippers={"gripper": np.array([-0.15, 0.0, 0.31])},
    )
    first = interp.step(sc).literals
    assert first["contact(gripper,board)"] == pytest.approx(0.0)
    assert "-movesTowards(cubes,bowl)" in first
    sc.points = cubes + [0.02, 0, 0]
    sc.grippers = {"gripper": np.array([-0.3, 0.0, 0.31])}
    second = interp.step(sc).literals
    assert second["movesTowards(cubes,bowl)"] == pytest.approx(0.02)
    assert "-contact(gripper,board)" in second


def test_query_driven_only_queried_and_always_facts_are_computed():
    src, dst = cup(), bowl()
    pts = np.vstack([points_in(src, 10), points_in(dst, 5)])
    interp = Interpreter(always=["near"], static=["SourceRole(cup)", "contains(cup,particles)"])
    sc = scene(source=src, dest=dst, points=pts, goal=40)
    plain = interp.step(sc)
    assert plain.families == ["near"]
    assert set(plain.literals) == {"near(cup,bowl)", "SourceRole(cup)", "contains(cup,particles)"}
    asked = interp.step(sc, queries=["movesUpIn(particles,bowl)", "Q_almostGoalReached(bowl)"])
    assert asked.families == ["near", "movesUp", "almostGoal"]
    assert "-movesUpIn(particles,bowl)" in asked.literals
    assert "-almostGoalReached(bowl)" in asked.literals
    contains = interp.step(sc, queries=["contains(cup,particles)", "flyAway(x)"])
    assert contains.literals["contains(cup,particles)"] == 10  # computed replaces static
    assert contains.unknown_queries == ["flyAway"]


def test_thresholds_come_from_the_config():
    cfg = SemintConfig().with_overrides({"near_m": 0.5})
    lits = Interpreter(cfg, always=["near"]).step(scene(source=cup((0.4, 0, 0.3)))).literals
    assert "near(cup,bowl)" in lits
    with pytest.raises(ValueError):
        SemintConfig().with_overrides({"nearness": 1})
    with pytest.raises(ValueError):
        Interpreter(always=["teleported"])


def test_flow_aware_goal_facts_count_what_is_in_flight():
    src, dst = cup(), bowl()
    wanted = ["inFlight", "projectedGoalReached", "nearGoal"]
    flying = np.tile([0.0, 0.0, 0.2], (1, 1))  # above the bowl's rim, outside both: in flight

    def lits(in_dst, n_fly):
        pts = np.vstack([points_in(src, 50), points_in(dst, in_dst), np.repeat(flying, n_fly, 0)])
        return facts(scene(source=src, dest=dst, points=pts, goal=40), wanted)

    none = lits(30, 0)
    assert set(none) == {"-inFlight(particles)", "-projectedGoalReached(bowl)", "-nearGoal(bowl)"}
    near = lits(30, 7)  # 3 missing <= max(3, 4)
    assert near["inFlight(particles)"] == 7 and near["nearGoal(bowl)"] == 3
    assert near["-projectedGoalReached(bowl)"] == 37
    made = lits(30, 10)
    assert made["projectedGoalReached(bowl)"] == 40 and "-nearGoal(bowl)" in made


def test_goal_takes_all_when_it_wants_at_least_what_is_left_in_the_source():
    src, dst = cup(), bowl()
    flying = np.array([[0.0, 0.0, 0.2]])

    def lits(in_src, in_dst, n_fly, goal):
        pts = np.vstack(
            [points_in(src, in_src), points_in(dst, in_dst), np.repeat(flying, n_fly, 0)]
        )
        return facts(scene(source=src, dest=dst, points=pts, goal=goal), ["goalTakesAll"])

    assert lits(8, 90, 2, 100)["goalTakesAll(bowl)"] == 0  # 100 - 92 - 8: all of it is wanted
    assert lits(8, 90, 0, 100)["goalTakesAll(bowl)"] == 2
    assert lits(50, 30, 0, 40)["-goalTakesAll(bowl)"] == -40  # a flow may overshoot
    assert "-goalTakesAll(bowl)" in lits(5, 0, 0, 0)  # no goal


def test_little_left_below_thirty_in_the_source():
    src = cup()
    lit = facts(scene(source=src, points=points_in(src, 29)), ["littleLeft"])
    assert lit["littleLeft(cup)"] == 29
    assert "-littleLeft(cup)" in facts(scene(source=src, points=points_in(src, 30)), ["littleLeft"])


def test_flow_will_reach_goal_counts_the_particles_sliding_over_the_lip():
    src, dst = cup(), bowl()
    flying = np.array([[0.0, 0.0, 0.2]])  # above the bowl's rim, outside both: in flight
    rest = points_in(src, 40) * [1, 1, 0] + [0, 0, 0.26]  # low in the cup, at rest
    lip = np.array([[0.0, 0.0, 0.37], [0.01, 0.0, 0.37], [0.0, 0.01, 0.37]])  # 1 cm below it
    in_dst = points_in(dst, 36)
    interp = Interpreter(always=["flowWillReachGoal"])

    def step(lip_pts, fly):
        pts = np.vstack([rest, lip_pts, in_dst, fly])
        return interp.step(scene(source=src, dest=dst, points=pts, goal=40, total=80)).literals

    # First cycle: no motion known yet, 36 in + 1 in flight.
    assert step(lip - [0, 0, 0.02], flying)["-flowWillReachGoal(bowl)"] == 37
    # The three at the lip moved 2 cm outwards in one cycle while particles fly: they count.
    assert step(lip, flying)["flowWillReachGoal(bowl)"] == 40
    # Resting at the lip (no motion), or moving while nothing flows: they do not.
    assert step(lip, flying)["-flowWillReachGoal(bowl)"] == 37
    still = np.array([[0.0, 0.0, 0.0]])  # a point in the bowl instead of the flying one
    step(lip - [0, 0, 0.02], still)
    assert step(lip, still)["-flowWillReachGoal(bowl)"] == 37


def test_approaches_opening_with_hysteresis():
    src = Box("pot", np.array([0, 0, 0.3]), rot_x(np.radians(40)), np.array([0.1, 0.1, 0.05]))
    low = src.rim(1.0, corners=True)
    corner = low[np.argmin(low[:, 2])]
    towards = (src.pos - corner) / np.linalg.norm(src.pos - corner)
    interp = Interpreter(always=["approachesOpening"])

    def step(dist, t):
        sc = scene(source=src, ball="ball", ball_pos=corner + towards * dist, has_edges=True, t=t)
        return interp.step(sc).literals

    assert "-approachesOpening(ball,pot)" in step(0.10, 0.0)  # first look: no motion known
    assert step(0.09, 0.1)["approachesOpening(ball,pot)"] == pytest.approx(0.09)  # 1 cm/cycle
    assert "approachesOpening(ball,pot)" in step(0.089, 0.2)  # slowing down: still holds
    assert "-approachesOpening(ball,pot)" in step(0.095, 0.3)  # rolls back 6 mm: released
    assert "approachesOpening(ball,pot)" in step(0.085, 0.35)  # on its way again
    assert "-approachesOpening(ball,pot)" in step(0.0848, 0.4)  # stopped (0.2 mm): released
    assert "-approachesOpening(ball,pot)" in step(0.085, 0.45)
    assert "-approachesOpening(ball,pot)" in step(0.084, 0.5)  # creeping 1 mm: not enough
    assert "-approachesOpening(ball,pot)" in step(0.14, 0.55)  # outside the 12 cm zone
    assert "-approachesOpening(ball,pot)" in step(0.13, 0.6)
    assert "-approachesOpening(ball,pot)" in step(0.08, 2.0)  # last look too long ago


def test_at_rim_level_measures_the_depth_below_the_opening_plane_whatever_the_tilt():
    src = Box("pot", np.array([0, 0, 0.3]), rot_x(np.radians(60)), np.array([0.06, 0.09, 0.035]))
    interp = Interpreter(always=["atRimLevel"])

    def at(local):  # a ball given in the pot's own frame
        sc = scene(source=src, ball="ball", ball_pos=src.pos + src.R @ np.array(local), t=0.0)
        return interp.step(sc).literals

    # on the floor (depth 7 cm - radius), even in the corner nearest the low rim: deep, safe
    assert at([0.04, 0.07, -0.02])["-atRimLevel(ball,pot)"] == pytest.approx(0.055)
    # on the pile, 1.8 cm under the rim's plane: not yet
    assert at([0.04, 0.07, 0.017])["-atRimLevel(ball,pot)"] == pytest.approx(0.018)
    # lifted by the flow to 1 cm under it: it can roll out; and it holds until 1.6 cm deep again
    assert at([0.04, 0.07, 0.025])["atRimLevel(ball,pot)"] == pytest.approx(0.01)
    assert "atRimLevel(ball,pot)" in at([0.04, 0.07, 0.02])
    assert "-atRimLevel(ball,pot)" in at([0.04, 0.07, 0.018])
    # no ball, no fact
    assert not any("atRimLevel" in k for k in interp.step(scene(source=src, t=0.1)).literals)


def test_at_rim_level_lets_go_of_a_ball_at_rest_once_the_source_is_upright():
    # Seed 329 of drain_precise: tilted back upright, the ball came to rest on the pile inside
    # the hysteresis band, and the held tilt-back (which upright cannot tilt back further) ended
    # the run with nothing drained.
    interp = Interpreter(always=["atRimLevel"])
    half = np.array([0.06, 0.09, 0.035])

    def at(deg, z, t):
        src = Box("pot", np.array([0, 0, 0.3]), rot_x(np.radians(deg)), half)
        ball = src.pos + src.R @ np.array([0.04, 0.07, z])
        return interp.step(scene(source=src, ball="ball", ball_pos=ball, t=t)).literals

    assert "atRimLevel(ball,pot)" in at(60, 0.025, 0.0)  # lifted to 1 cm: on
    assert "atRimLevel(ball,pot)" in at(30, 0.021, 0.1)  # tilting back, 1.4 cm deep: held
    assert "atRimLevel(ball,pot)" in at(5, 0.020, 0.2)  # upright but still sinking: held
    assert "-atRimLevel(ball,pot)" in at(5, 0.0199, 0.3)  # upright and at rest: let go
    assert "-atRimLevel(ball,pot)" in at(5, 0.0199, 0.4)
    # tilted, a ball at rest in the band stays held (the tilt-back goes on)
    assert "atRimLevel(ball,pot)" in at(60, 0.025, 0.5)
    assert "atRimLevel(ball,pot)" in at(40, 0.020, 0.6)
    assert "atRimLevel(ball,pot)" in at(40, 0.020, 0.7)


def test_extended_measures_the_pusher_along_the_board():
    board = Box("board", np.array([0, 0, 0.3]), np.eye(3), np.array([0.15, 0.1, 0.01]))
    interp = Interpreter(always=["extended"])
    sc = scene(
        source=board, dest=bowl((0.5, 0, 0.06)), grippers={"gripper": np.array([-0.15, 0, 0.31])}
    )
    assert "-extended(gripper,board)" in interp.step(sc).literals
    sc.grippers = {"gripper": np.array([-0.12, 0.0, 0.31])}
    assert interp.step(sc).literals["extended(gripper,board)"] == pytest.approx(0.03)


def test_theory_specific_facts_are_added_by_the_task_config():
    from controller.config import load_task

    task = load_task("pour")
    assert "nearGoal" in task.always_for("pour_precise")
    assert "nearGoal" not in task.always_for("pour")
    assert "farAbove" in task.always


def test_ball_leads_once_nothing_lies_between_it_and_the_corner_and_holds_until_upright():
    half = np.array([0.06, 0.09, 0.035])

    def pot(deg):
        return Box("pot", np.array([0, 0, 0.3]), rot_x(np.radians(deg)), half)

    interp = Interpreter(always=["ballLeads"])

    def step(deg, pts_local, t):
        src = pot(deg)  # its lowest rim corner is (0.06, -0.09, 0.035) in its own frame
        world = src.pos + np.array([[0.03, -0.05, -0.01], *pts_local]).reshape(-1, 3) @ src.R.T
        bowl_pt = np.array([[1.0, 1.0, 0.0]])  # outside the pot: not counted
        sc = scene(
            source=src,
            points=np.vstack([world[1:], bowl_pt]),
            ball="ball",
            ball_pos=world[0],
            has_edges=True,
            t=t,
        )
        return interp.step(sc).literals

    ahead = [[0.045, -0.07, 0.01], [0.055, -0.085, 0.03]]  # between the ball and the corner
    behind = [[0.0, 0.0, -0.02]]
    # tilted far, two particles between the ball and the corner, one behind: it does not lead
    assert step(80, ahead + behind, 0.0)["-ballLeads(ball,pot)"] == 1
    # those two drained: the ball leads the one behind it
    assert step(80, behind, 0.1)["ballLeads(ball,pot)"] == 1
    # tilting back: still holds at 30 degrees (the line has not broken up), released upright
    assert "ballLeads(ball,pot)" in step(30, behind, 0.2)
    assert "-ballLeads(ball,pot)" in step(5, behind, 0.3)
    # below 75 degrees a ball nearest the corner is in the floor's corner, no line yet: no
    assert "-ballLeads(ball,pot)" in step(60, behind, 0.4)
    # nothing left behind it: nothing to let pass
    assert step(80, [], 0.5)["-ballLeads(ball,pot)"] == 0
    assert not any("ballLeads" in k for k in interp.step(scene(source=pot(80), t=0.6)).literals)


def test_a_theory_may_set_its_own_thresholds_on_top_of_the_tasks():
    from controller.config import parse_task

    raw = {
        "frames": [{"name": "f", "arms": ["right"], "primitives": {"moveUp": "z+"}}],
        "semint": {
            "close_to_opening_m": 0.04,
            "theories": {"precise": {"always": ["nearGoal"], "few_left_below": 2}},
        },
    }
    task = parse_task(raw)
    assert task.semint_for("precise").few_left_below == 2
    assert task.semint_for("precise").close_to_opening_m == 0.04  # the task's still holds
    assert task.semint_for("other") is task.semint
    assert task.semint.few_left_below == 6
    assert task.always_for("precise") == ("nearGoal",)
    raw["semint"]["theories"]["precise"]["few_left_bellow"] = 3
    with pytest.raises(ValueError, match="few_left_bellow"):
        parse_task(raw)


def test_a_board_holds_what_lies_on_it():
    board = Box("board", np.array([0, 0, 0.3]), np.eye(3), np.array([0.1, 0.2, 0.01]), 0.05)
    cubes = np.array([[0.0, 0.0, 0.322], [0.0, 0.1, 0.35], [0.0, 0.0, 0.4], [0.3, 0.0, 0.32]])
    np.testing.assert_array_equal(board.contains(cubes), [True, True, False, False])
    assert board.distance_to(np.array([0.0, 0.0, 0.33])) == pytest.approx(0.02)
