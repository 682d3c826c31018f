"""Evaluation suites (issue 21, part 2): named scene variations, each a row beside the default's.

A suite file is TOML: the task, what every variation runs by default (``robot``, ``goals``: the
task's goal if not given, ``runs``, ``seed``: the first seed, then +1 a run, the same seeds in
every variation), whether the default scene runs as the first row (``default = true``), and a
list of ``[[variation]]`` tables, each a ``name`` and any of ``set`` (a list of ``KEY=VALUE`` as
``--set`` takes them), ``scene`` (a scene file, relative to the suite's folder), ``robot``,
``goals``, ``runs``, ``seed``, ``note`` (why it is there, kept in the JSON). Every variation's scene
is checked (``sim.scene_file``) before any episode starts; a problem names the suite file, the
line of the variation and the variation.
"""

from __future__ import annotations

import difflib
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sim.scene_file import Scene, SceneError, load_scene

#: The keys of a suite file's top level and of one variation.
TOP_KEYS = ("task", "robot", "goals", "runs", "seed", "default", "variation", "note")
VARIATION_KEYS = ("name", "set", "scene", "robot", "goals", "runs", "seed", "note")
ROBOTS = ("pr2", "tiago")
#: Name of the default scene's row.
DEFAULT_ROW = "default"


@dataclass(frozen=True)
class Variation:
    """One row of a suite: a named scene with the robot, goals, runs and first seed it runs."""

    name: str
    scene: Scene | None
    robot: str
    goals: tuple[float, ...]
    runs: int
    seed: int
    note: str = ""

    def describe(self) -> dict[str, Any]:
        """The variation as the eval JSON keeps it."""
        return {
            "name": self.name,
            "robot": self.robot,
            "goals": list(self.goals),
            "runs": self.runs,
            "seed": self.seed,
            "note": self.note,
            "scene": None if self.scene is None else self.scene.record(),
        }


@dataclass(frozen=True)
class Suite:
    """A checked suite file."""

    path: Path
    task: str
    variations: tuple[Variation, ...] = field(default_factory=tuple)

    def describe(self) -> dict[str, Any]:
        """The suite as the eval JSON keeps it."""
        return {"file": str(self.path), "variations": [v.describe() for v in self.variations]}


class SuiteError(ValueError):
    """Problems of a suite file, each ``FILE:LINE: ...``."""

    def __init__(self, problems: list[str]) -> None:
        super().__init__("\n".join(problems))
        self.problems = problems


def _variation_lines(text: str) -> list[int]:
    """The line of each ``[[variation]]`` header, in order."""
    return [
        n
        for n, line in enumerate(text.splitlines(), start=1)
        if re.match(r"^\s*\[\[\s*variation\s*\]\]", line)
    ]


def _unknown(key: str, known: tuple[str, ...]) -> str:
    near = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
    return f"unknown key {key!r}" + (f"; did you mean {near[0]!r}?" if near else "")


def _goals(value: Any) -> tuple[float, ...] | None:
    if isinstance(value, int | float) and not isinstance(value, bool):
        value = [value]
    if not isinstance(value, list) or not value:
        return None
    if not all(isinstance(g, int | float) and not isinstance(g, bool) and g > 0 for g in value):
        return None
    return tuple(float(g) for g in value)


def _positive_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value > 0


def _row_problems(
    where: str, robot: object, goals: object, runs: object, seed: object
) -> list[str]:
    """What is wrong with a row's robot, goals, runs and seed (the suite's own or a variation's)."""
    out = []
    if robot not in ROBOTS:
        out.append(f"{where}: robot {robot!r}: one of {', '.join(ROBOTS)}")
    if goals is None:
        out.append(f"{where}: goals: a list of positive goal counts")
    if not _positive_int(runs) or not isinstance(seed, int):
        out.append(f"{where}: runs must be a positive integer, seed an integer")
    return out


def load_suite(path: Path | str, task: str, runs: int | None = None) -> Suite:
    """The checked suite of ``task`` in ``path``; ``runs`` (``--runs``) replaces every
    variation's. Raises :class:`SuiteError` listing every problem."""
    path = Path(path)
    problems: list[str] = []
    try:
        text = path.read_text()
        doc = tomllib.loads(text)
    except OSError as exc:
        raise SuiteError([f"{path}: cannot read the suite: {exc.strerror or exc}"]) from None
    except tomllib.TOMLDecodeError as exc:
        raise SuiteError([f"{path}: not TOML: {exc}"]) from None
    for key in doc:
        if key not in TOP_KEYS:
            problems.append(f"{path}: {_unknown(key, TOP_KEYS)}")
    named = doc.get("task", task)
    if named != task:
        problems.append(f"{path}: a suite for {named!r}, but the task is {task!r}")
    robot = doc.get("robot", "pr2")
    from kbs.outcome import DEFAULT_GOALS

    goals = _goals(doc.get("goals", [DEFAULT_GOALS.get(task, 40.0)]))
    base_runs = doc.get("runs", 10)
    seed = doc.get("seed", 1)
    problems += _row_problems(f"{path}", robot, goals, base_runs, seed)
    raw = doc.get("variation", [])
    if not isinstance(raw, list) or not all(isinstance(v, dict) for v in raw) or not raw:
        problems.append(f"{path}: [[variation]] tables expected, at least one")
        raw = []
    if problems:
        raise SuiteError(problems)
    lines = _variation_lines(text)
    out: list[Variation] = []
    if doc.get("default", True):
        out.append(Variation(DEFAULT_ROW, None, robot, goals, base_runs, seed, "the default scene"))
    seen = {v.name for v in out}
    for i, v in enumerate(raw):
        where = f"{path}:{lines[i]}" if i < len(lines) else str(path)
        name = v.get("name")
        label = f"variation {name!r}" if isinstance(name, str) else f"variation {i + 1}"
        bad = [k for k in v if k not in VARIATION_KEYS]
        for k in bad:
            problems.append(f"{where}: {label}: {_unknown(k, VARIATION_KEYS)}")
        if not isinstance(name, str) or not name.strip():
            problems.append(f"{where}: {label}: needs a name")
            continue
        if name in seen:
            problems.append(f"{where}: {label}: the name is taken")
        seen.add(name)
        sets = v.get("set", [])
        if isinstance(sets, str):
            sets = [sets]
        if not isinstance(sets, list) or not all(isinstance(s, str) for s in sets):
            problems.append(f'{where}: {label}: set is a list of "KEY=VALUE" strings')
            continue
        file = v.get("scene")
        scene_path = None if file is None else (path.parent / str(file))
        scene = None
        if sets or scene_path is not None:
            try:
                scene = load_scene(task, scene_path, sets)
            except SceneError as exc:
                problems += [f"{where}: {label}: {p}" for p in exc.problems]
        vrobot = v.get("robot", robot)
        vgoals = _goals(v["goals"]) if "goals" in v else goals
        vruns = v.get("runs", base_runs)
        vseed = v.get("seed", seed)
        problems += _row_problems(f"{where}: {label}", vrobot, vgoals, vruns, vseed)
        if vrobot == "tiago" and task in ("drain", "scrape"):
            problems.append(f"{where}: {label}: {task} needs two arms; tiago has one")
        out.append(
            Variation(name, scene, vrobot, vgoals or (), vruns, vseed, str(v.get("note", "")))
        )
    if problems:
        raise SuiteError(problems)
    if runs is not None:
        out = [Variation(v.name, v.scene, v.robot, v.goals, runs, v.seed, v.note) for v in out]
    return Suite(path, task, tuple(out))


def suite_episodes(suite: Suite) -> list[Any]:
    """Every run of the suite: per variation, each goal ``runs`` times from its seed on (+1 a
    run), so that every variation runs the same seeds."""
    from kbs.evaluation import Episode

    out = []
    for v in suite.variations:
        i = 0
        for goal in v.goals:
            for _ in range(v.runs):
                out.append(Episode(suite.task, goal, None, v.seed + i, v.name, v.robot, v.scene))
                i += 1
    return out
