"""Scene files and ``--set`` overrides: any field of a scene's config, checked before anything runs.

A scene file is TOML whose keys are the fields of the task's config in ``sim/config.py`` (nested
configs as tables: ``[destination]`` ``inner_radius = 0.07``), with an optional ``task = "pour"``
that must match the run's task. ``--set KEY=VALUE`` sets one field by its dotted key
(``--set particles.count=200``); VALUE is read as a TOML value (``0.07``, ``[0.3, 0.5]``,
``"bottle"``), a bare word as a string (``--set variant=bottle``). The file comes first, then
the ``--set`` arguments in order. Each field's type and physical range come from the config's
field metadata (``sim.config.bounded``); a bad file or key raises :class:`SceneError` naming the
file and line (tomllib gives no positions: the line is found in the text) or the ``--set``
argument, with the nearest known key for an unknown one.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
import re
import tomllib
import typing
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sim.config import DrainConfig, PourConfig, ScrapeConfig

#: The config class of each task.
CONFIGS: dict[str, type] = {"pour": PourConfig, "drain": DrainConfig, "scrape": ScrapeConfig}


class SceneError(ValueError):
    """One or more problems with a scene file or ``--set`` argument, each with where it is."""

    def __init__(self, problems: Sequence[str]) -> None:
        super().__init__("\n".join(problems))
        self.problems = list(problems)


@dataclass(frozen=True)
class Leaf:
    """One settable field: its dotted key, Python type, default and metadata."""

    key: str
    kind: Any
    default: Any
    meta: dict[str, Any]


def _leaves(cls: type, prefix: str = "") -> dict[str, Leaf]:
    """Every field of a config dataclass, nested configs flattened to dotted keys."""
    hints = typing.get_type_hints(cls)
    defaults = cls()
    out: dict[str, Leaf] = {}
    for f in dataclasses.fields(cls):
        kind = hints[f.name]
        key = prefix + f.name
        if dataclasses.is_dataclass(kind):
            out.update(_leaves(kind, key + "."))  # type: ignore[arg-type]
        else:
            out[key] = Leaf(key, kind, getattr(defaults, f.name), dict(f.metadata))
    return out


def schema(task: str) -> dict[str, Leaf]:
    """The settable fields of ``task``'s scene config by dotted key."""
    if task not in CONFIGS:
        raise ValueError(f"unknown task {task!r}; choose one of {', '.join(CONFIGS)}")
    return _leaves(CONFIGS[task])


@dataclass(frozen=True)
class Override:
    """One checked value and where it came from (``FILE:LINE`` or ``--set KEY=VALUE``)."""

    key: str
    value: Any
    origin: str


@dataclass(frozen=True)
class Scene:
    """A task's scene as given: the file, the ``--set`` arguments and the checked overrides."""

    task: str
    file: Path | None = None
    sets: tuple[str, ...] = ()
    overrides: tuple[Override, ...] = ()

    @property
    def values(self) -> dict[str, Any]:
        """The overridden fields by dotted key, last one winning (what differs from the default)."""
        return {o.key: o.value for o in self.overrides}

    def apply(self, config: Any) -> Any:
        """``config`` (the task's config dataclass) with the overrides applied."""
        nested: dict[str, Any] = {}
        for key, value in self.values.items():
            node = nested
            *parents, last = key.split(".")
            for p in parents:
                node = node.setdefault(p, {})
            node[last] = value
        return _replace(config, nested)

    def record(self) -> dict[str, Any]:
        """What the outcome and the eval JSON keep to repeat the run (JSON-ready)."""
        values = {k: list(v) if isinstance(v, tuple) else v for k, v in self.values.items()}
        return {
            "file": None if self.file is None else str(self.file),
            "set": list(self.sets),
            "overrides": values,
        }

    def args(self) -> list[str]:
        """The ``--set`` flags that give a child process (``kbs sim``) this same scene: every
        checked value, the file's included, so that the child builds what was checked and
        recorded even if the file changes meanwhile."""
        out: list[str] = []
        for key, value in self.values.items():
            out += ["--set", f"{key}={toml_value(value)}"]
        return out


def toml_value(value: Any) -> str:
    """A value as TOML writes it (``parse_value`` reads it back exactly: floats by ``repr``)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, tuple | list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    return repr(value)


def _replace(obj: Any, changes: dict[str, Any]) -> Any:
    """``dataclasses.replace`` through nested configs."""
    direct = {}
    for name, value in changes.items():
        if isinstance(value, dict):
            direct[name] = _replace(getattr(obj, name), value)
        else:
            direct[name] = value
    return dataclasses.replace(obj, **direct)


# --- reading ---------------------------------------------------------------------------------

_HEADER = re.compile(r"^\s*\[\s*([^\[\]]+?)\s*\]\s*(#.*)?$")
_PART = r"""(?:[A-Za-z0-9_-]+|"[^"]*"|'[^']*')"""
_ASSIGN = re.compile(rf"^\s*({_PART}(?:\s*\.\s*{_PART})*)\s*=")
_INLINE = re.compile(r"[{,]\s*([A-Za-z0-9_-]+)\s*=")


def _parts(dotted: str) -> list[str]:
    """The parts of a TOML dotted key (dots inside quotes kept), quotes and spaces stripped."""
    parts, cur, quote = [], "", ""
    for ch in dotted:
        if quote:
            quote = "" if ch == quote else quote
            cur += "" if not quote else ch
        elif ch in "\"'":
            quote = ch
        elif ch == ".":
            parts.append(cur.strip())
            cur = ""
        else:
            cur += ch
    return [*parts, cur.strip()]


def key_lines(text: str) -> dict[str, int]:
    """The line (1-based) where each dotted key of a TOML text is assigned (tables included)."""
    lines: dict[str, int] = {}
    table: list[str] = []
    for n, line in enumerate(text.splitlines(), start=1):
        if m := _HEADER.match(line):
            table = _parts(m.group(1))
            lines.setdefault(".".join(table), n)
            continue
        if m := _ASSIGN.match(line):
            key = ".".join([*table, *_parts(m.group(1))])
            lines.setdefault(key, n)
            rest = line[m.end() :]
            if rest.lstrip().startswith("{"):
                for inner in _INLINE.finditer(rest):
                    lines.setdefault(f"{key}.{inner.group(1)}", n)
    return lines


def line_of(key: str, lines: dict[str, int]) -> int | None:
    """The line of ``key``, else of its longest assigned prefix (an inline table's key)."""
    parts = key.split(".")
    for i in range(len(parts), 0, -1):
        n = lines.get(".".join(parts[:i]))
        if n is not None:
            return n
    return None


def _flatten(table: dict[str, Any], prefix: str = "") -> Iterable[tuple[str, Any]]:
    for k, v in table.items():
        if isinstance(v, dict):
            yield from _flatten(v, f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}", v


def parse_value(text: str) -> Any:
    """A ``--set`` value: a TOML value (number, array, quoted string, boolean), else the text."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


# --- checking --------------------------------------------------------------------------------


def _number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _fmt(value: Any) -> str:
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    return f"{value:g}" if isinstance(value, float) else str(value)


def _kind_name(kind: Any) -> str:
    if kind is float:
        return "a number"
    if kind is int:
        return "an integer"
    if kind is str:
        return "a string"
    args = typing.get_args(kind)
    return f"an array of {len(args)} numbers"


def _type_name(value: Any) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return f"an array of {len(value)}"
    return type(value).__name__


def convert(leaf: Leaf, value: Any) -> Any:
    """The field's value from a TOML value; ValueError saying what is wrong."""
    kind, meta = leaf.kind, leaf.meta
    if "fixed" in meta:
        raise ValueError(f"{leaf.key} is not a scene setting: {meta['fixed']} sets it")
    wrong = ValueError(
        f"{leaf.key} = {_fmt(value)}: {_kind_name(kind)} expected, not {_type_name(value)}"
    )
    if kind is float:
        if not _number(value):
            raise wrong
        out: Any = float(value)
    elif kind is int:
        if not isinstance(value, int) or isinstance(value, bool):
            raise wrong
        out = value
    elif kind is str:
        if not isinstance(value, str):
            raise wrong
        out = value
    else:  # a tuple of numbers
        n = len(typing.get_args(kind))
        if _number(value) and meta.get("scalar"):
            value = [value] * n
        if not isinstance(value, list) or len(value) != n or not all(map(_number, value)):
            raise wrong
        out = tuple(float(v) for v in value)
    if "choices" in meta and out not in meta["choices"]:
        choices = ", ".join(_fmt(c) for c in meta["choices"])
        raise ValueError(f"{leaf.key} = {_fmt(out)}: one of {choices} expected")
    if "range" in meta:
        _check_range(leaf, out)
    return out


def _check_range(leaf: Leaf, value: Any) -> None:
    lo, hi = leaf.meta["range"]
    unit = f" {leaf.meta['unit']}" if "unit" in leaf.meta else ""
    items = value if isinstance(value, tuple) else (value,)
    for i, v in enumerate(items):
        a = lo[i] if isinstance(lo, tuple) else lo
        b = hi[i] if isinstance(hi, tuple) else hi
        if not (math.isfinite(v) and a <= v <= b):
            which = f" (element {i + 1})" if isinstance(value, tuple) else ""
            raise ValueError(
                f"{leaf.key} = {_fmt(value)}{which}: out of its range {a:g} to {b:g}{unit}"
            )


def _unknown(key: str, known: dict[str, Leaf]) -> str:
    tables = sorted({k.rsplit(".", 1)[0] for k in known if "." in k})
    if key in tables:
        fields = ", ".join(k for k in known if k.startswith(key + "."))
        return f"{key} is a table: set its fields ({fields})"
    near = difflib.get_close_matches(key, list(known), n=1, cutoff=0.5)
    if not near:  # a misspelt table or a field in the wrong table: match the last part
        last = key.rsplit(".", 1)[-1]
        by_last = {k.rsplit(".", 1)[-1]: k for k in known}
        hit = difflib.get_close_matches(last, list(by_last), n=1, cutoff=0.6)
        near = [by_last[hit[0]]] if hit else []
    hint = f"; did you mean {near[0]}?" if near else ""
    return f"unknown key {key}{hint}"


def _check(task: str, raw: Iterable[tuple[str, Any, str]], problems: list[str]) -> list[Override]:
    """Checked overrides from (key, value, origin); what is wrong goes to ``problems``."""
    known = schema(task)
    out = []
    for key, value, origin in raw:
        leaf = known.get(key)
        if leaf is None:
            problems.append(f"{origin}: {_unknown(key, known)}")
            continue
        try:
            out.append(Override(key, convert(leaf, value), origin))
        except ValueError as exc:
            problems.append(f"{origin}: {exc}")
    return out


def _from_file(task: str, path: Path, problems: list[str]) -> list[tuple[str, Any, str]]:
    """(key, value, FILE:LINE) of every setting in a scene file."""
    try:
        text = path.read_text()
    except OSError as exc:
        problems.append(f"{path}: cannot read the scene file: {exc.strerror or exc}")
        return []
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"\(at line (\d+), column (\d+)\)", str(exc))
        where = f"{path}:{m.group(1)}:{m.group(2)}" if m else str(path)
        message = re.sub(r"\s*\(at line \d+, column \d+\)", "", str(exc))
        problems.append(f"{where}: not TOML: {message}")
        return []
    lines = key_lines(text)

    def at(key: str) -> str:
        n = line_of(key, lines)
        return f"{path}:{n}" if n is not None else str(path)

    named = doc.pop("task", task)
    if named != task:
        problems.append(f"{at('task')}: a scene for {_fmt(named)}, but the task is {task!r}")
    return [(k, v, at(k)) for k, v in _flatten(doc)]


def _from_sets(sets: Sequence[str], problems: list[str]) -> list[tuple[str, Any, str]]:
    out = []
    for arg in sets:
        key, eq, text = arg.partition("=")
        if not eq or not key.strip():
            problems.append(f"--set {arg}: KEY=VALUE expected (e.g. particles.count=200)")
            continue
        out.append((key.strip(), parse_value(text.strip()), f"--set {arg}"))
    return out


def load_scene(task: str, file: Path | str | None = None, sets: Sequence[str] = ()) -> Scene:
    """The checked scene of ``task`` from a scene file and ``--set`` arguments.

    Raises :class:`SceneError` listing every problem, each with its file and line or its
    ``--set`` argument, including what only the whole scene can tell (particles that do not fit
    their container, a goal above the particle count: :func:`check_scene`).
    """
    problems: list[str] = []
    path = None if file is None else Path(file)
    raw = [] if path is None else _from_file(task, path, problems)
    raw += _from_sets(sets, problems)
    overrides = _check(task, raw, problems)
    scene = Scene(task, path, tuple(sets), tuple(overrides))
    if not problems:
        origins = {o.key: o.origin for o in overrides}
        for keys, message in check_scene(task, scene.apply(CONFIGS[task]())):
            if keys[0] == "goal" and "goal" not in origins:
                continue  # the scene's own goal is a default: the run's --goal may replace it
            where = next((origins[k] for k in keys if k in origins), None)
            where = where or (str(path) if path else "--set")
            problems.append(f"{where}: {message}")
    if problems:
        raise SceneError(problems)
    return scene


# --- the whole scene -------------------------------------------------------------------------


def check_scene(task: str, cfg: Any) -> list[tuple[tuple[str, ...], str]]:
    """What no single field can tell: (keys involved, problem) for a complete config."""
    import numpy as np

    out: list[tuple[tuple[str, ...], str]] = []
    if task in ("pour", "drain"):
        lo, hi = cfg.start_distance
        if lo > hi:
            out.append((("start_distance",), f"start_distance {lo:g} > {hi:g}: [near, far]"))
        p = cfg.particles
        if cfg.goal > p.count:
            out.append((("goal", "particles.count"), f"goal {cfg.goal} > {p.count} particles"))
    if task == "pour":
        from sim.scenes.pour import _containers

        source, dest = _containers(cfg)
        p = cfg.particles
        if cfg.variant == "bottle" and p.radius >= 0.8 * source.neck_radius:
            out.append(
                (
                    ("particles.radius", "bottle.neck_radius"),
                    f"particles of {p.radius:g} m cannot leave a neck of {source.neck_radius:g} m",
                )
            )
        if cfg.variant == "bottle" and cfg.bottle.neck_radius >= cfg.source.inner_radius:
            out.append(
                (("bottle.neck_radius", "source.inner_radius"), "the neck is wider than the bottle")
            )
        out += _packs(source, p.count, p.radius, ("particles.count", "particles.radius"))
        if dest.radius <= 2 * p.radius:
            out.append((("particles.radius",), "the destination is narrower than a particle"))
    elif task == "drain":
        from sim.containers import Container

        hx, hy, h = cfg.pot_inner
        pot = Container(
            "pot", "pot", "box", h + cfg.bottom, cfg.wall, half_x=hx, half_y=hy, bottom=cfg.bottom
        )
        br, p = cfg.ball_radius, cfg.particles
        if br < 2 * p.radius:
            out.append(
                (
                    ("ball_radius", "particles.radius"),
                    f"a ball of {br:g} m is not retained among particles of {p.radius:g} m "
                    "(at least twice their radius)",
                )
            )
        if 2 * br >= min(hx, h):
            out.append((("ball_radius", "pot_inner"), f"a ball of {br:g} m does not fit the pot"))
        else:
            ball = np.array([hx - br - 0.003, 0.0, pot.floor + br + 0.0005])
            out += _packs(
                pot, p.count, p.radius, ("particles.count", "particles.radius"), [(ball, br)]
            )
    elif task == "scrape":
        bx, by, _ = cfg.board
        last = 0.09 + 0.035 * (cfg.cube_count - 1) + cfg.cube_half
        if last > 2 * by - 0.02:
            out.append(
                (
                    ("cube_count", "board"),
                    f"{cfg.cube_count} cubes do not fit on a board {2 * by:g} m long",
                )
            )
        if 2 * cfg.cube_half >= 0.035:
            out.append((("cube_half",), "cubes of that size overlap (they sit 3.5 cm apart)"))
        if cfg.cube_half >= bx:
            out.append((("cube_half", "board"), "cubes wider than the board"))
        if cfg.goal > cfg.cube_count:
            out.append((("goal", "cube_count"), f"goal {cfg.goal} > {cfg.cube_count} cubes"))
    return out


#: Volume fraction of settled spheres (random close packing is 0.64; a poured heap is looser).
SETTLED_FRACTION = 0.6


def _packs(container, count, radius, keys, skip=None) -> list[tuple[tuple[str, ...], str]]:
    """The problem, if any, of ``count`` spheres in ``container``: the builder must be able to
    place them (``pack_spheres``), and settled they must lie below its rim."""
    import numpy as np

    from sim.scenes.common import pack_spheres

    try:
        pack_spheres(container, count, radius, np.random.default_rng(0), skip=skip)
    except ValueError as exc:
        return [(keys, str(exc))]
    c = container
    if c.kind == "cup":
        area = c.sides * c.radius**2 * math.tan(math.pi / c.sides)
    else:
        area = 4.0 * c.half_x * c.half_y
    volume = count * 4.0 / 3.0 * math.pi * radius**3 / SETTLED_FRACTION
    volume += sum(4.0 / 3.0 * math.pi * r**3 for _, r in skip or ())
    top = c.floor + volume / area
    if top > c.height:
        return [
            (
                keys,
                f"{count} particles of {radius:g} m fill {c.name} to {top:.3f} m, above its rim "
                f"at {c.height:g} m",
            )
        ]
    return []
