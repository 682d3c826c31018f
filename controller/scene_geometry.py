"""What the controller takes from the sim's scene besides SEMINT's facts.

- :func:`read_setup`: what the first state fixes for the whole run: which object is the source
  and which the destination, the substance and how many of it there are, the world placements
  the servo measures its grasp offsets from, and the joint order of the state;
- :func:`static_facts`: the task's static facts with those names filled in;
- :func:`gripper_points`: the free hand's tool point (the eq. 3 frames'), for SEMINT's contact
  facts;
- :func:`servo_hints`: the directions ``moveTowards`` (source -> destination, horizontal) and
  ``rotateTowards`` (the sign of the pouring corner's angle to the destination) follow.

Pure functions of the state, the robot model and the task; no bus, no state between calls.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from controller.config import TaskConfig
from controller.model import RobotModel
from controller.semint.adapter import placement, roles_of
from controller.semint.config import SemintConfig
from controller.semint.context import Context, Memory
from controller.semint.opening import corner_angle
from controller.semint.scene import Scene
from controller.servo import Hints


@dataclass(frozen=True)
class Setup:
    """What the first state of a run fixes until the run ends."""

    source: str
    destination: str
    #: the poured substance: ``State.particles`` group of the counts and flow facts
    substance: str
    #: how many of the substance there are (the sim's count, else the points of the first state)
    total: int
    #: for each joint of the model (command order), its index in the state's ``joint_names``
    joint_index: np.ndarray
    #: world placements of the state's objects (grasp offsets, tilt direction)
    objects: dict[str, pin.SE3]
    #: object -> tool frame that really holds it, from the sim (None: not said)
    held: dict[str, str] | None
    #: the state's joint names, in its order (the run's later states must keep it)
    joint_names: list[str] = field(default_factory=list)

    def joint_positions(self, state: Any) -> np.ndarray:
        """The state's joint positions in the model's command order."""
        return np.asarray(state.q, dtype=float)[self.joint_index]


def read_setup(state: Any, model: RobotModel, substance: str) -> Setup:
    """The run's :class:`Setup` from its first state.

    ``substance`` is the task's default; ``State.scene["substance"]`` overrides it when the state
    has particles of that name. Raises ``ValueError`` when the roles, a joint of the model or an
    object pose is missing (the service reports it and waits for a usable state).
    """
    source, destination = roles_of(state.scene)
    named = state.scene.get("substance")
    if isinstance(named, str) and named in state.particles:
        substance = named
    joint_index = np.array([list(state.joint_names).index(j) for j in model.joint_names])
    objects = {n: placement(p) for n, p in state.objects.items()}
    held = state.scene.get("held") if isinstance(state.scene.get("held"), dict) else None
    pts = state.particles.get(substance)
    counts = state.scene.get("counts", {})
    given = counts.get(substance) if isinstance(counts, dict) else None
    total = int(given) if isinstance(given, int) else (len(pts) if pts is not None else 0)
    names = list(state.joint_names)
    return Setup(source, destination, substance, total, joint_index, objects, held, names)


def static_facts(task: TaskConfig, setup: Setup) -> list[str]:
    """The task's static facts (``Container({source})``, ...) with the run's names."""
    names = {
        "source": setup.source,
        "destination": setup.destination,
        "substance": setup.substance,
        "ball": "ball",
    }
    return [s.format(**names) for s in task.static]


def gripper_points(model: RobotModel, task: TaskConfig) -> dict[str, np.ndarray]:
    """Tool points of the eq. (3) frames' arms (the free hand), world coordinates.

    The model's kinematics must be up to date (``model.update(q)``).
    """
    out = {}
    for f in task.frames:
        if f.equation == "eq3":
            for arm in f.arms:
                out["gripper"] = model.placement(model.tool_frames[arm]).translation
    return out


def servo_hints(scene: Scene, semint: SemintConfig, memory: Memory) -> Hints:
    """Directions for ``moveTowards`` and ``rotateTowards`` from the scene (in C).

    ``towards``: the horizontal unit vector source -> destination (None when they are above one
    another); ``rotate_sign``: for a source with edges, the sign of the angle from its pouring
    corner (its lowest rim point) to the destination, 0 otherwise. ``memory`` is SEMINT's, which
    a measuring context needs; the angle itself is the geometry of this scene.
    """
    d = scene.destination.pos[:2] - scene.source.pos[:2]
    n = float(np.linalg.norm(d))
    towards = np.array([d[0] / n, d[1] / n, 0.0]) if n > 1e-9 else None
    sign = 0.0
    if scene.has_edges:
        ctx = Context(scene, semint, memory)
        sign = float(np.sign(corner_angle(ctx)))
    return Hints(towards=towards, rotate_sign=sign)
