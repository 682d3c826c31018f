"""Relative placement of source and destination in the common frame (x forward, y left, z up).

Argument order follows the authors' theory: ``near(src,dest)``, ``above(src,dest)``,
``farAbove(src,dest)``, and the destination first in ``leftOf(dest,src)`` ("the destination is
left of the source"), ``rightOf``, ``behind``, ``inFrontOf``. Directions are measured from the
source's opening point nearest to the destination (the pouring lip) to the destination's centre.
"""

from __future__ import annotations

from controller.semint.context import Context
from controller.semint.facts import Fact
from controller.semint.opening import pouring_point
from controller.semint.scene import horizontal_distance


def near(ctx: Context) -> list[Fact]:
    """near(src,dest): centres at most ``near_m`` apart horizontally; value: distance (m)."""
    d = horizontal_distance(ctx.scene.source.pos, ctx.scene.destination.pos)
    return [Fact("near", (ctx.src, ctx.dest), d <= ctx.config.near_m, d)]


def above(ctx: Context) -> list[Fact]:
    """above / farAbove(src,dest): clearance of the source bottom over the destination rim (m)."""
    clearance = ctx.scene.source.bottom_centre_z() - ctx.scene.destination.top_z()
    args = (ctx.src, ctx.dest)
    return [
        Fact("above", args, clearance > 0.0, clearance),
        Fact("farAbove", args, clearance > ctx.config.far_above_m, clearance),
    ]


def clears_rim(ctx: Context) -> list[Fact]:
    """clearsRim(src,dest): the source's lowest point over the destination's rim; value: that
    clearance (m). ``above`` measures from the bottom's centre (the authors'): a pot tilted to
    90 degrees then has its pouring corner 12 cm lower, inside the destination."""
    clearance = float(ctx.scene.source.bottom_z() - ctx.scene.destination.top_z())
    return [Fact("clearsRim", (ctx.src, ctx.dest), clearance > 0.0, clearance)]


def direction(ctx: Context) -> list[Fact]:
    """leftOf / rightOf / inFrontOf / behind(dest,src): offset per axis beyond the tolerance (m)."""
    (px, py, _), (cx, cy, _) = pouring_point(ctx).tolist(), ctx.scene.destination.pos.tolist()
    dx, dy = cx - px, cy - py  # the offset, in Python floats (the same differences)
    tol = ctx.config.placement_tolerance_m
    args = (ctx.dest, ctx.src)
    return [
        Fact("inFrontOf", args, dx > tol, dx, negatable=False),
        Fact("behind", args, dx < -tol, -dx, negatable=False),
        Fact("leftOf", args, dy > tol, dy, negatable=False),
        Fact("rightOf", args, dy < -tol, -dy, negatable=False),
    ]
