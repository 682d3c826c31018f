"""Benchmark of one controller tick on the full robot: SEMINT + kinematics + QP.

``kbs bench controller --robot pr2 [--ticks N] [--json]``: the robot holds a cup of 140
particles near a bowl; every tick interprets the scene (the pour task's facts plus the queries),
runs pinocchio kinematics and solves the QP, while the active primitives change every few ticks
(through every primitive of the pour table and some combinations). Reports wall-clock p50/p99/max
in ms, the thread's CPU time per tick (what the tick costs without preemption by other
processes), and the split between SEMINT and kinematics + QP.

Collision avoidance is on (``[collision]`` of the pour config; ``--no-avoid`` turns it off): the
bowl stands on a table whose top is 5 cm under the cup's bottom, so the cup, the gripper and the
forearm come within the influence distance as the primitives move them; the figures add the
candidate pairs, the pairs the narrow phase measured and the damper rows per tick.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

#: Primitive sets cycled through, each held for ``HOLD_TICKS`` ticks.
SEQUENCE: tuple[tuple[str, ...], ...] = (
    ("moveLeft(cup)",),
    ("moveLeft(cup)", "moveForward(cup)"),
    ("increaseTilting(cup)",),
    ("increaseTilting(cup)", "moveUp(cup)"),
    ("decreaseTilting(cup)",),
    ("rotateLeft(cup)", "moveDown(cup)"),
    ("moveBack(cup)", "moveRight(cup)", "rotateRight(cup)"),
    (),
)
HOLD_TICKS = 5
QUERIES = ("Q_movesUpIn(particles,bowl)", "Q_almostGoalReached(bowl)")


def add_bench_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``kbs bench controller``."""
    parser.add_argument("--robot", default="pr2", choices=("pr2", "tiago"))
    parser.add_argument("--ticks", type=int, default=10_000, help="timed ticks (default 10000)")
    parser.add_argument(
        "--no-avoid", action="store_true", help="without collision avoidance (the QP as before)"
    )


def _scene(cup_w, bowl_pos: np.ndarray, frame: str) -> tuple[dict, dict]:
    """A ``State.scene`` and ``State.objects`` for the bench: the held cup, the bowl, a table."""

    def obj(T) -> dict:
        import pinocchio as pin

        x, y, z, w = pin.Quaternion(T.rotation).coeffs()
        return {"pos": [float(v) for v in T.translation], "quat": [w, x, y, z]}

    import pinocchio as pin

    cup = {
        "kind": "cup",
        "radius": 0.035,
        "sides": 8,
        "height": 0.16,
        "rim_height": 0.16,
        "wall": 0.0088,
    }
    bowl = dict(cup, radius=0.05, height=0.12, rim_height=0.12)
    bottom = cup_w.translation[2] - 0.08
    top = bottom - 0.05
    bowl_T = pin.SE3(np.eye(3), np.array([bowl_pos[0], bowl_pos[1], top]))
    scene = {
        "containers": {"cup": cup, "bowl": bowl},
        "held": {"cup": frame},
        "statics": [
            {
                "name": "table_top",
                "type": "box",
                "size": [0.4, 1.4, 0.02],
                "pos": [float(bowl_pos[0]), float(bowl_pos[1]), top - 0.02],
                "quat": [1.0, 0.0, 0.0, 0.0],
            },
        ],
    }
    cup_bottom = cup_w * pin.SE3(np.eye(3), np.array([0.0, 0.0, -0.08]))
    return scene, {"cup": obj(cup_bottom), "bowl": obj(bowl_T)}


def _hold_pose(model) -> np.ndarray:
    """The pouring scene's start pose (the gripper level, the arm behind it), in the model's
    joint order: with a held cup and a table under it, no robot shape starts inside the safety
    distance. (``robots.poses.HOLD`` brings the PR2's forearm up through that table from below;
    the dampers keep a pair that starts that near at its start distance, so every tick would
    measure 16 close pairs that no real start pose has.)"""
    from robots import robot_spec
    from sim.scenes.common import arm_pose
    from sim.scenes.pour import TOOL_START

    spec = robot_spec(model.description.name)
    q = arm_pose(spec, {"right": (np.array(TOOL_START[spec.name]), np.eye(3))})
    order = list(spec.controlled_joints)
    return np.array([q[order.index(n)] for n in model.joint_names])


def run_bench(args: argparse.Namespace) -> dict:
    """Time ``args.ticks`` ticks; print a summary; return the figures."""
    import pinocchio as pin

    if args.ticks < 1:
        raise SystemExit("kbs bench controller: --ticks must be at least 1")

    from controller.config import load_task
    from controller.model import load_robot
    from controller.semint import Box, Interpreter, Scene
    from controller.servo import Servo

    dt = 0.02
    model = load_robot(args.robot)
    task = load_task("pour")
    arm = task.frames[0].arms[0] if task.frames[0].arms[0] in model.tool_frames else "right"
    q = _hold_pose(model)
    model.update(q)
    cup_w = model.placement(model.tool_frames[arm]) * pin.SE3(np.eye(3), np.array([0.1, 0, 0]))
    bowl_pos = cup_w.translation + np.array([0.05, 0.25, -0.25])
    servo = Servo(model, task, dt)
    servo.start(q, {"cup": cup_w, "bowl": pin.SE3(np.eye(3), bowl_pos)}, "cup", "bowl")
    if not getattr(args, "no_avoid", False):
        scene, objects = _scene(cup_w, bowl_pos, model.description.tool_frames[arm])
        servo.avoid(scene, objects, q)
    counts = np.zeros((args.ticks, 2))
    interp = Interpreter(task.semint, always=task.always, static=[])
    rng = np.random.default_rng(0)
    local = rng.uniform(-0.8, 0.8, (140, 3)) * np.array([0.035, 0.035, 0.07])
    bowl = Box("bowl", servo.R_wc.T @ bowl_pos, np.eye(3), np.array([0.05, 0.05, 0.06]))
    half = np.array([0.04, 0.04, 0.08])

    def tick(k: int) -> tuple[float, float]:
        """One tick; returns the wall time of SEMINT and of kinematics + QP."""
        prims = SEQUENCE[(k // HOLD_TICKS) % len(SEQUENCE)]
        t0 = time.perf_counter()
        T = servo.frame_placement_c("source")
        src = Box("cup", T.translation, T.rotation, half)
        pts = local @ T.rotation.T + T.translation
        interp.step(Scene(src, bowl, points=pts, total=140, goal=40), QUERIES)
        t1 = time.perf_counter()
        res = servo.tick(q, prims)
        q[:] = q + res.qdot * dt
        if servo.collision is not None and 0 <= k - 200 < args.ticks:
            counts[k - 200] = (servo.collision.checked, len(res.close))
        return t1 - t0, time.perf_counter() - t1

    for k in range(200):  # warm-up: allocations, solver caches
        tick(k)
    wall = np.empty(args.ticks)
    cpu = np.empty(args.ticks)
    parts = np.empty((args.ticks, 2))
    for k in range(args.ticks):
        c0, t0 = time.thread_time(), time.perf_counter()
        parts[k] = tick(k + 200)
        wall[k], cpu[k] = time.perf_counter() - t0, time.thread_time() - c0
    ms, cpu_ms, parts_ms = wall * 1e3, cpu * 1e3, parts * 1e3
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    out = {
        "robot": args.robot,
        "dof": model.nv,
        "ticks": int(args.ticks),
        "p50_ms": float(np.percentile(ms, 50)),
        "p99_ms": float(np.percentile(ms, 99)),
        "max_ms": float(ms.max()),
        "mean_ms": float(ms.mean()),
        "cpu_p50_ms": float(np.percentile(cpu_ms, 50)),
        "cpu_p99_ms": float(np.percentile(cpu_ms, 99)),
        "semint_p50_ms": float(np.percentile(parts_ms[:, 0], 50)),
        "kinematics_qp_p50_ms": float(np.percentile(parts_ms[:, 1], 50)),
        "kinematics_qp_p99_ms": float(np.percentile(parts_ms[:, 1], 99)),
        "load_average": float(load),
        "avoidance": servo.collision is not None,
        "pairs": servo.collision.pairs if servo.collision is not None else 0,
        "checked_mean": float(counts[:, 0].mean()),
        "close_mean": float(counts[:, 1].mean()),
        "close_max": int(counts[:, 1].max()),
    }
    print(f"controller tick on {args.robot} ({model.nv} dof, SEMINT + kinematics + QP)")
    print(f"  {args.ticks} ticks, primitives changing every {HOLD_TICKS} ticks")
    print(
        f"  wall  p50 {out['p50_ms']:.3f} ms   p99 {out['p99_ms']:.3f} ms   "
        f"max {out['max_ms']:.3f} ms"
    )
    print(
        f"  cpu   p50 {out['cpu_p50_ms']:.3f} ms   p99 {out['cpu_p99_ms']:.3f} ms (thread CPU time)"
    )
    print(
        f"  parts p50: SEMINT {out['semint_p50_ms']:.3f} ms, kinematics + QP "
        f"{out['kinematics_qp_p50_ms']:.3f} ms (p99 {out['kinematics_qp_p99_ms']:.3f} ms)"
    )
    if out["avoidance"]:
        print(
            f"  collision avoidance: {out['pairs']} candidate pairs, {out['checked_mean']:.1f} "
            f"measured a tick, {out['close_mean']:.1f} damper rows (max {out['close_max']})"
        )
    else:
        print("  collision avoidance off")
    print(f"  machine load average {load:.2f} (other processes inflate the wall-clock tail)")
    return out


if __name__ == "__main__":  # the same as `kbs bench controller`, without the CLI
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--json", action="store_true", help="last stdout line: figures as JSON")
    add_bench_arguments(p)
    a = p.parse_args()
    figures = run_bench(a)
    if a.json:
        print(json.dumps(figures, sort_keys=True))
