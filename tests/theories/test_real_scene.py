"""The theories on real facts: the MuJoCo scenes at their start pose, seen by the real SEMINT.

Situation tests use facts written by hand; these use what the controller's semantic interpreter
computes from the sim's own scene (the task's config: static facts, `always` facts, thresholds),
so a mismatch of names, argument order or polarity between SEMINT and a theory shows here before
it shows as a robot that does nothing. No bus, no controller loop: one state, three reasoning
cycles with last cycle's queries fed back, as the service does.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import reasoner
import sim.scenes as scenes
import sim.service as sim_service
from controller import config
from controller.semint import adapter, interpreter

HERE = Path(__file__).resolve().parents[2] / "theories"  # the theory files

#: (task, theory): every theory with the task config it runs under.
CASES = [
    ("pour", "pour"),
    ("pour", "pour_precise"),
    ("drain", "drain"),
    ("drain", "drain_precise"),
    ("scrape", "scrape"),
]


def _yaw_frame(state) -> np.ndarray:
    """The common frame the controller uses: world rotated by the base's start yaw."""
    yaw = float(state.q[list(state.joint_names).index("base_yaw")])
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@pytest.fixture(scope="module")
def start_states():
    """One start state per task (building a scene takes about a second)."""
    out = {}
    for task in {t for t, _ in CASES}:
        world = scenes.build_scene(task, "pr2")
        out[task] = sim_service.make_state(world, 0, True, sim_service.scene_description(world))
    return out


@pytest.mark.parametrize(("task", "theory_name"), CASES, ids=[f"{a}-{b}" for a, b in CASES])
def test_start_pose_decision_on_real_facts(start_states, task, theory_name):
    state = start_states[task]
    cfg = config.load_task(task)
    src, dst = adapter.roles_of(state.scene)
    substance = state.scene.get("substance", "particles")
    names = {"source": src, "destination": dst, "substance": substance, "ball": "ball"}
    interp = interpreter.Interpreter(
        cfg.semint_for(theory_name),
        always=cfg.always_for(theory_name),
        static=[s.format(**names) for s in cfg.static],
    )
    scene = adapter.scene_from_state(state, _yaw_frame(state), substance)
    theory = reasoner.load_theory([str(HERE / f"{theory_name}.dfl")])
    queries: list[str] = []
    for _ in range(3):
        it = interp.step(scene, queries)
        assert not it.unknown_queries, f"SEMINT cannot answer {it.unknown_queries}"
        facts = list(it.literals)
        result = theory.reason(facts)
        queries = ["Q_" + q for q in result.query]
    used = {p.split("(", 1)[0] for p in result.perform}
    assert result.perform, f"no decision at the start pose on {sorted(facts)}"
    assert used <= cfg.primitive_names, sorted(used - cfg.primitive_names)
    if f"-near({src},{dst})" in facts:
        assert f"moveTowards({dst})" in result.perform
        assert "increaseTilting" not in used  # never tilt away from the destination
    # nothing is poured at the start; without this fact every rule on the goal would be dead
    assert f"-goalReached({dst})" in facts


@pytest.mark.parametrize(("task", "theory_name"), CASES, ids=[f"{a}-{b}" for a, b in CASES])
def test_theory_primitives_are_in_its_task_config(task, theory_name):
    """Every P_ head a theory can conclude is mapped by the config of the task it runs."""
    from reasoner.syntax import parse_sources

    parsed = parse_sources([(str(HERE / f"{theory_name}.dfl"), None, None)])
    heads = [r.head for r in parsed.templates]
    used = {h.pred[2:] for h in heads if h.pred.startswith("P_") and not h.neg}
    missing = used - config.load_task(task).primitive_names
    assert not missing, f"{theory_name}.dfl concludes {sorted(missing)}, unknown to {task}.toml"
