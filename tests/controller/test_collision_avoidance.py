"""Collision avoidance in the QP (issue 20): the gripper driven straight into the table and into
an obstacle stops at the safety distance with avoidance on, and goes through with it off.

The scene is what a sim's first state would describe: the cup held in the right gripper, a
table board 5 cm under the cup's bottom, a 4 cm bottle in front of the cup (the ``between``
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
CUP = {"kind": "cup", "radius": 0.035, "sides": 8, "height": 0.16, "rim_height": 0.16,
       "wall": 0.0088}  # fmt: skip


def _pose(T: pin.SE3) -> dict:
    x, y, z, w = pin.Quaternion(T.rotation).coeffs()
    return {"pos": [float(v) for v in T.translation], "quat": [float(w), x, y, z]}


def _scene(pr2, q, obstacle: bool) -> tuple[dict, dict, dict]:
    """State.scene and State.objects of the test world, and the objects as placements."""
    pr2.update(q)
    tool = pr2.placement(pr2.tool_frames["right"])
    cup = pin.SE3(np.eye(3), tool.translation - np.array([0.0, 0.0, 0.096]))  # outer bottom
    top = cup.translation[2] - 0.05
    statics = [
        {"name": "table_top", "type": "box", "size": [0.4, 1.4, 0.02],
         "pos": [float(cup.translation[0]), float(cup.translation[1]), top - 0.02],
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


def _drive(pr2, q0, primitive: str, avoid: bool, obstacle: bool, ticks: int) -> float:
    """Run ``ticks`` servo ticks of one primitive; the closest robot-scene distance after."""
    task = load_task("pour")
    task = dataclasses.replace(task, collision=dataclasses.replace(task.collision, enabled=avoid))
    scene, objects, placements = _scene(pr2, q0, obstacle)
    servo = Servo(pr2, task, DT)
    q = q0.copy()
    servo.start(q, placements, "cup", None, scene["held"])
    assert (servo.avoid(scene, objects, q) is not None) == avoid
    closest = np.inf
    for _ in range(ticks):
        res = servo.tick(q, [primitive])
        assert res.status == "PROXQP_SOLVED"
        q = q + res.qdot * DT
    probe = CollisionScene(
        pr2.description, scene, objects, q0, task.collision.pairs, influence=1.0, max_pairs=999
    )
    for p in probe.close_pairs(q):
        if p.body_b is None:
            closest = min(closest, p.d)
    return closest


@pytest.mark.parametrize(
    ("primitive", "obstacle"),
    [("moveDown(cup)", False), ("moveForward(cup)", True)],
    ids=["into the table", "into the obstacle"],
)
def test_qp_stops_at_the_safety_distance(pr2, hold_q, primitive, obstacle):
    d_s = load_task("pour").collision.safety
    # 8 s at alpha = 2 cm/s: 16 cm of travel towards a shape 5 cm (table) / 12 cm (bottle) away
    q0 = hold_q(pr2)
    on = _drive(pr2, q0, primitive, avoid=True, obstacle=obstacle, ticks=400)
    off = _drive(pr2, q0, primitive, avoid=False, obstacle=obstacle, ticks=400)
    assert d_s - 0.002 <= on <= d_s + 0.01, on  # held at the safety distance
    assert off < 0.0, off  # without avoidance the cup goes into it
