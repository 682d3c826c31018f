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
    #: a suite's row (``kbs.suite``): its name, robot and scene (None: the eval's own)
    variation: str | None = None
    robot: str | None = None
    scene: Any = None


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
    """The file name of an episode's recording: (suite variation,) task, goal, friction, seed."""
    goal = "default" if ep.goal is None else f"{ep.goal:g}"
    friction = "default" if ep.friction is None else f"{ep.friction:g}"
    row = "" if ep.variation is None else f"{ep.variation}-"  # a suite's rows share their seeds
    return f"{row}{ep.task}-goal{goal}-friction{friction}-seed{ep.seed}.rrd"


def episode_config(ep: Episode, base: RunConfig, record_dir: Path | None = None) -> RunConfig:
    """The run configuration of one episode: ``base`` with its task, goal, friction and seed
    (and a suite variation's robot and scene; a recording in ``record_dir``)."""
    cfg = dataclasses.replace(
        base, task=ep.task, goal=ep.goal, friction=ep.friction, seed=ep.seed, lockstep=True
    )
    if ep.variation is not None:
        cfg = dataclasses.replace(cfg, robot=ep.robot or base.robot, scene=ep.scene)
    if record_dir is not None:
        from kbs.record.sinks import RerunTarget

        cfg = dataclasses.replace(cfg, rerun=RerunTarget(save=record_dir / recording_name(ep)))
    return cfg


def record_of(ep: Episode, cfg: RunConfig, result: RunResult) -> dict[str, Any]:
    """The JSON record of one episode's run (what the table and ``--resume`` read)."""
    head: dict[str, Any] = {}
    if ep.variation is not None:  # only then: the records of a plain eval stay as they were
        head = {"variation": ep.variation, "robot": cfg.robot}
    rec = {**head, "friction": ep.friction, "seed": ep.seed}
    rec.update(summarize(ep.task, ep.goal, result))
    return rec


def run_episodes(
    episodes: Sequence[Episode],
    base: RunConfig,
    jobs: int = 1,
    on_done: Callable[[dict[str, Any]], None] | None = None,
    cluster: str | None = None,
    record_dir: Path | None = None,
) -> list[tuple[dict[str, Any], RunResult]]:
    """Run the episodes, ``jobs`` at a time; records in plan order with their raw results.

    ``cluster``: a Ray address (or ``local``) to run them as tasks there (``kbs.cluster``).
    ``record_dir``: a Rerun recording of each episode there (``recording_name``; on a cluster,
    on the node that ran it).
    """
    configs = [episode_config(ep, base, record_dir) for ep in episodes]
    if cluster is not None:
        from kbs.cluster import run_on_cluster

        return run_on_cluster(episodes, configs, cluster, jobs=jobs, on_done=on_done)

    def one(i: int) -> tuple[dict[str, Any], RunResult]:
        result = Launcher(configs[i]).run()
        rec = record_of(episodes[i], configs[i], result)
        if on_done:
            on_done(rec)
        return rec, result

    with cf.ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        return list(pool.map(one, range(len(episodes))))


def _mean_std(xs: list[float]) -> tuple[float, float]:
    if not xs:
        return float("nan"), float("nan")
    return statistics.fmean(xs), (statistics.stdev(xs) if len(xs) > 1 else 0.0)


def summary(records: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (goal, friction), and per suite variation first when the runs name one: n,
    goal error and spill mean/std, success rate (and, in a suite, how often the goal was
    reached and the ball kept)."""
    rows: dict[tuple[Any, Any, Any], list[dict[str, Any]]] = {}
    for r in records:
        rows.setdefault((r.get("variation"), r["goal"], r["friction"]), []).append(r)
    out = []
    for (variation, goal, friction), rs in rows.items():
        err_m, err_s = _mean_std([r["goal_error"] for r in rs])
        sp_m, sp_s = _mean_std([r["spilled"] for r in rs])
        dur_m, _ = _mean_std([r["duration_s"] for r in rs])
        row: dict[str, Any] = {}
        if variation is not None:
            row = {"variation": variation, "robot": rs[0].get("robot")}
            row["reached_rate"] = sum(1 for r in rs if _reached(r)) / len(rs)
            kept = [r.get("ball_retained") for r in rs if r.get("ball_retained") is not None]
            row["ball_kept_rate"] = sum(1 for k in kept if k == 1.0) / len(kept) if kept else None
        out.append(
            {
                **row,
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
                **_collision_columns(rs),
            }
        )
    return out


def _collision_columns(rs: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Runs with robot collisions recorded (issue 20): how many collided, the periods with a
    collision over all runs, the deepest penetration; nothing for older records."""
    known = [r for r in rs if r.get("collisions") is not None]
    if not known:
        return {}
    return {
        "collided_runs": sum(1 for r in known if r["collisions"] > 0),
        "collisions": sum(r["collisions"] for r in known),
        "max_penetration_mm": max(r.get("max_penetration_mm") or 0.0 for r in known),
    }


def _reached(r: dict[str, Any]) -> bool:
    """The run ended done with the goal reached (within its tolerance), whatever it spilled."""
    tol = float(r.get("tolerance", 2.0))
    return r.get("ended") == "done" and float(r["poured"]) >= float(r["goal"]) - tol


def run_key(record: dict[str, Any]) -> tuple[Any, ...]:
    """What names a run within a table: (goal, friction, seed), after a suite's variation."""
    key = (record["goal"], record["friction"], record["seed"])
    return key if record.get("variation") is None else (record["variation"], *key)


def eval_doc(
    task: str,
    theory: str,
    robot: str | None,
    records: list[dict[str, Any]],
    complete: bool,
    scene: dict[str, Any] | None = None,
    suite: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The eval JSON document: task, theory, robot (when known), the scene (when not the
    default: ``sim.scene_file.Scene.record``), the suite (``kbs.suite.Suite.describe``),
    complete, runs, summary."""
    head = {"task": task, "theory": theory, **({"robot": robot} if robot else {})}
    if scene:
        head["scene"] = scene
    if suite:
        head["suite"] = suite
    return {**head, "complete": complete, "runs": records, "summary": summary(records)}


def save_json(
    path: Path,
    task: str,
    theory: str,
    records: list[dict[str, Any]],
    complete: bool = True,
    robot: str | None = None,
    scene: dict[str, Any] | None = None,
    suite: dict[str, Any] | None = None,
) -> dict:
    """Write the eval JSON file (task, theory, robot, scene, runs, summary); ``complete`` false
    meanwhile.

    Written through a temporary file and renamed, so a reader (or an interrupted eval) never
    finds half a file.
    """
    import json

    doc = eval_doc(task, theory, robot, records, complete, scene, suite)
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
    files merge when task, theory, robot and scene agree (a file without ``robot`` agrees with
    any; one without ``scene`` ran the default scene)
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
        if _overrides(doc) != _overrides(first):
            raise MergeError(
                f"{name}: scene {_overrides(doc) or 'default'}, but {first_name} has "
                f"{_overrides(first) or 'default'}"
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
    doc = eval_doc(first["task"], first["theory"], robot, records, not warnings, first.get("scene"))
    return doc, warnings


def _overrides(doc: dict[str, Any]) -> dict[str, Any]:
    """What an eval file's scene changes (its file's name aside: the same overrides are the
    same scene)."""
    return dict((doc.get("scene") or {}).get("overrides") or {})
