"""The outcome of one closed-loop run, from the sim's ground-truth measures (never from SEMINT).

Pour and drain count particles in the destination against the goal; scrape counts cubes in the
bowl. ``success`` means the controller reported the task done within the budgets, nothing leaked
through a wall and (draining) the retained ball is still in the pot.
"""

from __future__ import annotations

from typing import Any

from kbs.launcher import RunResult

#: The goal each task uses when none is given (particles for pour/drain, cubes for scrape).
DEFAULT_GOALS = {"pour": 40.0, "drain": 40.0, "scrape": 2.0}
#: Sim-time budget of a run when none is given (s). Draining is slow (the paper stopped at ~3
#: min); draining all 100 past the ball, drain_precise retries for up to 400 s (BENCHMARKS.md).
DEFAULT_MAX_SIM_S = {"pour": 180.0, "drain": 600.0, "scrape": 180.0}


def summarize(task: str, goal: float | None, result: RunResult) -> dict[str, Any]:
    """One run as the flat record `kbs eval` stores and `kbs up` prints."""
    m = result.measures
    goal = float(goal if goal is not None else result.outcome.get("goal", DEFAULT_GOALS[task]))
    if task == "scrape":
        poured = m.get("cubes_in_bowl", 0.0)
        spilled = m.get("cubes_dropped", 0.0)
    else:
        poured = m.get("in_destination", 0.0)
        spilled = m.get("spilled", 0.0)
    success = result.ended == "done" and m.get("leaked", 0.0) == 0
    if task == "drain":
        success = success and m.get("ball_retained", 0.0) == 1.0
    if task == "scrape":
        success = success and poured >= goal
    return {
        "ended": result.ended,
        "success": bool(success),
        "goal": goal,
        "poured": poured,
        "goal_error": poured - goal,
        "spilled": spilled,
        "in_source": m.get("in_source"),
        "in_transit": m.get("in_transit"),
        "ball_retained": m.get("ball_retained"),
        "leaked": m.get("leaked", 0.0),
        "duration_s": round(result.sim_time, 3),
        "wall_s": round(result.wall_s, 2),
        "message": result.message,
    }


def format_outcome(task: str, rec: dict[str, Any]) -> str:
    """A few human lines: what was poured, spilled, the goal error and the time taken."""
    unit = "cubes" if task == "scrape" else "particles"
    lines = [
        f"outcome: {rec['ended']}{' (success)' if rec['success'] else ''}",
        f"  poured {rec['poured']:g} {unit} for a goal of {rec['goal']:g}: "
        f"goal error {rec['goal_error']:+g}, spilled {rec['spilled']:g}",
        f"  sim time {rec['duration_s']:.1f} s, wall {rec['wall_s']:.1f} s",
    ]
    if rec.get("ball_retained") is not None:
        lines.append(f"  retained ball {'kept' if rec['ball_retained'] else 'LOST'}")
    if rec.get("leaked"):
        lines.append(f"  {rec['leaked']:g} bodies leaked through walls (a physics failure)")
    if rec["message"] and rec["ended"] not in ("done",):
        lines.append(f"  {rec['message']}")
    return "\n".join(lines)
