"""``world/...``: the robot from its URDF, the containers, the table, the particles by region.

The robot is the processed URDF the sim and the controller build from (``robots/``), logged with
Rerun's own URDF loader; each state sets its joints (named frames, as Rerun's URDF support
wants). Particles are coloured by where the sim's measures count them (``sim/measures.py``):
in the source, in flight, in the destination, spilled. States are buffered and sent as columns
(``flush``): a state logged row by row cost 8 ms, as columns well under one.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from kbs.record import CYCLE, SIM_TIME

#: Colours of the particle regions (RGB).
REGION_COLORS = {
    "source": (70, 130, 230),
    "in_flight": (250, 200, 40),
    "destination": (60, 190, 90),
    "spilled": (230, 50, 50),
}
_REGION_ORDER = ("source", "in_flight", "destination", "spilled")
#: Arrow lengths: metres of arrow per m/s of the commanded linear speed, per rad/s of the angular.
LINEAR_SCALE, ANGULAR_SCALE = 2.0, 0.2


def containers_from_scene(scene: dict[str, Any]) -> dict[str, Any]:
    """The sim's containers (``sim.containers.Container``) rebuilt from ``State.scene``."""
    from sim.containers import Container

    out = {}
    for name, d in scene.get("containers", {}).items():
        if d.get("kind") not in ("cup", "box"):
            continue
        out[name] = Container(
            name=name,
            body=str(d.get("body", name)),
            kind=str(d["kind"]),
            height=float(d["height"]),
            wall=float(d["wall"]),
            radius=float(d.get("radius", 0.0)),
            sides=int(d.get("sides", 8)),
            half_x=float(d.get("half_x", 0.0)),
            half_y=float(d.get("half_y", 0.0)),
            neck_radius=float(d.get("neck_radius", 0.0)),
            neck_height=float(d.get("neck_height", 0.0)),
            bottom=float(d.get("floor", 0.02)),
        )
    return out


def rotation(quat_wxyz: list[float]) -> np.ndarray:
    """The rotation matrix of a unit quaternion [w, x, y, z]."""
    w, x, y, z = quat_wxyz
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def tilt_deg(pose: dict[str, list[float]]) -> float:
    """How far a container's axis is from the vertical (degrees)."""
    zz = float(rotation(pose["quat"])[2, 2])
    return math.degrees(math.acos(max(-1.0, min(1.0, zz))))


def regions(state: Any, containers: dict[str, Any], radius: float) -> np.ndarray:
    """Index into ``_REGION_ORDER`` of each particle, as ``sim/measures.py`` classifies them."""
    p = np.asarray(state.particles.get("particles", np.zeros((0, 3))), dtype=float)
    roles = state.scene.get("roles", state.scene)
    src, dst = roles.get("source"), roles.get("destination")
    margin = 2.5 * radius
    none = np.zeros(len(p), dtype=bool)

    def inside(name: str | None) -> np.ndarray:
        if name not in containers or name not in state.objects:
            return none
        pose = state.objects[name]
        c = containers[name]
        return c.inside(c.local(p, np.asarray(pose["pos"]), rotation(pose["quat"])), margin)

    in_src = inside(src)
    in_dst = inside(dst) & ~in_src
    outside = ~(in_src | in_dst)
    rim = -math.inf
    if dst in containers and dst in state.objects:
        pose = state.objects[dst]
        rim = pose["pos"][2] + rotation(pose["quat"])[2, 2] * containers[dst].rim_height
    spilled = outside & (p[:, 2] < rim)
    out = np.ones(len(p), dtype=np.uint8)  # in flight
    out[in_src], out[in_dst], out[spilled] = 0, 2, 3
    return out


def container_lines(c: Any) -> list[np.ndarray]:
    """A wireframe of a container in its own frame: rim, bottom and a few vertical edges."""
    h = c.height
    if c.kind == "cup":
        r = (c.radius + c.wall) / math.cos(math.pi / c.sides)
        a = np.linspace(0, 2 * math.pi, c.sides + 1) + math.pi / c.sides
        ring = np.stack([r * np.cos(a), r * np.sin(a), np.zeros_like(a)], axis=1)
    else:
        hx, hy = c.half_x + c.wall, c.half_y + c.wall
        ring = np.array([[hx, hy, 0], [-hx, hy, 0], [-hx, -hy, 0], [hx, -hy, 0], [hx, hy, 0]])
    top = ring + [0, 0, h]
    edges = [np.stack([ring[i], top[i]]) for i in range(len(ring) - 1)]
    return [ring, top, *edges]


class WorldLog:
    """Logs the world of one run: static geometry once, then buffered states as columns."""

    def __init__(self, rec: Any, robot: str) -> None:
        import rerun as rr

        self.rr, self.rec, self.robot = rr, rec, robot
        self.containers: dict[str, Any] = {}
        self.radius = 0.005
        self.joints: dict[str, Any] = {}
        self.base = "world/robot"  # the URDF's entities, world/<robot name>, once started
        self._buf: list[tuple[float, int, Any]] = []
        self._started = False

    def start(self, state: Any) -> None:
        """Static geometry from the run's first state: robot model, table, container shapes."""
        rr, rec = self.rr, self.rec
        from robots.registry import robot_spec

        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        # the prefix is one path part: the model is world/<robot name in the URDF>/...
        tree = rr.urdf.UrdfTree.from_file_path(
            robot_spec(self.robot).urdf_path, entity_path_prefix="world"
        )
        tree.log_urdf_to_recording(rec)
        self.base = f"world/{tree.name}"
        # the URDF's root frame (its ``world`` link) is the entity tree's ``world``
        root = tree.root_link().name
        rec.log(
            f"{self.base}/root",
            rr.Transform3D(parent_frame="tf#/world", child_frame=root),
            static=True,
        )
        self.joints = {j.name: j for j in tree.joints() if j.joint_type != "fixed"}
        scene = state.scene
        self.radius = float(scene.get("params", {}).get("particle_radius", self.radius))
        for g in scene.get("statics", []):
            path = f"world/statics/{g['name']}"
            color = [int(255 * c) for c in g.get("rgba", (0.6, 0.6, 0.6, 1))[:3]]
            R = rotation(g["quat"])
            pose = rr.Transform3D(translation=g["pos"], mat3x3=R)
            if g["type"] == "box":
                shape = rr.Boxes3D(half_sizes=[g["size"]], colors=[color], fill_mode="solid")
            else:
                shape = rr.Cylinders3D(
                    lengths=[2 * g["size"][1]], radii=[g["size"][0]], colors=[color]
                )
            rec.log(path, pose, shape, static=True)
        self.containers = containers_from_scene(scene)
        for name, c in self.containers.items():
            rec.log(
                f"world/containers/{name}/shape",
                rr.LineStrips3D(container_lines(c), colors=[[200, 200, 210]], radii=0.0015),
                static=True,
            )
        legend = ", ".join(f"{k.replace('_', ' ')}" for k in _REGION_ORDER)
        rec.log(
            "world/particles/legend",
            rr.TextDocument(f"particle colours: {legend} (blue, yellow, green, red)"),
            static=True,
        )
        self._started = True

    def add(self, state: Any, cycle: int) -> None:
        """Buffer one state (sent by :meth:`flush`)."""
        if not self._started:
            self.start(state)
        self._buf.append((float(state.t), cycle, state))

    def flush(self) -> None:
        """Send the buffered states as columns: joints, container poses, particles."""
        if not self._buf:
            return
        rr, rec = self.rr, self.rec
        buf, self._buf = self._buf, []
        times = [
            rr.TimeColumn(SIM_TIME, duration=np.array([b[0] for b in buf])),
            rr.TimeColumn(CYCLE, sequence=np.array([b[1] for b in buf])),
        ]
        first = buf[0][2]
        for k, name in enumerate(first.joint_names):
            joint = self.joints.get(name)
            if joint is None:
                continue
            values = [float(b[2].q[k]) for b in buf]
            cols = joint.compute_transform_columns(values, clamp=False)
            rec.send_columns(f"{self.base}/joints/{name}", indexes=times, columns=cols)
        for name in self.containers:
            poses = [b[2].objects.get(name) for b in buf]
            if any(p is None for p in poses):
                continue
            cols = rr.Transform3D.columns(
                translation=[p["pos"] for p in poses],
                quaternion=[[*p["quat"][1:], p["quat"][0]] for p in poses],
            )
            rec.send_columns(f"world/containers/{name}", indexes=times, columns=cols)
        pts, colors, lengths = [], [], []
        palette = np.array([REGION_COLORS[k] for k in _REGION_ORDER], dtype=np.uint8)
        for _, _, st in buf:
            p = np.asarray(st.particles.get("particles", np.zeros((0, 3))), dtype=np.float32)
            pts.append(p)
            colors.append(palette[regions(st, self.containers, self.radius)])
            lengths.append(len(p))
        if sum(lengths):
            cols = rr.Points3D.columns(
                positions=np.concatenate(pts),
                colors=np.concatenate(colors),
                radii=np.full(sum(lengths), self.radius, dtype=np.float32),
            ).partition(lengths)
            rec.send_columns("world/particles", indexes=times, columns=cols)

    def task(self, t: float, cycle: int, frames: dict[str, dict[str, list[float]]]) -> None:
        """The controller's task frames and their commanded twists (from its status)."""
        rr, rec = self.rr, self.rec
        rec.set_time(SIM_TIME, duration=t)
        rec.set_time(CYCLE, sequence=cycle)
        for name, f in frames.items():
            quat = f["quat"]
            rec.log(
                f"world/task/{name}",
                rr.Transform3D(translation=f["pos"], quaternion=[*quat[1:], quat[0]]),
                rr.TransformAxes3D(axis_length=0.08),
            )
            xi = np.asarray(f["twist"], dtype=float)
            rec.log(
                f"world/twist/{name}",
                rr.Arrows3D(
                    origins=[f["pos"], f["pos"]],
                    vectors=[xi[:3] * LINEAR_SCALE, xi[3:] * ANGULAR_SCALE],
                    colors=[[255, 120, 0], [180, 60, 255]],
                    labels=["v", "w"],
                    radii=0.003,
                ),
            )
