"""Thresholds of the semantic interpretation, with the authors' values where they published one.

Sources: the paper (6.3: fewer than 6 particles left) and the authors' SEMINT code (see
``docs/paper-parameters.md``). Values marked "ours" had no published counterpart.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Any


@dataclass(frozen=True)
class SemintConfig:
    """Every threshold a fact family uses; one instance per task (overridable from its TOML)."""

    #: near(src, dest): horizontal centre distance at most this (m), authors' 0.30.
    near_m: float = 0.30
    #: farAbove(src, dest): source bottom this far above the destination rim (m), ours.
    far_above_m: float = 0.10
    #: leftOf/rightOf/behind/inFrontOf: offsets below this count as aligned (m), authors' 5 mm.
    placement_tolerance_m: float = 0.005
    #: hasOpeningWithin: destination opening shrunk to this fraction, authors' 0.65.
    dest_opening_fraction: float = 0.65
    #: Source rim points taken at this fraction of its width, authors' 0.85.
    source_rim_fraction: float = 0.85
    #: isTilted(src): tilt of the up axis at least this (deg), authors' tilt reference 45.
    tilted_deg: float = 45.0
    #: upright(src): tilt at most this (deg), authors' 10.
    upright_deg: float = 10.0
    #: overTilted(src): tilt at least this (deg): the opening faces down, the rest falls out, ours.
    over_tilted_deg: float = 100.0
    #: pastVertical(src): tilt at least this (deg): the pouring corner's valley runs downhill to
    #: the opening, so what lies in it rolls out in line, ours.
    past_vertical_deg: float = 90.0
    #: poursTo needs the source tilted beyond upright (outflow while upright is sloshing), ours.
    pours_requires_tilt: bool = True
    #: Flow rate = mean outflow over this many reasoning cycles, authors' 3.
    flow_window: int = 3
    #: flowedRecently: points left the source in one of this many last cycles (1 s at 10 Hz), ours;
    #: at most 33 (SEMINT remembers the outflow of the last 32 cycles).
    flowed_recently_cycles: int = 10
    #: slowFlowFrom: rate below this (particles per cycle), authors' 10.
    slow_flow_below: float = 10.0
    #: fastFlowFrom: rate above this (particles per cycle), authors' 10.
    fast_flow_above: float = 10.0
    #: isSpilling, a burst: newly spilled particles in one cycle above this fraction of all
    #: (the authors' isSpilled, 0.2) ...
    spilling_fraction: float = 0.20
    #: ... or, when ``spilling_cycles`` > 0, a trickle: the spilled count grew in at least that
    #: many of the last ``spilling_window`` cycles (the authors' code names this isSpilling, with
    #: 5 of 10). Off by default: with pour.dfl it tilts back from every first-drop spill and
    #: spills more on the way up again.
    spilling_window: int = 10
    spilling_cycles: int = 0
    #: almostGoalReached(dest): this fraction of the goal in the destination, authors' 0.8.
    almost_goal_fraction: float = 0.80
    #: fewLeft(src): fewer than this many particles left in the source, paper 6.3: 6.
    few_left_below: int = 6
    #: littleLeft(src): fewer than this many left in the source, too few to heap up in the
    #: pouring corner and come out as a burst (draining: the first flow of 100 is at 73-81
    #: degrees, a burst of 20-60), ours.
    little_left_below: int = 30
    #: nearGoal(dest): at most max(near_goal_min, near_goal_fraction * goal) still missing, ours.
    near_goal_min: float = 3.0
    near_goal_fraction: float = 0.10
    #: Particles leaving the source (flowWillReachGoal): inside it, within this distance of its
    #: opening plane (m, 1.5 particle diameters) ...
    leaving_lip_m: float = 0.015
    #: ... and moving out along its height axis by more than this since the last cycle (m, 3 cm/s
    #: at 10 Hz), ours.
    leaving_step_m: float = 0.003
    #: extended(gripper, board): moved this far along the board from its start (m), ours.
    extended_m: float = 0.01
    #: closeToOpening(ball, src): measured from the lowest rim point (``"corner"``) or from the
    #: rim edges meeting there (``"rim"``, the authors' measure: their SEMINT took the ball's
    #: distance to the pouring edge of the pot's rim, 0.05 m in their scene).
    close_to_opening_from: str = "corner"
    #: ... "corner": ball centre this close to the lowest rim point (m), ours.
    close_to_opening_m: float = 0.06
    #: ... "rim": ball centre this close to the rim's edges at the pouring corner (m), ours: a
    #: ball radius and a particle diameter, i.e. one layer of particles under the ball short of
    #: resting on the lip.
    close_to_rim_m: float = 0.025
    #: ... and once it holds, until the ball is farther than this from the rim again (m), ours:
    #: more than a particle layer above the floor (the ball lies 5.5-5.7 cm from the rim on the
    #: floor of the 7 cm pot, 4.5-4.7 cm on one layer of particles), or the source upright.
    close_to_rim_release_m: float = 0.045
    #: approachesOpening(ball, src): the ball's distance to the pouring corner shrank by more
    #: than this since the last cycle (m, 2 cm/s at 10 Hz) ...
    approach_step_m: float = 0.002
    #: ... while within this distance of it (m); once it holds it keeps holding while the ball
    #: still comes closer by more than this a cycle (m, 5 mm/s; hysteresis), ours. It lets go
    #: once the ball stops, not only once it rolls back: a ball at rest on the pile 4 cm from the
    #: corner would "approach" for ever and the pot rock at 45 degrees.
    approach_within_m: float = 0.12
    approach_release_m: float = 0.0005
    #: atRimLevel(ball, src): the ball's centre less than this below the opening's plane (m).
    #: Chosen in a pot 5 cm deep inside (ball radius 1.5 cm), where the ball lies 3.5 cm deep
    #: upright and 1.6-1.8 cm deep on the pile in the pouring corner at 40-60 degrees, and a ball
    #: on its way out rises through 1.3 cm about two seconds before it leaves. In the 7 cm pot it
    #: lies 5.5 cm deep. Ours.
    at_rim_m: float = 0.013
    #: ... and once it holds, until the ball is deeper than this again (m), ours.
    at_rim_release_m: float = 0.016
    #: ballLeads(ball, src): at most this many particles in the source nearer the pouring corner
    #: than the ball, ours.
    ball_leads_ahead: int = 0
    #: ... judged from this tilt on (deg), ours: below it nothing leaves a nearly empty pot
    #: (the corner's valley still rises towards the rim), and in the floor's corner the bigger
    #: ball's centre is always nearest the rim (judged from 45 degrees, with 2 left the ball
    #: "leads" on every retry and every tilt-back is the same).
    ball_leads_deg: float = 75.0
    #: aligned(corner, dest): pouring corner within this angle of the destination (deg), ours.
    aligned_deg: float = 3.0
    #: contact(gripper, board): tool point this close to the board's surface (m), ours.
    contact_m: float = 0.02
    #: movesTowards(cubes, bowl): mean distance shrank by more than this per cycle (m), ours.
    moves_towards_m: float = 0.001

    def __post_init__(self) -> None:
        if self.close_to_opening_from not in ("corner", "rim"):
            got = self.close_to_opening_from
            raise ValueError(f"close_to_opening_from must be 'corner' or 'rim', not {got!r}")

    def with_overrides(self, values: dict[str, Any]) -> SemintConfig:
        """A copy with some thresholds replaced; unknown names are an error."""
        known = {f.name for f in fields(self)}
        unknown = set(values) - known
        if unknown:
            raise ValueError(f"unknown SEMINT thresholds: {sorted(unknown)}")
        return replace(self, **values)
