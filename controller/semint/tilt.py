"""Tilt of the source: the angle between its height axis and the common frame's up axis.

isTilted(src) at ``tilted_deg`` or more (the authors' tilt reference, 45 deg); upright(src) at
``upright_deg`` or less (10 deg); overTilted(src) at ``over_tilted_deg`` or more (100 deg, ours:
the opening turned down, where a pot dumps what is left); pastVertical(src) at
``past_vertical_deg`` or more (90 deg, ours: a cuboid's pouring corner then runs downhill to the
opening). All carry the angle in degrees.
"""

from __future__ import annotations

import math

from controller.semint.context import Context
from controller.semint.facts import Fact


def tilt_deg(ctx: Context) -> float:
    """Angle (deg) between the source's up axis and +z."""
    a = ctx.cache.get("tilt_deg")
    if a is None:
        cos = min(1.0, max(-1.0, float(ctx.scene.source.R[2, 2])))
        a = ctx.cache["tilt_deg"] = math.degrees(math.acos(cos))
    return a  # type: ignore[return-value]


def _at_least(ctx: Context, predicate: str, degrees: float) -> list[Fact]:
    """``predicate(src)`` holding at a tilt of ``degrees`` or more; value: tilt angle (deg)."""
    a = tilt_deg(ctx)
    return [Fact(predicate, (ctx.src,), a >= degrees, a)]


def tilted(ctx: Context) -> list[Fact]:
    """isTilted(src); value: tilt angle (deg)."""
    return _at_least(ctx, "isTilted", ctx.config.tilted_deg)


def upright(ctx: Context) -> list[Fact]:
    """upright(src); value: tilt angle (deg)."""
    a = tilt_deg(ctx)
    return [Fact("upright", (ctx.src,), a <= ctx.config.upright_deg, a)]


def past_vertical(ctx: Context) -> list[Fact]:
    """pastVertical(src); value: tilt angle (deg)."""
    return _at_least(ctx, "pastVertical", ctx.config.past_vertical_deg)


def over_tilted(ctx: Context) -> list[Fact]:
    """overTilted(src); value: tilt angle (deg)."""
    return _at_least(ctx, "overTilted", ctx.config.over_tilted_deg)
