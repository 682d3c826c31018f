"""Eq. (2) on the full PR2: tracking, limits, never infeasible, smooth switches, limit hand-over."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin

from controller.config import load_task
from controller.limits import intersect, position_bounds, velocity_bounds
from controller.model import RobotModel
from controller.qp import FullBodyQP
from controller.servo import Servo
from controller.tasks import FrameTwistTask

DT = 0.02


def limits(model: RobotModel, q: np.ndarray):
    return intersect(
        [velocity_bounds(model.v_max), position_bounds(q, model.q_lower, model.q_upper, DT)]
    )


def offset_object(model: RobotModel, q: np.ndarray, arm: str = "right") -> pin.SE3:
    """An object 10 cm along the gripper's x axis (a cup in the hand), world placement."""
    model.update(q)
    return model.placement(model.tool_frames[arm]) * pin.SE3(np.eye(3), np.array([0.1, 0, 0]))


def test_tracks_random_twists_within_tolerance_and_limits(pr2, hold_q):
    rng = np.random.default_rng(0)
    q = hold_q(pr2)
    task = FrameTwistTask(pr2.tool_frames["right"], pin.SE3(np.eye(3), np.array([0.1, 0, 0])))
    qp = FullBodyQP(np.ones(pr2.nv))
    for _ in range(30):
        xi = np.concatenate([rng.uniform(-0.05, 0.05, 3), rng.uniform(-0.3, 0.3, 3)])
        pr2.update(q)
        rows = task.rows(pr2, xi)
        lo, hi = limits(pr2, q)
        sol = qp.solve([rows], lo, hi)
        assert sol.status == "PROXQP_SOLVED"
        np.testing.assert_allclose(rows.A @ sol.qdot, xi, atol=1e-3)
        assert np.all(sol.qdot >= lo - 1e-9) and np.all(sol.qdot <= hi + 1e-9)
        q = q + sol.qdot * DT


def test_infeasible_twist_is_relaxed_not_refused(pr2, hold_q):
    q = hold_q(pr2)
    pr2.update(q)
    task = FrameTwistTask(pr2.tool_frames["right"], pin.SE3.Identity())
    xi = np.array([50.0, 0, 0, 0, 0, 80.0])  # far beyond every joint speed
    lo, hi = limits(pr2, q)
    sol = FullBodyQP(np.ones(pr2.nv)).solve([task.rows(pr2, xi)], lo, hi)
    assert np.all(np.isfinite(sol.qdot))
    assert np.all(sol.qdot >= lo - 1e-9) and np.all(sol.qdot <= hi + 1e-9)
    assert np.linalg.norm(sol.slack) > 1.0


def test_servo_tilts_the_held_cup_about_n_t_and_keeps_it_in_place(pr2, hold_q):
    q = hold_q(pr2)
    cup = offset_object(pr2, q)
    bowl = pin.SE3(np.eye(3), cup.translation + np.array([0.05, 0.3, -0.2]))  # on the left
    servo = Servo(pr2, load_task("pour"), DT)
    servo.start(q, {"cup": cup, "bowl": bowl}, source="cup", destination="bowl")
    np.testing.assert_allclose(servo.n_t, [-1, 0, 0])
    R0 = servo.frame_placement_c("source").rotation
    p0 = servo.frame_placement_c("source").translation
    for _ in range(50):  # 1 s of increaseTilting
        res = servo.tick(q, ["increaseTilting(cup)"])
        lo, hi = limits(pr2, q)
        assert np.all(res.qdot >= lo - 1e-9) and np.all(res.qdot <= hi + 1e-9)
        q = q + res.qdot * DT
    pr2.update(q)
    T = servo.frame_placement_c("source")
    rot = pin.log3(T.rotation @ R0.T)  # rotation over the second, in C
    # beta = 0.03 rad/s about n_t (the first ticks ramp up under the acceleration limit).
    np.testing.assert_allclose(rot, 0.03 * servo.n_t, atol=2e-3)
    assert np.linalg.norm(T.translation - p0) < 2e-3


def test_switching_primitives_ramps_the_command(pr2, hold_q):
    task = load_task("pour")
    q = hold_q(pr2)
    servo = Servo(pr2, task, DT)
    servo.start(q, {})
    prev = np.zeros(pr2.nv)
    step = task.acceleration * DT
    sequence = [["moveLeft(c)"]] * 10 + [["decreaseTilting(c)", "moveUp(c)"]] * 20 + [[]] * 20
    for prims in sequence:
        res = servo.tick(q, prims)
        assert np.all(np.abs(res.qdot - prev) <= step + 1e-9)
        prev = res.qdot
        q = q + res.qdot * DT
    assert np.abs(prev).max() < 0.2  # settling to rest once no primitive is active


def test_joint_at_its_limit_hands_the_tilt_to_base_and_arm(pr2, hold_q):
    """The paper's HSR case: the wrist cannot turn further; the rest of the body does it."""
    q = hold_q(pr2, r_wrist_roll_joint=0.4)
    roll = pr2.joint_names.index("r_wrist_roll_joint")
    limited = RobotModel(
        dataclasses.replace(
            pr2.description,
            position_limits={**pr2.description.position_limits, "r_wrist_roll_joint": (-1, 0.4)},
        )
    )
    frame = limited.tool_frames["right"]
    limited.update(q)
    axis = limited.placement(frame).rotation[:, 0]  # the wrist roll axis, in the world
    xi = np.concatenate([np.zeros(3), 0.3 * axis])  # rotate the gripper about its roll axis
    task = FrameTwistTask(frame, pin.SE3.Identity())
    weights = np.array([load_task("pour").weight_of(j) for j in limited.joint_names])

    # Free wrist: the roll joint is the one that turns most.
    pr2.update(q)
    lo, hi = limits(pr2, q)
    free = FullBodyQP(weights).solve([task.rows(pr2, xi)], lo, hi)
    assert int(np.argmax(np.abs(free.qdot))) == roll and free.qdot[roll] > 0.1

    # Wrist alone, at its limit: nothing else may move, so the tilt cannot be realised.
    lo, hi = limits(limited, q)
    only = np.zeros(limited.nv, dtype=bool)
    only[roll] = True
    wrist_only = FullBodyQP(weights).solve(
        [task.rows(limited, xi)], np.where(only, lo, 0.0), np.where(only, hi, 0.0)
    )
    assert np.linalg.norm(task.rows(limited, xi).A @ wrist_only.qdot - xi) > 0.25

    # Whole body, wrist at its limit: the tilt is realised over half a second by the others.
    qp = FullBodyQP(weights)
    R0 = limited.placement(frame).rotation.copy()
    base_motion = 0.0
    for _ in range(25):
        limited.update(q)
        rows = task.rows(limited, xi)
        lo, hi = limits(limited, q)
        sol = qp.solve([rows], lo, hi)
        np.testing.assert_allclose(rows.A @ sol.qdot, xi, atol=2e-3)
        assert sol.qdot[roll] <= 1e-9
        base_motion += np.abs(sol.qdot[:3]).sum() * DT
        q = q + sol.qdot * DT
    assert q[roll] <= 0.4 + 1e-9
    limited.update(q)
    turned = pin.log3(limited.placement(frame).rotation @ R0.T)
    np.testing.assert_allclose(turned, 0.3 * 0.5 * axis, atol=5e-3)
    assert base_motion > 1e-3  # the base takes part


def test_a_size_seen_before_reuses_its_solver_and_answers_as_a_new_one(pr2, hold_q):
    """The number of damper rows changes every few ticks: the solver of each size is kept
    (warm-started from that size's last result when the size comes back) and answers what a
    new solver answers, to the solver's tolerance (as a warm start of the same size does)."""
    from controller.limits.collision import InequalityRows

    rng = np.random.default_rng(1)
    q = hold_q(pr2)
    task = FrameTwistTask(pr2.tool_frames["right"], pin.SE3(np.eye(3), np.array([0.1, 0, 0])))
    qp = FullBodyQP(np.ones(pr2.nv))
    solvers: dict[int, object] = {}
    for k in range(40):
        p = (0, 2, 3, 2)[k % 4]
        pr2.update(q)
        rows = task.rows(pr2, np.concatenate([rng.uniform(-0.05, 0.05, 3), np.zeros(3)]))
        C = rng.normal(size=(p, pr2.nv)) * 0.1
        ineq = InequalityRows(C=C, lower=rng.uniform(-0.05, 0.01, p), slack_weight=np.full(p, 1e8))
        lo, hi = limits(pr2, q)
        sol = qp.solve([rows], lo, hi, ineq)
        fresh = FullBodyQP(np.ones(pr2.nv)).solve([rows], lo, hi, ineq)
        assert sol.status == fresh.status == "PROXQP_SOLVED"
        np.testing.assert_allclose(sol.qdot, fresh.qdot, atol=1e-5)  # warm vs cold
        assert solvers.setdefault(p, qp._solver) is qp._solver  # one solver per size
        q = q + sol.qdot * DT
