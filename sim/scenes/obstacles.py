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

- between: the bottle's axis at dest + bottle_at (src - dest) on the table;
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
