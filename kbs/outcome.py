"""The outcome of one closed-loop run, from the sim's ground-truth measures (never from SEMINT).

Pour and drain count particles in the destination against the goal; scrape counts cubes in the
bowl. ``success`` (:func:`judge`) means the controller reported the task done within the budgets,
the goal was reached (at least the goal minus the run's ``tolerance``: 2 particles for pour and
drain, none for scrape), nothing leaked through a wall and (draining) the retained ball is still
in the pot. Overshoot is no failure: it stays in the goal error.
"""

from __future__ import annotations

from typing import Any

from kbs.launcher import RunResult

#: The goal each task uses when none is given (particles for pour/drain, cubes for scrape).
DEFAULT_GOALS = {"pour": 40.0, "drain": 40.0, "scrape": 2.0}
#: Sim-time budget of a run when none is given (s). Draining is slow (the paper stopped at ~3
#: min); draining all 100 past the ball, drain_precise retries for up to 400 s (BENCHMARKS.md).
DEFAULT_MAX_SIM_S = {"pour": 180.0, "drain": 600.0, "scrape": 180.0}
#: How far under the goal a run may end and still have reached it (particles; cubes for scrape).
#: Two particles: the paper's drain stops with fewer than 6 left, and a pour's last particles
#: arrive in pulses of one or two, so "reached" must allow one pulse short.
DEFAULT_TOLERANCE = {"pour": 2.0, "drain": 2.0, "scrape": 0.0}


def judge(task: str, rec: dict[str, Any]) -> bool:
    """Whether a run's record is a success under the definition above (its own ``tolerance``).

    Records written before runs stated a tolerance are judged with the task's default, so old
    evaluations can be re-tabulated with this definition without rerunning an episode.
    """
    tolerance = float(rec.get("tolerance", DEFAULT_TOLERANCE[task]))
    ok = (
        rec["ended"] == "done"
        and float(rec["poured"]) >= float(rec["goal"]) - tolerance
        and not rec.get("leaked")
    )
    if task == "drain":
        ok = ok and rec.get("ball_retained") == 1.0
    return bool(ok)


def summarize(
    task: str, goal: float | None, result: RunResult, scene: Any = None
) -> dict[str, Any]:
    """One run as the flat record `kbs eval` stores and `kbs up` prints; with a ``scene``
    (``sim.scene_file.Scene``) its file and overrides too, so the run can be repeated."""
    m = result.measures
    goal = float(goal if goal is not None else result.outcome.get("goal", DEFAULT_GOALS[task]))
    if task == "scrape":
        poured = m.get("cubes_in_bowl", 0.0)
        spilled = m.get("cubes_dropped", 0.0)
    else:
        poured = m.get("in_destination", 0.0)
        spilled = m.get("spilled", 0.0)
    rec: dict[str, Any] = {
        "ended": result.ended,
        "success": False,
        "goal": goal,
        "tolerance": DEFAULT_TOLERANCE[task],
        "poured": poured,
        "goal_error": poured - goal,
        "spilled": spilled,
        "in_source": m.get("in_source"),
        "in_transit": m.get("in_transit"),
        "ball_retained": m.get("ball_retained"),
        "leaked": m.get("leaked", 0.0),
        "collisions": m.get("collisions"),
        "max_penetration_mm": m.get("max_penetration_mm"),
        "duration_s": round(result.sim_time, 3),
        "wall_s": round(result.wall_s, 2),
        "message": result.message,
    }
    if result.ended == "crashed":  # which child died (only then: records stay comparable)
        rec["crashed"] = result.crashed
    if scene is not None:  # only then: records of the default scene stay as they were
        rec["scene"] = scene.record()
    rec["success"] = judge(task, rec)
    return rec


def format_outcome(task: str, rec: dict[str, Any]) -> str:
    """A few human lines: what was poured, spilled, the goal error and the time taken."""
    unit = "cubes" if task == "scrape" else "particles"
    how = f" ({rec['crashed']})" if rec.get("crashed") else ""
    lines = [
        f"outcome: {rec['ended']}{how}{' (success)' if rec['success'] else ''}",
        f"  poured {rec['poured']:g} {unit} for a goal of {rec['goal']:g}: "
        f"goal error {rec['goal_error']:+g}, spilled {rec['spilled']:g}",
        f"  sim time {rec['duration_s']:.1f} s, wall {rec['wall_s']:.1f} s",
    ]
    if rec.get("ball_retained") is not None:
        lines.append(f"  retained ball {'kept' if rec['ball_retained'] else 'LOST'}")
    short = float(rec["goal"]) - float(rec.get("tolerance", DEFAULT_TOLERANCE[task]))
    if rec["ended"] == "done" and float(rec["poured"]) < short:
        lines.append(
            f"  goal not reached: at least {short:g} {unit} needed "
            f"(the goal less a tolerance of {rec.get('tolerance', DEFAULT_TOLERANCE[task]):g})"
        )
    if rec.get("leaked"):
        lines.append(f"  {rec['leaked']:g} bodies leaked through walls (a physics failure)")
    if rec.get("collisions"):
        lines.append(
            f"  robot collisions in {rec['collisions']:g} control periods "
            f"(deepest {rec.get('max_penetration_mm') or 0:g} mm)"
        )
    if rec.get("scene"):
        sc = rec["scene"]  # every override, the file's included: enough to repeat the run
        given = " ".join(f"--set {k}={_toml(v)}" for k, v in sc.get("overrides", {}).items())
        source = (
            f" (from {sc['file']}{' and --set' if sc.get('set') else ''})" if sc.get("file") else ""
        )
        lines.append(f"  scene{source}: {given or 'the default'}")
    if rec["message"] and rec["ended"] not in ("done",):
        lines.append(f"  {rec['message']}")
    return "\n".join(lines)


def _toml(value: Any) -> str:
    """A scene value as ``--set`` reads it back (strings quoted, arrays bracketed)."""
    import json

    return json.dumps(value) if not isinstance(value, float) else repr(value)
