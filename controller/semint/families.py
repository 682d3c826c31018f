"""The registry of fact families: which function computes which predicates.

A family is computed in a cycle when one of its predicates is in the task's ``always`` list or
was queried by the theory in the previous cycle (a ``Q_`` conclusion); otherwise it is skipped.
"""

from __future__ import annotations

from collections.abc import Callable

from controller.semint import (
    contact,
    containment,
    cubes,
    flow,
    goal,
    opening,
    placement,
    retained,
    tilt,
)
from controller.semint.context import Context
from controller.semint.facts import Fact

Family = Callable[[Context], list[Fact]]

#: family name -> (predicates it produces, function)
FAMILIES: dict[str, tuple[frozenset[str], Family]] = {
    "near": (frozenset({"near"}), placement.near),
    "above": (frozenset({"above", "farAbove"}), placement.above),
    "clearsRim": (frozenset({"clearsRim"}), placement.clears_rim),
    "direction": (
        frozenset({"leftOf", "rightOf", "behind", "inFrontOf"}),
        placement.direction,
    ),
    "opening": (frozenset({"hasOpeningWithin"}), opening.opening_within),
    "aligned": (frozenset({"aligned"}), opening.aligned),
    "tilted": (frozenset({"isTilted"}), tilt.tilted),
    "upright": (frozenset({"upright"}), tilt.upright),
    "overTilted": (frozenset({"overTilted"}), tilt.over_tilted),
    "pastVertical": (frozenset({"pastVertical"}), tilt.past_vertical),
    "contains": (frozenset({"contains"}), containment.contains),
    "poursTo": (frozenset({"poursTo"}), flow.pours_to),
    "flowSpeed": (frozenset({"slowFlowFrom", "fastFlowFrom"}), flow.flow_speed),
    "spilling": (frozenset({"isSpilling"}), flow.spilling),
    "movesUp": (frozenset({"movesUpIn"}), flow.moves_up),
    "flowedRecently": (frozenset({"flowedRecently"}), flow.flowed_recently),
    "goal": (frozenset({"goalReached"}), goal.goal_reached),
    "almostGoal": (frozenset({"almostGoalReached"}), goal.almost_goal_reached),
    "fewLeft": (frozenset({"fewLeft"}), goal.few_left),
    "littleLeft": (frozenset({"littleLeft"}), goal.little_left),
    "inFlight": (frozenset({"inFlight"}), goal.in_flight),
    "projectedGoal": (frozenset({"projectedGoalReached"}), goal.projected_goal),
    "nearGoal": (frozenset({"nearGoal"}), goal.near_goal),
    "goalTakesAll": (frozenset({"goalTakesAll"}), goal.goal_takes_all),
    "flowWillReachGoal": (frozenset({"flowWillReachGoal"}), goal.flow_will_reach_goal),
    "closeToOpening": (frozenset({"closeToOpening"}), retained.close_to_opening),
    "approachesOpening": (frozenset({"approachesOpening"}), retained.approaches_opening),
    "atRimLevel": (frozenset({"atRimLevel"}), retained.at_rim_level),
    "ballLeads": (frozenset({"ballLeads"}), retained.ball_leads),
    "contact": (frozenset({"contact"}), contact.contact),
    "extended": (frozenset({"extended"}), contact.extended),
    "movesTowards": (frozenset({"movesTowards"}), cubes.moves_towards),
}

#: Every predicate SEMINT can compute.
PREDICATES: frozenset[str] = frozenset().union(*(p for p, _ in FAMILIES.values()))


def families_for(predicates: set[str] | frozenset[str]) -> list[str]:
    """Names of the families needed to produce any of ``predicates``, in registry order."""
    return [name for name, (preds, _) in FAMILIES.items() if preds & predicates]
