"""The openings: source opening within the destination's, and the pouring corner's alignment.

The source's rim points (edge midpoints, or corners for a cuboid with ``hasEdges``) are taken at
``source_rim_fraction`` of its width; the one nearest the destination's centre is the pouring
point. It is *within* the destination when it lies, in the destination's x-y, inside the opening
shrunk to ``dest_opening_fraction`` (the authors' 0.85 and 0.65).
"""

from __future__ import annotations

import math

import numpy as np

from controller.semint.context import Context
from controller.semint.facts import Fact
from controller.semint.scene import horizontal_distance


def pouring_point(ctx: Context) -> np.ndarray:
    """The source rim point nearest the destination's centre (in C)."""
    p = ctx.cache.get("pouring_point")
    if p is None:
        s = ctx.scene
        rim = s.source.rim(ctx.config.source_rim_fraction, corners=s.has_edges)
        p = ctx.cache["pouring_point"] = rim[nearest(rim, s.destination.pos)]
    return p  # type: ignore[return-value]


def nearest(points: np.ndarray, target: np.ndarray) -> int:
    """Index of the point (k, 3) nearest ``target`` (3,): ``np.argmin`` of the squared distances.

    In Python floats, for a handful of points: the squares summed x, y, z as numpy's
    ``((points - target) ** 2).sum(axis=1)`` sums them (the same bits), the first of equal
    distances chosen, and a NaN chosen first, as ``argmin`` does.
    """
    tx, ty, tz = target.tolist()
    best, best_d2 = 0, math.inf
    for i, (x, y, z) in enumerate(points.tolist()):
        dx, dy, dz = x - tx, y - ty, z - tz
        d2 = dx * dx + dy * dy + dz * dz
        if d2 != d2:  # NaN
            return i
        if d2 < best_d2:
            best, best_d2 = i, d2
    return best


def lowest_rim_point(ctx: Context) -> np.ndarray:
    """The lowest point of the source's rim (its corner when it has edges): where it pours.

    Computed once a cycle: the retained ball's families and ``aligned`` all measure from it.
    """
    p = ctx.cache.get("lowest_rim_point")
    if p is None:
        s = ctx.scene
        rim = s.source.rim(1.0, corners=s.has_edges)
        p = ctx.cache["lowest_rim_point"] = rim[int(np.argmin(rim[:, 2]))]
    return p  # type: ignore[return-value]


def opening_within(ctx: Context) -> list[Fact]:
    """hasOpeningWithin(src,dest); value: horizontal distance of the pouring point to the centre."""
    p = pouring_point(ctx)
    dst = ctx.scene.destination
    # the comparisons in Python floats (the same products and tests as on the arrays)
    (x, y, _), (hx, hy, _) = dst.to_local(p[None])[0].tolist(), dst.half.tolist()
    f = ctx.config.dest_opening_fraction
    inside = abs(x) < hx * f and abs(y) < hy * f
    d = horizontal_distance(p, dst.pos)
    return [Fact("hasOpeningWithin", (ctx.src, ctx.dest), inside, d)]


def corner_angle(ctx: Context) -> float:
    """Signed angle (deg, about +z) from the pouring corner's direction to the destination's.

    Both directions are horizontal and start at the centre of the source's bottom; a positive
    angle means turning the source counter-clockwise (about +z) brings the corner to the
    destination. Upright, the bottom's centre is under the opening's and the angle is the same
    from either. Tilted by t, the corner's offset along the tilt seen from the opening's centre
    is its offset in the rim's plane times cos(t): the angle grows as 1/cos(t) towards 90
    degrees and turns round past it (a pot pouring its last particles at 91-115 degrees read
    140-180 degrees off, and ``rotateTowards`` spun it, tilted, until the ball fell out). From
    the bottom the pot's depth times sin(t) adds to that offset, so the angle stays defined
    until the corner comes over the bottom (past 120 degrees for the default pot).
    """
    o = ctx.scene.source.bottom_centre()
    a = (lowest_rim_point(ctx) - o)[:2]
    b = (ctx.scene.destination.pos - o)[:2]
    if np.linalg.norm(a) < 1e-9 or np.linalg.norm(b) < 1e-9:
        return 0.0
    return float(np.degrees(np.arctan2(a[0] * b[1] - a[1] * b[0], a @ b)))


def aligned(ctx: Context, corner: str = "corner") -> list[Fact]:
    """aligned(corner,dest): the pouring corner points at the destination; value: angle (deg)."""
    angle = corner_angle(ctx)
    return [Fact("aligned", (corner, ctx.dest), abs(angle) <= ctx.config.aligned_deg, angle)]
