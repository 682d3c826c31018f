"""SEMINT's geometric thresholds relative to the scene's sizes, not to the default cup's.

Each geometric threshold was tuned (or published) in one scene per task; in another scene it is
``value * (size / reference)``: the configured value times the ratio of one size of this scene
(read from the first ``State.scene``) to the same size of the task's default scene. On the
default scene the ratio is ``x / x == 1.0`` exactly, so the thresholds, and the runs, are bit for
bit what they were. Which size each threshold follows, and why, is in ``docs/theories.md``
("Thresholds relative to the scene"). A size the state does not give leaves its thresholds as
configured.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

from controller.semint.adapter import roles_of
from controller.semint.config import SemintConfig

#: threshold -> the size it is relative to (names of :func:`sizes_of`)
RELATIVE: dict[str, str] = {
    # the authors' own near (their rule 15a): within the source's larger dimension
    "near_m": "source_size",
    # room for the tilting source over the destination: the source's larger dimension
    "far_above_m": "source_size",
    # lined up with the destination: a tenth of its opening's radius
    "placement_tolerance_m": "destination_opening",
    # the lip zone of the particles about to leave: 1.5 particle diameters
    "leaving_lip_m": "particle_radius",
    # the ball near the pouring corner, and rolling towards it: the pot's opening half width
    "close_to_opening_m": "source_opening",
    "approach_within_m": "source_opening",
    # the ball up at the rim's level: about its own radius below the opening's plane
    "at_rim_m": "ball_radius",
    # the ball near the rim's edges: its own radius and a particle diameter from them
    "close_to_rim_m": "ball_radius",
    # ... and away from them again: down near the floor, whose depth is the pot's
    "close_to_rim_release_m": "source_depth",
    # ... and down again: deeper than it lies on the pile, less than on the floor (pot depth)
    "at_rim_release_m": "source_depth",
}

#: The sizes of each task's default scene (``sim/config.py``), as :func:`sizes_of` reads them
#: from its first state (``tests/controller/test_relative.py`` checks they are the sim's).
REFERENCE: dict[str, dict[str, float]] = {
    "pour": {
        "source_size": 0.16,
        "source_opening": 0.035,
        "source_depth": 0.13,
        "destination_opening": 0.05,
        "particle_radius": 0.005,
    },
    "drain": {
        "source_size": 0.18,
        "source_opening": 0.06,
        "source_depth": 0.07,
        "destination_opening": 0.09,
        "particle_radius": 0.005,
        "ball_radius": 0.015,
    },
    "scrape": {"source_size": 0.36, "destination_opening": 0.1},
}


def _num(value: Any) -> float | None:
    return float(value) if isinstance(value, int | float) and not isinstance(value, bool) else None


def sizes_of(scene: Mapping[str, Any]) -> dict[str, float]:
    """The sizes thresholds follow, from ``State.scene`` (those it gives).

    ``source_size``: the source's larger dimension (rim height or inner width; a board's
    length); ``source_opening``: its opening's radius (half width); ``source_depth``: rim height
    above the inner floor; ``destination_opening``: the destination opening's radius;
    ``particle_radius``, ``ball_radius``: from ``params``.
    """
    out: dict[str, float] = {}
    try:
        src, dst = roles_of(scene)
    except ValueError:
        return out
    containers = scene.get("containers") or {}
    s, d = containers.get(src) or {}, containers.get(dst) or {}
    if "half" in s:  # a board: its length
        out["source_size"] = 2.0 * max(float(v) for v in s["half"][:2])
    elif (rim := _num(s.get("rim_height"))) is not None:
        if s.get("kind") == "box":
            width = 2.0 * max(float(s["half_x"]), float(s["half_y"]))
        else:
            width = 2.0 * float(s.get("radius", 0.0))
        out["source_size"] = max(rim, width)
        if (floor := _num(s.get("floor"))) is not None:
            out["source_depth"] = rim - floor
    if (v := _num(s.get("opening_radius"))) is not None:
        out["source_opening"] = v
    if (v := _num(d.get("opening_radius"))) is not None:
        out["destination_opening"] = v
    params = scene.get("params") if isinstance(scene.get("params"), Mapping) else {}
    for name in ("particle_radius", "ball_radius"):
        if (v := _num(params.get(name))) is not None:
            out[name] = v
    return out


def relative_to_scene(
    config: SemintConfig, scene: Mapping[str, Any], task: str
) -> tuple[SemintConfig, dict[str, float]]:
    """``config`` with its geometric thresholds scaled to ``scene``; also the ratios used.

    ``at_rim_release_m`` stays at least ``at_rim_m`` (the hysteresis must not invert).
    """
    reference = REFERENCE.get(task, {})
    sizes = sizes_of(scene)
    ratios = {
        size: sizes[size] / reference[size]
        for size in set(RELATIVE.values())
        if size in sizes and size in reference and reference[size] > 0
    }
    ratios = {k: r for k, r in ratios.items() if math.isfinite(r) and r > 0}
    changes = {
        name: getattr(config, name) * ratios[size]
        for name, size in RELATIVE.items()
        if size in ratios
    }
    out = dataclasses.replace(config, **changes)
    if out.at_rim_release_m < out.at_rim_m:
        out = dataclasses.replace(out, at_rim_release_m=out.at_rim_m)
    return out, ratios
