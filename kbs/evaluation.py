"""Closed-loop evaluation: many lockstep episodes through the real three-process loop.

Each episode is one :class:`kbs.launcher.Launcher` run (its own reasoner, sim and controller on
their own loopback port) from its own seed, so ``--jobs`` episodes can run side by side and any
single run can be replayed with ``kbs up TASK --seed N``. Rows group the runs by goal and
friction: n, mean and standard deviation of goal error and spill, success rate.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import statistics
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from kbs.launcher import Launcher, RunConfig, RunResult
from kbs.outcome import DEFAULT_TOLERANCE, judge, summarize


@dataclasses.dataclass(frozen=True)
class Episode:
    """One planned run: what to pour and from which seed."""

    task: str
    goal: float | None
    friction: float | None
    seed: int


def plan(
    task: str,
    goals: Sequence[float | None],
    frictions: Sequence[float | None],
    runs: int,
    seed: int,
) -> list[Episode]:
    """Every (goal, friction) row times ``runs``, each episode with its own seed."""
    out: list[Episode] = []
    i = 0
    for goal in goals:
        for friction in frictions:
            for _ in range(runs):
                out.append(Episode(task, goal, friction, seed + i))
                i += 1
    return out


def recording_name(ep: Episode) -> str:
    """The file name of an episode's recording: task, goal, friction and seed."""
    goal = "default" if ep.goal is None else f"{ep.goal:g}"
    friction = "default" if ep.friction is None else f"{ep.friction:g}"
    return f"{ep.task}-goal{goal}-friction{friction}-seed{ep.seed}.rrd"


def run_episodes(
    episodes: Sequence[Episode],
    base: RunConfig,
    jobs: int = 1,
    on_done: Callable[[dict[str, Any]], None] | None = None,
    record_dir: Path | None = None,
) -> list[tuple[dict[str, Any], RunResult]]:
    """Run the episodes, ``jobs`` at a time; records in plan order with their raw results.

    ``record_dir``: a Rerun recording of each episode there (``recording_name``)."""

    def one(ep: Episode) -> tuple[dict[str, Any], RunResult]:
        cfg = dataclasses.replace(
            base, task=ep.task, goal=ep.goal, friction=ep.friction, seed=ep.seed, lockstep=True
        )
        if record_dir is not None:
            from kbs.record.sinks import RerunTarget

            cfg.rerun = RerunTarget(save=record_dir / recording_name(ep))
        result = Launcher(cfg).run()
        rec = {"friction": ep.friction, "seed": ep.seed, **summarize(ep.task, ep.goal, result)}
        if on_done:
            on_done(rec)
        return rec, result

    with cf.ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        return list(pool.map(one, episodes))


def _mean_std(xs: list[float]) -> tuple[float, float]:
    if not xs:
        return float("nan"), float("nan")
    return statistics.fmean(xs), (statistics.stdev(xs) if len(xs) > 1 else 0.0)


def summary(records: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (goal, friction): n, goal error and spill mean/std, success rate."""
    rows: dict[tuple[Any, Any], list[dict[str, Any]]] = {}
    for r in records:
        rows.setdefault((r["goal"], r["friction"]), []).append(r)
    out = []
    for (goal, friction), rs in rows.items():
        err_m, err_s = _mean_std([r["goal_error"] for r in rs])
        sp_m, sp_s = _mean_std([r["spilled"] for r in rs])
        dur_m, _ = _mean_std([r["duration_s"] for r in rs])
        out.append(
            {
                "goal": goal,
                "friction": friction,
                "n": len(rs),
                "goal_error_mean": err_m,
                "goal_error_std": err_s,
                "abs_goal_error_mean": statistics.fmean(abs(r["goal_error"]) for r in rs),
                "spilled_mean": sp_m,
                "spilled_std": sp_s,
                "success_rate": sum(1 for r in rs if r["success"]) / len(rs),
                "duration_mean_s": dur_m,
            }
        )
    return out


def run_key(record: dict[str, Any]) -> tuple[Any, Any, Any]:
    """What names a run within a table: (goal, friction, seed)."""
    return (record["goal"], record["friction"], record["seed"])


def eval_doc(
    task: str, theory: str, robot: str | None, records: list[dict[str, Any]], complete: bool
) -> dict[str, Any]:
    """The eval JSON document: task, theory, robot (when known), complete, runs, summary."""
    head = {"task": task, "theory": theory, **({"robot": robot} if robot else {})}
    return {**head, "complete": complete, "runs": records, "summary": summary(records)}


def save_json(
    path: Path,
    task: str,
    theory: str,
    records: list[dict[str, Any]],
    complete: bool = True,
    robot: str | None = None,
) -> dict:
    """Write the eval JSON file (task, theory, robot, runs, summary); ``complete`` false meanwhile.

    Written through a temporary file and renamed, so a reader (or an interrupted eval) never
    finds half a file.
    """
    import json

    doc = eval_doc(task, theory, robot, records, complete)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(doc, indent=2, default=float))
    tmp.replace(path)
    return doc


def rejudged(task: str, record: dict[str, Any]) -> dict[str, Any]:
    """A copy of a run's record with its tolerance stated and its success judged anew."""
    rec = {**record, "tolerance": float(record.get("tolerance", DEFAULT_TOLERANCE[task]))}
    rec["success"] = judge(task, rec)
    return rec


class MergeError(ValueError):
    """Eval files that do not make one table (another task, theory or robot, a run twice)."""


def merge(
    docs: Sequence[tuple[str, dict[str, Any]]], robot: str | None = None
) -> tuple[dict[str, Any], list[str]]:
    """One eval document from several ``(name, doc)`` of the same table; also the warnings.

    Long tables are run as several evaluations (a row each, or more runs a row later); their
    files merge when task, theory and robot agree (a file without ``robot`` agrees with any)
    and no (goal, friction, seed) appears twice: the same run counted twice would narrow the
    spread. An incomplete file (an interrupted eval) merges with a warning. ``robot`` names the
    robot of files written before evals recorded it (and must agree with those that do). Every
    run is judged again with :func:`kbs.outcome.judge`, so a merged table counts success by the
    current definition (a run without a ``tolerance`` gets the task's default).
    """
    if not docs:
        raise MergeError("no eval files to merge")
    first_name, first = docs[0]
    robot = robot or next((d["robot"] for _, d in docs if d.get("robot")), None)
    records: list[dict[str, Any]] = []
    seen: dict[tuple[Any, Any, Any], str] = {}
    warnings: list[str] = []
    for name, doc in docs:
        for key in ("task", "theory"):
            if doc.get(key) != first.get(key):
                raise MergeError(
                    f"{name}: {key} {doc.get(key)!r}, but {first_name} has {first.get(key)!r}"
                )
        if doc.get("robot") and doc["robot"] != robot:
            raise MergeError(f"{name}: robot {doc['robot']!r}, but another file has {robot!r}")
        if not doc.get("complete", True):
            warnings.append(f"{name}: incomplete (an interrupted eval), {len(doc['runs'])} runs")
        for r in doc["runs"]:
            key = run_key(r)
            if key in seen:
                raise MergeError(
                    f"{name}: goal {r['goal']:g} friction {r['friction']} seed {r['seed']} "
                    f"is already in {seen[key]}"
                )
            seen[key] = name
            records.append(rejudged(first["task"], r))
    records.sort(key=lambda r: (r["goal"], r["friction"] or 0.0, r["seed"]))
    return eval_doc(first["task"], first["theory"], robot, records, not warnings), warnings
