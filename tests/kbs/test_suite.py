"""kbs eval --suite (kbs/suite.py): named variations checked before any episode, the same seeds in
every row, one row per variation beside the default scene's in the JSON and the report."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import kbs.evaluation
from kbs.cli import main
from kbs.launcher import RunConfig, RunResult
from kbs.report import format_suite_table
from kbs.suite import SuiteError, load_suite, suite_episodes

EVALS = Path(__file__).parents[2] / "evals"


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "suite.toml"
    path.write_text(text)
    return path


def test_the_shipped_suites_span_what_the_issue_asks() -> None:
    pour = load_suite(EVALS / "generalization-pour.toml", "pour")
    drain = load_suite(EVALS / "generalization-drain.toml", "drain")
    assert pour.variations[0].name == "default" and pour.variations[0].scene is None
    assert len(pour.variations) - 1 >= 12 and len(drain.variations) - 1 >= 6
    assert {v.robot for v in pour.variations} == {"pr2", "tiago"}
    keys = {k for v in pour.variations if v.scene for k in v.scene.values}
    for needed in (
        "source.inner_radius",
        "source.height",
        "destination.inner_radius",
        "variant",
        "particles.count",
        "particles.radius",
        "particles.friction",
        "start_distance",
        "side",
        "table_offset",
    ):
        assert needed in keys, needed
    keys = {k for v in drain.variations if v.scene for k in v.scene.values}
    assert {"pot_inner", "ball_radius", "ball_friction", "particles.count"} <= keys


def test_every_variation_runs_the_same_seeds() -> None:
    suite = load_suite(EVALS / "generalization-drain.toml", "drain", runs=2)
    episodes = suite_episodes(suite)
    by_row: dict[str, list[int]] = {}
    for ep in episodes:
        by_row.setdefault(ep.variation, []).append(ep.seed)
    assert set(map(tuple, by_row.values())) == {(301, 302)}
    wide = next(ep for ep in episodes if ep.variation == "wide pot")
    assert wide.scene.values["pot_inner"] == (0.08, 0.11, 0.07) and wide.robot == "pr2"


def test_a_bad_suite_names_the_line_and_the_variation(tmp_path: Path) -> None:
    path = write(
        tmp_path,
        'task = "pour"\ngoals = [40]\n\n'
        '[[variation]]\nname = "a"\nset = ["particles.cout=3"]\n\n'
        '[[variation]]\nname = "a"\ngaols = [10]\n\n'
        '[[variation]]\nname = "t"\nrobot = "r2d2"\n',
    )
    with pytest.raises(SuiteError) as err:
        load_suite(path, "pour")
    assert err.value.problems == [
        f"{path}:4: variation 'a': --set particles.cout=3: unknown key particles.cout; "
        "did you mean particles.count?",
        f"{path}:8: variation 'a': unknown key 'gaols'; did you mean 'goals'?",
        f"{path}:8: variation 'a': the name is taken",
        f"{path}:12: variation 't': robot 'r2d2': one of pr2, tiago",
    ]
    with pytest.raises(SuiteError, match="needs two arms"):
        load_suite(write(tmp_path, '[[variation]]\nname = "t"\nrobot = "tiago"\n'), "drain")


def _fake_launcher(calls: list[RunConfig]):
    class Fake:
        def __init__(self, cfg: RunConfig, *a, **kw) -> None:
            self.cfg = cfg
            calls.append(cfg)

        def run(self) -> RunResult:
            wide = self.cfg.scene is not None
            m = {"in_destination": 41.0 if wide else 40.0, "spilled": 0.0, "leaked": 0.0}
            series = [(0.0, {"in_destination": 0.0}, []), (1.0, m, [])]
            return RunResult("done", {"goal": 40}, m, 10.0, 1.0, [], series)

    return Fake


def test_kbs_eval_suite_reports_a_row_per_variation(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls: list[RunConfig] = []
    monkeypatch.setattr(kbs.evaluation, "Launcher", _fake_launcher(calls))
    suite = write(
        tmp_path,
        'task = "pour"\ngoals = [40]\nruns = 2\nseed = 5\n\n'
        '[[variation]]\nname = "wide"\nset = ["destination.inner_radius=0.08"]\n\n'
        '[[variation]]\nname = "tiago"\nrobot = "tiago"\n',
    )
    out, report = tmp_path / "gen.json", tmp_path / "report"
    args = ["eval", "pour", "--suite", str(suite), "--json", str(out), "--report", str(report)]
    assert main(args) == 0
    assert len(calls) == 6 and sorted({c.seed for c in calls}) == [5, 6]
    assert {c.robot for c in calls} == {"pr2", "tiago"}
    doc = json.loads(out.read_text())
    assert [v["name"] for v in doc["suite"]["variations"]] == ["default", "wide", "tiago"]
    assert [(r["variation"], r["seed"]) for r in doc["runs"]][:3] == [
        ("default", 5),
        ("default", 6),
        ("wide", 5),
    ]
    rows = {r["variation"]: r for r in doc["summary"]}
    assert rows["wide"]["goal_error_mean"] == 1.0 and rows["default"]["reached_rate"] == 1.0
    assert rows["tiago"]["robot"] == "tiago"
    table = (report / "table.md").read_text()
    assert "| wide | pr2 | 40 | 2 | 1.0 |" in table and "| met |" in table
    assert "variation" in (report / "runs.csv").read_text().splitlines()[0]


def test_a_bad_suite_or_a_suite_with_goals_exits_2_before_any_episode(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    calls: list[RunConfig] = []
    monkeypatch.setattr(kbs.evaluation, "Launcher", _fake_launcher(calls))
    bad = write(tmp_path, '[[variation]]\nname = "x"\nset = ["bogus.key=1"]\n')
    assert main(["eval", "pour", "--suite", str(bad)]) == 2
    assert "variation 'x': --set bogus.key=1: unknown key bogus.key" in capsys.readouterr().err
    good = EVALS / "generalization-pour.toml"
    assert main(["eval", "pour", "--suite", str(good), "--goal", "10"]) == 2
    assert "drop --goal" in capsys.readouterr().err
    assert calls == []


def _suite_row(**fields) -> dict:
    """One summary row of a suite (``kbs.evaluation.summary``'s keys), fields overridden."""
    row = {
        "variation": "narrow glass",
        "robot": "pr2",
        "goal": 40.0,
        "n": 10,
        "abs_goal_error_mean": 1.5,
        "goal_error_mean": 1.5,
        "goal_error_std": 0.5,
        "spilled_mean": 5.0,
        "spilled_std": 1.0,
        "reached_rate": 1.0,
        "ball_kept_rate": None,
        "success_rate": 1.0,
        "duration_mean_s": 80.0,
    }
    return {**row, **fields}


def test_a_suite_table_says_which_rows_miss_the_target() -> None:
    row = _suite_row()
    assert format_suite_table("pour", "pour_precise", [row]).rstrip().endswith("| missed |")


def test_a_suite_table_shows_robot_collisions_when_the_runs_recorded_them() -> None:
    row = _suite_row(
        variation="small pot",
        n=3,
        abs_goal_error_mean=0.3,
        goal_error_mean=0.3,
        spilled_mean=0.3,
        spilled_std=0.5,
        ball_kept_rate=1.0,
        duration_mean_s=60.0,
    )
    plain = format_suite_table("drain", "drain_precise", [row])
    assert "collided runs" not in plain
    touched = {**row, "collided_runs": 3, "collisions": 2334.0, "max_penetration_mm": 16.04}
    text = format_suite_table("drain", "drain_precise", [row, touched])
    head, rule, first, second = text.strip().splitlines()[-4:]
    assert "| collided runs | max penetration [mm] | target |" in head
    assert rule.count("---") == first.count("|") - 1 == second.count("|") - 1
    assert "| 3 / 3 (2334 periods) | 16.0 | met |" in second
    assert first.endswith("|  |  | met |")


@pytest.mark.slow
@pytest.mark.timeout(1800)
@pytest.mark.parametrize("task", ["pour", "drain"])
def test_every_shipped_variation_builds_and_settles(task: str) -> None:
    """Reachable start poses (IK), particles that settle in the source, nothing leaked."""
    from sim.scenes import build_scene, default_config

    for v in load_suite(EVALS / f"generalization-{task}.toml", task).variations:
        cfg = default_config(task, seed=v.seed)
        world = build_scene(task, v.robot, v.scene.apply(cfg) if v.scene else cfg)
        m = world.measures()
        assert m["in_source"] == m["particles"] and m["leaked"] == 0, v.name


def test_an_interrupted_suite_resumes_with_the_runs_it_lacks(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls: list[RunConfig] = []
    monkeypatch.setattr(kbs.evaluation, "Launcher", _fake_launcher(calls))
    suite = write(
        tmp_path,
        'task = "pour"\nruns = 2\n\n[[variation]]\nname = "wide"\n'
        'set = ["destination.inner_radius=0.08"]\n',
    )
    out = tmp_path / "gen.json"
    assert main(["eval", "pour", "--suite", str(suite), "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    doc["runs"] = [r for r in doc["runs"] if (r["variation"], r["seed"]) != ("wide", 2)]
    out.write_text(json.dumps({**doc, "complete": False}))
    calls.clear()
    assert main(["eval", "pour", "--suite", str(suite), "--json", str(out), "--resume"]) == 0
    assert [(c.seed, c.scene is not None) for c in calls] == [(2, True)]
    assert len(json.loads(out.read_text())["runs"]) == 4
