"""Pouring: a source cup (or bottle) in the right gripper with 140 particles, a destination cup
(or wineglass) on a table.

Layout: the robot faces +x; the destination stands on the table at the world origin; the source
starts upright, ``start_distance`` (seeded, 50-100 cm) away on either side (+y is "left" of the
destination from the robot's view), its bottom ``clearance`` above the destination's rim. The
table height follows from the robot's start pose.
"""

from __future__ import annotations

import math

import numpy as np

from robots import RobotSpec
from sim.config import PhysicsConfig, PourConfig
from sim.containers import Container, add_container
from sim.scenes import common, obstacles
from sim.world import SceneInfo, World

#: Tool frame target of the start pose, in the base frame (x forward, z up).
#: Table half extents (x, y; m). 4 m long: the base stands under the board's edge up to 1.2 m
#: (start_distance's bound) plus the grasp's offset along y from the destination, and a 2.8 m
#: table put a leg inside the base's hull at the start of one seed in four (seed 116: 146 mm)
TABLE_HALF = (0.4, 2.0)
TOOL_START = {"pr2": (0.6, -0.25, 0.9), "tiago": (0.6, -0.15, 0.9)}
#: The idle left hand's tool frame target when ``idle_arm`` is raised, in the base frame: up at
#: the side, 7.5 cm or more from the table, the shelf and the bottle and 12 cm from the right
#: arm at the starts of seeds 1-10 (measured with ``mj_geomDistance`` on the hulls).
IDLE_LEFT = {"pr2": (0.1, 0.55, 1.2)}


def _containers(cfg: PourConfig) -> tuple[Container, Container]:
    s, d = cfg.source, cfg.destination
    if cfg.variant == "bottle":
        b, g = cfg.bottle, cfg.wineglass
        source = Container(
            "bottle",
            "bottle",
            "cup",
            b.height,
            s.wall,
            radius=s.inner_radius,
            sides=b.sides,
            neck_radius=b.neck_radius,
            neck_height=b.neck_height,
            bottom=s.bottom,
        )
        dest = Container(
            "wineglass",
            "wineglass",
            "cup",
            g.height,
            d.wall,
            radius=g.inner_radius,
            sides=g.sides,
            bottom=d.bottom,
        )
    elif cfg.variant == "cup":
        source = common.cup_container("cup", s)
        dest = common.cup_container("bowl", d)
    else:
        raise ValueError(f"unknown pour variant {cfg.variant!r} (cup or bottle)")
    return source, dest


def build(robot: RobotSpec, cfg: PourConfig, physics: PhysicsConfig) -> World:
    """Build and settle the pouring scene for ``robot``."""
    import mujoco

    rng = np.random.default_rng(cfg.seed)
    source, dest = _containers(cfg)
    tool = robot.tool_frames["right"]
    start = np.array(TOOL_START[robot.name]) + np.array([0.0, 0.0, cfg.table_offset])
    targets = {"right": (start, np.eye(3))}
    raised = cfg.idle_arm == "raised" or (cfg.idle_arm == "auto" and cfg.obstacles.kind != "none")
    if raised and robot.name in IDLE_LEFT:
        left = np.array(IDLE_LEFT[robot.name]) + np.array([0.0, 0.0, cfg.table_offset])
        targets["left"] = (left, np.eye(3))
    q_arm = common.arm_pose(robot, targets)
    q_arm, attach = common.neutral_wrist(robot, q_arm, "right")
    tool_pos, _ = common.tool_in_base(robot, q_arm, tool)

    side = cfg.side or (1 if rng.random() < 0.5 else -1)
    dist = rng.uniform(*cfg.start_distance)
    dx = rng.uniform(-0.05, 0.05)
    dy = side * math.sqrt(dist**2 - dx**2)
    grasp_z = cfg.grasp_height * source.height
    src_bottom = tool_pos[2] - grasp_z
    stem = cfg.wineglass.stem if cfg.variant == "bottle" else 0.0
    table_top = src_bottom - cfg.clearance - dest.rim_height - stem
    dest_pos = np.array([0.0, 0.0, table_top + stem])
    base_xy = (dest_pos[0] + dx - tool_pos[0], dest_pos[1] + dy - tool_pos[1])
    q0 = common.place_base(robot, q_arm, base_xy)

    spec = common.robot_mjspec(robot, physics)
    common.add_table(spec, "table", (0.0, 0.0), TABLE_HALF, table_top)
    holder = spec.body(tool).add_body()
    holder.name = source.body
    holder.pos = [float(v) for v in attach @ np.array([0.0, 0.0, -grasp_z])]
    holder.quat = common.matrix_to_quat(attach)
    holder.gravcomp = 1.0
    add_container(holder, source)
    dbody = common.add_static_container(spec, dest, tuple(dest_pos))
    if stem:
        for name, size, z in (
            ("stem", [0.006, stem / 2], -stem / 2),
            ("foot", [0.04, 0.004], -stem + 0.004),
        ):
            g = dbody.add_geom()
            g.name = f"wineglass_{name}"
            g.type = mujoco.mjtGeom.mjGEOM_CYLINDER
            g.size = size + [0]
            g.pos = [0, 0, z]
            g.contype, g.conaffinity = 1, 2

    src_world = np.array([dest_pos[0] + dx, dest_pos[1] + dy, src_bottom])
    blocks = obstacles.add_obstacles(
        spec, cfg.obstacles, cfg.seed, dest, dest_pos, src_world, table_top
    )
    obstacles.pair_with_held(spec, [g.name for g in holder.geoms], blocks)
    p = cfg.particles
    local = common.pack_spheres(source, p.count, p.radius, rng)
    names = common.add_spheres(
        spec, "p", local + src_world, p.radius, p.mass, p.friction, physics.condim
    )

    info = SceneInfo(
        name="pour",
        robot=robot,
        containers={source.name: source, dest.name: dest},
        roles={"source": source.name, "destination": dest.name},
        groups={"particles": names},
        held={source.name: tool},
        objects=[source.name, dest.name],
        params={
            "variant": cfg.variant,
            "particle_radius": p.radius,
            "friction": p.friction,
            "goal": cfg.goal,
            "side": side,
            "start_distance": dist,
            "idle_arm": "raised" if "left" in targets else "forward",
            "table": {"center": [0.0, 0.0], "half": list(TABLE_HALF), "top": table_top},
        }
        | ({"obstacles": cfg.obstacles.kind} if blocks else {}),
        table_top=table_top,
    )

    def place_bottle(model, data) -> None:
        """The bottle clear of the robot's start pose (``obstacles.clear_bottle``)."""
        robot = obstacles.robot_geoms(model, [source.body])
        f, clear = obstacles.clear_bottle(model, data, cfg.obstacles, dest_pos, src_world, robot)
        info.params["bottle_at"] = round(f, 4)
        info.params["bottle_clear"] = round(clear, 4)

    place = place_bottle if cfg.obstacles.kind == "between" else None
    return common.compile_world(spec, info, physics, q0, place=place)
