"""A built scene at run time: MuJoCo model and data, velocity commands, measures, state fields.

How the robot is driven: every controlled joint has a large armature (``PhysicsConfig.
robot_armature``) and gravity compensation, and before each physics step its velocity is SET to
the commanded velocity (clipped to the URDF velocity limits and so that the next position stays
within the position limits); after the step its position is set to q_k + v dt. The heavy,
non-colliding chain follows the command exactly, while the held containers, rigid children of
the tool frames, move with a true velocity, so particles feel the moving walls (their friction
included). (An armature of 1e4 broke the contact solve: particles fell through the held cup; 100
holds them, measured.)

Robot contacts (issue 20): the robot's collision hulls collide with the table, the containers it
does not hold, the obstacles and the other arm (``sim.scenes.common.robot_mjspec``); the chain
still follows its command exactly, so a contact pushes what the robot touches and never the
robot. Every contact of a robot collision geom (none is intended: the grasps are excluded, the
scraping blade is a scene geom, particles are not counted) is read after each physics step;
:meth:`World.contacts` gives the last control period's, deepest per pair, and the run's totals
are ``collisions`` (control periods with a contact deeper than ``COLLISION_DEPTH``) and
``max_penetration_mm`` in the measures.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from protocol.messages import COLLISION_DEPTH
from robots import RobotSpec
from sim.config import PhysicsConfig
from sim.containers import Container

#: A command is refused when a speed exceeds this multiple of the joint's velocity limit.
HUGE_FACTOR = 10.0


@dataclass
class SceneInfo:
    """What a scene builder tells the world besides the MuJoCo model."""

    name: str
    robot: RobotSpec
    containers: dict[str, Container]  # object name -> geometry
    roles: dict[str, str]  # role ("source", "destination", ...) -> object name
    groups: dict[str, list[str]]  # particle group ("particles", "ball", "cubes") -> body names
    held: dict[str, str]  # object name -> tool frame holding it
    objects: list[str]  # bodies whose poses go into the State
    params: dict = field(default_factory=dict)  # scene facts for State.scene (radii, goal, ...)
    floor_z: float = 0.0
    table_top: float = 0.0
    #: held object's body -> every tool frame gripping it (default: ``held``'s one frame)
    grasps: dict[str, list[str]] = field(default_factory=dict)


class CommandError(ValueError):
    """A command that the sim refuses (the robot then holds still)."""


class World:
    """Steps one scene; see the module docstring for how commands act on the robot."""

    def __init__(self, model, data, info: SceneInfo, physics: PhysicsConfig) -> None:
        self.model, self.data, self.info, self.physics = model, data, info, physics
        spec = info.robot
        self.joint_names = list(spec.controlled_joints)
        jids = [model.joint(j).id for j in self.joint_names]
        self.qadr = np.array([model.jnt_qposadr[j] for j in jids])
        self.dadr = np.array([model.jnt_dofadr[j] for j in jids])
        self.lo = np.array([spec.position_limits[j][0] for j in self.joint_names])
        self.hi = np.array([spec.position_limits[j][1] for j in self.joint_names])
        self.vmax = np.array([spec.velocity_limits[j] for j in self.joint_names])
        self.command = np.zeros(len(self.joint_names))
        self.group_bodies = {
            g: np.array([model.body(b).id for b in names], dtype=int)
            for g, names in info.groups.items()
        }
        self.object_bodies = {
            o: model.body(info.containers[o].body if o in info.containers else o).id
            for o in info.objects
        }
        self._radii = {
            g: float(model.geom_size[model.body_geomadr[ids[0]]][0])
            for g, ids in self.group_bodies.items()
        }
        self._radius_any = min(self._radii.values(), default=0.005)
        self._body_ids = {
            name: model.body(name).id
            for name in {c.body for c in info.containers.values()} | set(info.objects)
        }
        self._init_contacts()
        self._leaked: dict[str, np.ndarray] = {}
        self._inside_before: dict[tuple[str, str], np.ndarray] = {}
        #: bodies in a wall that entered it from inside (a leak once they reach its outer face)
        self._in_wall: dict[tuple[str, str], np.ndarray] = {}
        self.reset_leaks()

    def reset_leaks(self) -> None:
        """Forget past leaks (after settling, before t = 0)."""
        self._leaked = {g: np.zeros(len(ids), dtype=bool) for g, ids in self.group_bodies.items()}
        self._inside_before = {}
        self._in_wall = {}
        self.leak_log: list[tuple[float, str, int, str]] = []
        self.collisions = 0
        self.max_penetration = 0.0
        self._period: dict[tuple[int, int], float] = {}
        self._last_period: dict[tuple[int, int], float] = {}

    # --- commands ---------------------------------------------------------------------------

    def set_command(self, names: list[str], qd: np.ndarray) -> None:
        """Validate and store a joint velocity command; raise :class:`CommandError` if bad.

        Joints not named keep zero velocity. Unknown joints, non-finite values or speeds above
        ``HUGE_FACTOR`` times a joint's limit are refused as a whole, and the robot stops.
        """
        qd = np.asarray(qd, dtype=float)
        try:
            if qd.shape != (len(names),):
                raise CommandError(f"{len(names)} joint names but qd has shape {qd.shape}")
            index = {n: i for i, n in enumerate(self.joint_names)}
            unknown = [n for n in names if n not in index]
            if unknown:
                raise CommandError(f"unknown joints {unknown[:5]}")
            if len(set(names)) != len(names):
                raise CommandError("a joint is named twice")
            if not np.all(np.isfinite(qd)):
                raise CommandError("qd contains NaN or infinity")
            cmd = np.zeros(len(self.joint_names))
            cmd[[index[n] for n in names]] = qd
            over = np.abs(cmd) > HUGE_FACTOR * self.vmax
            if np.any(over):
                worst = [self.joint_names[i] for i in np.flatnonzero(over)][:3]
                raise CommandError(f"speeds far above the velocity limits on {worst}")
        except CommandError:
            self.command[:] = 0.0
            raise
        self.command = np.clip(cmd, -self.vmax, self.vmax)

    def hold(self) -> None:
        """Stop the robot (zero velocity)."""
        self.command[:] = 0.0

    # --- stepping ---------------------------------------------------------------------------

    def step(self, n: int = 1) -> None:
        """Advance ``n`` physics steps with the current command.

        Per step: v = clip(v_cmd, (q_lo - q)/dt, (q_hi - q)/dt), qvel[robot] = v, mj_step,
        then q[robot] = q + v dt exactly (the heavy chain barely moves under contact forces, and
        this removes even that drift).
        """
        import mujoco

        m, d, dt = self.model, self.data, self.model.opt.timestep
        for _ in range(n):
            q = d.qpos[self.qadr]
            v = np.clip(self.command, (self.lo - q) / dt, (self.hi - q) / dt)
            d.qvel[self.dadr] = v
            mujoco.mj_step(m, d)
            # exact integration of the command, whatever the contacts did within the step
            d.qpos[self.qadr] = q + v * dt
            d.qvel[self.dadr] = v
            self._track_leaks()
            self._track_contacts()

    def advance(self, period: float) -> None:
        """Advance one control period (a whole number of physics steps); count it as a
        collision when a robot contact within it went deeper than ``COLLISION_DEPTH``."""
        self._period = {}
        self.step(self.steps_per(period))
        self._last_period = self._period
        deepest = max(self._period.values(), default=0.0)
        if deepest > COLLISION_DEPTH:
            self.collisions += 1
        self.max_penetration = max(self.max_penetration, deepest)

    def steps_per(self, period: float) -> int:
        """Physics steps in one control period."""
        return max(1, round(period / self.model.opt.timestep))

    # --- reading ----------------------------------------------------------------------------

    @property
    def time(self) -> float:
        """Sim time in seconds."""
        return float(self.data.time)

    def q(self) -> np.ndarray:
        """Controlled joint positions, in ``joint_names`` order."""
        return self.data.qpos[self.qadr].copy()

    def qd(self) -> np.ndarray:
        """Controlled joint velocities."""
        return self.data.qvel[self.dadr].copy()

    def positions(self, group: str) -> np.ndarray:
        """World positions (n, 3) of a particle group's bodies."""
        return self.data.xpos[self.group_bodies[group]]

    def pose(self, body_id: int) -> tuple[np.ndarray, np.ndarray]:
        """(position, rotation matrix) of a body."""
        return self.data.xpos[body_id], self.data.xmat[body_id].reshape(3, 3)

    def container_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """World pose of a container's frame."""
        return self.pose(self._body_id(self.info.containers[name].body))

    def frame_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """World pose of any body (tool frames are bodies)."""
        return self.pose(self._body_id(name))

    def objects(self) -> dict[str, dict[str, list[float]]]:
        """Poses of the published objects: pos [x, y, z], quat [w, x, y, z]."""
        out = {}
        for name, bid in self.object_bodies.items():
            out[name] = {
                "pos": [float(v) for v in self.data.xpos[bid]],
                "quat": [float(v) for v in self.data.xquat[bid]],
            }
        return out

    def inside(self, container: str, group: str, margin: float = 0.0) -> np.ndarray:
        """Mask of a group's bodies inside a container's inner volume."""
        c = self.info.containers[container]
        pos, rot = self.container_pose(container)
        return c.inside(c.local(self.positions(group), pos, rot), margin)

    def _track_leaks(self) -> None:
        """Remember bodies that went through a wall, fell through the table, or got lost.

        Through a wall: from inside a container (at the previous check, or into its wall since)
        to beyond the wall's outer face where nothing leaves normally; a body pressed into a wall
        that comes back is no leak (``Container.wall_crossings``). Checked after every physics
        step (a bouncing particle can leave over the rim and fall below it within one control
        period). The first reason per body goes to ``leak_log`` as (t, group, index, reason).
        """
        for g, ids in self.group_bodies.items():
            p = self.data.xpos[ids]
            lost = ~np.all(np.isfinite(p), axis=1) | (np.abs(p) > 50.0).any(axis=1)
            lost |= p[:, 2] < self.info.floor_z - 0.02
            self._flag(g, lost, "lost")
            self._flag(g, self._under_table(p), "through the table")
            r = self._radius(g)
            for name, c in self.info.containers.items():
                pos, rot = self.pose(self._body_ids[c.body])
                local = c.local(p, pos, rot)
                now_in = c.inside(local)
                key = (g, name)
                was_in = self._inside_before.get(key)
                if was_in is not None:
                    entered = was_in | self._in_wall.get(key, False)
                    crossed, self._in_wall[key] = c.wall_crossings(local, entered, 4 * r)
                    self._flag(g, crossed, f"through {name}")
                self._inside_before[key] = now_in

    def _init_contacts(self) -> None:
        """Which geoms are the robot's collision geoms, and what their contacts count as."""
        from sim.containers import ROBOT_COLLISION_GROUP

        m = self.model
        collides = (m.geom_contype != 0) | (m.geom_conaffinity != 0)
        self._robot_geom = (m.geom_group == ROBOT_COLLISION_GROUP) & collides
        held = np.zeros(m.nbody, dtype=bool)  # held objects move with the robot: its side
        for obj in self.info.held:
            held[
                self._body_id(
                    self.info.containers[obj].body if obj in self.info.containers else obj
                )
            ] = True
        self._robot_geom |= held[m.geom_bodyid]
        loose = np.zeros(m.nbody, dtype=bool)
        for ids in self.group_bodies.values():
            loose[ids] = True
        self._loose_geom = loose[m.geom_bodyid]  # particles, balls, cubes: not counted
        self._any_robot = bool(self._robot_geom.any())

    def _track_contacts(self) -> None:
        """Deepest penetration per (robot geom, other geom) pair in this control period."""
        n = self.data.ncon
        if not n or not self._any_robot:
            return
        c = self.data.contact
        g = np.asarray(c.geom[:n])
        dist = np.asarray(c.dist[:n])
        r0, r1 = self._robot_geom[g[:, 0]], self._robot_geom[g[:, 1]]
        hit = (r0 | r1) & ~self._loose_geom[g[:, 0]] & ~self._loose_geom[g[:, 1]]
        for i in np.flatnonzero(hit):
            a, b = (int(g[i, 0]), int(g[i, 1])) if r0[i] else (int(g[i, 1]), int(g[i, 0]))
            depth = max(0.0, -float(dist[i]))
            if depth >= self._period.get((a, b), -1.0):
                self._period[(a, b)] = depth

    def contacts(self) -> list[dict]:
        """The last control period's robot contacts, deepest per pair of bodies: ``{"robot":
        robot body, "other": body, "kind": "self" (the other arm) | "env", "depth": m}``."""
        import mujoco

        m = self.model
        best: dict[tuple[int, int], float] = {}
        for (a, b), depth in self._last_period.items():
            key = (int(m.geom_bodyid[a]), int(m.geom_bodyid[b]), bool(self._robot_geom[b]))
            best[key] = max(best.get(key, 0.0), depth)

        def name(i: int) -> str:
            return mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, i) or f"body{i}"

        return [
            {
                "robot": name(a),
                "other": name(b),
                "kind": "self" if own else "env",
                "depth": min(d, 1.0),
            }
            for (a, b, own), d in sorted(best.items())
        ]

    def _flag(self, group: str, mask: np.ndarray, reason: str) -> None:
        new = mask & ~self._leaked[group]
        if new.any():
            for i in np.flatnonzero(new):
                self.leak_log.append((self.time, group, int(i), reason))
            self._leaked[group] |= new

    def _body_id(self, name: str) -> int:
        """Body id by name, cached (name lookups are slow in the bindings)."""
        if name not in self._body_ids:
            self._body_ids[name] = self.model.body(name).id
        return self._body_ids[name]

    def _radius(self, group: str) -> float:
        """Size of a group's bodies (sphere radius, cube half side)."""
        return self._radii[group]

    def _under_table(self, p: np.ndarray) -> np.ndarray:
        """Bodies below the table top but within its footprint: fell through it."""
        t = self.info.params.get("table")
        if not t:
            return np.zeros(len(p), dtype=bool)
        cx, cy, hx, hy = t["center"][0], t["center"][1], t["half"][0], t["half"][1]
        within = (np.abs(p[:, 0] - cx) < hx - 0.01) & (np.abs(p[:, 1] - cy) < hy - 0.01)
        depth = self.info.table_top - p[:, 2]
        return within & (depth > 3 * self._radius_any) & (depth < 0.2)

    def leaked(self, group: str = "particles") -> int:
        """Bodies of a group that have ever leaked (see :meth:`_track_leaks`)."""
        return int(self._leaked[group].sum()) if group in self._leaked else 0

    def measures(self) -> dict[str, float]:
        """Ground-truth counts from geometry (see the scene's ``measure`` for its own terms)."""
        from sim.measures import measure

        out = measure(self)
        out["collisions"] = float(self.collisions)
        out["max_penetration_mm"] = round(1000.0 * self.max_penetration, 3)
        return out
