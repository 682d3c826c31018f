"""What SEMINT looks at: boxes for the containers, point sets for substances, in the common frame.

The common frame C has z up and x forward, y left from the robot's start pose; every position
here is already expressed in C (see :func:`controller.semint.adapter.scene_from_state`). A
container is its bounding box with the opening on the local +z face.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np


@dataclass(frozen=True)
class Box:
    """An oriented box: centre ``pos``, rotation ``R`` (columns = local axes), ``half`` extents.

    ``room_above`` extends the volume that *holds* things beyond the +z face (a board holds what
    lies on it); geometry (rim, distances) stays the box's own.
    """

    name: str
    pos: np.ndarray
    R: np.ndarray
    half: np.ndarray
    room_above: float = 0.0

    @property
    def up(self) -> np.ndarray:
        """The box's local +z axis (the container's height axis, towards its opening)."""
        return self.R[:, 2]

    def to_local(self, points: np.ndarray) -> np.ndarray:
        """Points (n, 3) in the box's own frame."""
        return (np.asarray(points, dtype=float) - self.pos) @ self.R

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Boolean mask of the points (n, 3) inside the box."""
        if len(points) == 0:
            return np.zeros(0, dtype=bool)
        return self.contains_local(self.to_local(points))

    def contains_local(self, local: np.ndarray) -> np.ndarray:
        """Boolean mask of points inside the box, given already in its frame (:meth:`to_local`).

        For a caller that needs the local points anyway (SEMINT transforms the substance into
        the source's frame once a cycle). The per-axis masks are and-ed column by column: the
        same booleans as ``.all(axis=1)``, at a third of its cost on a few hundred points.
        """
        m = np.abs(local) <= _rows_of(*self.half.tolist(), len(local))
        if not self.room_above:
            return m[:, 0] & m[:, 1] & m[:, 2]
        z = local[:, 2]
        return m[:, 0] & m[:, 1] & (z >= -self.half[2]) & (z <= self.half[2] + self.room_above)

    def rim(self, fraction: float = 1.0, corners: bool = False) -> np.ndarray:
        """Four points of the opening (+z face): edge midpoints, or corners, scaled by fraction."""
        h0, h1, hz = self.half.tolist()
        return _rim_local(h0 * fraction, h1 * fraction, hz, corners) @ self.R.T + self.pos

    def opening_centre(self) -> np.ndarray:
        """Centre of the +z face."""
        return self.pos + self.R[:, 2] * self.half[2]

    def bottom_centre(self) -> np.ndarray:
        """Centre of the -z face."""
        return self.pos - self.R[:, 2] * self.half[2]

    def bottom_centre_z(self) -> float:
        """Height of the -z face's centre: ``bottom_centre()[2]``, without the 3-vector."""
        return float(self.pos[2]) - float(self.R[2, 2]) * float(self.half[2])

    def _height_extent(self) -> float:
        """Half the box's vertical extent: ``np.abs(R[2]) @ half`` in Python floats.

        The same products summed left to right, as numpy's dot of two 3-vectors is with BLAS
        kernels without fused multiply-add (not all: SkylakeX's rounds otherwise; the Python
        sum is the same bits on every machine), at a fifth of the
        cost (``tests/controller/test_semint_fast.py`` checks it).
        """
        (r0, r1, r2), (h0, h1, h2) = self.R[2].tolist(), self.half.tolist()
        return abs(r0) * h0 + abs(r1) * h1 + abs(r2) * h2

    def top_z(self) -> float:
        """Height of the highest corner (for an upright container: its rim)."""
        return float(self.pos[2]) + self._height_extent()

    def bottom_z(self) -> float:
        """Height of the lowest corner (for a tilted container: its lip, not its bottom)."""
        return float(self.pos[2]) - self._height_extent()

    def distance_to(self, point: np.ndarray) -> float:
        """Euclidean distance from a point to the box (0 inside)."""
        local = self.to_local(np.asarray(point, dtype=float)[None])[0]
        # the norm of the 3-vector in Python floats: numpy's is the square root of a dot,
        # summed left to right by most BLAS kernels; this sum is the same on every machine
        (x, y, z), (hx, hy, hz) = local.tolist(), self.half.tolist()
        ex, ey, ez = max(abs(x) - hx, 0.0), max(abs(y) - hy, 0.0), max(abs(z) - hz, 0.0)
        return math.sqrt(ex * ex + ey * ey + ez * ez)


@lru_cache(maxsize=64)
def _rows_of(x: float, y: float, z: float, n: int) -> np.ndarray:
    """``[x, y, z]`` repeated in ``n`` rows (read-only, made once per size and count).

    numpy compares an (n, 3) array with a (3,) one row by row, n inner loops of 3 elements,
    five times slower than with an (n, 3) one; the values compared are the same.
    """
    rows = np.tile([x, y, z], (n, 1))
    rows.setflags(write=False)
    return rows


@lru_cache(maxsize=64)
def _rim_local(hx: float, hy: float, hz: float, corners: bool) -> np.ndarray:
    """The rim points of :meth:`Box.rim` in the box's frame (read-only, made once per size:
    every cycle asks for the same few boxes' rims)."""
    if corners:
        local = np.array([[hx, hy, hz], [hx, -hy, hz], [-hx, hy, hz], [-hx, -hy, hz]])
    else:
        local = np.array([[hx, 0, hz], [-hx, 0, hz], [0, hy, hz], [0, -hy, hz]])
    local.setflags(write=False)
    return local


def horizontal_distance(a: np.ndarray, b: np.ndarray) -> float:
    """``float(np.linalg.norm(a[:2] - b[:2]))`` in Python floats, for two points (3,).

    numpy's norm of a 2-vector is the square root of its dot with itself, summed left to right
    (BLAS ``ddot``, no fused multiply-add, with the kernels seen so far): this is the same sum,
    the same bits on every machine, without the four numpy calls
    (``tests/controller/test_semint_fast.py`` checks it).
    """
    (ax, ay, _), (bx, by, _) = a.tolist(), b.tolist()
    dx, dy = ax - bx, ay - by
    return math.sqrt(dx * dx + dy * dy)


@dataclass
class Scene:
    """One snapshot for SEMINT: roles, containers, substances and the robot's tool points (in C)."""

    source: Box
    destination: Box
    #: Name of the poured substance (``particles`` or ``cubes``) and its positions (n, 3).
    substance: str = "particles"
    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    #: Particles the source held at the start (the 100 % of the spilling threshold).
    total: int = 0
    #: Goal: this many of the substance in the destination.
    goal: float = 0.0
    #: The retained ball (draining), its name and centre, if any.
    ball: str | None = None
    ball_pos: np.ndarray | None = None
    #: The source is a cuboid poured from a corner (``hasEdges``).
    has_edges: bool = False
    #: Tool points of the robot's grippers by name (``gripper`` for the free hand), in C.
    grippers: dict[str, np.ndarray] = field(default_factory=dict)
    #: Sim time (s), for the trace.
    t: float = 0.0
