"""Closed loop among obstacles (issue 20): ``kbs eval pour --theory pour_precise --obstacles
between --runs 1`` in lockstep, seed 1: the theory is the same, the controller's collision
avoidance takes the robot and the held cup past the bottle, and the sim saw no robot contact
deeper than 1 mm. About 90 s of sim time, 2-3 min of wall time: slow."""

from __future__ import annotations

from pathlib import Path

import pytest

from kbs.launcher import Launcher, RunConfig
from kbs.outcome import summarize
from sim.scene_file import load_scene


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_pour_precise_past_the_bottle_without_a_collision(tmp_path: Path) -> None:
    scene = load_scene("pour", None, ['obstacles.kind="between"'])
    cfg = RunConfig(
        task="pour",
        theory="pour_precise",
        goal=40,
        seed=1,
        max_sim_s=180,
        max_wall_s=800,
        log_dir=tmp_path,
        scene=scene,
    )
    result = Launcher(cfg).run()
    rec = summarize("pour", 40, result, scene)
    assert rec["success"], (rec, result.message)
    assert rec["collisions"] == 0, rec
    assert rec["max_penetration_mm"] <= 1.0, rec
    log = Path(result.logs["controller"]).read_text()
    assert "collision avoidance:" in log
