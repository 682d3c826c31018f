"""One control tick: active primitives -> desired twists (eq. 1, 3) -> full-body QP (eq. 2).

:class:`Servo` is set up once from the first state (:meth:`Servo.start`): the common reference
frame C (the robot base's heading at the start, z up), the grasp offsets gripper -> object centre
(the object is welded to the gripper, so the offset measured once holds for the whole run) and
the tilt direction n_t (left or right, from where the source starts). Each :meth:`Servo.tick`
then runs kinematics, builds the task rows and limits, and solves the QP. With collision
avoidance (``[collision]``, :meth:`Servo.avoid` from the first state's scene), each tick adds a
velocity-damper row per close pair of shapes (``controller/collision.py``).
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from controller.collision import CollisionScene, Proximity, warm
from controller.config import FrameConfig, TaskConfig
from controller.limits import collision_rows
from controller.limits.joint import JointBounds
from controller.model import RobotModel
from controller.qp import FullBodyQP
from controller.tasks import FrameTwistTask
from controller.tasks.clearance import clearance_rows
from controller.twist import (
    boolean_set,
    eq1_twist,
    eq3_twist,
    primitive_name,
    tilt_back_choice,
    tilt_direction,
)

log = logging.getLogger("kbs.controller")


def yaw_rotation(yaw: float) -> np.ndarray:
    """Rotation about +z by ``yaw`` (rad)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class Hints:
    """Scene-dependent directions for the special tokens (in C): ``w+`` and ``r~``; and whether
    a negative tilt turns about n_t and then straight up whatever the frame's ``tilt_back_axis``
    (the safe posture: it must reach upright, not the nearest point of n_t's circle)."""

    towards: np.ndarray | None = None
    rotate_sign: float = 0.0
    upright_back: bool = False


@dataclass(frozen=True)
class TickResult:
    """A tick's command and what led to it (twists in C, per frame; unknown primitives)."""

    qdot: np.ndarray
    twists: dict[str, np.ndarray]
    unknown: list[str]
    status: str
    active: dict[str, list[str]] = field(default_factory=dict)
    #: the close pairs that got a damper row this tick
    close: list[Proximity] = field(default_factory=list)


class Servo:
    """Primitives to joint velocities for one robot and one task."""

    def __init__(self, model: RobotModel, task: TaskConfig, dt: float) -> None:
        if dt <= 0:
            raise ValueError(f"control period must be positive, got {dt}")
        self.model, self.task, self.dt = model, task, dt
        for f in task.frames:
            missing = [a for a in f.arms if a not in model.tool_frames]
            if missing:
                raise ValueError(f"frame {f.name!r}: robot has no arm {missing}")
        weights = np.array([task.weight_of(j) for j in model.joint_names])
        self.qp = FullBodyQP(weights)
        #: velocity, position and acceleration limits, their constants computed once
        self._bounds = JointBounds(
            model.v_max, model.q_lower, model.q_upper, dt, task.position_gain, task.acceleration
        )
        self.R_wc = np.eye(3)
        self.n_t = np.array([1.0, 0.0, 0.0])
        self.tasks: dict[str, list[FrameTwistTask]] = {}
        #: frame -> (the model's kinematics version, its placement in C then)
        self._placed_c: dict[str, tuple[int, pin.SE3]] = {}
        self.qdot = np.zeros(model.nv)
        self.started = False
        #: the run's collision model (None: no avoidance, or not built yet)
        self.collision: CollisionScene | None = None
        self._collision_args: tuple | None = None
        if task.collision.enabled:
            warm(model.description)
        #: object -> tool frame holding it (``start``: the sim's word, else the frame's arm)
        self.holders: dict[str, str] = {}

    def avoid(self, scene: Mapping, objects: Mapping, q: np.ndarray) -> bool:
        """Collision avoidance for this run, from the first state's ``scene`` and ``objects``
        (``State.scene``, ``State.objects``) at joint positions ``q``; False when
        ``[collision]`` is off. The model is built at the next :meth:`tick` (after the first
        facts went out: its ~0.1 s must not count as the reasoner's answer time)."""
        self.collision = None
        self._collision_args = None
        if not self.task.collision.enabled:
            return False
        scene = dict(scene)
        if "held" not in scene:  # an old sim: each frame's object is held by its first arm
            scene["held"] = dict(self.holders)
        self._collision_args = (scene, dict(objects), np.asarray(q, dtype=float).copy())
        return True

    def _build_collision(self) -> None:
        """The pending :meth:`avoid`'s collision model."""
        scene, objects, q = self._collision_args
        self._collision_args = None
        c = self.task.collision
        self.collision = CollisionScene(
            self.model.description,
            scene,
            objects,
            q,
            c.pairs,
            c.influence,
            c.max_pairs,
            c.exclude,
            c.safety,
        )
        log.info("collision avoidance: %d candidate pairs", self.collision.pairs)

    def start(
        self,
        q: np.ndarray,
        objects: Mapping[str, pin.SE3],
        source: str | None = None,
        destination: str | None = None,
        held: Mapping[str, str] | None = None,
    ) -> None:
        """Fix the common frame, the grasp offsets and n_t from the first state.

        ``objects`` are world placements by name; ``source``/``destination`` name the roles.
        A frame whose object is not given is the gripper's tool frame itself. ``held`` (object ->
        tool frame, from the sim) says which gripper really holds an object: the other arms of
        that frame follow with slack weights a hundred times lower, so they never pull the
        object off its desired twist when they cannot keep up.
        """
        m = self.model
        q = np.asarray(q, dtype=float)
        m.update(q)
        yaw = float(q[m.joint_names.index("base_yaw")]) if "base_yaw" in m.joint_names else 0.0
        self.R_wc = yaw_rotation(yaw)
        roles = {"source": source, "destination": destination}
        self.tasks = {}
        self._placed_c.clear()
        self.holders = {}
        for f in self.task.frames:
            obj_name = roles.get(f.object, f.object) if f.object else None
            holder = (held or {}).get(obj_name or "")
            arms = sorted(f.arms, key=lambda a: m.description.tool_frames[a] != holder)
            if obj_name is not None and obj_name in objects:
                self.holders[obj_name] = holder or m.description.tool_frames[arms[0]]
            rows = []
            for arm in arms:
                fid = m.tool_frames[arm]
                if obj_name is not None and obj_name in objects:
                    offset = m.placement(fid).actInv(objects[obj_name])
                else:
                    offset = pin.SE3.Identity()
                scale = 0.01 if holder and m.description.tool_frames[arm] != holder else 1.0
                rows.append(
                    FrameTwistTask(fid, offset, f.linear_weight * scale, f.angular_weight * scale)
                )
            self.tasks[f.name] = rows
        if source in objects and destination in objects:
            src_c = self.R_wc.T @ objects[source].translation
            dst_c = self.R_wc.T @ objects[destination].translation
            self.n_t = tilt_direction(src_c[:2], dst_c[:2])
        self.qdot = np.zeros(m.nv)
        self.started = True

    def frame_placement_c(self, frame: str) -> pin.SE3:
        """Placement of a controlled frame (its first arm's) in C, after kinematics (once per
        kinematics update: read it, never write it)."""
        version = self.model.version
        cached = self._placed_c.get(frame)
        if cached is not None and cached[0] == version:
            return cached[1]
        T = self.tasks[frame][0].placement(self.model)
        T_c = pin.SE3(self.R_wc.T @ T.rotation, self.R_wc.T @ T.translation)
        self._placed_c[frame] = (version, T_c)
        return T_c

    def _twist_c(
        self, f: FrameConfig, b: Mapping[str, float], hints: Hints, done: dict[str, np.ndarray]
    ) -> np.ndarray:
        """Desired twist of frame ``f`` in C (eq. 1 or eq. 3, plus the followed frame's motion)."""
        T = self.frame_placement_c(f.name)
        g = self.task.gains
        if f.equation == "eq1":
            n_z = T.rotation[:, 2] if f.rotation_axis == "object_z" else np.array([0, 0, 1.0])
            # the tilt-back axis matters only while decreaseTilting is active (a negative net tilt)
            upright = hints.upright_back or f.tilt_back_axis == "n_t_then_upright"
            back = None
            if upright and b["t-"] > 0.0:
                back = tilt_back_choice(T.rotation[:, 2], self.n_t)
            xi = eq1_twist(b, g, self.n_t, n_z, hints.towards, hints.rotate_sign, back)
        else:
            xi = eq3_twist(b, g, self._push_axis(f, hints))
        if f.follow is not None and f.follow in done:
            lead = done[f.follow]
            r = T.translation - self.frame_placement_c(f.follow).translation
            xi = xi + np.concatenate([lead[:3] + np.cross(lead[3:], r), lead[3:]])
        return xi

    def _push_axis(self, f: FrameConfig, hints: Hints) -> np.ndarray:
        """n_p of eq. (3): an axis of the followed frame (the board), signed towards the target."""
        lead = f.follow or self.task.frames[0].name
        axis = self.frame_placement_c(lead).rotation[:, "xyz".index(f.push_axis)]
        if hints.towards is not None and float(axis[:2] @ hints.towards[:2]) < 0.0:
            axis = -axis
        return axis

    def tick(
        self, q: np.ndarray, primitives: Iterable[str], hints: Hints | None = None
    ) -> TickResult:
        """Joint velocities (command order) realising the active primitives at positions ``q``."""
        if not self.started:
            raise RuntimeError("Servo.start must be called with the first state before tick")
        m, hints = self.model, hints or Hints()
        q = np.asarray(q, dtype=float)
        m.update(q)
        prims = list(primitives)
        known_anywhere = self.task.primitive_names
        twists: dict[str, np.ndarray] = {}
        active: dict[str, list[str]] = {}
        rows = []
        for f in self.task.frames:
            b, unknown_here = boolean_set(prims, f.primitives)
            active[f.name] = [p for p in prims if p not in unknown_here]
            xi_c = self._twist_c(f, b, hints, twists)
            twists[f.name] = xi_c
            xi_w = np.concatenate([self.R_wc @ xi_c[:3], self.R_wc @ xi_c[3:]])
            rows.extend(t.rows(m, xi_w) for t in self.tasks[f.name])
        unknown = [p for p in prims if _name(p) not in known_anywhere]
        lo, hi = self._bounds(q, self.qdot)
        close: list[Proximity] = []
        ineq = None
        if self._collision_args is not None:
            self._build_collision()
        if self.collision is not None:
            c = self.task.collision
            close = self.collision.close_pairs(q)
            if close:
                ineq = collision_rows(m, close, c.safety, c.influence, c.speed, c.slack_weight)
                lift = (
                    clearance_rows(m, close, c.lift_speed, c.lift_max, c.lift_weight)
                    if c.lift_speed > 0
                    else None
                )
                if lift is not None:
                    rows.append(lift)
        sol = self.qp.solve(rows, lo, hi, ineq)
        self.qdot = sol.qdot
        return TickResult(
            qdot=sol.qdot,
            twists=twists,
            unknown=unknown,
            status=sol.status,
            active=active,
            close=close,
        )

    def stop(self) -> np.ndarray:
        """Zero command (safe stop); the next tick ramps up from rest."""
        self.qdot = np.zeros(self.model.nv)
        return self.qdot.copy()


def _name(primitive: str) -> str:
    """Primitive name without arguments (tolerant: bad literals yield themselves)."""
    try:
        return primitive_name(primitive)
    except ValueError:
        return primitive
