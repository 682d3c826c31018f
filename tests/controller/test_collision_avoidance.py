"""Collision avoidance in the QP (issue 20): the gripper driven straight into the table and into
an obstacle stops at the safety distance with avoidance on, and goes through with it off.

The scene is what a sim's first state would describe: the PR2 in the pouring scene's start pose
(the gripper level, the arm behind it), the cup held in the right gripper, a table board 5 cm
under the cup's bottom, a 4 cm bottle in front of the cup (the ``between``
obstacle's size); distances are measured afterwards with an independent collision model of all
pairs (``CollisionScene`` with a 1 m influence), not with the QP's own rows.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from controller.collision import CollisionScene
from controller.config import load_task
from controller.servo import Servo

DT = 0.02


@pytest.fixture(scope="module")
def start_q(pr2) -> np.ndarray:
    """The pouring scene's start pose in the controller's joint order (the bench's): no robot
    shape starts within the safety distance of this file's table or bottle."""
    from controller.bench import _hold_pose

    return _hold_pose(pr2)


CUP = {"kind": "cup", "radius": 0.035, "sides": 8, "height": 0.16, "rim_height": 0.16,
       "wall": 0.0088}  # fmt: skip


def _pose(T: pin.SE3) -> dict:
    x, y, z, w = pin.Quaternion(T.rotation).coeffs()
    return {"pos": [float(v) for v in T.translation], "quat": [float(w), x, y, z]}


def _scene(pr2, q, obstacle: bool, below: float = 0.05) -> tuple[dict, dict, dict]:
    """State.scene and State.objects of the test world, and the objects as placements: the
    table ``below`` the cup's bottom (a narrow one, from 12 cm behind the cup's axis to 42 cm
    ahead, 24 cm wide: the start pose's arms are clear of it), the bottle
    (25 cm) 20 cm ahead of the cup's axis."""
    pr2.update(q)
    tool = pr2.placement(pr2.tool_frames["right"])
    cup = pin.SE3(np.eye(3), tool.translation - np.array([0.0, 0.0, 0.096]))  # outer bottom
    top = cup.translation[2] - below
    statics = [
        {"name": "table_top", "type": "box", "size": [0.27, 0.12, 0.02],
         "pos": [float(cup.translation[0]) + 0.15, float(cup.translation[1]), top - 0.02],
         "quat": [1.0, 0.0, 0.0, 0.0]},
    ]  # fmt: skip
    if obstacle:
        c = cup.translation + np.array([0.20, 0.0, 0.0])
        statics.append(
            {"name": "obstacle_bottle", "type": "cylinder", "size": [0.04, 0.125, 0.0],
             "pos": [float(c[0]), float(c[1]), top + 0.125], "quat": [1.0, 0.0, 0.0, 0.0]}
        )  # fmt: skip
    scene = {"containers": {"cup": CUP}, "held": {"cup": "r_gripper_tool_frame"},
             "statics": statics}  # fmt: skip
    return scene, {"cup": _pose(cup)}, {"cup": cup}


def _drive(
    pr2,
    q0,
    primitive: str,
    avoid: bool,
    obstacle: bool,
    ticks: int,
    below: float = 0.05,
    only: str = "",
) -> tuple[float, float, np.ndarray]:
    """Run ``ticks`` servo ticks of one primitive: the closest robot-scene distance after, the
    closest over the run (every 10 ticks) and the last configuration (``only``: distances to
    that scene shape only)."""
    task = load_task("pour")
    task = dataclasses.replace(task, collision=dataclasses.replace(task.collision, enabled=avoid))
    scene, objects, placements = _scene(pr2, q0, obstacle, below)
    servo = Servo(pr2, task, DT)
    q = q0.copy()
    servo.start(q, placements, "cup", None, scene["held"])
    assert servo.avoid(scene, objects, q) == avoid
    probe = CollisionScene(
        pr2.description, scene, objects, q0, task.collision.pairs, influence=1.0, max_pairs=999
    )

    def closest(q: np.ndarray) -> float:
        pairs = probe.close_pairs(q)
        return min(
            (p.d for p in pairs if p.body_b is None and p.name_b.endswith(only)), default=np.inf
        )

    worst = np.inf
    for k in range(ticks):
        res = servo.tick(q, [primitive])
        assert res.status == "PROXQP_SOLVED"
        q = q + res.qdot * DT
        if k % 10 == 0:
            worst = min(worst, closest(q))
    return closest(q), min(worst, closest(q)), q


@pytest.mark.parametrize(
    ("primitive", "obstacle"),
    [("moveDown(cup)", False), ("moveForward(cup)", True)],
    ids=["into the table", "into the obstacle"],
)
def test_qp_stops_at_the_safety_distance(pr2, start_q, primitive, obstacle):
    d_s = load_task("pour").collision.safety
    # 8 s at alpha = 2 cm/s: 16 cm of travel towards a shape 5 cm (table) / 12 cm (bottle) away
    q0 = start_q
    on, _, _ = _drive(pr2, q0, primitive, avoid=True, obstacle=obstacle, ticks=400)
    off, _, _ = _drive(pr2, q0, primitive, avoid=False, obstacle=obstacle, ticks=400)
    assert d_s - 0.002 <= on <= d_s + 0.01, on  # held at the safety distance
    assert off < 0.0, off  # without avoidance the cup goes into it


def test_a_held_cup_pressed_against_a_low_bottle_rises_over_it(pr2, start_q):
    """The ``between`` case: the cup's bottom 20 cm above the table, the bottle 25 cm tall on its
    path. The dampers alone would hold it still against the bottle; the clearance row lifts it
    over (``controller/tasks/clearance.py``), never nearer than the safety distance."""
    d_s = load_task("pour").collision.safety
    q0 = start_q
    pr2.update(q0)
    x0 = pr2.placement(pr2.tool_frames["right"]).translation[0]
    _, worst, q = _drive(
        pr2, q0, "moveForward(cup)", True, True, 1500, below=0.20, only="obstacle_bottle"
    )
    pr2.update(q)
    x = pr2.placement(pr2.tool_frames["right"]).translation[0]
    assert x - x0 > 0.30, x - x0  # past the bottle (its axis 20 cm ahead, 4 cm wide)
    assert worst >= d_s - 0.003, worst


def test_excluded_link_pairs_are_never_candidates(pr2, start_q):
    """``[collision].exclude`` drops pairs of links by name globs, either way round, and leaves
    every other arm-arm pair."""
    scene, objects, _ = _scene(pr2, start_q, obstacle=False)
    pairs = (("right_arm", "left_arm"),)

    def names(exclude):
        cs = CollisionScene(pr2.description, scene, objects, start_q, pairs, 0.1, 16, exclude)
        return {(cs.body_name[a], cs.body_name[b]) for a, b in cs.candidates}

    every = names(())
    kept = names((("l_gripper_*", "r_gripper_*"),))
    hands = {p for p in every if {p[0][:10], p[1][:10]} == {"l_gripper_", "r_gripper_"}}
    assert hands and every - kept == hands
    assert names((("r_gripper_*", "l_gripper_*"),)) == kept


def test_the_holding_arm_is_checked_against_what_it_holds_but_not_its_hand(pr2, start_q):
    """A held object is never checked against the hand holding it (the shapes within
    ``HAND_REACH`` of it at the start pose), but the rest of the holding arm is: a tilted pot
    went 90-230 mm into the right shoulder and forearm of the arm holding it."""
    from controller.collision import HAND_REACH

    scene, objects, _ = _scene(pr2, start_q, obstacle=False)
    cs = CollisionScene(pr2.description, scene, objects, start_q, (("right_arm", "held"),), 0.1, 16)
    bodies = {cs.body_name[b] for a, b in cs.candidates if cs.group[a] == "held"}
    bodies |= {cs.body_name[a] for a, b in cs.candidates if cs.group[b] == "held"}
    assert {"r_shoulder_pan_link", "r_shoulder_lift_link", "r_forearm_link"} <= bodies
    assert not {b for b in bodies if b.startswith("r_gripper_")}, bodies
    cs.data.qpos[cs._qadr] = start_q
    import mujoco

    mujoco.mj_kinematics(cs.model, cs.data)
    ft = np.zeros(6)
    for a, b in cs.candidates:  # every pair left starts beyond the hand's reach
        assert mujoco.mj_geomDistance(cs.model, cs.data, a, b, 1.0, ft) >= HAND_REACH


def test_exclude_must_name_pairs_of_links():
    from controller.config import _avoidance

    assert _avoidance({"exclude": [["l_*", "r_*"]]}, "t").exclude == (("l_*", "r_*"),)
    with pytest.raises(ValueError, match=r"\[collision\]\.exclude"):
        _avoidance({"exclude": [["l_*"]]}, "t")


def test_a_pair_that_starts_inside_the_safety_distance_keeps_its_start_distance(pr2, start_q):
    """A start pose nearer than d_s (here the cup's bottom 1.5 cm over the table; in draining,
    the two hands' fingers on the pot): that pair's damper keeps the start distance less
    START_MARGIN, so the QP neither tears the start pose apart nor lets the pair close further."""
    from controller.collision import START_MARGIN

    d_s = load_task("pour").collision.safety
    held = (("held", "statics"),)
    scene, objects, _ = _scene(pr2, start_q, obstacle=False, below=0.015)
    cs = CollisionScene(pr2.description, scene, objects, start_q, held, 0.1, 16, (), d_s)
    (near,) = [p for p in cs.close_pairs(start_q) if p.name_a == "held:cup"]
    assert near.d == pytest.approx(0.015, abs=1e-4)
    assert near.safety == pytest.approx(near.d - START_MARGIN)
    scene, objects, _ = _scene(pr2, start_q, obstacle=False)
    far = CollisionScene(pr2.description, scene, objects, start_q, held, 0.1, 16, (), d_s)
    assert np.all(far.safety == d_s)
    # driven down for 4 s at 2 cm/s: held at the start distance less the margin, not lifted
    end, _, _ = _drive(pr2, start_q, "moveDown(cup)", True, False, 200, below=0.015)
    assert 0.015 - START_MARGIN - 0.002 <= end <= 0.015, end


def test_a_pair_may_have_its_own_safety_and_influence_distances(pr2, start_q):
    """``[a, b, d_s, d_i]`` in ``pairs`` (pour.toml: the hand holding the source against the
    destination): that pair gets a damper only within its own d_i and keeps its own d_s."""
    own = (("held", "statics", 0.005, 0.03),)
    for below, expect in ((0.05, False), (0.02, True)):
        scene, objects, _ = _scene(pr2, start_q, obstacle=False, below=below)
        cs = CollisionScene(pr2.description, scene, objects, start_q, own, 0.1, 16, (), 0.03)
        near = [p for p in cs.close_pairs(start_q) if p.name_a == "held:cup"]
        assert bool(near) == expect, below
        if near:
            assert (near[0].safety, near[0].influence) == (0.005, 0.03)


def test_a_pairs_own_distances_must_fit_the_tasks():
    from controller.config import _avoidance

    ok = _avoidance({"pairs": [["right_arm", "containers", 0.005, 0.03]]}, "t")
    assert ok.pairs == (("right_arm", "containers", 0.005, 0.03),)
    for bad in (["right_arm", "containers", 0.03, 0.02], ["right_arm", "containers", 0.0, 0.2],
                ["right_arm", "containers", 0.01]):  # fmt: skip
        with pytest.raises(ValueError, match=r"\[collision\]\.pairs"):
            _avoidance({"pairs": [bad]}, "t")


def test_the_broad_phase_bounds_never_exceed_the_true_distance(pr2, start_q):
    """The broad phase skips a pair's narrow phase when a lower bound of its distance (at the
    first call its bounding sphere against the scene box, then the last tick's distance or
    bound less how far either shape can have moved since) is beyond the influence distance.
    On a random walk with small steps and jumps, every candidate's bound stays at or under its
    true distance (``mj_geomDistance`` unbounded), and the close pairs are exactly those found
    measuring every pair the bounding spheres leave (the temporal bound reset before each
    call)."""
    import mujoco

    pairs = load_task("pour").collision.pairs
    scene, objects, _ = _scene(pr2, start_q, obstacle=True)
    cs = CollisionScene(pr2.description, scene, objects, start_q, pairs, 0.1, 16, (), 0.03)
    ref = CollisionScene(pr2.description, scene, objects, start_q, pairs, 0.1, 16, (), 0.03)
    m, d = cs.model, cs.data
    rng = np.random.default_rng(7)
    lo, hi = pr2.q_lower, pr2.q_upper
    q = start_q.copy()
    skipped = 0
    for k in range(300):
        if k % 50 == 49:  # a jump
            q = np.clip(start_q + rng.normal(0.0, 0.3, q.size), lo, hi)
        else:
            q = np.clip(q + rng.normal(0.0, 0.002, q.size), lo, hi)  # ~0.1 rad/s a joint
        got = cs.close_pairs(q)
        ref._prev_centre = None  # the broad phase's spheres alone
        want = ref.close_pairs(q)
        assert [(p.d, p.name_a, p.name_b) for p in got] == [(p.d, p.name_a, p.name_b) for p in want]
        for p, w in zip(got, want, strict=True):
            assert np.array_equal(p.p_a, w.p_a) and np.array_equal(p.n, w.n)
        skipped += ref.checked - cs.checked
        ft = np.zeros(6)
        for i, (ga, gb) in enumerate(cs._pairs):
            true = mujoco.mj_geomDistance(m, d, ga, gb, 10.0, ft)
            assert cs._lb[i] <= true + 1e-9, (k, cs.geom_name[ga], cs.geom_name[gb])
    assert skipped > 0  # fewer narrow phases than the spheres alone, jumps included


def test_damper_rows_are_the_witness_points_jacobians_along_the_normal(pr2, start_q):
    """Each damper row is n^T (J_a(p_a) - J_b(p_b)), the points' linear Jacobians on their
    links (``RobotModel.jacobian``), and its bound -xi (d - d_s) / (d_i - d_s); the rows are
    built for all pairs at once, so check them against that formula pair by pair, for pairs
    on the scene and between two robot links, several on one link."""
    from controller.collision import Proximity
    from controller.limits import collision_rows

    rng = np.random.default_rng(3)
    pr2.update(start_q + rng.normal(0.0, 0.2, start_q.size))
    links = ["r_gripper_palm_link", "r_forearm_link", "l_forearm_link", "r_gripper_palm_link"]
    pairs = []
    for k, a in enumerate(links):
        n = rng.normal(size=3)
        b = "l_upper_arm_link" if k % 2 else None
        own = (0.01, 0.05) if k == 2 else (float("nan"), float("nan"))
        pairs.append(Proximity(d=0.02 + 0.01 * k, p_a=rng.normal(size=3), p_b=rng.normal(size=3),
                               n=n / np.linalg.norm(n), body_a=a, body_b=b, name_a=a,
                               name_b=str(b), safety=own[0], influence=own[1]))  # fmt: skip
    rows = collision_rows(pr2, pairs, 0.03, 0.1, 0.05, 1e8)
    for k, p in enumerate(pairs):
        J = pr2.jacobian(pr2.frame_id(p.body_a), p.p_a)[:3]
        if p.body_b is not None:
            J = J - pr2.jacobian(pr2.frame_id(p.body_b), p.p_b)[:3]
        np.testing.assert_allclose(rows.C[k], p.n @ J, rtol=0, atol=1e-12)
        d_s, d_i = (0.01, 0.05) if k == 2 else (0.03, 0.1)
        assert rows.lower[k] == pytest.approx(-0.05 * (p.d - d_s) / (d_i - d_s))
    assert np.all(rows.slack_weight == 1e8)
    assert collision_rows(pr2, [], 0.03, 0.1, 0.05, 1e8).C.shape == (0, pr2.nv)


def test_close_pair_normals_are_the_vector_formula():
    """``close_pairs`` builds each normal from MuJoCo's fromto in Python floats; it must be the
    bits of the vector expression it replaced (v = p_a - p_b, v / sqrt(v . v), the dot summed
    left to right), since the damper rows and so every rerun of a seed depend on them."""
    import math

    rng = np.random.default_rng(5)
    for _ in range(20000):
        ft = rng.normal(scale=rng.choice([1e-3, 0.1, 1.0]), size=6)
        p_a, p_b = ft[:3], ft[3:]
        v = p_a - p_b
        want = v / math.sqrt((v * v).sum())  # not v.dot(v): BLAS rounds it by kernel
        ax, ay, az, bx, by, bz = ft.tolist()
        vx, vy, vz = ax - bx, ay - by, az - bz
        norm = math.sqrt(vx * vx + vy * vy + vz * vz)
        got = np.array([vx / norm, vy / norm, vz / norm])
        assert got.tobytes() == want.tobytes()
