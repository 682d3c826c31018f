"""Pieces every scene builder shares: the robot as an MjSpec, physics options, start poses,
tables, particle bodies and their initial packing, compiling and settling.
"""

from __future__ import annotations

import itertools
import math
import os
from collections.abc import Callable
from typing import Any

import numpy as np

from robots import RobotSpec
from sim.config import PhysicsConfig
from sim.containers import (
    CONTAINER_BITS,
    FLOOR_BITS,
    PARTICLE_BITS,
    ROBOT_ARM_BITS,
    ROBOT_BODY_BITS,
    ROBOT_COLLISION_GROUP,
    Container,
)
from sim.ik import solve_ik

#: Torso height used by the start poses (PR2 and TIAGo torso lift joints).
TORSO_START = {"pr2": 0.1, "tiago": 0.15}
#: How long particles settle in their container before t = 0.
SETTLE_TIME = 0.6


def cup_container(name: str, c) -> Container:
    """A round cup-shaped container (cup, bowl) from a cup config (height, wall, radius, sides)."""
    return Container(
        name, name, "cup", c.height, c.wall, radius=c.inner_radius, sides=c.sides, bottom=c.bottom
    )


def robot_mjspec(robot: RobotSpec, physics: PhysicsConfig):
    """The robot's processed URDF as an MjSpec with the scene's physics options applied.

    Visual geoms get no collision bits; the URDF's collision geoms (convex hulls of its meshes)
    go to group ``ROBOT_COLLISION_GROUP`` with the bits of :func:`robot_collision_bits` (none
    when ``physics.robot_collisions`` is off). The robot's bodies never sleep; every joint gets
    the large armature that makes it a velocity-driven chain (see ``sim.world``).
    """
    import mujoco

    s = mujoco.MjSpec.from_file(str(robot.urdf_path))
    s.modelname = f"kbs_{robot.name}"
    o = s.option
    o.timestep = physics.timestep
    o.solver = getattr(mujoco.mjtSolver, f"mjSOL_{physics.solver.upper()}")
    o.cone = getattr(mujoco.mjtCone, f"mjCONE_{physics.cone.upper()}")
    o.iterations = physics.iterations
    o.tolerance = physics.tolerance
    o.ls_iterations = physics.ls_iterations
    o.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{physics.integrator.upper()}")
    if physics.sleep:
        o.enableflags |= int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    for j in s.joints:
        j.armature = physics.robot_armature
        j.damping = [0.0, 0.0, 0.0]
        j.frictionloss = 0.0
    sides = arm_sides(robot, s)
    for b in s.bodies:
        for g in b.geoms:
            collision = int(g.group) == 0  # MuJoCo's URDF import: visuals are group 1
            g.contype, g.conaffinity = 0, 0
            if collision:
                g.group = ROBOT_COLLISION_GROUP
                if physics.robot_collisions:
                    g.contype, g.conaffinity = robot_collision_bits(sides.get(b.name), physics)
                    if not physics.robot_particles:
                        g.priority, g.condim = 1, 1
                        g.solimp = ROBOT_CONTACT_SOLIMP
                        g.solref = ROBOT_CONTACT_SOLREF
    for b in s.bodies:
        b.gravcomp = 1.0
    root = s.body("base_x_link")  # the robot's root body: its whole tree never sleeps
    root.sleep = mujoco.mjtSleepPolicy.mjSLEEP_NEVER
    # contact parameters for every scene geom created from here on (robot geoms never collide)
    s.default.geom.solref = list(physics.solref)
    s.default.geom.solimp = list(physics.solimp) + [0.5, 2.0]
    s.default.geom.condim = physics.condim
    s.visual.global_.offwidth = 1280
    s.visual.global_.offheight = 720
    w = s.worldbody
    floor = w.add_geom()
    floor.name = "floor"
    floor.type = mujoco.mjtGeom.mjGEOM_PLANE
    floor.size = [10, 10, 0.1]
    floor.contype, floor.conaffinity = FLOOR_BITS
    floor.rgba = [0.35, 0.37, 0.4, 1]
    light = w.add_light()
    light.pos = [0.5, 0, 3.0]
    light.dir = [0, 0, -1]
    return s


#: Contact parameters of the robot's collision geoms (their priority makes them the pair's):
#: MuJoCo detects these contacts (the depth the sim reports) and they enter the solver, but
#: with a direct stiffness and damping of 1e-9 (solref < 0), the smallest impedance and no
#: friction (condim 1) their force is nil (measured: 2e-5 N, the robot's velocity changed by
#: 1e-5 rad/s in a step, against 1.2e4 N and 0.23 rad/s with the scene's contact parameters).
#: Everything the robot can touch is static or held by the robot, and the chain follows its
#: command exactly whatever a contact does, so a real contact force could only shake the held
#: objects: with the scene's parameters, the PR2's shoulders touching the scraping table during
#: settling jerked the board and dropped all four cubes. (A gap does not do it: MuJoCo then
#: reports every pair the broad phase finds, 880 in scrape.) With ``physics.robot_particles``
#: the robot's contacts are normal ones instead (it then pushes particles).
ROBOT_CONTACT_SOLREF = [-1e-9, -1e-9]
ROBOT_CONTACT_SOLIMP = [1e-4, 1e-4, 0.001, 0.5, 2.0]


def robot_collision_bits(side: str | None, physics: PhysicsConfig) -> tuple[int, int]:
    """(contype, conaffinity) of a robot collision geom on arm ``side`` (None: base, torso,
    head). Arms touch the environment and the other arm; the body touches the environment;
    with ``physics.robot_particles`` both touch the particles too."""
    contype, conaffinity = ROBOT_ARM_BITS[side] if side else ROBOT_BODY_BITS
    if physics.robot_particles:
        conaffinity |= PARTICLE_BITS[0]
    return contype, conaffinity


def _subtree(body) -> list:
    """A spec body and every body below it."""
    out = [body]
    for child in body.bodies:
        out.extend(_subtree(child))
    return out


def _joint_body(s, joint: str):
    """The spec body a joint moves."""
    for b in s.bodies:
        if any(j.name == joint for j in b.joints):
            return b
    raise KeyError(joint)


def arm_sides(robot: RobotSpec, s) -> dict[str, str]:
    """Body name -> arm side ("right", "left") for every body moved by an arm's first joint."""
    out: dict[str, str] = {}
    for side, joints in robot.arm_joints.items():
        for b in _subtree(_joint_body(s, joints[0])):
            out[b.name] = side
    return out


def hand_bodies(robot: RobotSpec, s, side: str) -> list[str]:
    """The bodies of one hand: the last arm joint's body and everything below it (palm,
    fingers, tool frame, what the scene hung on it)."""
    return [b.name for b in _subtree(_joint_body(s, robot.arm_joints[side][-1]))]


def exclude_grasps(s, robot: RobotSpec, grasps: dict[str, list[str]]) -> None:
    """No contacts between a held object's body and the hands holding it: ``grasps`` maps the
    object's body to the tool frames that hold it (the grasp is a rigid attachment, as before;
    the fingers' hulls would otherwise overlap the walls they hold)."""
    side_of = {frame: side for side, frame in robot.tool_frames.items()}
    for body, frames in grasps.items():
        for frame in frames:
            for hand in hand_bodies(robot, s, side_of[frame]):
                if hand == body:
                    continue
                ex = s.add_exclude()
                ex.bodyname1, ex.bodyname2 = hand, body


def seeds_for(robot: RobotSpec, side: str) -> list[dict[str, float]]:
    """A fixed list of IK seeds for one arm (the best solution over them is kept)."""
    arm = robot.arm_joints[side]
    if robot.name == "pr2":
        sign = -1.0 if side == "right" else 1.0
        out = []
        for roll, froll, lift in itertools.product(
            (0.0, 0.5, -1.57), (3.14, 1.57, 0.0), (0.0, 0.5)
        ):
            vals = (0.3 * sign, lift, roll * -sign, -1.2, froll * -sign, -0.8, 0.0)
            out.append(dict(zip(arm, vals, strict=True)))
        return out
    out = []
    for a1, a3, a4 in itertools.product((1.5, 0.5), (1.0, -1.0, 0.0), (1.5, 2.2)):
        vals = (a1, 0.0, a3, a4, 0.0, 0.5, 0.0)
        out.append(dict(zip(arm, vals, strict=True)))
    return out


def _limit_margin(robot: RobotSpec, arm: list[str], qpos: np.ndarray, adr: dict[str, int]) -> float:
    """Smallest distance of an arm joint to its nearest limit, as a fraction of its range
    (ranges over 2 pi count as 0.5): start poses far from the limits leave room to move."""
    worst = 0.5
    for j in arm:
        lo, hi = robot.position_limits[j]
        if hi - lo > 2 * math.pi:
            continue
        worst = min(worst, min(qpos[adr[j]] - lo, hi - qpos[adr[j]]) / (hi - lo))
    return worst


#: Bump when the IK, its seeds or the start torso height change (invalidates cached poses).
POSE_VERSION = 2


def arm_pose(
    robot: RobotSpec,
    targets: dict[str, tuple[np.ndarray, np.ndarray]],
    torso: float | None = None,
) -> np.ndarray:
    """Start configuration for arm ``targets`` (see :func:`_solve_arm_pose`), cached on disk.

    ``torso``: the torso lift at the start (default ``TORSO_START``). The IK is deterministic,
    so its result is stored under the robot cache directory, keyed by the processed URDF, the
    torso, the targets and ``POSE_VERSION``; scene builds then skip it.
    """
    torso = TORSO_START[robot.name] if torso is None else float(torso)
    import hashlib
    import json

    from robots.cache import cache_dir

    key_src = json.dumps(
        [
            POSE_VERSION,
            robot.urdf_path.name,
            torso,
            {
                k: [np.round(p, 9).tolist(), np.round(r, 9).tolist()]
                for k, (p, r) in sorted(targets.items())
            },
        ]
    )
    path = cache_dir() / "poses" / (hashlib.sha256(key_src.encode()).hexdigest()[:16] + ".json")
    if path.is_file():
        try:
            q = np.array(json.loads(path.read_text())["q"], dtype=float)
            if q.shape == (len(robot.controlled_joints),):
                return q
        except (ValueError, KeyError):
            pass
    q = _solve_arm_pose(robot, targets, torso)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".tmp{os.getpid()}")
        tmp.write_text(json.dumps({"q": q.tolist(), "key": key_src}))
        os.replace(tmp, path)
    except OSError:  # an unwritable cache only costs the IK next time
        pass
    return q


def _solve_arm_pose(
    robot: RobotSpec,
    targets: dict[str, tuple[np.ndarray, np.ndarray]],
    torso: float,
) -> np.ndarray:
    """Controlled configuration with the base at the origin, the torso lifted by ``torso``, and
    each arm's tool frame at ``targets[side] = (position, rotation)`` in the base frame.

    Every seed is tried; among the solutions within 0.1 mm / 0.1 mrad the one farthest from the
    joint limits is kept. Raises RuntimeError when a target is not reached within 1 mm / 1 mrad.
    """
    import mujoco

    m = mujoco.MjModel.from_xml_path(str(robot.urdf_path))
    d = mujoco.MjData(m)
    adr = {j: m.jnt_qposadr[m.joint(j).id] for j in robot.controlled_joints}
    q = np.zeros(m.nq)
    for t in robot.torso_joints:
        q[adr[t]] = torso
    for side, (pos, rot) in targets.items():
        arm = list(robot.arm_joints[side])
        found: list[tuple[float, float, np.ndarray]] = []  # (error, -margin, qpos)
        for seed in seeds_for(robot, side):
            for posture in (0.1, 0.0):
                d.qpos[:] = q
                for j, v in seed.items():
                    d.qpos[adr[j]] = v
                err = solve_ik(m, d, robot.tool_frames[side], pos, rot, arm, posture_gain=posture)
                margin = _limit_margin(robot, arm, d.qpos, adr)
                found.append((round(err, 4), -margin, d.qpos.copy()))
        found.sort(key=lambda f: (f[0], f[1]))
        err, _, best = found[0]
        if err > 1e-3:
            raise RuntimeError(f"{robot.name}: {side} arm cannot reach {pos} (error {err:.3g})")
        for j in arm:
            q[adr[j]] = best[adr[j]]
    return np.array([q[adr[j]] for j in robot.controlled_joints])


def neutral_wrist(robot: RobotSpec, q: np.ndarray, side: str) -> tuple[np.ndarray, np.ndarray]:
    """Put a bounded last arm joint (the wrist roll) mid-range, so tilting has room both ways.

    Returns the new configuration and R_attach = R_tool^T, the rotation of a held object in the
    tool frame that keeps it upright (world rotation R_tool R_attach = I). Robots whose wrist
    roll is unbounded (the PR2) are returned unchanged with R_attach = I.
    """
    wrist = robot.arm_joints[side][-1]
    lo, hi = robot.position_limits[wrist]
    if hi - lo > 2 * math.pi:
        return q, np.eye(3)
    q = q.copy()
    q[robot.controlled_joints.index(wrist)] = (lo + hi) / 2
    _, rot = tool_in_base(robot, q, robot.tool_frames[side])
    return q, rot.T


def matrix_to_quat(R: np.ndarray) -> list[float]:
    """Unit quaternion [w, x, y, z] of a rotation matrix."""
    import mujoco

    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(R, dtype=float).ravel())
    return [float(v) for v in quat]


#: Thickness of a table's top board and side of its square legs (m).
TABLE_BOARD = 0.04
TABLE_LEG = 0.04


def add_table(spec, name: str, center: tuple[float, float], half: tuple[float, float], top: float):
    """A static table: a board whose top face is at height ``top``, on four legs at its corners
    (the robot's base stands under the board's edge, as at a real table)."""
    import mujoco

    b = spec.worldbody.add_body()
    b.name = name
    b.pos = [center[0], center[1], top / 2]
    g = b.add_geom()
    g.name = f"{name}_top"
    g.type = mujoco.mjtGeom.mjGEOM_BOX
    g.size = [half[0], half[1], TABLE_BOARD / 2]
    g.pos = [0.0, 0.0, top / 2 - TABLE_BOARD / 2]
    g.contype, g.conaffinity = CONTAINER_BITS
    g.friction = [0.8, 0.005, 0.0001]
    g.rgba = [0.55, 0.4, 0.25, 1]
    leg_h = (top - TABLE_BOARD) / 2
    for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
        leg = b.add_geom()
        leg.name = f"{name}_leg{i}"
        leg.type = mujoco.mjtGeom.mjGEOM_BOX
        leg.size = [TABLE_LEG / 2, TABLE_LEG / 2, leg_h]
        leg.pos = [sx * (half[0] - TABLE_LEG / 2), sy * (half[1] - TABLE_LEG / 2), leg_h - top / 2]
        leg.contype, leg.conaffinity = CONTAINER_BITS
        leg.rgba = [0.45, 0.32, 0.2, 1]
    return b


def add_static_container(spec, c: Container, pos: tuple[float, float, float]):
    """A container standing in the world at ``pos`` (its outer bottom centre)."""
    from sim.containers import add_container

    b = spec.worldbody.add_body()
    b.name = c.body
    b.pos = list(pos)
    add_container(b, c)
    return b


def add_spheres(
    spec,
    prefix: str,
    positions: np.ndarray,
    radius: float,
    mass: float,
    friction: float,
    condim: int,
    rgba=(0.9, 0.5, 0.1, 1),
    bits=PARTICLE_BITS,
) -> list[str]:
    """Free spheres at world ``positions``; returns their body names."""
    import mujoco

    names = []
    for i, p in enumerate(positions):
        b = spec.worldbody.add_body()
        b.name = f"{prefix}{i}"
        b.pos = [float(v) for v in p]
        b.add_freejoint()
        g = b.add_geom()
        g.name = f"{prefix}{i}_geom"
        g.type = mujoco.mjtGeom.mjGEOM_SPHERE
        g.size = [radius, 0, 0]
        g.mass = mass
        g.contype, g.conaffinity = bits
        g.condim = condim
        g.friction = [friction, 0.005, 0.0001]
        g.rgba = list(rgba)
        names.append(b.name)
    return names


def pack_spheres(
    c: Container,
    count: int,
    radius: float,
    rng: np.random.Generator,
    skip: list[tuple[np.ndarray, float]] | None = None,
) -> np.ndarray:
    """``count`` sphere centres in the container frame on a loose square lattice, bottom up.

    The lattice spacing is 2.1 r; each centre gets a seeded jitter of at most 0.02 r so runs
    from different seeds differ while runs from one seed are identical. ``skip`` lists
    (centre, radius) obstacles the spheres must not overlap (the draining ball).
    """
    s = 2.1 * radius
    pts: list[np.ndarray] = []
    z = c.floor + radius + 0.0005
    if c.kind == "cup":
        lim = c.radius - radius - 0.001
        xs = np.arange(-lim, lim + 1e-9, s)
        grid = [(x, y) for x in xs for y in xs if math.hypot(x, y) <= lim]
    else:
        gx = np.arange(-(c.half_x - radius - 0.001), c.half_x - radius - 0.001 + 1e-9, s)
        gy = np.arange(-(c.half_y - radius - 0.001), c.half_y - radius - 0.001 + 1e-9, s)
        grid = [(x, y) for x in gx for y in gy]
    if not grid:
        raise ValueError(f"{c.name}: too small for spheres of radius {radius}")
    while len(pts) < count:
        for x, y in grid:
            p = np.array([x, y, z])
            if skip and any(np.linalg.norm(p - o) < r + radius + 0.001 for o, r in skip):
                continue
            pts.append(p)
            if len(pts) == count:
                break
        z += s
        if z > 3 * c.height:
            raise ValueError(f"{c.name}: cannot pack {count} spheres")
    jitter = rng.uniform(-0.02 * radius, 0.02 * radius, size=(count, 3))
    jitter[:, 2] = 0.0
    return np.array(pts) + jitter


def place_base(robot: RobotSpec, q_arm: np.ndarray, base_xy: tuple[float, float]) -> np.ndarray:
    """Copy of ``q_arm`` with the planar base at ``base_xy`` and yaw 0."""
    q = q_arm.copy()
    q[0], q[1], q[2] = base_xy[0], base_xy[1], 0.0
    return q


def tool_in_base(robot: RobotSpec, q: np.ndarray, frame: str) -> tuple[np.ndarray, np.ndarray]:
    """Pose of a body of the robot for configuration ``q`` (robot-only model)."""
    import mujoco

    m = mujoco.MjModel.from_xml_path(str(robot.urdf_path))
    d = mujoco.MjData(m)
    for j, v in zip(robot.controlled_joints, q, strict=True):
        d.qpos[m.jnt_qposadr[m.joint(j).id]] = v
    mujoco.mj_kinematics(m, d)
    b = m.body(frame).id
    return d.xpos[b].copy(), d.xmat[b].reshape(3, 3).copy()


def compile_world(
    spec,
    info,
    physics: PhysicsConfig,
    q0: np.ndarray,
    settle: float = SETTLE_TIME,
    place: Callable[[Any, Any], None] | None = None,
):
    """Compile, put the robot at ``q0``, let the loose bodies settle, and reset the clock.

    ``place(model, data)``, if given, runs with the robot at ``q0`` before the settling: fixed
    bodies placed against the robot's start pose (the ``between`` bottle).
    """
    import mujoco

    from sim.world import World

    exclude_grasps(
        spec,
        info.robot,
        info.grasps
        or {
            info.containers[o].body if o in info.containers else o: [f]
            for o, f in info.held.items()
        },
    )
    model = spec.compile()
    data = mujoco.MjData(model)
    world = World(model, data, info, physics)
    data.qpos[world.qadr] = q0
    mujoco.mj_forward(model, data)
    if place is not None:
        place(model, data)
    world.step(world.steps_per(settle))
    data.time = 0.0
    world.reset_leaks()
    mujoco.mj_forward(model, data)
    return world
