"""Run a MuJoCo scene (pour, drain, scrape) as a service on the Zenoh bus.

Publishes kbs/<robot>/sim/state every control period (joint positions and velocities, object
poses, particle positions as float32 (n, 3), the scene description and ground-truth measures)
and applies the latest joint velocity command from kbs/<robot>/sim/command. In --lockstep mode
(default) it advances one period only when the command for the current state has arrived; in
--realtime mode it follows the wall clock, and brings the robot to rest when no command has
come for --command-timeout seconds (0.1; a dead controller), saying so in its log and on
kbs/<robot>/sim/status; the next command moves it again. Liveliness token kbs/alive/sim/<robot>.

--scene FILE and --set KEY=VALUE change any field of the task's scene config (sim/scene_file.py);
`--scene pour|drain|scrape` still names the task as before, when no such file exists.

Examples:
  kbs sim --task pour --robot pr2 --seed 3 --listen tcp/127.0.0.1:7450
  kbs sim --task pour --robot pr2 --realtime --record /tmp/pour.gif --max-time 10
  kbs sim --task pour --scene scenes/wide-bowl.toml --set particles.count=200
"""

from __future__ import annotations

import argparse

TASKS = ("pour", "drain", "scrape")


def parents() -> list[argparse.ArgumentParser]:
    """The shared flags ``kbs sim`` takes (kbs/commands/common.py)."""
    from kbs.commands.common import (
        clock_parent,
        logging_parent,
        robot_parent,
        scene_parent,
        zenoh_parent,
    )

    # Lockstep by default: a run is then the same for the same seed, and a controller that is
    # slower than real time still sees every state; --realtime for a viewer or a live demo.
    return [robot_parent(), scene_parent(), clock_parent(True), logging_parent(), zenoh_parent()]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``kbs sim`` of its own."""
    parser.add_argument(
        "--task", choices=TASKS, help="the scene to build: pour, drain or scrape (default pour)"
    )
    parser.add_argument("--seed", type=int, default=0, help="scene seed (start pose, jitter)")
    parser.add_argument("--rate", type=float, default=50.0, help="control rate in Hz (default 50)")
    parser.add_argument(
        "--friction",
        type=float,
        default=None,
        help="particle sliding friction (paper: 1 or 3; default 1)",
    )
    parser.add_argument("--goal", type=int, default=None, help="goal count put in State.scene")
    parser.add_argument(
        "--variant",
        choices=("cup", "bottle"),
        help="pour: cup into a cup (default), or bottle into a wineglass",
    )
    parser.add_argument(
        "--side",
        type=int,
        choices=(-1, 0, 1),
        help="start left (+1) or right (-1) of the destination; 0 seeded (default)",
    )
    parser.add_argument("--max-time", type=float, default=0.0, help="stop after this sim time (s)")
    parser.add_argument(
        "--exit-on-done", action="store_true", help="stop when a command says the task is done"
    )
    parser.add_argument(
        "--command-timeout",
        type=float,
        default=0.1,
        metavar="S",
        help="realtime: bring the robot to rest after S wall seconds without a command "
        "(default 0.1; 0 turns the watchdog off)",
    )
    parser.add_argument("--view", action="store_true", help="open the MuJoCo viewer (display)")
    parser.add_argument(
        "--record",
        metavar="FILE",
        help="record offscreen: PNG directory, .gif, or .mp4 (ffmpeg)",
    )
    parser.add_argument("--record-fps", type=float, default=10.0)
    parser.add_argument(
        "--record-size",
        type=_size,
        default=(960, 540),
        metavar="WxH",
        help="frame size of --record (default 960x540)",
    )


def _size(text: str) -> tuple[int, int]:
    """``WxH`` as a pair of positive ints."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WxH, got {text!r}") from None
    if w <= 0 or h <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive size, got {text!r}")
    return w, h


def task_of(args: argparse.Namespace) -> str:
    """The task: ``--task``, else the old spelling ``--scene TASK`` (no file of that name)."""
    from pathlib import Path

    if args.task:
        return args.task
    if args.scene in TASKS and not Path(args.scene).exists():
        task, args.scene = args.scene, None
        return task
    return "pour"


def scene_config(args: argparse.Namespace, scene=None):
    """The scene config: the paper's defaults, the scene (file, --set), then the flags given."""
    import dataclasses

    from sim.scenes import default_config

    task = args.task
    cfg = default_config(task, seed=args.seed)
    if scene is not None:
        cfg = scene.apply(cfg)
    changes: dict = {}
    if args.goal is not None:
        changes["goal"] = args.goal
    if args.variant is not None:
        if task != "pour":
            raise ValueError("--variant applies to pour")
        changes["variant"] = args.variant
    if args.side is not None:
        if task not in ("pour", "drain"):
            raise ValueError("--side applies to pour and drain")
        changes["side"] = args.side
    if args.friction is not None:
        if task not in ("pour", "drain"):
            raise ValueError("--friction applies to the particles of pour and drain")
        changes["particles"] = dataclasses.replace(cfg.particles, friction=args.friction)
    return dataclasses.replace(cfg, **changes)


def run(args: argparse.Namespace) -> int:
    """Build the scene, open the session and serve until stopped."""
    import logging
    import os
    import sys

    log = logging.getLogger("kbs.sim")
    if args.record:
        from sim.render import ensure_gl_backend

        ensure_gl_backend()  # before mujoco is imported: it reads MUJOCO_GL once
    from kbs.commands.common import scene_from_args
    from protocol.lifecycle import stop_on_signals
    from protocol.session import session_from_args
    from sim.scenes import build_scene
    from sim.service import ServiceOptions, SimService

    args.task = task_of(args)
    scene = scene_from_args("sim", args.task, args)
    if isinstance(scene, int):
        return scene
    try:
        cfg = scene_config(args, scene)
        world = build_scene(args.task, args.robot, cfg)
    except (ValueError, RuntimeError) as exc:
        log.error("%s", exc)
        return 2
    recorder = viewer = None
    if args.record:
        from sim.render import Recorder

        try:
            recorder = Recorder(world, args.record, fps=args.record_fps, size=args.record_size)
        except RuntimeError as exc:  # no ffmpeg for .mp4, no GL context
            log.error("cannot record to %s: %s", args.record, exc)
            return 2
    if args.view:
        if os.environ.get("DISPLAY") or sys.platform == "darwin":
            import mujoco.viewer

            viewer = mujoco.viewer.launch_passive(world.model, world.data)
        else:
            log.warning("--view needs a display (DISPLAY is not set); running without a viewer")
    opts = ServiceOptions(
        robot=args.robot,
        lockstep=args.lockstep,
        rate=args.rate,
        max_time=args.max_time,
        exit_on_done=args.exit_on_done,
        command_timeout=args.command_timeout,
    )
    try:
        with session_from_args(args) as session:
            service = SimService(world, session, opts, recorder=recorder, viewer=viewer)
            stop_on_signals(service.stop_event)
            try:
                return service.run()
            finally:
                service.close()
    finally:
        if recorder is not None:
            recorder.close()
            log.info("recorded %d frames to %s", recorder.count, args.record)
        if viewer is not None:
            viewer.close()
