"""The retained ball (draining): near the pouring edge, rolling towards it, up at the rim, ahead.

The pouring edge is the lowest point of the source's rim (its lowest corner when it has edges).
closeToOpening measures the ball's distance to it, approachesOpening its motion towards it, and
atRimLevel how far below the opening's plane the ball sits, which is what decides whether it can
roll out: a ball resting in the corner on the floor is deep below the rim at any tilt under 90
degrees, one lifted by the particles piled under it is not. ballLeads says whether the ball
has become the first thing in line for the corner, with the rest behind it.
"""

from __future__ import annotations

import numpy as np

from controller.semint.context import Context
from controller.semint.facts import Fact
from controller.semint.opening import lowest_rim_point
from controller.semint.tilt import tilt_deg


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Distance from the point p to the segment a-b."""
    ab = b - a
    t = float(np.clip((p - a) @ ab / (ab @ ab), 0.0, 1.0)) if ab @ ab > 0 else 0.0
    return float(np.linalg.norm(p - (a + t * ab)))


def rim_distance(ctx: Context, point: np.ndarray) -> float:
    """Distance from a point to the rim where the source pours: the two rim edges meeting at its
    lowest corner (a source with edges), else its lowest rim point.

    The authors' SEMINT measured the retained ball's distance to the pouring edge, one edge of
    the rim in the pot's frame; which of the two edges at the pouring corner is the pouring one
    depends on how the pot is tilted and turned, so both count, whichever is nearer.
    """
    s = ctx.scene
    corner = lowest_rim_point(ctx)
    if not s.has_edges:
        return float(np.linalg.norm(np.asarray(point) - corner))
    p, c = s.source.to_local(np.array([point, corner]))
    hz = s.source.half[2]
    along_x = np.array([-c[0], c[1], hz])  # the rim edge from the corner along the source's x
    along_y = np.array([c[0], -c[1], hz])  # ... and along its y
    return min(_segment_distance(p, c, along_x), _segment_distance(p, c, along_y))


def close_to_opening(ctx: Context) -> list[Fact]:
    """closeToOpening(ball,src); value: the measured distance (m); none without a ball.

    ``close_to_opening_from = "corner"``: the ball's centre within ``close_to_opening_m`` of the
    lowest rim point (the pouring corner); ``"rim"``: within ``close_to_rim_m`` of the rim
    edges at that corner (:func:`rim_distance`, the authors' measure), which a ball lying deep
    in the pot, on the floor or on the pile, is never close to, at any tilt. Measured from the
    rim it has hysteresis: once it holds it keeps holding until the ball is farther than
    ``close_to_rim_release_m`` from the rim again (it has moved away from the rim: rolled off
    the pile it rode up on, down to the floor) or the source is upright (``upright_deg``), so
    that a tilt-back for it ends there at the latest.
    """
    s, cfg = ctx.scene, ctx.config
    if s.ball is None or s.ball_pos is None:
        return []
    ball = np.asarray(s.ball_pos, dtype=float)
    if cfg.close_to_opening_from == "rim":
        d = rim_distance(ctx, ball)
        held = ctx.memory.ball_close and d < cfg.close_to_rim_release_m
        holds = d <= cfg.close_to_rim_m or (held and tilt_deg(ctx) > cfg.upright_deg)
        ctx.memory.ball_close = holds
        return [Fact("closeToOpening", (s.ball, ctx.src), holds, d)]
    d = float(np.linalg.norm(ball - lowest_rim_point(ctx)))
    return [Fact("closeToOpening", (s.ball, ctx.src), d <= cfg.close_to_opening_m, d)]


def approaches_opening(ctx: Context) -> list[Fact]:
    """approachesOpening(ball,src): the ball rolls towards the pouring corner; value: distance (m).

    Holds when, within ``approach_within_m`` of the corner, the ball's distance to it shrank by
    more than ``approach_step_m`` since the previous reasoning cycle; once it holds, it keeps
    holding while the ball still comes closer by more than ``approach_release_m`` a cycle
    (hysteresis: a ball that merely slows down while the pot tilts back is still on its way out,
    and closeToOpening can let go after two cycles of tilting back, the ball still rolling out),
    so it ends once the ball stops, rolls back or leaves that zone. Compared with the last
    measurement only when that was at most 0.25 s ago; none without a ball.
    """
    s, mem, cfg = ctx.scene, ctx.memory, ctx.config
    if s.ball is None or s.ball_pos is None:
        return []
    d = float(np.linalg.norm(np.asarray(s.ball_pos) - lowest_rim_point(ctx)))
    recent = mem.ball_time is not None and 0.0 < s.t - mem.ball_time <= 0.25
    holds = False
    if recent and mem.ball_distance is not None and d <= cfg.approach_within_m:
        shrink = mem.ball_distance - d
        holds = shrink > cfg.approach_step_m or (
            mem.ball_approaching and shrink > cfg.approach_release_m
        )
    mem.ball_distance, mem.ball_time, mem.ball_approaching = d, s.t, holds
    return [Fact("approachesOpening", (s.ball, ctx.src), holds, d)]


def at_rim_level(ctx: Context) -> list[Fact]:
    """atRimLevel(ball,src): the ball's centre less than ``at_rim_m`` below the opening's plane.

    Depth ``h = (c - b) . u`` with ``c`` the opening's centre, ``b`` the ball's centre and ``u``
    the source's height axis; the ball can leave over the rim only once ``h`` is under about its
    radius, whatever the tilt (gravity presses it to the floor until 90 degrees), so the depth
    tells a ball resting in the corner from one being lifted out by the flow. Once it holds it
    keeps holding until the ball is back deeper than ``at_rim_release_m`` (hysteresis: tilting
    back flattens the pile under the ball only over a few cycles), or until it has come to rest
    with the source upright: a ball settled on a thick pile short of that depth (3.1-4.0 cm in
    the 7 cm pot) would otherwise hold the tilt-back for ever where nothing can tilt back any
    further, and the run end with nothing drained. Value: ``h`` (m); none without a ball.
    """
    s = ctx.scene
    if s.ball is None or s.ball_pos is None:
        return []
    h = float((s.source.opening_centre() - np.asarray(s.ball_pos)) @ s.source.up)
    cfg, mem = ctx.config, ctx.memory
    held = mem.ball_at_rim and h < cfg.at_rim_release_m
    if held and tilt_deg(ctx) <= cfg.upright_deg and mem.ball_depth is not None:
        held = h - mem.ball_depth > cfg.approach_release_m  # still sinking: keep holding
    holds = h < cfg.at_rim_m or held
    mem.ball_at_rim, mem.ball_depth = holds, h
    return [Fact("atRimLevel", (s.ball, ctx.src), holds, h)]


def ball_leads(ctx: Context) -> list[Fact]:
    """ballLeads(ball,src): the ball is the nearest thing to the pouring corner, the rest behind.

    Tilted far (``ball_leads_deg``), the particles left and the ball lie in one line in the
    valley of the pouring corner's two walls, where a 0.5 cm particle cannot pass a 1.5 cm ball:
    once at most ``ball_leads_ahead`` particles in the source are nearer the corner than the
    ball, the rest can only leave after it. Once it holds it keeps holding until the source is
    upright again (``upright_deg``), where the line breaks up on the floor. Value: the particles
    behind the ball; none without a ball.
    """
    s, cfg, mem = ctx.scene, ctx.config, ctx.memory
    if s.ball is None or s.ball_pos is None:
        return []
    corner = lowest_rim_point(ctx)
    pts = s.points[ctx.inside_source] if len(s.points) else s.points
    ball = float(np.linalg.norm(np.asarray(s.ball_pos) - corner))
    dist = np.linalg.norm(pts - corner, axis=1)
    ahead = int(np.count_nonzero(dist < ball))
    behind = len(pts) - ahead
    tilt = tilt_deg(ctx)
    now = behind > 0 and ahead <= cfg.ball_leads_ahead and tilt >= cfg.ball_leads_deg
    holds = now or (mem.ball_leads and tilt > cfg.upright_deg)
    mem.ball_leads = holds
    return [Fact("ballLeads", (s.ball, ctx.src), holds, behind)]
