"""Run closed-loop episodes in lockstep and tabulate them beside the paper's Tables 1 and 2.

Each episode runs the real three-process loop (reasoner, sim, controller) from its own seed
(start pose 50-100 cm from the destination, either side), `--jobs` at a time, with a progress
bar. Writes a JSON file (`task`, `theory`, `runs`, `summary`) and a report folder (markdown table
beside the paper's rows, CSV, plots, reasoning graphs at the paper's three stages).

Examples:
  kbs eval pour --goal 10,40,100 --friction 1,3 --runs 10 --json pour.json --report out/pour
  kbs eval pour --theory pour_precise --scene scenes/wide-bowl.toml --runs 5
  kbs eval pour --theory pour_precise --suite evals/generalization-pour.toml --json gen.json
  kbs eval drain --goal 10,40,70,100 --runs 10 --theory drain_precise
  kbs eval pour --goal 40 --runs 100 --cluster head.example:6379 --json pour.json
"""

from __future__ import annotations

import argparse
import sys
import threading
from pathlib import Path


def _floats(text: str) -> list[float]:
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected numbers separated by commas: {text!r}"
        ) from None


def parents() -> list[argparse.ArgumentParser]:
    """The shared flags of `kbs eval`: robot, theory and budgets as in `kbs up`."""
    from kbs.commands.common import episode_parent, robot_parent, scene_parent

    # No clock flags: an eval runs lockstep always, so that every run reruns bit for bit.
    return [robot_parent(), episode_parent(), scene_parent()]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of `kbs eval` of its own."""
    parser.add_argument("task", choices=("pour", "drain", "scrape"))
    parser.add_argument("--goal", type=_floats, help="goals, comma separated (default: the task's)")
    parser.add_argument("--friction", type=_floats, help="particle frictions, comma separated")
    parser.add_argument(
        "--runs", type=int, help="runs per goal and friction (10; with --suite: the suite's)"
    )
    parser.add_argument(
        "--suite",
        type=Path,
        metavar="FILE",
        help="run a suite of named scene variations (TOML, kbs/suite.py), a row each beside "
        "the default scene's",
    )
    parser.add_argument(
        "--seed", type=int, default=1, help="seed of the first run; then +1 each (--suite: its own)"
    )
    parser.add_argument("--jobs", type=int, default=1, help="episodes at a time")
    parser.add_argument(
        "--json",
        type=Path,
        metavar="FILE",
        help="write runs and summary (rewritten as each run ends, complete: false until the last)",
    )
    parser.add_argument("--report", type=Path, metavar="DIR", help="write the report folder")
    parser.add_argument(
        "--cluster",
        metavar="ADDRESS",
        help="run the episodes as tasks on the Ray cluster at ADDRESS (host:port of its head, "
        "or 'local' for a throwaway one-node cluster of --jobs CPUs); needs the cluster extra",
    )
    parser.add_argument(
        "--record",
        type=Path,
        metavar="DIR",
        help="write a Rerun recording of each run there (kbs view FILE opens one)",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="keep the runs already in --json FILE (an interrupted eval) and run only the rest",
    )


def _resumed(
    args: argparse.Namespace, theory: str, planned: set[tuple], scene: dict | None
) -> list[dict]:
    """The runs of an earlier, interrupted eval of this same command, from its --json file."""
    import json

    from kbs.evaluation import merge, run_key

    if not args.json.exists():
        return []
    doc = json.loads(args.json.read_text())
    this = {"task": args.task, "theory": theory, "robot": args.robot, "runs": []}
    if scene:
        this["scene"] = scene
    merge([(str(args.json), doc), ("this eval", this)])  # raises when it is another table
    extra = [r for r in doc["runs"] if run_key(r) not in planned]
    if extra:
        r = extra[0]
        raise ValueError(
            f"{args.json} has runs this command does not plan (goal {r['goal']:g}, friction "
            f"{r['friction']}, seed {r['seed']}); use another --json file and `kbs tabulate`"
        )
    return list(doc["runs"])


def _suite_episodes(args: argparse.Namespace, scene) -> tuple[list, dict] | int:
    """The episodes of ``--suite`` and its description for the JSON, or exit code 2 with every
    problem printed (a suite brings its own scenes, goals and robots)."""
    from kbs.suite import SuiteError, load_suite, suite_episodes

    given = [
        flag
        for flag, value in (
            ("--scene/--set", scene),
            ("--goal", args.goal),
            ("--friction", args.friction),
        )
        if value
    ]
    if given:
        drop = ", ".join(given)
        print(f"kbs eval: --suite brings its own scenes and goals: drop {drop}", file=sys.stderr)
        return 2
    try:
        suite = load_suite(args.suite, args.task, runs=args.runs)
    except SuiteError as exc:
        for problem in exc.problems:
            print(problem, file=sys.stderr)
        print(f"kbs eval: bad suite ({len(exc.problems)} problem(s))", file=sys.stderr)
        return 2
    return suite_episodes(suite), suite.describe()


def run(args: argparse.Namespace) -> int:
    """Run every episode; exit 0 when every run succeeded."""
    from tqdm import tqdm

    from kbs.commands.common import scene_from_args
    from kbs.evaluation import Episode, plan, run_episodes, run_key, save_json, summary
    from kbs.launcher import RunConfig
    from kbs.outcome import DEFAULT_GOALS, DEFAULT_MAX_SIM_S
    from kbs.report import plot_fill, row_lines, write_graphs, write_summary

    scene = scene_from_args("eval", args.task, args)
    if isinstance(scene, int):
        return scene
    scene_rec = None if scene is None else scene.record()
    theory = args.theory or args.task
    suite_rec = None
    if args.suite is not None:
        planned = _suite_episodes(args, scene)
        if isinstance(planned, int):
            return planned
        episodes, suite_rec = planned
    else:
        runs = 10 if args.runs is None else args.runs
        episodes = plan(args.task, args.goal or [None], args.friction or [None], runs, args.seed)
    finished: list[dict] = []
    if args.resume:
        if not args.json:
            print("kbs eval: --resume needs --json FILE (the interrupted eval)", file=sys.stderr)
            return 2

        def key(ep: Episode) -> tuple:
            """The run_key its record will have (the task's default goal when none is given)."""
            goal = float(ep.goal if ep.goal is not None else DEFAULT_GOALS[args.task])
            rec = {"goal": goal, "friction": ep.friction, "seed": ep.seed}
            return run_key({**rec, "variation": ep.variation})

        try:
            finished = _resumed(args, theory, {key(ep) for ep in episodes}, scene_rec)
        except (OSError, ValueError, KeyError) as exc:
            print(f"kbs eval: cannot resume: {exc}", file=sys.stderr)
            return 2
        have = {run_key(r) for r in finished}
        episodes = [ep for ep in episodes if key(ep) not in have]
        print(f"resuming: {len(finished)} runs kept, {len(episodes)} to run", file=sys.stderr)
    if args.record is not None:
        from kbs.record.sinks import RecordingUnavailable, import_rerun

        try:
            import_rerun()
        except RecordingUnavailable as exc:
            print(f"kbs eval: --record: {exc}", file=sys.stderr)
            return 2
    base = RunConfig(
        task=args.task,
        robot=args.robot,
        theory=args.theory,
        theories_dir=args.theories,
        max_sim_s=args.max_sim_s or DEFAULT_MAX_SIM_S[args.task],
        max_wall_s=args.max_wall_s,
        scene=scene,
    )
    rank = {v["name"]: i for i, v in enumerate((suite_rec or {}).get("variations", []))}

    def in_order(rec: dict) -> tuple[int, int]:
        """A suite's runs by variation, then seed; a plain eval's by seed."""
        return (rank.get(rec.get("variation"), 0), rec["seed"])

    bar = tqdm(total=len(episodes), desc=f"eval {args.task}", unit="run", file=sys.stderr)
    lock = threading.Lock()

    def done(rec: dict) -> None:
        with lock:  # called from the worker threads
            bar.update(1)
            bar.set_postfix_str(f"seed {rec['seed']}: {rec['ended']}, error {rec['goal_error']:+g}")
            finished.append(rec)
            if args.json:  # what has finished survives an interrupted eval
                order = sorted(finished, key=in_order)
                save_json(
                    args.json,
                    args.task,
                    theory,
                    order,
                    complete=False,
                    robot=None if suite_rec else args.robot,
                    scene=scene_rec,
                    suite=suite_rec,
                )

    from kbs.cluster import ClusterError

    try:
        pairs = run_episodes(
            episodes, base, jobs=args.jobs, on_done=done, cluster=args.cluster,
            record_dir=args.record,
        )  # fmt: skip
    except ClusterError as exc:
        bar.close()
        print(f"kbs eval: {exc}", file=sys.stderr)
        return 2
    bar.close()
    records = sorted(finished, key=in_order)  # the resumed runs and this eval's
    rows = summary(records)
    if args.json:
        robot = None if suite_rec else args.robot
        save_json(
            args.json, args.task, theory, records, robot=robot, scene=scene_rec, suite=suite_rec
        )
    if args.report:
        print(write_summary(args.report, args.task, theory, records, rows))
    if args.report and pairs:  # the fill plot and the graphs need a live run
        rec0, res0 = pairs[0]
        plot_fill(
            args.report / "fill.png",
            res0,
            rec0["goal"],
            f"{args.task} seed {rec0['seed']}, theory {theory}",
        )
        if args.task in ("pour", "drain"):
            write_graphs(args.report, args.theories, theory, res0.decisions)
    print("\n".join(row_lines(rows)))
    return 0 if all(r["success"] for r in records) else 1
