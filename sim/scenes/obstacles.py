"""Static obstacles of the pouring scene (issue 20): ``between``, ``shelf``, ``clutter``.

Each is a world body with no joint, so the sim publishes its geoms in ``State.scene["statics"]``
(``sim.service.static_geoms``), the controller avoids them (``controller/collision.py``) and the
theory never hears of them. Their geoms carry the container bits: particles bounce off them and
the robot's collision geoms touch them. The held source is no robot geom, so it gets an
explicit contact pair with every obstacle geom, force-free like the robot's contacts
(``sim.scenes.common.ROBOT_CONTACT_SOLREF``), so the sim reports the held object hitting one.

Placement (``sim.config.ObstacleConfig``), with the destination at ``dest`` (its outer bottom
centre) and the source's start ``src`` (its outer bottom centre), u the unit horizontal vector
from the destination to the source:

- between: the bottle's axis at dest + f (src - dest) on the table, f = bottle_at where the
  bottle is at least bottle_clear from the robot and the held source at the start pose, else
  the nearest such f on the line (``clear_bottle``: the idle left arm of the PR2 stands on the
  line at some starts, and a scene must not start in contact);
- shelf: a board whose bottom face is shelf_gap above the destination's rim, from the
  destination's outer edge towards the source (along u) for shelf_depth, shelf_width across;
- clutter: cups at angles 90, 180 and 270 degrees from u (more: evenly between), their walls
  clutter_gap (seeded) from the destination's, with a seeded jitter of +-15 degrees.
"""

from __future__ import annotations

import math

import numpy as np

from sim.config import ObstacleConfig
from sim.containers import CONTAINER_BITS, Container

RGBA = [0.3, 0.6, 0.35, 1.0]


def _outer_radius(c: Container) -> float:
    """Radius of the circle around a cup's polygonal walls."""
    return (c.radius + c.wall) / math.cos(math.pi / c.sides)


def add_obstacles(
    spec,
    cfg: ObstacleConfig,
    seed: int,
    dest: Container,
    dest_pos: np.ndarray,
    src_pos: np.ndarray,
    table_top: float,
) -> list[str]:
    """Add the obstacles of ``cfg.kind`` to ``spec``; return the names of their geoms."""
    import mujoco

    if cfg.kind == "none":
        return []
    u = np.array([src_pos[0] - dest_pos[0], src_pos[1] - dest_pos[1], 0.0])
    u /= np.linalg.norm(u)
    yaw = math.atan2(u[1], u[0])
    names: list[str] = []

    def body(name: str, pos, angle: float = 0.0):
        b = spec.worldbody.add_body()
        b.name = name
        b.pos = [float(v) for v in pos]
        b.quat = [math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2)]
        return b

    def geom(b, name: str, gtype, size) -> None:
        g = b.add_geom()
        g.name = name
        g.type = gtype
        g.size = list(size)
        g.contype, g.conaffinity = CONTAINER_BITS
        g.rgba = RGBA
        names.append(name)

    if cfg.kind == "between":
        p = dest_pos + cfg.bottle_at * (src_pos - dest_pos)
        b = body("obstacle_bottle", [p[0], p[1], table_top + cfg.bottle_height / 2])
        # mocap: as fixed as any world body in the physics, but placeable after compiling
        # (``clear_bottle``), where a world-welded body's pose is baked into the model
        b.mocap = True
        geom(
            b,
            "obstacle_bottle",
            mujoco.mjtGeom.mjGEOM_CYLINDER,
            [cfg.bottle_radius, cfg.bottle_height / 2, 0],
        )
    elif cfg.kind == "shelf":
        r = _outer_radius(dest)
        centre = dest_pos + (r + cfg.shelf_depth / 2) * u
        z = dest_pos[2] + dest.rim_height + cfg.shelf_gap + cfg.shelf_thickness / 2
        b = body("obstacle_shelf", [centre[0], centre[1], z], yaw)
        half = [cfg.shelf_depth / 2, cfg.shelf_width / 2, cfg.shelf_thickness / 2]
        geom(b, "obstacle_shelf", mujoco.mjtGeom.mjGEOM_BOX, half)
    elif cfg.kind == "clutter":
        from sim.containers import add_container
        from sim.scenes.common import cup_container

        rng = np.random.default_rng([seed, 20])  # its own stream: the scene's draws stay
        n = cfg.clutter_count
        for i in range(n):
            c = cup_container(f"clutter{i}", cfg.clutter)
            angle = yaw + math.pi / 2 + i * math.pi / max(1, n - 1) + rng.uniform(-0.26, 0.26)
            gap = rng.uniform(*cfg.clutter_gap)
            dist = _outer_radius(dest) + gap + _outer_radius(c)
            pos = dest_pos + dist * np.array([math.cos(angle), math.sin(angle), 0.0])
            b = body(f"obstacle_clutter{i}", [pos[0], pos[1], table_top])
            before = len(list(b.geoms))
            add_container(b, c)
            for k, g in enumerate(list(b.geoms)[before:]):
                g.name = g.name or f"obstacle_clutter{i}_{k}"
                names.append(g.name)
    else:
        raise ValueError(f"unknown obstacles {cfg.kind!r}")
    return names


def pair_with_held(spec, held_geoms: list[str], obstacle_geoms: list[str]) -> None:
    """A force-free contact pair between every geom of the held object and every obstacle geom
    (the held object has container bits, which never touch the obstacles' own)."""
    from sim.scenes.common import ROBOT_CONTACT_SOLIMP, ROBOT_CONTACT_SOLREF

    for a in held_geoms:
        for b in obstacle_geoms:
            p = spec.add_pair()
            p.geomname1, p.geomname2 = a, b
            p.condim = 1
            p.solref = ROBOT_CONTACT_SOLREF
            p.solimp = ROBOT_CONTACT_SOLIMP


def line_fractions(cfg: ObstacleConfig) -> list[float]:
    """Where on its line the bottle may stand, ``bottle_at`` first, then outwards in
    ``bottle_step`` steps alternately nearer the destination and nearer the source, within the
    bounds of ``bottle_at``."""
    from dataclasses import fields

    lo, hi = next(f for f in fields(ObstacleConfig) if f.name == "bottle_at").metadata["range"]
    out = [cfg.bottle_at]
    k = 1
    while True:
        more = [
            f
            for f in (cfg.bottle_at - k * cfg.bottle_step, cfg.bottle_at + k * cfg.bottle_step)
            if lo - 1e-9 <= f <= hi + 1e-9
        ]
        if not more:
            return out
        out += more
        k += 1


def robot_geoms(model, held_bodies: list[str]) -> list[int]:
    """Ids of the robot's collision geoms (whatever their contact bits: ``--no-robot-collisions``
    keeps the shapes) and of the geoms of the held bodies."""
    import mujoco

    from sim.containers import ROBOT_COLLISION_GROUP

    held = {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in held_bodies}
    return [
        g
        for g in range(model.ngeom)
        if model.geom_group[g] == ROBOT_COLLISION_GROUP or int(model.geom_bodyid[g]) in held
    ]


def clear_bottle(
    model, data, cfg: ObstacleConfig, dest_pos: np.ndarray, src_pos: np.ndarray, robot: list[int]
) -> tuple[float, float]:
    """Slide the ``between`` bottle along its line to the first fraction of
    :func:`line_fractions` that keeps it ``bottle_clear`` from every geom in ``robot`` (ids: the
    robot's collision geoms and the held source) at the pose ``data`` holds; if none does, to
    the clearest. Moves the (mocap) body in ``data`` and ``model`` and runs the kinematics.

    Returns (fraction, clearance in m).
    """
    import mujoco

    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "obstacle_bottle")
    gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "obstacle_bottle")
    mocap = int(model.body_mocapid[bid])
    z = float(model.body_pos[bid][2])

    def put(f: float) -> None:
        p = dest_pos + f * (src_pos - dest_pos)
        data.mocap_pos[mocap] = model.body_pos[bid] = [p[0], p[1], z]  # a reset keeps it

    fromto = np.zeros(6)
    reach = cfg.bottle_clear + 0.01
    best = (cfg.bottle_at, -np.inf)
    for f in line_fractions(cfg):
        put(f)
        mujoco.mj_kinematics(model, data)
        clear = min(
            (mujoco.mj_geomDistance(model, data, gid, g, reach, fromto) for g in robot),
            default=reach,
        )
        if clear > best[1]:
            best = (f, clear)
        if clear >= cfg.bottle_clear:
            break
    f, clear = best
    put(f)
    mujoco.mj_forward(model, data)
    return f, float(clear)
