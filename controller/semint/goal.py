"""The goal: goalReached / almostGoalReached(dest), fewLeft(src), and the flow-aware goal facts.

goalReached at the goal count in the destination, almostGoalReached from 80 % of it (the
authors' value), fewLeft when fewer than 6 points remain in the source (paper 6.3, draining),
littleLeft when fewer than 30 do (too few for a burst).
For the precision theories (``docs/theories.md``), counting what is on its way:

- inFlight(substance): at least one point left the source and is neither in the destination
  nor spilled;
- projectedGoalReached(dest): in destination + in flight >= goal;
- nearGoal(dest): 0 < goal - (in destination + in flight) <= max(3, 10 % of the goal);
- goalTakesAll(dest): the goal wants at least all that is still in the source, so no flow can
  overshoot it (draining to the last particle).
"""

from __future__ import annotations

from controller.semint.context import Context
from controller.semint.facts import Fact


def goal_reached(ctx: Context) -> list[Fact]:
    """goalReached(dest); value: count in the destination."""
    n, goal = ctx.counts.in_destination, ctx.scene.goal
    return [Fact("goalReached", (ctx.dest,), goal > 0 and n >= goal, n)]


def almost_goal_reached(ctx: Context) -> list[Fact]:
    """almostGoalReached(dest); value: count in the destination."""
    n, goal = ctx.counts.in_destination, ctx.scene.goal
    holds = goal > 0 and n >= ctx.config.almost_goal_fraction * goal
    return [Fact("almostGoalReached", (ctx.dest,), holds, n)]


def _left_below(ctx: Context, predicate: str, below: int) -> list[Fact]:
    """``predicate(src)``: fewer than ``below`` points in the source; value: the count."""
    n = ctx.counts.in_source
    return [Fact(predicate, (ctx.src,), n < below, n)]


def few_left(ctx: Context) -> list[Fact]:
    """fewLeft(src); value: count in the source."""
    return _left_below(ctx, "fewLeft", ctx.config.few_left_below)


def little_left(ctx: Context) -> list[Fact]:
    """littleLeft(src); value: count in the source."""
    return _left_below(ctx, "littleLeft", ctx.config.little_left_below)


def in_flight(ctx: Context) -> list[Fact]:
    """inFlight(substance); value: points in flight."""
    n = ctx.counts.in_flight
    return [Fact("inFlight", (ctx.scene.substance,), n >= 1, n)]


def projected_goal(ctx: Context) -> list[Fact]:
    """projectedGoalReached(dest); value: in destination + in flight."""
    c, goal = ctx.counts, ctx.scene.goal
    projected = c.in_destination + c.in_flight
    return [Fact("projectedGoalReached", (ctx.dest,), goal > 0 and projected >= goal, projected)]


def near_goal(ctx: Context) -> list[Fact]:
    """nearGoal(dest); value: points still missing once those in flight are counted."""
    c, goal = ctx.counts, ctx.scene.goal
    remaining = goal - (c.in_destination + c.in_flight)
    band = max(ctx.config.near_goal_min, ctx.config.near_goal_fraction * goal)
    return [Fact("nearGoal", (ctx.dest,), goal > 0 and 0 < remaining <= band, remaining)]


def goal_takes_all(ctx: Context) -> list[Fact]:
    """goalTakesAll(dest); value: goal - (in destination + in flight) - in source."""
    c, goal = ctx.counts, ctx.scene.goal
    spare = goal - (c.in_destination + c.in_flight) - c.in_source
    return [Fact("goalTakesAll", (ctx.dest,), goal > 0 and spare >= 0, spare)]


def leaving(ctx: Context) -> int:
    """Points about to leave the source: inside it, near its opening, moving out of it.

    Those at the lip when the stop is decided still come out during the tilt-back (the source
    turns back at gamma, with the controller's acceleration ramp), so they are as good as in
    flight. Near the opening: within ``leaving_lip_m`` of its plane; moving out: their position
    along the source's height axis grew by more than ``leaving_step_m`` since the last cycle (in
    the source's own frame, so that the source's own motion does not count). 0 on the first
    cycle, when the point set changed, and while nothing flows (neither outflow this cycle nor
    points in flight): particles shifting at the lip between pulses mostly settle back (closed
    loop, goal 40: counted then, they stopped the pour at 38 over and over).
    """
    cached = ctx.cache.get("leaving")
    if cached is not None:
        return cached  # type: ignore[return-value]
    n = 0
    prev = ctx.memory.source_local
    pts = ctx.scene.points
    flowing = ctx.outflow > 0 or ctx.counts.in_flight > 0
    if flowing and prev is not None and len(pts) and prev.shape == pts.shape:
        src = ctx.scene.source
        local = ctx.source_local
        cfg = ctx.config
        inside = ctx.inside_source
        at_lip = local[:, 2] >= src.half[2] - cfg.leaving_lip_m
        moving_out = local[:, 2] - prev[:, 2] > cfg.leaving_step_m
        n = int((inside & at_lip & moving_out).sum())
    ctx.cache["leaving"] = n
    return n


def flow_will_reach_goal(ctx: Context) -> list[Fact]:
    """flowWillReachGoal(dest): in destination + in flight + leaving >= goal; value: that sum.

    The stop of projectedGoalReached counts what is in the air; this one also counts the points
    sliding over the lip, which the tilt-back cannot hold back any more (on average one of them
    per stop comes out after projectedGoalReached, a pulse late).
    """
    c, goal = ctx.counts, ctx.scene.goal
    predicted = c.in_destination + c.in_flight + leaving(ctx)
    return [Fact("flowWillReachGoal", (ctx.dest,), goal > 0 and predicted >= goal, predicted)]
