"""Benchmark of the sim: real-time factor while the scene is doing its work, and leaks.

``kbs bench sim --scene pour --robot pr2 [--json]``: builds the scene, brings the source beside
the destination (not timed), then times ``--seconds`` of sim time while a scripted motion tilts
the container and pours (pour, drain) or pushes the cubes along the board (scrape). Pinned to one
core. Reports the real-time factor (sim seconds per wall second, and per CPU second, which is
what the sim costs without preemption by other processes), the physics step and the State
publication cost, when the flow starts and when half the substance has left the source (the
flow changes with friction), and the ground-truth counts at the end (``leaked`` must be 0).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time

import numpy as np


def add_bench_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``kbs bench sim``."""
    parser.add_argument("--scene", choices=("pour", "drain", "scrape"), default="pour")
    parser.add_argument("--robot", choices=("pr2", "tiago"), default="pr2")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--friction", type=float, default=None, help="particle friction")
    parser.add_argument(
        "--set",
        dest="set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a scene field, as kbs sim --set (the solver settings follow the scene: "
        "sim.scenes.physics_for)",
    )
    parser.add_argument("--seconds", type=float, default=8.0, help="timed sim seconds")
    parser.add_argument("--timestep", type=float, default=None)
    parser.add_argument("--iterations", type=int, default=None)
    parser.add_argument("--tolerance", type=float, default=None)
    parser.add_argument("--ls-iterations", type=int, default=None)
    parser.add_argument("--solver", choices=("CG", "Newton", "PGS"), default=None)
    parser.add_argument("--cone", choices=("elliptic", "pyramidal"), default=None)
    parser.add_argument("--no-sleep", action="store_true", help="disable MuJoCo's sleeping")
    parser.add_argument(
        "--no-robot-collisions",
        action="store_true",
        help="robot collision geoms off (the sim before issue 20)",
    )
    parser.add_argument(
        "--robot-particles",
        action="store_true",
        help="robot collision geoms touch the particles too (normal contacts)",
    )
    parser.add_argument("--all-cores", action="store_true", help="do not pin to one core")


def _physics(args: argparse.Namespace, cfg):
    from sim.scenes import physics_for

    ph = physics_for(args.scene, cfg)
    changes = {
        k: getattr(args, k)
        for k in ("timestep", "iterations", "tolerance", "ls_iterations", "solver", "cone")
        if getattr(args, k) is not None
    }
    if args.no_sleep:
        changes["sleep"] = False
    if getattr(args, "no_robot_collisions", False):
        changes["robot_collisions"] = False
    if getattr(args, "robot_particles", False):
        changes["robot_particles"] = True
    return dataclasses.replace(ph, **changes)


def _config(args: argparse.Namespace):
    from sim.config import ParticleConfig
    from sim.scene_file import load_scene
    from sim.scenes import default_config

    cfg = load_scene(args.scene, None, args.set).apply(default_config(args.scene, seed=args.seed))
    if args.friction is not None and args.scene != "scrape":
        old = cfg.particles
        cfg = dataclasses.replace(
            cfg, particles=ParticleConfig(old.count, old.radius, old.mass, args.friction)
        )
    return cfg


def _driver(world, scene: str):
    """(prepare, command) for the scene: prepare runs untimed, command gives each period's qd."""
    from sim.scripted import ScriptedPour, frame_velocity

    if scene == "scrape":
        left = list(world.info.robot.arm_joints["left"])
        push = np.array([0.0, 0.06, 0.0])

        def prepare() -> None:
            return None

        return prepare, lambda: frame_velocity(
            world, world.info.robot.tool_frames["left"], left, push
        )
    if scene == "drain":  # turn the pot about its centre, over the destination's edge
        pour = ScriptedPour(world, offset=0.06, rate=0.4, max_tilt=1.6, pivot="centre")
    else:
        pour = ScriptedPour(world, offset=0.2, rate=0.4, max_tilt=2.0)

    def prepare_pour() -> None:
        while not pour.tilting and world.time < 10.0:
            world.set_command(world.joint_names, pour.command())
            world.advance(0.02)

    return prepare_pour, pour.command


def run_bench(args: argparse.Namespace) -> dict:
    """Run the benchmark, print the figures, return them."""
    from sim.scenes import build_scene
    from sim.service import make_state, scene_description

    if not args.all_cores and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    cfg = _config(args)
    physics = _physics(args, cfg)
    t0 = time.perf_counter()
    world = build_scene(args.scene, args.robot, cfg, physics)
    build_s = time.perf_counter() - t0
    prepare, command = _driver(world, args.scene)
    prepare()
    period = 0.02
    steps = round(args.seconds / period)
    scene = scene_description(world)
    pub_s = 0.0
    sim0 = world.time
    wall0, cpu0 = time.perf_counter(), time.process_time()
    first = half = None
    counts_ok = True
    for _ in range(steps):
        world.set_command(world.joint_names, command())
        world.advance(period)
        t = time.perf_counter()
        state = make_state(world, 0, True, scene)
        state.encode()
        pub_s += time.perf_counter() - t
        m = state.measures
        if "in_source" in m:
            parts = m["in_source"] + m["in_destination"] + m["in_transit"] + m["spilled"]
            counts_ok = counts_ok and parts == m["particles"]
            left = m["in_source"] / m["particles"]
            if first is None and left < 1.0:
                first = world.time - sim0
            if half is None and left <= 0.5:
                half = world.time - sim0
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    sim_s = world.time - sim0
    m = world.measures()
    n_phys = steps * world.steps_per(period)
    figures = {
        "scene": args.scene,
        "set": list(args.set),
        "robot": args.robot,
        "seed": args.seed,
        "sim_seconds": round(sim_s, 3),
        "rtf": round(sim_s / wall, 3),
        "rtf_cpu": round(sim_s / cpu, 3) if cpu > 0 else None,
        "step_ms": round((wall - pub_s) / n_phys * 1e3, 4),
        "publish_ms": round(pub_s / steps * 1e3, 4),
        "build_s": round(build_s, 2),
        "timestep": physics.timestep,
        "solver": physics.solver,
        "cone": physics.cone,
        "iterations": physics.iterations,
        "tolerance": physics.tolerance,
        "ls_iterations": physics.ls_iterations,
        "sleep": physics.sleep,
        "robot_collisions": physics.robot_collisions,
        "robot_particles": physics.robot_particles,
        "flow_start_s": None if first is None else round(first, 2),
        "flow_half_s": None if half is None else round(half, 2),
        "counts_add_up": counts_ok,
        "particles": int(m.get("particles", m.get("cubes", 0))),
        "leaked": int(m.get("leaked", 0)),
        "measures": {k: int(v) for k, v in m.items()},
        "load_average": round(os.getloadavg()[0], 2),
    }
    print(
        f"sim {args.scene}/{args.robot} seed {args.seed}: {sim_s:.2f} s of sim in {wall:.2f} s wall"
        f" ({cpu:.2f} s CPU) -> rtf {figures['rtf']:.2f} (CPU {figures['rtf_cpu']:.2f})"
    )
    print(
        f"  physics step {figures['step_ms']:.3f} ms at dt {physics.timestep * 1e3:g} ms"
        f" ({physics.solver}, {physics.cone}, {physics.iterations} it, tol {physics.tolerance:g},"
        f" sleep {physics.sleep}); State build+encode {figures['publish_ms']:.3f} ms per period"
    )
    print(f"  measures {json.dumps(figures['measures'])}; leaked {figures['leaked']}")
    if first is not None:
        print(
            f"  flow: first particle out {figures['flow_start_s']} s, half out"
            f" {figures['flow_half_s']} s after the tilt began; counts add up: {counts_ok}"
        )
    print(f"  load average {figures['load_average']} (the machine is shared)")
    return figures
