"""Report folders of `kbs eval` and `kbs demo`: tables beside the paper, CSV, plots, proof graphs.

- ``table.md``: one row per goal and friction, ours beside the paper's (Tables 1 and 2);
- ``runs.csv``: every run;
- ``fill.png``: destination count over sim time, the active primitives drawn under it;
- ``rows.png``: goal error and spill per row as bars with error bars, ours and the paper's;
- ``stage{1,2,3}-<primitive>.svg``: the reasoning graph (rules as boxes, literals as diamonds) at
  the paper's three stages of a pour: approaching (a move), pouring (tilting more), goal reached
  (tilting back), re-derived from the facts the controller sent at that moment.
"""

from __future__ import annotations

import csv
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from kbs.launcher import RunResult
from kbs.paper import paper_row

RUN_FIELDS = (
    "variation",
    "robot",
    "goal",
    "friction",
    "seed",
    "success",
    "ended",
    "poured",
    "goal_error",
    "spilled",
    "duration_s",
    "wall_s",
)


def _f(x: float | None, digits: int = 1) -> str:
    return "" if x is None else f"{x:.{digits}f}"


def write_table(path: Path, task: str, theory: str, rows: Sequence[dict[str, Any]]) -> str:
    """Write :func:`format_table` to ``path``; returns the text."""
    text = format_table(task, theory, rows)
    path.write_text(text)
    return text


#: The targets of a suite's row (issue 21, part 2): mean absolute goal error and mean spill at
#: most this many, the goal reached in at least this fraction of the runs, the ball always kept.
SUITE_TARGET = {"abs_goal_error": 1.0, "spilled": 1.0, "reached": 0.95, "ball_kept": 1.0}


def meets_target(row: dict[str, Any]) -> bool:
    """Whether a suite's row meets :data:`SUITE_TARGET`."""
    t = SUITE_TARGET
    ok = (
        row["abs_goal_error_mean"] <= t["abs_goal_error"]
        and row["spilled_mean"] <= t["spilled"]
        and row.get("reached_rate", 0.0) >= t["reached"]
    )
    kept = row.get("ball_kept_rate")
    return bool(ok and (kept is None or kept >= t["ball_kept"]))


def format_suite_table(task: str, theory: str, rows: Sequence[dict[str, Any]]) -> str:
    """Markdown table of a suite: one row per variation and goal, the default scene's first;
    rows whose runs recorded robot collisions add the collision columns (not in the target)."""
    coll = any(r.get("collisions") is not None for r in rows)
    c_head, c_rule = _collision_head(coll)
    head = (
        f"### {task}, theory `{theory}`: generalization suite\n\n"
        "| variation | robot | goal | n | abs goal error | goal error | spilled | goal reached "
        f"| ball kept | success | duration [s] {c_head}| target |\n"
        f"| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | {c_rule}--- |\n"
    )
    lines = []
    for r in rows:
        kept = r.get("ball_kept_rate")
        lines.append(
            f"| {r['variation']} | {r.get('robot') or ''} | {r['goal']:g} | {r['n']} "
            f"| {_f(r['abs_goal_error_mean'])} "
            f"| {_f(r['goal_error_mean'])} ± {_f(r['goal_error_std'])} "
            f"| {_f(r['spilled_mean'])} ± {_f(r['spilled_std'])} "
            f"| {r.get('reached_rate', 0.0) * 100:.0f} % "
            f"| {'' if kept is None else f'{kept * 100:.0f} %'} "
            f"| {r['success_rate'] * 100:.0f} % | {_f(r['duration_mean_s'])} "
            + (_collision_cells(r) if coll else "")
            + f"| {'met' if meets_target(r) else 'missed'} |"
        )
    return head + "\n".join(lines) + "\n"


def _collision_head(coll: bool) -> tuple[str, str]:
    """The collision columns' header cells and rule cells (nothing when no run recorded them)."""
    return ("| collided runs | max penetration [mm] ", "--- | --- | ") if coll else ("", "")


def _collision_cells(r: dict[str, Any]) -> str:
    """The robot-collision cells of a row (issue 20): runs with a collision / runs (and the
    control periods in contact), the deepest penetration; blank for older records."""
    if r.get("collisions") is None:
        return "|  |  "
    return (
        f"| {r['collided_runs']} / {r['n']} ({r['collisions']:g} periods) "
        f"| {r['max_penetration_mm']:.1f} "
    )


def format_table(task: str, theory: str, rows: Sequence[dict[str, Any]]) -> str:
    """Markdown table of our rows beside the paper's (a suite's: :func:`format_suite_table`);
    rows whose runs recorded robot collisions add the collision columns."""
    if rows and "variation" in rows[0]:
        return format_suite_table(task, theory, rows)
    coll = any(r.get("collisions") is not None for r in rows)
    c_head, c_rule = _collision_head(coll)
    head = (
        f"### {task}, theory `{theory}`\n\n"
        "| goal | friction | n | goal error (ours) | spilled (ours) | success | duration [s] "
        f"{c_head}| goal error (paper) | spilled (paper) |\n"
        f"| --- | --- | --- | --- | --- | --- | --- | {c_rule}--- | --- |\n"
    )
    lines = []
    for r in rows:
        paper = paper_row(task, r["goal"], r["friction"])
        pe = f"{paper[0]} ± {paper[1]}" if paper else "-"
        ps = f"{paper[2]} ± {paper[3]}" if paper else "-"
        lines.append(
            f"| {r['goal']:g} | {'' if r['friction'] is None else r['friction']} | {r['n']} "
            f"| {_f(r['goal_error_mean'])} ± {_f(r['goal_error_std'])} "
            f"| {_f(r['spilled_mean'])} ± {_f(r['spilled_std'])} "
            f"| {r['success_rate'] * 100:.0f} % | {_f(r['duration_mean_s'])} "
            + (_collision_cells(r) if coll else "")
            + f"| {pe} | {ps} |"
        )
    return head + "\n".join(lines) + "\n"


def write_csv(path: Path, records: Sequence[dict[str, Any]]) -> None:
    """Every run as one CSV row."""
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=RUN_FIELDS, extrasaction="ignore")
        w.writeheader()
        for r in records:
            w.writerow(r)


def write_summary(
    folder: Path, task: str, theory: str, records: Sequence[dict[str, Any]], rows: Sequence[dict]
) -> str:
    """The parts of a report folder that need only the runs: table.md, runs.csv, rows.png."""
    folder.mkdir(parents=True, exist_ok=True)
    text = write_table(folder / "table.md", task, theory, rows)
    write_csv(folder / "runs.csv", records)
    plot_rows(folder / "rows.png", task, rows)
    return text


def row_lines(rows: Sequence[dict[str, Any]]) -> list[str]:
    """One line per row for the terminal: n, goal error and spill as mean ± std, success."""
    return [
        (f"{r['variation']}: " if "variation" in r else "")
        + f"goal {r['goal']:g} friction {r['friction']}: n={r['n']} "
        f"error {r['goal_error_mean']:+.1f} ± {r['goal_error_std']:.1f}, "
        f"spilled {r['spilled_mean']:.1f} ± {r['spilled_std']:.1f}, "
        f"success {r['success_rate'] * 100:.0f} %"
        for r in rows
    ]


def plot_fill(path: Path, result: RunResult, goal: float, title: str) -> None:
    """Destination count over time, with one lane per primitive showing when it was active."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = [s[0] for s in result.series]
    key = (
        "cubes_in_bowl" if any("cubes_in_bowl" in s[1] for s in result.series) else "in_destination"
    )
    fill = [s[1].get(key, 0.0) for s in result.series]
    spilled = [s[1].get("spilled", s[1].get("cubes_dropped", 0.0)) for s in result.series]
    prims = sorted({p for s in result.series for p in s[2]})
    fig, (ax, lanes) = plt.subplots(
        2,
        1,
        figsize=(9, 4 + 0.25 * len(prims)),
        sharex=True,
        gridspec_kw={"height_ratios": [3, max(1, 0.35 * len(prims))]},
    )
    ax.plot(t, fill, label=key.replace("_", " "))
    ax.plot(t, spilled, label="spilled", color="tab:red")
    ax.axhline(goal, ls="--", color="gray", label=f"goal {goal:g}")
    ax.set_ylabel("count")
    ax.set_title(title)
    ax.legend(loc="upper left")
    for i, prim in enumerate(prims):
        on = [prim in s[2] for s in result.series]
        xs = [x for x, o in zip(t, on, strict=True) if o]
        lanes.scatter(xs, [i] * len(xs), marker="|", s=60)
    lanes.set_yticks(range(len(prims)), [p.split("(")[0] for p in prims])
    lanes.set_xlabel("sim time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_rows(path: Path, task: str, rows: Sequence[dict[str, Any]]) -> None:
    """Goal error and spill per row as bars with error bars, ours beside the paper's."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    labels = [
        (f"{r['variation']} " if "variation" in r else "")
        + f"{r['goal']:g}"
        + (f"/f{r['friction']:g}" if r["friction"] else "")
        for r in rows
    ]
    x = np.arange(len(rows))
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, (mean, std, pidx, name) in zip(
        axes,
        (
            ("goal_error_mean", "goal_error_std", 0, "goal error"),
            ("spilled_mean", "spilled_std", 2, "spilled"),
        ),
        strict=True,
    ):
        ax.bar(
            x - 0.2,
            [r[mean] for r in rows],
            0.4,
            yerr=[r[std] for r in rows],
            capsize=3,
            label="kbs",
        )
        paper = [  # the paper has no rows for a suite's variations
            None if "variation" in r else paper_row(task, r["goal"], r["friction"]) for r in rows
        ]
        if any(paper):
            ax.bar(
                x + 0.2,
                [p[pidx] if p else 0 for p in paper],
                0.4,
                yerr=[p[pidx + 1] if p else 0 for p in paper],
                capsize=3,
                label="paper",
            )
        ax.set_xticks(x, labels)
        ax.set_title(f"{name} [count]")
        ax.axhline(0, color="black", lw=0.5)
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


#: The paper's three stages of a pour (Fig. 3): the primitive that marks each one, and a fact
#: the situation must hold (none, the source pouring, the goal reached).
STAGES = (
    ("approach", ("moveLeft", "moveRight", "moveForward", "moveBack", "moveTowards"), ()),
    ("pouring", ("increaseTilting",), ("slowFlowFrom(", "poursTo(")),
    ("goal", ("decreaseTilting",), ("goalReached(",)),
)


def stage_decisions(decisions: Sequence[dict[str, Any]]) -> list[tuple[str, str, dict]]:
    """For each stage, the first decision (after the previous stage) that performs its primitive."""
    out, start = [], 0
    for name, prims, needs in STAGES:
        for i in range(start, len(decisions)):
            d = decisions[i]
            facts = d.get("facts", {})
            if not facts:
                continue  # its facts were not seen (they are only kept for a short window)
            if needs and not any(f.startswith(n) for f in facts for n in needs):
                continue
            hit = next((p for p in d["perform"] if p.split("(")[0] in prims), None)
            if hit:
                out.append((name, hit, d))
                start = i + 1
                break
    return out


def write_graphs(
    folder: Path, theories_dir: Path, theory: str, decisions: Sequence[dict[str, Any]]
) -> list[Path]:
    """Proof graph of each stage's primitive as SVG (DOT when Graphviz's `dot` is missing)."""
    from reasoner import load_theory

    th = load_theory([theories_dir / f"{theory}.dfl"])
    written = []
    for k, (name, prim, d) in enumerate(stage_decisions(decisions), start=1):
        result = th.reason(list(d.get("facts", {})))
        dot = result.explain(f"P_{prim}").to_dot()
        base = folder / f"stage{k}-{name}"
        if shutil.which("dot"):
            import graphviz

            graphviz.Source(dot).render(outfile=str(base) + ".svg", format="svg", cleanup=True)
            written.append(base.with_suffix(".svg"))
        else:
            base.with_suffix(".dot").write_text(dot)
            written.append(base.with_suffix(".dot"))
    return written
