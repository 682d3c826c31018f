"""Run outcomes from ground truth, eval summaries, and the choice of the paper's three stages."""

from __future__ import annotations

import json
from pathlib import Path

from kbs.evaluation import merge, plan, save_json, summary
from kbs.launcher import RunResult
from kbs.outcome import format_outcome, summarize
from kbs.report import stage_decisions, write_graphs, write_table


def _result(ended: str, **measures: float) -> RunResult:
    return RunResult(
        ended=ended,
        outcome={},
        measures=measures,
        sim_time=12.5,
        wall_s=3.0,
        decisions=[],
        series=[],
    )


def test_outcome_counts_from_the_sims_measures() -> None:
    rec = summarize("pour", 40, _result("done", in_destination=42, spilled=3, leaked=0))
    assert rec["success"] and rec["goal_error"] == 2 and rec["spilled"] == 3
    assert not summarize("pour", 40, _result("timeout", in_destination=12))["success"]
    assert not summarize("pour", 40, _result("done", in_destination=40, leaked=1))["success"]
    assert not summarize("drain", 40, _result("done", in_destination=40, ball_retained=0))[
        "success"
    ]
    scrape = summarize("scrape", 2, _result("done", cubes_in_bowl=1, cubes_dropped=0))
    assert scrape["goal_error"] == -1 and not scrape["success"]


def test_success_needs_the_goal_reached_within_the_stated_tolerance() -> None:
    # A theory that concludes nothing "finishes" at once: done, but nothing poured (issue 19).
    empty = summarize("pour", 40, _result("done", in_destination=0, spilled=0, leaked=0))
    assert empty["ended"] == "done" and not empty["success"] and empty["tolerance"] == 2
    assert "goal not reached: at least 38 particles needed" in format_outcome("pour", empty)
    assert summarize("pour", 40, _result("done", in_destination=38))["success"]
    assert not summarize("pour", 40, _result("done", in_destination=37))["success"]
    kept = {"ball_retained": 1.0}
    assert summarize("drain", 100, _result("done", in_destination=98, **kept))["success"]
    assert not summarize("drain", 100, _result("done", in_destination=95, **kept))["success"]
    assert summarize("scrape", 2, _result("done", cubes_in_bowl=2))["tolerance"] == 0


def test_merged_runs_are_judged_by_the_current_definition() -> None:
    old = {"goal": 100.0, "friction": None, "seed": 1, "ended": "done", "success": True}
    old.update(spilled=0.0, duration_s=200.0)
    doc = {"task": "drain", "theory": "drain", "complete": True}
    runs = [
        {**old, "poured": 95.0, "goal_error": -5.0, "ball_retained": 1.0},
        {**old, "seed": 2, "poured": 99.0, "goal_error": -1.0, "ball_retained": 1.0},
    ]
    merged, _ = merge([("a.json", {**doc, "runs": runs})])
    assert [(r["success"], r["tolerance"]) for r in merged["runs"]] == [(False, 2.0), (True, 2.0)]
    assert merged["summary"][0]["success_rate"] == 0.5


def test_plan_gives_every_run_its_own_seed_and_summary_groups_rows() -> None:
    eps = plan("pour", [10, 40], [1, 3], runs=2, seed=7)
    assert len(eps) == 8 and [e.seed for e in eps] == list(range(7, 15))
    recs = [
        {
            "goal": e.goal,
            "friction": e.friction,
            "goal_error": i % 3,
            "spilled": 1.0,
            "success": i != 0,
            "duration_s": 10.0,
        }
        for i, e in enumerate(eps)
    ]
    rows = summary(recs)
    assert len(rows) == 4 and all(r["n"] == 2 for r in rows)
    first = rows[0]
    assert (first["goal"], first["friction"]) == (10, 1)
    assert first["goal_error_mean"] == 0.5 and first["success_rate"] == 0.5


def test_eval_json_is_marked_incomplete_until_the_last_run(tmp_path: Path) -> None:
    rec = {
        "goal": 10,
        "friction": 1,
        "goal_error": 1,
        "spilled": 0,
        "success": True,
        "duration_s": 9.0,
        "seed": 3,
    }
    out = tmp_path / "eval.json"
    save_json(out, "pour", "pour", [rec], complete=False)
    doc = json.loads(out.read_text())
    assert doc["complete"] is False and doc["summary"][0]["n"] == 1
    save_json(out, "pour", "pour", [rec, {**rec, "seed": 4}])
    doc = json.loads(out.read_text())
    assert doc["complete"] is True and doc["summary"][0]["n"] == 2
    assert [p.name for p in tmp_path.iterdir()] == ["eval.json"]  # no temporary file left


def test_table_puts_the_papers_row_beside_ours(tmp_path: Path) -> None:
    rows = summary(
        [
            {
                "goal": 40.0,
                "friction": 1.0,
                "goal_error": 2.0,
                "spilled": 0.0,
                "success": True,
                "duration_s": 80.0,
            }
        ]
    )
    text = write_table(tmp_path / "t.md", "pour", "pour", rows)
    assert "13.1 ± 6.42" in text and "| 40 | 1.0 | 1 |" in text


def test_table_shows_robot_collisions_when_the_runs_recorded_them(tmp_path: Path) -> None:
    run = {"goal": 40.0, "friction": 1.0, "goal_error": 0.0, "spilled": 0.0, "success": True,
           "duration_s": 80.0}  # fmt: skip
    old = write_table(tmp_path / "a.md", "pour", "pour", summary([run]))
    assert "penetration" not in old  # records from before issue 20 keep their table
    runs = [
        {**run, "collisions": 0.0, "max_penetration_mm": 0.0},
        {**run, "collisions": 12.0, "max_penetration_mm": 3.5},
    ]
    text = write_table(tmp_path / "b.md", "pour", "pour", summary(runs))
    assert "| collided runs | max penetration [mm] |" in text
    assert "| 1 / 2 (12 periods) | 3.5 | 13.1 ± 6.42 |" in text


def _d(t: float, perform: list[str], facts: list[str]) -> dict:
    return {"t": t, "perform": perform, "rules": {}, "facts": {f: None for f in facts}}


def test_three_stages_need_their_situation_not_just_their_primitive() -> None:
    decisions = [
        _d(0.0, ["moveRight(cup)"], ["-poursTo(cup,bowl)"]),
        _d(5.0, ["increaseTilting(cup)"], ["-poursTo(cup,bowl)"]),  # tilting, not yet pouring
        _d(9.0, ["increaseTilting(cup)"], ["poursTo(cup,bowl)", "slowFlowFrom(cup,bowl)"]),
        _d(12.0, ["decreaseTilting(cup)"], ["almostGoalReached(bowl)"]),  # not the goal yet
        _d(13.0, ["decreaseTilting(cup)"], ["goalReached(bowl)"]),
    ]
    stages = stage_decisions(decisions)
    assert [(n, d["t"]) for n, _, d in stages] == [
        ("approach", 0.0),
        ("pouring", 9.0),
        ("goal", 13.0),
    ]


def test_stage_graphs_are_rendered_from_the_theory(tmp_path: Path) -> None:
    theories = Path(__file__).resolve().parents[2] / "theories"
    facts = [
        "SourceRole(cup)",
        "DestinationRole(bowl)",
        "Container(cup)",
        "Container(bowl)",
        "-hasOpeningWithin(cup,bowl)",
        "rightOf(bowl,cup)",
        "-goalReached(bowl)",
    ]
    written = write_graphs(tmp_path, theories, "pour", [_d(0.0, ["moveRight(cup)"], facts)])
    assert len(written) == 1
    text = written[0].read_text()
    assert "moveRight" in text and ("<svg" in text or "digraph" in text)
