"""Distances between the robot's collision shapes and the scene's, for collision avoidance.

The controller owns a MuJoCo model of its own (never the sim's): the processed URDF's collision
geoms (the convex hulls of the PR2's 32 meshes, exactly the shapes the sim collides), the held
objects as shapes on the tool frames holding them, and the scene the first state describes:
``State.scene["statics"]`` (the table's board and legs, the obstacles) and the containers not
held, each a cylinder around its polygonal walls (a box for box containers). Every shape
belongs to one group:

    right_arm, left_arm   the bodies an arm's first joint moves (hands included)
    body                  the other robot bodies (base, torso, head)
    held                  the held objects (they move with the hands holding them)
    statics               the fixed boxes and cylinders of the scene
    containers            the containers not held (the destination)

and ``[collision].pairs`` in the task config lists which groups are checked against which, each
with the task's d_s and d_i or its own (``[a, b, d_s, d_i]``: the hand holding the source nears
the destination's rim when it pours); a hand is never checked against the object it holds (the
holding arm's shapes within ``HAND_REACH`` of it at the start pose: its hand; the rest of that
arm is, if the config pairs the arm with ``held``), and ``[collision].exclude`` drops pairs of
links by name.
:meth:`CollisionScene.close_pairs` runs, per tick:

1. ``mj_kinematics`` at the tick's joint positions (the same tree as pinocchio's: one URDF);
2. the broad phase, a lower bound of every candidate pair's distance against the influence
   distance d_i. At the first call, bounding spheres: each robot shape is the sphere around its
   bounding box (centre c_a, radius r_a); against a scene shape, a box or the box around a
   cylinder (centre c_b, rotation R_b, half sizes h_b), the bound is
   |max(|R_b^T (c_a - c_b)| - h_b, 0)| - r_a; between two robot shapes, |c_a - c_b| - r_a - r_b.
   Afterwards, the temporal bound: the pair's last bound or distance less how far either shape
   can have moved since (its sphere centre's displacement plus 2 sin(theta/2) r_a for a
   rotation by theta), a handful of operations on the 35 shapes instead of the 228 pairs; a
   pair found beyond d_i is measured once more up to d_i + 0.2 m for that bound. A pair is
   measured only when its bound is under d_i, so the answers are the same as measuring every
   pair the spheres leave, with ~8 narrow phases a tick instead of ~26 (the bench);
3. the narrow phase for the pairs left: ``mj_geomDistance`` (GJK on the hulls), the signed
   distance d and the witness points p_a (on the robot side) and p_b;
4. the ``max_pairs`` closest pairs with d < d_i, as :class:`Proximity` (d, the points, the unit
   normal n from p_b to p_a, and the bodies, i.e. the pinocchio frames the points move with).

Why MuJoCo and not coal (pinocchio's ``GeometryModel``, also installed): on the same convex
hulls, measured on the PR2 (one core, ``/tmp`` script in the issue 20 report), a gripper palm
against a box took 25 us in MuJoCo and 22 us in coal, a forearm against the other forearm
10 us against 57 us (and 30 to 220 us with coal's cached-guess functor); MuJoCo also gives the
very hulls and distances the sim's contacts use, so "the QP kept 3 cm" and "the sim saw no
contact" are statements about one geometry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from robots import RobotSpec, grip

GROUPS = ("right_arm", "left_arm", "body", "held", "statics", "containers")
#: Groups whose shapes move with the robot (the ``a`` side of a pair).
ROBOT_GROUPS = ("right_arm", "left_arm", "body", "held")
#: How much nearer than its start distance a pair that starts inside d_s may come (m).
START_MARGIN = 0.005
#: The holding arm's shapes this near a held object at the start pose are its hand (m): never
#: checked against it (they touch it, and move with it). The rest of the arm is: a tilted pot
#: was pressed 90-230 mm into the right shoulder and forearm of the arm holding it.
HAND_REACH = 0.03
#: How far beyond the reach a pair's lower bound must be for its narrow phase to be skipped (m):
#: well above GJK's tolerance, so a skipped pair is one ``mj_geomDistance`` puts beyond it too.
_SKIP_MARGIN = 1.0e-4
#: How far beyond the reach a pair found farther is measured, for its temporal bound (m).
_LOOKAHEAD = 0.2
#: MuJoCo's URDF import puts collision geoms in group 0 and visuals in group 1.
_COLLISION_GROUP = 0


@dataclass(slots=True)
class Proximity:
    """One close pair: signed distance ``d`` (m), witness points (world), the unit normal ``n``
    from ``p_b`` to ``p_a`` (the direction in which a grows the distance), and the robot bodies
    (link names) ``p_a`` and ``p_b`` move with (``body_b`` is None for the scene).

    Read it, never write it (not frozen: a frozen dataclass's ``__init__`` costs ~6 us against
    ~1.5, and the narrow phase makes up to ``max_pairs`` of these every tick)."""

    d: float
    p_a: np.ndarray
    p_b: np.ndarray
    n: np.ndarray
    body_a: str
    body_b: str | None
    name_a: str
    name_b: str
    #: the groups of the two shapes (``GROUPS``)
    group_a: str = ""
    group_b: str = ""
    #: world height of the top of the b shape (a scene box or cylinder; its bounding box's)
    top_b: float = float("nan")
    #: the distance this pair keeps: d_s, or less for a pair that starts nearer than d_s (nan:
    #: the rows' own d_s)
    safety: float = float("nan")
    #: the distance from which this pair's damper acts: d_i, or the pair's own (``pairs``)
    influence: float = float("nan")


#: The robot's collision-only MjSpec and its compiled model, per processed URDF: parsing, taking
#: the visuals out and the first compile (the hulls) cost ~2 s; a copy compiles in ~0.1 s.
_ROBOTS: dict[str, tuple[Any, Any]] = {}


def _robot_spec(spec: RobotSpec) -> tuple[Any, Any]:
    """The cached (MjSpec, MjModel) of the robot's collision geoms alone."""
    import mujoco

    key = str(spec.urdf_path)
    if key not in _ROBOTS:
        s = mujoco.MjSpec.from_file(key)
        for b in s.bodies:  # visuals out: the model holds only what is measured
            for g in list(b.geoms):
                if int(g.group) != _COLLISION_GROUP:
                    s.delete(g)
        _ROBOTS[key] = (s, s.compile())
    return _ROBOTS[key]


def warm(spec: RobotSpec) -> None:
    """Build the cached robot part now (a controller does it before its first state)."""
    _robot_spec(spec)


def _side_bodies(spec: RobotSpec, model) -> dict[int, str]:
    """MuJoCo body id -> arm side, for every body below an arm's first joint."""
    out: dict[int, str] = {}
    for side, joints in spec.arm_joints.items():
        root = int(model.jnt_bodyid[model.joint(joints[0]).id])
        for b in range(model.nbody):
            k = b
            while k > 0 and k != root:
                k = int(model.body_parentid[k])
            if k == root:
                out[b] = side
    return out


def _held_shape(c: dict[str, Any]) -> tuple[str, list[float], float]:
    """(MuJoCo type, size, centre height above the object's frame) of a container."""
    if c.get("kind") == "board":
        return "box", [float(v) for v in c["half"]], float(c.get("centre_z", 0.0))
    h = float(c.get("rim_height", c.get("height", 0.0)))
    wall = float(c.get("wall", 0.0))
    if c.get("kind") == "cup":
        r = (float(c["radius"]) + wall) / math.cos(math.pi / int(c.get("sides", 8)))
        return "cylinder", [r, h / 2, 0.0], h / 2
    return "box", [float(c["half_x"]) + wall, float(c["half_y"]) + wall, h / 2], h / 2


def _excluded(a: str, b: str, exclude: tuple[tuple[str, str], ...]) -> bool:
    """Whether the body pair (a, b) matches an ``exclude`` pair of link-name globs, either way."""
    from fnmatch import fnmatchcase

    return any(
        (fnmatchcase(a, x) and fnmatchcase(b, y)) or (fnmatchcase(a, y) and fnmatchcase(b, x))
        for x, y in exclude
    )


class CollisionScene:
    """The controller's collision model of the robot and one run's scene (see module doc)."""

    def __init__(
        self,
        spec: RobotSpec,
        scene: dict[str, Any],
        objects: dict[str, dict[str, list[float]]],
        q0: np.ndarray,
        pairs: tuple[tuple[Any, ...], ...],
        influence: float,
        max_pairs: int,
        exclude: tuple[tuple[str, str], ...] = (),
        safety: float = 0.0,
    ) -> None:
        import mujoco

        self.influence, self.max_pairs = float(influence), int(max_pairs)
        base, m0 = _robot_spec(spec)
        s = base.copy()
        # the fingers as open as the sim's scene has them (the drain pot's walls: closed on them)
        grip.apply_openings(s, scene.get("params", {}).get("grip_opening"))
        # The robot alone: where the tool frames are at q0 (held objects hang on them).
        d0 = mujoco.MjData(m0)
        self._qadr0 = [int(m0.jnt_qposadr[m0.joint(j).id]) for j in spec.controlled_joints]
        d0.qpos[self._qadr0] = q0
        mujoco.mj_kinematics(m0, d0)
        containers = scene.get("containers", {})
        held = scene.get("held", {})
        kinds = {"box": mujoco.mjtGeom.mjGEOM_BOX, "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER}
        extra: dict[str, str] = {}  # geom name -> group, for the shapes added here

        def pose(name: str) -> tuple[np.ndarray, np.ndarray]:
            o = objects[name]
            R = np.zeros(9)
            mujoco.mju_quat2Mat(R, np.asarray(o["quat"], dtype=float))
            return np.asarray(o["pos"], dtype=float), R.reshape(3, 3)

        for name, frame in held.items():
            if name not in objects or name not in containers:
                continue
            kind, size, zc = _held_shape(containers[name])
            p, R = pose(name)
            c_world = p + R @ np.array([0.0, 0.0, zc])
            bid = m0.body(frame).id
            Rt, pt = d0.xmat[bid].reshape(3, 3), d0.xpos[bid]
            g = s.body(frame).add_geom()
            g.name = f"held:{name}"
            g.type = kinds[kind]
            g.size = size
            g.pos = list(Rt.T @ (c_world - pt))
            quat = np.zeros(4)
            mujoco.mju_mat2Quat(quat, (Rt.T @ R).ravel())
            g.quat = list(quat)
            extra[g.name] = "held"
        for name, c in containers.items():
            if name in held or name not in objects:
                continue
            kind, size, zc = _held_shape(c)
            p, R = pose(name)
            b = s.worldbody.add_body()
            b.name = f"container:{name}"
            b.pos = list(p + R @ np.array([0.0, 0.0, zc]))
            quat = np.zeros(4)
            mujoco.mju_mat2Quat(quat, R.ravel())
            b.quat = list(quat)
            g = b.add_geom()
            g.name = f"container:{name}"
            g.type = kinds[kind]
            g.size = size
            extra[g.name] = "containers"
        for st in scene.get("statics", []):
            if st.get("type") not in kinds:
                continue
            b = s.worldbody.add_body()
            b.name = f"static:{st['name']}"
            b.pos = [float(v) for v in st["pos"]]
            b.quat = [float(v) for v in st["quat"]]
            g = b.add_geom()
            g.name = f"static:{st['name']}"
            g.type = kinds[st["type"]]
            g.size = [float(v) for v in st["size"]]
            extra[g.name] = "statics"
        for g in s.geoms:  # nothing here is simulated, only measured
            g.contype, g.conaffinity = 0, 0
        self.model = m = s.compile()
        self.data = mujoco.MjData(m)
        self._qadr = np.array([int(m.jnt_qposadr[m.joint(j).id]) for j in spec.controlled_joints])
        sides = _side_bodies(spec, m)
        group = []
        for gid in range(m.ngeom):
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, gid) or ""
            if name in extra:
                group.append(extra[name])
            else:
                side = sides.get(int(m.geom_bodyid[gid]))
                group.append(f"{side}_arm" if side else "body")
        self.group = group
        self.body_name = [
            mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g])) or ""
            for g in range(m.ngeom)
        ]
        self.geom_name = [
            mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or f"{self.body_name[g]}#{g}"
            for g in range(m.ngeom)
        ]
        hands = {f: side for side, f in spec.tool_frames.items()}
        held_side = {f"held:{o}": hands.get(f) for o, f in held.items()}
        # the holding hand: the holding arm's shapes within HAND_REACH of what it holds at q0
        self.data.qpos[self._qadr] = q0
        mujoco.mj_kinematics(m, self.data)
        ft = np.zeros(6)
        hand_of: set[tuple[int, int]] = set()
        for x in range(m.ngeom):
            side = held_side.get(self.geom_name[x])
            if not side:
                continue
            for y in range(m.ngeom):
                if group[y] == f"{side}_arm":
                    d = mujoco.mj_geomDistance(m, self.data, x, y, HAND_REACH, ft)
                    if d < HAND_REACH:
                        hand_of.add((x, y))
        cand: list[tuple[int, int]] = []
        # (group, group) -> the pair's own (safety, influence), None for the defaults
        wanted: dict[tuple[str, str], tuple[float, float] | None] = {}
        for p in pairs:
            own = (float(p[2]), float(p[3])) if len(p) == 4 else None
            wanted[(p[0], p[1])] = wanted[(p[1], p[0])] = own
        own_of: list[tuple[float, float] | None] = []
        for a in range(m.ngeom):
            if group[a] not in ROBOT_GROUPS:
                continue
            for b in range(m.ngeom):
                if b == a or (group[a], group[b]) not in wanted:
                    continue
                if group[b] in ROBOT_GROUPS and b < a:
                    continue  # robot-robot pairs once
                if m.geom_bodyid[a] == m.geom_bodyid[b]:
                    continue
                if _excluded(self.body_name[a], self.body_name[b], exclude):
                    continue
                # a held object is never checked against the hand holding it
                if (a, b) in hand_of or (b, a) in hand_of:
                    continue
                cand.append((a, b))
                own_of.append(wanted[(group[a], group[b])])
        self.candidates = np.array(cand, dtype=int).reshape(-1, 2)
        # bounding spheres around the geoms' boxes (MuJoCo's geom_aabb: centre, half sizes in
        # the geom frame), and the half sizes of the scene's boxes (a cylinder's box: r, r, h)
        self._aabb_c = m.geom_aabb[:, :3].copy()
        self._aabb_r = np.linalg.norm(m.geom_aabb[:, 3:], axis=1)
        half = m.geom_size.copy()
        cyl = m.geom_type == mujoco.mjtGeom.mjGEOM_CYLINDER
        half[cyl] = np.stack([half[cyl, 0], half[cyl, 0], half[cyl, 1]], axis=1)
        self._half = half
        b = self.candidates[:, 1]
        self._vs_scene = np.array([group[i] not in ROBOT_GROUPS for i in b], dtype=bool)
        self._fromto = np.zeros(6)
        self._scratch = np.zeros(6)
        self._broad_phase_arrays()
        #: pairs the narrow phase measured in the last call (for the benchmark)
        self.checked = 0
        #: each candidate's safety distance: ``safety`` (d_s), or its distance at q0 less
        #: START_MARGIN for a pair that starts nearer (a grasp's fingers, a start pose by a
        #: table): its damper keeps it from closing further instead of tearing the start apart
        self.safety = np.array([float(safety) if o is None else o[0] for o in own_of])
        #: each candidate's influence distance: ``influence``, or its pair's own (``pairs``)
        self.reach = np.array([self.influence if o is None else o[1] for o in own_of])
        if len(own_of) and self.safety.max() > 0:
            for dist, i, _ in self._measure(q0, float(self.safety.max())):
                self.safety[i] = min(self.safety[i], dist - START_MARGIN)
        # per-candidate and per-geom values as Python objects, read by close_pairs every tick
        self._safety: list[float] = self.safety.tolist()
        self._reach: list[float] = self.reach.tolist()
        self._is_robot = [g in ROBOT_GROUPS for g in group]
        #: the top of each scene shape (world z of its bounding box's highest point): fixed
        d = self.data
        mujoco.mj_kinematics(m, d)  # the scene's shapes are where they are at any q
        self._top: dict[int, float] = {}
        for g in range(m.ngeom):
            if not self._is_robot[g]:
                R = d.geom_xmat[g].reshape(3, 3)
                self._top[g] = float(d.geom_xpos[g][2] + np.abs(R[2]) @ self._half[g])

    @property
    def pairs(self) -> int:
        """Candidate pairs the broad phase looks at each tick."""
        return len(self.candidates)

    def _broad_phase_arrays(self) -> None:
        """The broad phase's per-candidate arrays, gathered once (the candidates are fixed):
        every tick then indexes only the geoms' poses, with the same numbers in the same order
        as gathering them from ``candidates`` would give."""
        a, b = self.candidates[:, 0], self.candidates[:, 1]
        s = self._vs_scene
        r = ~s
        #: candidate indices against the scene, and robot-robot ones
        self._s_idx, self._r_idx = np.flatnonzero(s), np.flatnonzero(r)
        self._s_a, self._s_b = a[s], b[s]
        self._s_half = self._half[b[s]]
        self._s_ra = self._aabb_r[a[s]]
        self._r_a, self._r_b = a[r], b[r]
        self._r_sum = self._aabb_r[a[r]] + self._aabb_r[b[r]]
        self._cand_a, self._cand_b = a.copy(), b.copy()
        #: each candidate's last lower bound of its distance, and the geoms' bounding-sphere
        #: centres and rotations when it was taken (the temporal bound, ``_measure``)
        self._lb = np.full(len(a), -np.inf)
        self._prev_centre: np.ndarray | None = None
        self._prev_xmat: np.ndarray | None = None
        #: (geom a, geom b) of each candidate as Python ints, for the narrow phase's loop
        self._pairs = [(int(x), int(y)) for x, y in self.candidates]

    def _spheres(self, centre: np.ndarray, xmat: np.ndarray) -> np.ndarray:
        """Every candidate's bounding-sphere lower bound of its distance (module doc, 2)."""
        xpos = self.data.geom_xpos
        gap = np.empty(len(self.candidates))
        sb = self._s_b
        local = np.einsum("pji,pj->pi", xmat[sb], centre[self._s_a] - xpos[sb])
        excess = np.maximum(np.abs(local) - self._s_half, 0.0)
        # the norms as np.linalg.norm(x, axis=1) computes them, without its checks
        gap[self._s_idx] = np.sqrt(np.add.reduce(excess * excess, axis=1)) - self._s_ra
        v = centre[self._r_a] - centre[self._r_b]
        dist_r = np.sqrt(np.add.reduce(v * v, axis=1))
        dist_r -= self._r_sum
        gap[self._r_idx] = dist_r
        return gap

    def _measure(self, q: np.ndarray, reach: float) -> list[tuple[float, int, np.ndarray]]:
        """(signed distance, candidate index, MuJoCo's fromto) of the candidate pairs nearer
        than ``reach`` at ``q``, nearest first: the broad phase, then ``mj_geomDistance``."""
        import mujoco

        m, d = self.model, self.data
        d.qpos[self._qadr] = q
        mujoco.mj_kinematics(m, d)
        if not len(self.candidates):
            self.checked = 0
            return []
        xm = d.geom_xmat
        xmat = xm.reshape(-1, 3, 3)
        centre = d.geom_xpos + np.einsum("gij,gj->gi", xmat, self._aabb_c)
        if self._prev_centre is None:  # the first call: the bounding spheres
            lb = self._spheres(centre, xmat)
        else:
            # the temporal bound: no point of a geom moved farther than its sphere's centre
            # did plus the rotation's 2 sin(theta/2) = sqrt(3 - tr(R0^T R)) times its radius
            dc = centre - self._prev_centre
            turn = np.sqrt(np.maximum(3.0 - np.add.reduce(xm * self._prev_xmat, axis=1), 0.0))
            move = np.sqrt(np.add.reduce(dc * dc, axis=1)) + turn * self._aabb_r
            lb = self._lb - (move[self._cand_a] + move[self._cand_b])
        self._prev_centre, self._prev_xmat = centre, xm.copy()
        # skipped: a pair whose bound puts it beyond reach
        near = np.flatnonzero(lb < reach + _SKIP_MARGIN).tolist()
        self.checked = len(near)
        found: list[tuple[float, int, np.ndarray]] = []
        pairs, fromto, geom_distance = self._pairs, self._fromto, mujoco.mj_geomDistance
        scratch = self._scratch
        for i in near:
            ga, gb = pairs[i]
            dist = geom_distance(m, d, ga, gb, reach, fromto)
            if dist < reach:
                lb[i] = dist
                found.append((float(dist), i, fromto.copy()))
            else:  # farther: how much (a second query, so the first stays the one it was)
                lb[i] = geom_distance(m, d, ga, gb, reach + _LOOKAHEAD, scratch)
        self._lb = lb
        found.sort(key=lambda f: (f[0], f[1]))
        return found

    def close_pairs(self, q: np.ndarray) -> list[Proximity]:
        """The closest pairs (at most ``max_pairs``) nearer than the influence distance."""
        reach = self._reach
        found = [f for f in self._measure(q, self.influence) if f[0] < reach[f[1]]]
        d = self.data
        out = []
        names, bodies, groups, is_robot = self.geom_name, self.body_name, self.group, self._is_robot
        for dist, i, ft in found[: self.max_pairs]:
            ga, gb = self._pairs[i]
            p_a, p_b = ft[:3], ft[3:]
            # Python floats: the same differences, and the 3-vector dot summed left to right, as
            # numpy's is with BLAS kernels without fused multiply-add (SkylakeX's rounds it
            # otherwise; this sum is the same bits on every machine), at a third the cost
            ax, ay, az, bx, by, bz = ft.tolist()
            vx, vy, vz = ax - bx, ay - by, az - bz
            norm = math.sqrt(vx * vx + vy * vy + vz * vz)
            if norm < 1e-9:  # touching: the centres' direction
                vx, vy, vz = (d.geom_xpos[ga] - d.geom_xpos[gb]).tolist()
                norm = math.sqrt(vx * vx + vy * vy + vz * vz) or 1.0
            n = np.array(
                [vx / norm, vy / norm, vz / norm]
                if dist >= 0
                else [-vx / norm, -vy / norm, -vz / norm]
            )
            top = self._top.get(gb)
            if top is None:  # a robot shape: where it is now
                R = d.geom_xmat[gb].reshape(3, 3)
                top = float(d.geom_xpos[gb][2] + np.abs(R[2]) @ self._half[gb])
            out.append(
                Proximity(
                    d=dist,
                    p_a=p_a,
                    p_b=p_b,
                    n=n,
                    body_a=bodies[ga],
                    body_b=bodies[gb] if is_robot[gb] else None,
                    name_a=names[ga],
                    name_b=names[gb],
                    group_a=groups[ga],
                    group_b=groups[gb],
                    top_b=top,
                    safety=self._safety[i],
                    influence=reach[i],
                )
            )
        return out
