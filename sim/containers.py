"""Containers built from primitive geoms, and the geometric membership tests behind the measures.

A container's frame has its origin at the centre of the OUTER bottom face and z along the axis;
the inner floor is at ``z = bottom`` and the rim at ``z = height``. Walls are boxes (sphere-box
contacts are analytic and cheap in MuJoCo) at least ``wall`` thick, so a 5 mm particle moving at
pouring speeds cannot tunnel through them within one time step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: collision bits: containers, the table and obstacles (1) touch particles (2); particles touch
#: containers and each other; items (8: cubes) touch containers, the pusher (4) and each other
#: (sticky cubes may stick together). The floor (contype 0) touches particles and items only, so
#: the robot's base stands on it without a contact. Robot collision geoms: the body (base,
#: torso, head: 16) touches the environment (1); each arm (32 right, 64 left) touches the
#: environment and the other arm, never its own links (``sim.scenes.common.robot_mjspec``).
CONTAINER_BITS = (1, 2)  # (contype, conaffinity)
PARTICLE_BITS = (2, 1 | 2)
ITEM_BITS = (8, 1 | 4 | 8)
PUSHER_BITS = (4, 0)
FLOOR_BITS = (0, 2 | 8)
ROBOT_BODY_BITS = (16, 1)
ROBOT_ARM_BITS = {"right": (32, 1 | 64), "left": (64, 1 | 32)}
#: MuJoCo geom group of the robot's collision geoms (hidden in the viewer; the sim's contact
#: readout tells them from the visuals, which never collide, and from the scenes' own geoms)
ROBOT_COLLISION_GROUP = 3


@dataclass(frozen=True)
class Container:
    """Geometry of one container, enough to test membership and to describe it in the State.

    ``kind`` is "cup" (regular polygon of ``sides`` walls around a disc bottom, ``radius`` the
    inner apothem) or "box" (``half_x``, ``half_y`` inner half extents). ``neck_radius`` > 0 makes
    a bottle: a flat shoulder at ``height`` with a round opening of that radius and a neck of
    ``neck_height`` above it.
    """

    name: str
    body: str
    kind: str
    height: float
    wall: float
    radius: float = 0.0
    sides: int = 8
    half_x: float = 0.0
    half_y: float = 0.0
    neck_radius: float = 0.0
    neck_height: float = 0.0
    #: bottom plate thickness; thicker than the walls because particles hit it fastest
    bottom: float = 0.02

    @property
    def floor(self) -> float:
        """Height of the inner floor above the outer bottom."""
        return self.bottom

    @property
    def rim_height(self) -> float:
        """Height of the opening above the container's outer bottom."""
        return self.height + (self.neck_height if self.neck_radius > 0 else 0.0)

    @property
    def opening_radius(self) -> float:
        """Radius (or half width) of the opening the substance leaves or enters through."""
        if self.neck_radius > 0:
            return self.neck_radius
        return self.radius if self.kind == "cup" else min(self.half_x, self.half_y)

    def describe(self) -> dict[str, float | str | int]:
        """Plain-data description for ``State.scene``."""
        d: dict[str, float | str | int] = {
            "body": self.body,
            "kind": self.kind,
            "height": self.height,
            "rim_height": self.rim_height,
            "wall": self.wall,
            "floor": self.bottom,
            "opening_radius": self.opening_radius,
        }
        if self.kind == "cup":
            d.update(radius=self.radius, sides=self.sides)
        else:
            d.update(half_x=self.half_x, half_y=self.half_y)
        if self.neck_radius > 0:
            d.update(neck_radius=self.neck_radius, neck_height=self.neck_height)
        return d

    def local(self, points: np.ndarray, pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
        """Points (n, 3) in the container frame: p_local = R^T (p_world - x)."""
        return (points - pos) @ rot

    def inside(self, local: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Boolean mask of local points within the inner volume (up to ``margin`` above the rim)."""
        z = local[:, 2]
        in_z = (z > 0.0) & (z < self.rim_height + margin)
        if self.kind == "cup":
            circum = self.radius / math.cos(math.pi / self.sides)
            r = np.hypot(local[:, 0], local[:, 1])
            in_xy = r < circum
        else:
            in_xy = (np.abs(local[:, 0]) < self.half_x) & (np.abs(local[:, 1]) < self.half_y)
        return in_z & in_xy

    def _wall_zones(self, local: np.ndarray, clearance: float) -> tuple[np.ndarray, np.ndarray]:
        """Masks (in the wall, beyond it) of local points below the rim's clearance zone.

        In the wall: the centre past the inner face of a side wall but not past its outer face.
        Beyond: past the outer face, or under the bottom within the footprint (a body leaving
        over the rim is above ``height - clearance`` when first seen outside).
        """
        z = local[:, 2]
        low = (z > 0.0) & (z < self.height - clearance)
        if self.kind == "cup":
            r = np.hypot(local[:, 0], local[:, 1])
            inner = self.radius / math.cos(math.pi / self.sides)
            outer = (self.radius + self.wall) / math.cos(math.pi / self.sides)
            past_inner, past_outer = r > inner, r > outer
            under = (z <= 0.0) & (r < outer)
        else:
            ax, ay = np.abs(local[:, 0]), np.abs(local[:, 1])
            past_inner = (ax > self.half_x) | (ay > self.half_y)
            past_outer = (ax > self.half_x + self.wall) | (ay > self.half_y + self.wall)
            under = (z <= 0.0) & (ax < self.half_x + self.wall) & (ay < self.half_y + self.wall)
        return low & past_inner & ~past_outer, (low & past_outer) | under

    def wall_crossings(
        self, local: np.ndarray, entered: np.ndarray, clearance: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Which bodies went through a wall now, and which are in a wall having come from inside.

        ``entered`` is what this returned as its second mask last time, or-ed with what was
        inside then. A body pressed into a wall (soft contacts let a 1 g particle squeezed by the
        30 g draining ball sink its own radius in) that comes back has not leaked; one that
        reaches the outer face, in one step or over several, has.
        """
        in_wall, beyond = self._wall_zones(local, clearance)
        return entered & beyond, entered & in_wall


def _geom(body, name: str, gtype, size, pos, quat=(1.0, 0.0, 0.0, 0.0), rgba=None, bits=None):
    """Add one collision geom to a spec body (container bits unless ``bits`` says otherwise)."""
    contype, conaffinity = bits or CONTAINER_BITS
    g = body.add_geom()
    g.name = name
    g.type = gtype
    g.size = list(size) + [0.0] * (3 - len(size))
    g.pos = list(pos)
    g.quat = list(quat)
    g.contype = contype
    g.conaffinity = conaffinity
    g.friction = [0.6, 0.005, 0.0001]
    if rgba is not None:
        g.rgba = list(rgba)
    return g


def _zquat(angle: float) -> tuple[float, float, float, float]:
    """Quaternion (w, x, y, z) of a rotation by ``angle`` about z."""
    return (math.cos(angle / 2), 0.0, 0.0, math.sin(angle / 2))


def add_cup(body, c: Container, rgba=(0.8, 0.8, 0.9, 0.6)) -> None:
    """Polygonal cup (or bottle, if ``c.neck_radius``) in ``body``'s frame, as described above.

    Wall i sits at angle theta_i = 2 pi i / n, centre at apothem r + t/2, half width
    (r + t) tan(pi / n) so that neighbouring walls overlap at the outer corners (no gaps).
    """
    import mujoco

    box, cyl = mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_CYLINDER
    r, t, h, n = c.radius, c.wall, c.height, c.sides
    outer = r + t
    fb = c.bottom
    _geom(
        body,
        f"{c.name}_bottom",
        cyl,
        (outer / math.cos(math.pi / n), fb / 2),
        (0, 0, fb / 2),
        rgba=rgba,
    )
    half_w = outer * math.tan(math.pi / n)
    for i in range(n):
        th = 2 * math.pi * i / n
        ap = r + t / 2
        _geom(
            body,
            f"{c.name}_wall{i}",
            box,
            (t / 2, half_w, h / 2),
            (ap * math.cos(th), ap * math.sin(th), h / 2),
            _zquat(th),
            rgba,
        )
    if c.neck_radius > 0:
        # shoulder: 2n radial plates from the neck radius out to the wall, then the neck walls
        m = 2 * n
        rn = c.neck_radius
        for i in range(m):
            th = 2 * math.pi * i / m
            length = outer - rn
            _geom(
                body,
                f"{c.name}_shoulder{i}",
                box,
                (length / 2, outer * math.tan(math.pi / m), t / 2),
                ((rn + length / 2) * math.cos(th), (rn + length / 2) * math.sin(th), h - t / 2),
                _zquat(th),
                rgba,
            )
        for i in range(m):
            th = 2 * math.pi * i / m
            ap = rn + t / 2
            _geom(
                body,
                f"{c.name}_neck{i}",
                box,
                (t / 2, (rn + t) * math.tan(math.pi / m), c.neck_height / 2),
                (ap * math.cos(th), ap * math.sin(th), h + c.neck_height / 2),
                _zquat(th),
                rgba,
            )


def add_box(body, c: Container, rgba=(0.6, 0.6, 0.65, 0.7)) -> None:
    """Cuboid pot: a bottom plate and four walls, outer corners closed."""
    import mujoco

    box = mujoco.mjtGeom.mjGEOM_BOX
    a, b, t, h = c.half_x, c.half_y, c.wall, c.height
    fb = c.bottom
    _geom(body, f"{c.name}_bottom", box, (a + t, b + t, fb / 2), (0, 0, fb / 2), rgba=rgba)
    _geom(body, f"{c.name}_wall_px", box, (t / 2, b + t, h / 2), (a + t / 2, 0, h / 2), rgba=rgba)
    _geom(body, f"{c.name}_wall_nx", box, (t / 2, b + t, h / 2), (-a - t / 2, 0, h / 2), rgba=rgba)
    _geom(body, f"{c.name}_wall_py", box, (a + t, t / 2, h / 2), (0, b + t / 2, h / 2), rgba=rgba)
    _geom(body, f"{c.name}_wall_ny", box, (a + t, t / 2, h / 2), (0, -b - t / 2, h / 2), rgba=rgba)


def add_container(body, c: Container) -> None:
    """Dispatch on ``c.kind``."""
    (add_cup if c.kind == "cup" else add_box)(body, c)
