"""Scraping: a cutting board held at one end by the right gripper, sticky cubes on it, a bowl on
the table beyond the board's far end; the left gripper, fingers down, rests on the board near
the held end (the end far from the bowl) and pushes the cubes along the board.

The board is a rigid child of the right tool frame, its long axis along +y (towards the bowl),
its frame at the centre of the board. Each cube has a MuJoCo adhesion actuator (control 1
throughout), so it sticks to whatever it touches (the board, the bowl) until a push overcomes
the adhesion-loaded friction. The left gripper carries a blade geom that pushes the cubes (it
collides with them only); the robot's own collision hulls touch the table, the bowl, the board
and the other arm like everywhere else (issue 20), and the start pose is clear of them all.
"""

from __future__ import annotations

import numpy as np

from robots import RobotSpec
from sim.config import PhysicsConfig, ScrapeConfig
from sim.containers import ITEM_BITS, PUSHER_BITS, Container
from sim.scenes import common
from sim.world import SceneInfo, World

#: Right tool frame target (base frame) of the start pose; it holds the board's near end.
HOLD_START = (0.55, -0.3, 0.9)
#: Blade on the left gripper: half extents along the tool axes (x down, y across, z back).
BLADE_HALF = (0.015, 0.05, 0.004)
#: The table under the bowl (world, the bowl at the origin): centre and half extents (m). Its
#: near edge 32 cm from the bowl, not 40: at 40 the PR2's shoulders started 16 mm inside it.
TABLE_CENTRE = (0.04, 0.0)
TABLE_HALF = (0.36, 1.4)
#: The pusher's start along the board from the holding tool frame (m): at 5 cm the left
#: gripper's finger tip started 4 mm inside the right gripper's finger.
PUSH_FROM_HOLD = 0.07
#: The first cube's centre ahead of the pusher along the board (m), then one every 3.5 cm: the
#: cubes lie where they did before the pusher moved (their slide on a tilted board without
#: adhesion ends at the bowl's rim, under the board's far half).
CUBES_FROM_PUSH = 0.02
#: Rotation of the pushing gripper: tool x down, tool y along world x.
PUSH_ROT = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [-1.0, 0.0, 0.0]])


def build(robot: RobotSpec, cfg: ScrapeConfig, physics: PhysicsConfig) -> World:
    """Build and settle the scraping scene (needs a two-armed robot)."""
    import mujoco

    if "left" not in robot.arm_joints:
        raise ValueError(f"scrape needs two arms; {robot.name} has only {list(robot.arm_joints)}")
    rng = np.random.default_rng(cfg.seed)
    bx, by, bz = cfg.board
    hold = np.array(HOLD_START) + np.array([0.0, 0.0, cfg.table_offset])
    board_local = np.array([0.0, by - 0.02, 0.0])  # board centre in the right tool frame
    board_top = hold[2] + bz
    push_y = hold[1] + PUSH_FROM_HOLD  # where the pusher starts along the board
    push = np.array([hold[0], push_y, board_top + 0.002 + BLADE_HALF[0]])
    q_arm = common.arm_pose(robot, {"right": (hold, np.eye(3)), "left": (push, PUSH_ROT)})

    b = cfg.bowl
    bowl = Container(
        "bowl",
        "bowl",
        "cup",
        b.height,
        b.wall,
        radius=b.inner_radius,
        sides=b.sides,
        bottom=b.bottom,
    )
    far_end_y = hold[1] + board_local[1] + by
    table_top = board_top - cfg.clearance - bowl.rim_height
    # world layout: the bowl at the origin, the board's far end 3 cm short of the bowl's centre
    base_xy = (-hold[0], -(far_end_y + 0.03))
    q0 = common.place_base(robot, q_arm, base_xy)

    spec = common.robot_mjspec(robot, physics)
    common.add_table(spec, "table", TABLE_CENTRE, TABLE_HALF, table_top)
    common.add_static_container(spec, bowl, (0.0, 0.0, table_top))
    board = spec.body(robot.tool_frames["right"]).add_body()
    board.name = "board"
    board.pos = list(board_local)
    board.gravcomp = 1.0
    g = board.add_geom()
    g.name = "board_geom"
    g.type = mujoco.mjtGeom.mjGEOM_BOX
    g.size = [bx, by, bz]
    g.contype, g.conaffinity = 1, 2
    g.friction = [0.5, 0.005, 0.0001]
    g.rgba = [0.8, 0.65, 0.4, 1]
    pusher = spec.body(robot.tool_frames["left"])
    blade = pusher.add_geom()
    blade.name = "pusher_blade"
    blade.type = mujoco.mjtGeom.mjGEOM_BOX
    blade.size = list(BLADE_HALF)
    blade.contype, blade.conaffinity = PUSHER_BITS
    blade.rgba = [0.3, 0.3, 0.3, 1]

    ch = cfg.cube_half
    world_shift = np.array([base_xy[0], base_xy[1], 0.0])
    y0 = push_y + CUBES_FROM_PUSH
    ys = np.linspace(y0, y0 + 0.035 * (cfg.cube_count - 1), cfg.cube_count)
    cubes = []
    for i, y in enumerate(ys):
        body = spec.worldbody.add_body()
        body.name = f"cube{i}"
        jitter = rng.uniform(-0.01, 0.01)
        body.pos = list(np.array([hold[0] + jitter, y, board_top + ch]) + world_shift)
        body.sleep = mujoco.mjtSleepPolicy.mjSLEEP_NEVER  # a resting cube must feel the board tilt
        body.add_freejoint()
        cg = body.add_geom()
        cg.name = f"cube{i}_geom"
        cg.type = mujoco.mjtGeom.mjGEOM_BOX
        cg.size = [ch, ch, ch]
        cg.mass = cfg.cube_mass
        cg.contype, cg.conaffinity = ITEM_BITS
        cg.friction = [0.6, 0.005, 0.0001]
        cg.margin = 0.002  # adhesion acts through contacts; a small margin keeps them alive
        cg.gap = 0.002  # ...without making them push before the cube touches
        cg.rgba = [0.2, 0.7, 0.3, 1]
        act = spec.add_actuator()
        act.name = f"adhesion_cube{i}"
        act.set_to_adhesion(gain=cfg.adhesion_gain)
        act.target = body.name
        act.trntype = mujoco.mjtTrn.mjTRN_BODY
        act.ctrlrange = [0.0, 1.0]
        cubes.append(body.name)

    info = SceneInfo(
        name="scrape",
        robot=robot,
        containers={bowl.name: bowl},
        roles={"board": "board", "destination": bowl.name, "source": "board"},
        groups={"cubes": cubes},
        held={"board": robot.tool_frames["right"]},
        objects=["board", bowl.name],
        params={
            "goal": cfg.goal,
            "cube_half": ch,
            "board": {"half": [bx, by, bz], "centre_z": 0.0},
            "pusher": {"frame": robot.tool_frames["left"], "half": list(BLADE_HALF)},
            "table": {"center": [0.0, 0.0], "half": [0.4, 1.4], "top": table_top},
        },
        table_top=table_top,
    )
    world = common.compile_world(spec, info, physics, q0, settle=0.0)
    world.data.ctrl[:] = 1.0
    world.step(world.steps_per(common.SETTLE_TIME))
    world.data.time = 0.0
    world.reset_leaks()
    return world
