"""Outflow from the source, its rate, spilling, and the substance rising in the destination.

All per reasoning cycle: *outflow* is how many points left the source since the previous cycle,
the *rate* its mean over ``flow_window`` cycles (the authors' 3).

- poursTo(src,dest): outflow > 0 (and, by default, the source tilted beyond upright);
- slowFlowFrom / fastFlowFrom(src,dest): pouring and rate below / above 10 per cycle;
- isSpilling(substance): more than 20 % of all points newly spilled in this cycle (a burst), or,
  if configured (``spilling_cycles``), new spills in that many of the last 10 cycles (a trickle);
- movesUpIn(substance,dest): more points in the destination than in the previous cycle;
- flowedRecently(src,dest): points left the source in one of the last ``flowed_recently_cycles``
  cycles, this one included (tells the gaps between the pulses of a trickle from a flow that
  has stopped; asked by no shipped theory, see drain_precise.dfl's tried-and-dropped dp_k).
"""

from __future__ import annotations

from controller.semint.context import Context
from controller.semint.facts import Fact
from controller.semint.tilt import tilt_deg


def _pouring(ctx: Context) -> bool:
    """Points leave the source now (and it is not upright, if so configured)."""
    if ctx.outflow <= 0:
        return False
    return not ctx.config.pours_requires_tilt or tilt_deg(ctx) > ctx.config.upright_deg


def pours_to(ctx: Context) -> list[Fact]:
    """poursTo(src,dest); value: outflow this cycle (points)."""
    return [Fact("poursTo", (ctx.src, ctx.dest), _pouring(ctx), ctx.outflow)]


def flow_speed(ctx: Context) -> list[Fact]:
    """slowFlowFrom / fastFlowFrom(src,dest); value: flow rate (points per cycle)."""
    pouring, rate, cfg = _pouring(ctx), ctx.flow_rate, ctx.config
    args = (ctx.src, ctx.dest)
    return [
        Fact("slowFlowFrom", args, pouring and rate < cfg.slow_flow_below, rate, negatable=False),
        Fact("fastFlowFrom", args, pouring and rate > cfg.fast_flow_above, rate, negatable=False),
    ]


def spilling(ctx: Context) -> list[Fact]:
    """isSpilling(substance): a burst or a trickle of spill; value: points newly spilled now."""
    cfg = ctx.config
    prev = ctx.previous
    new = max(0, ctx.counts.spilled - prev.spilled) if prev else 0
    total = ctx.scene.total or ctx.counts.total
    burst = total > 0 and new > cfg.spilling_fraction * total
    trickle = cfg.spilling_cycles > 0 and _growing(ctx) >= cfg.spilling_cycles
    return [Fact("isSpilling", (ctx.scene.substance,), burst or trickle, new)]


def _growing(ctx: Context) -> int:
    """In how many of the last ``spilling_window`` cycles the spilled count grew (a trickle)."""
    cfg = ctx.config
    history = [c.spilled for c in list(ctx.memory.counts)[-(cfg.spilling_window - 1) :]]
    series = [*history, ctx.counts.spilled]
    return sum(1 for a, b in zip(series, series[1:], strict=False) if b > a)


def moves_up(ctx: Context) -> list[Fact]:
    """movesUpIn(substance,dest); value: increase of the count in the destination."""
    prev = ctx.previous
    delta = ctx.counts.in_destination - prev.in_destination if prev else 0
    return [Fact("movesUpIn", (ctx.scene.substance, ctx.dest), delta > 0, delta)]


def flowed_recently(ctx: Context) -> list[Fact]:
    """flowedRecently(src,dest); value: cycles since points last left it (the window if longer).

    A trickle near the goal comes in pulses with a cycle or two of nothing between them; this is
    the memory that tells such a gap from a flow that has stopped at this angle.
    """
    window = max(1, ctx.config.flowed_recently_cycles)
    series = ctx.recent_outflow(window)
    since = next((i for i, n in enumerate(reversed(series)) if n > 0), window)
    return [Fact("flowedRecently", (ctx.src, ctx.dest), since < window, since)]
