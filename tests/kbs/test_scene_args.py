"""--scene FILE and --set KEY=VALUE on kbs sim, up, demo and eval: a bad scene exits 2 before any
process starts, a good one reaches the sim's command line and the records."""

from __future__ import annotations

from pathlib import Path

import pytest

import kbs.evaluation
import kbs.launcher
from kbs.cli import build_parser, main
from kbs.evaluation import MergeError, merge
from kbs.launcher import RunConfig, RunResult, child_commands
from kbs.outcome import format_outcome, summarize
from sim.scene_file import load_scene


@pytest.fixture
def no_processes(monkeypatch: pytest.MonkeyPatch) -> list[RunConfig]:
    """Launchers record their config and start nothing."""
    started: list[RunConfig] = []

    class Refuse:
        def __init__(self, cfg: RunConfig, *a, **kw) -> None:
            started.append(cfg)
            raise AssertionError("a launcher was started")

    monkeypatch.setattr(kbs.launcher, "Launcher", Refuse)
    monkeypatch.setattr(kbs.evaluation, "Launcher", Refuse)
    return started


@pytest.mark.parametrize("command", [["up", "pour"], ["eval", "pour", "--runs", "1"], ["demo"]])
def test_a_bogus_key_exits_2_before_anything_starts(
    command: list[str], no_processes: list[RunConfig], capsys: pytest.CaptureFixture[str]
) -> None:
    assert main([*command, "--set", "bogus.key=1"]) == 2
    err = capsys.readouterr().err
    assert "--set bogus.key=1: unknown key bogus.key" in err
    assert no_processes == []


def test_a_bad_scene_file_exits_2_naming_its_line(
    tmp_path: Path, no_processes: list[RunConfig], capsys: pytest.CaptureFixture[str]
) -> None:
    scene = tmp_path / "s.toml"
    scene.write_text("[particles]\ncount = 99999\n")
    assert main(["up", "pour", "--scene", str(scene)]) == 2
    assert f"{scene}:2: particles.count = 99999: out of its range" in capsys.readouterr().err
    assert no_processes == []


def test_kbs_sim_checks_the_scene_before_building_it(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import sim.scenes

    monkeypatch.setattr(sim.scenes, "build_scene", lambda *a, **k: pytest.fail("built"))
    assert main(["sim", "--task", "drain", "--set", "ball_radius=1"]) == 2
    assert "--set ball_radius=1: ball_radius = 1: out of its range" in capsys.readouterr().err


def test_kbs_sim_still_reads_scene_as_the_task_name() -> None:
    from kbs.commands.sim import task_of

    args = build_parser().parse_args(["sim", "--scene", "drain"])
    assert task_of(args) == "drain" and args.scene is None
    args = build_parser().parse_args(["sim", "--task", "scrape", "--scene", "x.toml"])
    assert task_of(args) == "scrape" and args.scene == "x.toml"


def test_the_sim_gets_the_scene_flags_and_the_controller_does_not(tmp_path: Path) -> None:
    file = tmp_path / "wide.toml"
    file.write_text("[destination]\ninner_radius = 0.08\n")
    scene = load_scene("pour", file, ["particles.count=200"])
    cmds = child_commands(RunConfig(scene=scene), "tcp/127.0.0.1:1")
    sim = cmds["sim"]  # the checked values, not the file (it may change before the sim reads it)
    sets = [sim[i + 1] for i, a in enumerate(sim) if a == "--set"]
    assert sets == ["destination.inner_radius=0.08", "particles.count=200"]
    assert "--scene" not in sim
    assert "--scene" not in cmds["controller"] and "--set" not in cmds["controller"]
    assert "--scene" not in child_commands(RunConfig(), "tcp/127.0.0.1:1")["sim"]


def _result() -> RunResult:
    m = {"in_destination": 40.0, "spilled": 0.0, "leaked": 0.0}
    return RunResult("done", {"goal": 40}, m, 30.0, 40.0, [], [])


def test_the_outcome_records_the_scene_so_the_run_can_be_repeated() -> None:
    scene = load_scene("pour", None, ["particles.count=200", "variant=bottle"])
    rec = summarize("pour", 40, _result(), scene)
    assert rec["scene"]["overrides"] == {"particles.count": 200, "variant": "bottle"}
    assert 'scene: --set particles.count=200 --set variant="bottle"' in format_outcome("pour", rec)
    assert "scene" not in summarize("pour", 40, _result())  # the default scene: as before


def test_evals_of_different_scenes_do_not_merge() -> None:
    run = {"goal": 40.0, "friction": None, "seed": 1, "ended": "done", "poured": 40.0}
    run |= {"goal_error": 0.0, "spilled": 0.0, "duration_s": 1.0}
    wide = {"file": "w.toml", "set": [], "overrides": {"destination.inner_radius": 0.08}}
    a = {"task": "pour", "theory": "pour", "runs": [run], "scene": wide}
    b = {"task": "pour", "theory": "pour", "runs": [{**run, "seed": 2}]}
    with pytest.raises(MergeError, match="scene"):
        merge([("a", a), ("b", b)])
    doc, _ = merge([("a", a), ("c", {**b, "scene": {**wide, "file": "elsewhere.toml"}})])
    assert doc["scene"] == wide and len(doc["runs"]) == 2
