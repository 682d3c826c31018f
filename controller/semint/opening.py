"""The openings: source opening within the destination's, and the pouring corner's alignment.

The source's rim points (edge midpoints, or corners for a cuboid with ``hasEdges``) are taken at
``source_rim_fraction`` of its width; the one nearest the destination's centre is the pouring
point. It is *within* the destination when it lies, in the destination's x-y, inside the opening
shrunk to ``dest_opening_fraction`` (the authors' 0.85 and 0.65).
"""

from __future__ import annotations

import numpy as np

from controller.semint.context import Context
from controller.semint.facts import Fact


def pouring_point(ctx: Context) -> np.ndarray:
    """The source rim point nearest the destination's centre (in C)."""
    p = ctx.cache.get("pouring_point")
    if p is None:
        s = ctx.scene
        rim = s.source.rim(ctx.config.source_rim_fraction, corners=s.has_edges)
        d2 = ((rim - s.destination.pos) ** 2).sum(axis=1)
        p = ctx.cache["pouring_point"] = rim[int(np.argmin(d2))]
    return p  # type: ignore[return-value]


def lowest_rim_point(ctx: Context) -> np.ndarray:
    """The lowest point of the source's rim (its corner when it has edges): where it pours."""
    s = ctx.scene
    rim = s.source.rim(1.0, corners=s.has_edges)
    return rim[int(np.argmin(rim[:, 2]))]


def opening_within(ctx: Context) -> list[Fact]:
    """hasOpeningWithin(src,dest); value: horizontal distance of the pouring point to the centre."""
    p = pouring_point(ctx)
    dst = ctx.scene.destination
    local = dst.to_local(p[None])[0]
    inside = bool((np.abs(local[:2]) < dst.half[:2] * ctx.config.dest_opening_fraction).all())
    d = float(np.linalg.norm(p[:2] - dst.pos[:2]))
    return [Fact("hasOpeningWithin", (ctx.src, ctx.dest), inside, d)]


def corner_angle(ctx: Context) -> float:
    """Signed angle (deg, about +z) from the pouring corner's direction to the destination's.

    Both directions are horizontal and start at the source's opening centre; a positive angle
    means turning the source counter-clockwise (about +z) brings the corner to the destination.
    """
    o = ctx.scene.source.opening_centre()
    a = (lowest_rim_point(ctx) - o)[:2]
    b = (ctx.scene.destination.pos - o)[:2]
    if np.linalg.norm(a) < 1e-9 or np.linalg.norm(b) < 1e-9:
        return 0.0
    return float(np.degrees(np.arctan2(a[0] * b[1] - a[1] * b[0], a @ b)))


def aligned(ctx: Context, corner: str = "corner") -> list[Fact]:
    """aligned(corner,dest): the pouring corner points at the destination; value: angle (deg)."""
    angle = corner_angle(ctx)
    return [Fact("aligned", (corner, ctx.dest), abs(angle) <= ctx.config.aligned_deg, angle)]
