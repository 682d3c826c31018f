"""Draining: a cuboid pot held at its two end walls by both PR2 grippers, with 100 particles and
one larger, higher-friction ball, above a destination pot on a table.

The pot is a rigid child of the right tool frame; the left gripper starts on the pot's other end
wall (keeping it there is the controller's second task, eq. 3); with ``grip = "wall"`` both
grippers close onto the walls (``robots/grip.py``). The pot's x axis points forward, its y axis
from the right hand to the left hand. The destination stands at the world origin; the pot
starts ``start_distance`` (seeded) away on either side along y.
"""

from __future__ import annotations

import numpy as np

from robots import RobotSpec, grip
from sim.config import DrainConfig, PhysicsConfig
from sim.containers import Container, add_container
from sim.scenes import common
from sim.world import SceneInfo, World

#: Pot centre of the start pose, in the base frame.
POT_START = (0.55, 0.0, 0.9)


def build(robot: RobotSpec, cfg: DrainConfig, physics: PhysicsConfig) -> World:
    """Build and settle the draining scene (needs a two-armed robot)."""
    if "left" not in robot.arm_joints:
        raise ValueError(f"drain needs two arms; {robot.name} has only {list(robot.arm_joints)}")
    rng = np.random.default_rng(cfg.seed)
    hx, hy, h = cfg.pot_inner
    t = cfg.wall
    # Container heights run from the outer bottom: the inner depth h sits on the floor plate
    pot = Container("pot", "pot", "box", h + cfg.bottom, t, half_x=hx, half_y=hy, bottom=cfg.bottom)
    d = cfg.destination
    dest = common.cup_container("bowl", d)
    grasp_z = 0.5 * pot.height
    grip_y = hy + t / 2
    cx, cy, cz = POT_START[0], POT_START[1], POT_START[2] + cfg.table_offset
    targets = {
        "right": (np.array([cx, cy - grip_y, cz]), np.eye(3)),
        "left": (np.array([cx, cy + grip_y, cz]), np.eye(3)),
    }
    q_arm = common.arm_pose(robot, targets, cfg.torso)
    tool = robot.tool_frames["right"]
    tool_pos, _ = common.tool_in_base(robot, q_arm, tool)

    side = cfg.side or (1 if rng.random() < 0.5 else -1)
    dist = rng.uniform(*cfg.start_distance)
    pot_bottom = tool_pos[2] - grasp_z
    table_top = pot_bottom - cfg.clearance - dest.rim_height
    pot_world = np.array([0.0, side * dist, pot_bottom])
    base_xy = (pot_world[0] - cx, pot_world[1] - cy)
    q0 = common.place_base(robot, q_arm, base_xy)

    spec = common.robot_mjspec(robot, physics)
    # with grip = "wall" both hands close onto the end walls they hold (the URDF's fingers are
    # frozen open for the pouring cups: on a short pot the two hands' open fingers overlap)
    grip_opening = {}
    for frame in (tool, robot.tool_frames["left"]) if cfg.grip == "wall" else ():
        gripper = frame.removesuffix("_tool_frame")
        if spec.body(f"{gripper}_l_finger_link") is not None:
            grip_opening[gripper] = grip.angle_for_wall(t)
    grip.apply_openings(spec, grip_opening)
    common.add_table(spec, "table", (0.0, 0.0), (0.4, 1.4), table_top)
    holder = spec.body(tool).add_body()
    holder.name = pot.body
    holder.pos = [0.0, grip_y, -grasp_z]
    holder.gravcomp = 1.0
    add_container(holder, pot)
    common.add_static_container(spec, dest, (0.0, 0.0, table_top))

    br = cfg.ball_radius
    ball_local = np.array([hx - br - 0.003, 0.0, pot.floor + br + 0.0005])
    ball = common.add_spheres(
        spec,
        "ball",
        (ball_local + pot_world)[None],
        br,
        cfg.ball_mass,
        cfg.ball_friction,
        physics.condim,
        rgba=(0.2, 0.3, 0.9, 1),
    )
    p = cfg.particles
    local = common.pack_spheres(pot, p.count, p.radius, rng, skip=[(ball_local, br)])
    names = common.add_spheres(
        spec, "p", local + pot_world, p.radius, p.mass, p.friction, physics.condim
    )

    info = SceneInfo(
        name="drain",
        robot=robot,
        containers={pot.name: pot, dest.name: dest},
        roles={"source": pot.name, "destination": dest.name, "retained": "ball"},
        groups={"particles": names, "ball": ball},
        held={pot.name: tool},
        grasps={pot.body: [tool, robot.tool_frames["left"]]},
        objects=[pot.name, dest.name],
        params={
            "particle_radius": p.radius,
            "ball_radius": br,
            "friction": p.friction,
            "goal": cfg.goal,
            "side": side,
            "start_distance": dist,
            "table": {"center": [0.0, 0.0], "half": [0.4, 1.4], "top": table_top},
            "grasp": {"right": [0.0, -grip_y, grasp_z], "left": [0.0, grip_y, grasp_z]},
            # finger opening (rad) per gripper, which the controller's collision model copies
            "grip_opening": grip_opening,
        },
        table_top=table_top,
    )
    return common.compile_world(spec, info, physics, q0)
