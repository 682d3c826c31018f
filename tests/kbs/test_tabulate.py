"""`kbs tabulate`: files of one table merge; files of other tables or a run twice do not."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from kbs.cli import main
from kbs.evaluation import save_json


def _run(goal: float, friction: float, seed: int, error: float, spilled: float = 0.0) -> dict:
    return {
        "goal": goal,
        "friction": friction,
        "seed": seed,
        "success": True,
        "ended": "done",
        "poured": goal + error,
        "goal_error": error,
        "spilled": spilled,
        "duration_s": 80.0,
        "wall_s": 100.0,
    }


def _files(tmp_path: Path) -> tuple[Path, Path]:
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    save_json(a, "pour", "pour", [_run(40, 1, 10, 2), _run(40, 1, 11, 0)], robot="tiago")
    save_json(b, "pour", "pour", [_run(10, 1, 20, 1, spilled=3), _run(40, 1, 12, 1)])
    return a, b


def test_rows_of_several_files_make_one_table(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    a, b = _files(tmp_path)
    out = tmp_path / "table.json"
    assert (
        main(["tabulate", str(a), str(b), "--json", str(out), "--report", str(tmp_path / "r")]) == 0
    )
    doc = json.loads(out.read_text())
    assert doc["robot"] == "tiago" and doc["complete"] is True
    assert [(r["goal"], r["n"]) for r in doc["summary"]] == [(10, 1), (40, 3)]
    assert doc["summary"][1]["goal_error_mean"] == pytest.approx(1.0)
    assert sorted(p.name for p in (tmp_path / "r").iterdir()) == [
        "rows.png",
        "runs.csv",
        "table.md",
    ]
    text = capsys.readouterr().out
    assert "| 40 | 1 | 3 | 1.0 ± 1.0 |" in text and "13.1 ± 6.42" in text  # beside the paper's


def test_a_run_in_two_files_is_refused_naming_both(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    a, b = _files(tmp_path)
    save_json(b, "pour", "pour", [_run(40, 1, 11, 0)])
    assert main(["tabulate", str(a), str(b)]) == 2
    err = capsys.readouterr().err
    assert "seed 11" in err and str(a) in err and str(b) in err


@pytest.mark.parametrize(
    ("task", "theory", "robot", "word"),
    [
        ("drain", "pour", None, "task"),
        ("pour", "pour_precise", None, "theory"),
        ("pour", "pour", "pr2", "robot"),
    ],
)
def test_files_of_another_table_are_refused(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    task: str,
    theory: str,
    robot: str | None,
    word: str,
) -> None:
    a, _ = _files(tmp_path)
    other = tmp_path / "other.json"
    save_json(other, task, theory, [_run(70, 1, 50, 0)], robot=robot)
    assert main(["tabulate", str(a), str(other)]) == 2
    assert word in capsys.readouterr().err


def test_files_without_a_robot_take_the_one_given(tmp_path: Path) -> None:
    _, b = _files(tmp_path)  # b names no robot
    out = tmp_path / "m.json"
    assert main(["tabulate", str(b), "--robot", "pr2", "--json", str(out)]) == 0
    assert json.loads(out.read_text())["robot"] == "pr2"
    a, _ = _files(tmp_path)  # a names the TIAGo
    assert main(["tabulate", str(a), str(b), "--robot", "pr2"]) == 2


def test_an_interrupted_eval_merges_with_a_warning(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    a, b = _files(tmp_path)
    save_json(b, "pour", "pour", [_run(40, 1, 12, 1)], complete=False)
    out = tmp_path / "m.json"
    assert main(["tabulate", str(a), str(b), "--json", str(out)]) == 0
    assert "incomplete" in capsys.readouterr().err
    assert json.loads(out.read_text())["complete"] is False


def test_a_file_that_is_not_an_eval_is_named(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert main(["tabulate", str(bad)]) == 2
    assert "bad.json" in capsys.readouterr().err
    bad.write_text("[1, 2]")
    assert main(["tabulate", str(bad)]) == 2
    assert "not an eval file" in capsys.readouterr().err


def test_eval_resume_runs_only_what_the_interrupted_eval_left(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import kbs.evaluation

    asked: list[int] = []

    def fake_run_episodes(episodes, base, jobs=1, on_done=None, **kw):  # noqa: ANN001, ANN202
        out = []
        for ep in episodes:
            asked.append(ep.seed)
            rec = _run(ep.goal, ep.friction, ep.seed, 0)
            on_done(rec)
            out.append((rec, None))
        return out

    monkeypatch.setattr(kbs.evaluation, "run_episodes", fake_run_episodes)
    out = tmp_path / "e.json"
    save_json(out, "pour", "pour", [_run(10, 1, 6, 2)], complete=False, robot="pr2")
    cmd = ["eval", "pour", "--goal", "10", "--friction", "1", "--runs", "3", "--seed", "5"]
    assert main([*cmd, "--json", str(out), "--resume"]) == 0
    assert asked == [5, 7]  # seed 6 was done
    doc = json.loads(out.read_text())
    assert doc["complete"] is True and [r["seed"] for r in doc["runs"]] == [5, 6, 7]
    assert doc["summary"][0]["n"] == 3 and doc["summary"][0]["goal_error_mean"] == pytest.approx(
        2 / 3
    )
    assert "1 runs kept, 2 to run" in capsys.readouterr().err


def test_eval_resume_refuses_another_command_s_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "e.json"
    cmd = ["eval", "pour", "--goal", "10", "--friction", "1", "--runs", "3", "--seed", "5"]
    save_json(out, "pour", "pour_precise", [_run(10, 1, 6, 2)], complete=False)
    assert main([*cmd, "--json", str(out), "--resume"]) == 2
    assert "theory" in capsys.readouterr().err
    save_json(out, "pour", "pour", [_run(10, 1, 60, 2)], complete=False)
    assert main([*cmd, "--json", str(out), "--resume"]) == 2
    assert "does not plan" in capsys.readouterr().err
    assert main([*cmd, "--resume"]) == 2
    assert "--json" in capsys.readouterr().err
