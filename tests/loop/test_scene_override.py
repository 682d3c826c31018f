"""A scene override in the closed loop: it reaches the sim (the state's sizes), the controller
scales SEMINT to it, and the outcome records it so the run can be repeated."""

from __future__ import annotations

from pathlib import Path

import pytest

from kbs.launcher import Launcher, RunConfig
from kbs.outcome import summarize
from sim.scene_file import load_scene


@pytest.mark.timeout(600)
def test_a_short_lockstep_pour_with_an_override_records_it(tmp_path: Path) -> None:
    scene = load_scene("pour", None, ["destination.inner_radius=0.06"])
    cfg = RunConfig(
        task="pour", goal=5, seed=3, max_sim_s=150, max_wall_s=500, log_dir=tmp_path, scene=scene
    )
    result = Launcher(cfg).run()
    rec = summarize("pour", 5, result, scene)
    assert result.ended == "done", result.message
    assert rec["poured"] >= 5 and rec["leaked"] == 0
    assert rec["scene"] == {
        "file": None,
        "set": ["destination.inner_radius=0.06"],
        "overrides": {"destination.inner_radius": 0.06},
    }
    # the sim built the wider bowl (its state said so) and the controller scaled SEMINT to it
    log = Path(result.logs["controller"]).read_text()
    assert "SEMINT thresholds scaled to the scene's sizes: {'destination_opening': 1.2}" in log
