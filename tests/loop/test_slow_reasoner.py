"""A reasoner slower than its period in a whole realtime `kbs up pour` (issue 19, O8).

The issue's case: `theories/pour.dfl` with 40,000 irrelevant chain rules appended (0.4 s to 2 s
a cycle, machine-dependent), realtime, goal 10, seed 4. Before, the robot acted on stale
decisions and put 126 of 140 particles on the table; then (decisions too old were never acted
on) it poured nothing until the time budget. Now each old decision moves the cup half a step
(0.1 rad or 5 mm) and the robot holds until the next: the task ends, slower, with no more
spilled than a normal run of the same seed (run here too, the same way). The reasoner settles
its heap after loading (``reasoner.heap``): before, Python's full collections over the five
40,000-rule theories paused it for a second every ~20 cycles, and the controller, taking that
for a silent reasoner, turned the cup back upright each time (nothing poured in 400 s).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from kbs.launcher import REPO, Launcher, RunConfig

CHAIN = 40_000
GOAL, SEED = 10, 4


def slow_theories(folder: Path, n: int = CHAIN) -> Path:
    """A copy of `theories/` whose pour.dfl has ``n`` irrelevant chain rules appended."""
    folder.mkdir(parents=True, exist_ok=True)
    for f in (REPO / "theories").glob("*.dfl"):
        shutil.copy(f, folder)
    with open(folder / "pour.dfl", "a") as f:
        f.write("ch0: SourceRole(?s) -> Chain0(?s)\n")
        f.writelines(f"ch{i}: Chain{i - 1}(?s) -> Chain{i}(?s)\n" for i in range(1, n))
    return folder


def run(theories: Path, max_sim_s: float) -> tuple[str, dict[str, float], list[str]]:
    """One realtime pour: how it ended, the sim's last measures, and the trace's texts."""
    seen: list[str] = []
    cfg = RunConfig(
        task="pour",
        goal=GOAL,
        seed=SEED,
        lockstep=False,
        theories_dir=theories,
        max_sim_s=max_sim_s,
        max_wall_s=max_sim_s * 2 + 300,
    )
    result = Launcher(cfg, on_event=lambda ev: seen.append(f"{ev.kind} {ev.text}")).run()
    return result.ended, result.measures, seen


@pytest.mark.slow
@pytest.mark.timeout(3600)
def test_a_slow_reasoner_slows_the_pour_down_instead_of_spilling_it(tmp_path: Path) -> None:
    ended, slow, trace = run(slow_theories(tmp_path / "slow"), max_sim_s=900)
    assert any(line.startswith("slow reasoner: decisions every") for line in trace), trace
    assert ended == "done", (ended, slow)
    normal_ended, normal, _ = run(REPO / "theories", max_sim_s=180)
    assert normal_ended == "done", (normal_ended, normal)
    assert slow["spilled"] + slow.get("leaked", 0) <= normal["spilled"] + normal.get("leaked", 0)
    assert slow["in_destination"] >= GOAL - 2, slow
