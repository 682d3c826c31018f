"""Rewrite an example-robot-data URDF into the one file both engines load.

- the planar mobile base is put INTO the URDF: ``world`` -> ``base_x`` (prismatic x) ->
  ``base_y`` (prismatic y) -> ``base_yaw`` (revolute z) -> the robot's base link. MuJoCo and
  pinocchio therefore read exactly the same kinematic tree with a fixed root: build pinocchio
  with ``pin.buildModelFromUrdf(spec.urdf_path)`` and NO extra root joint;
- every movable joint that is not controlled (casters, wheels, laser tilt, head, gripper fingers,
  the hand's fingers) becomes fixed at a set angle (grippers open for holding a container);
- controlled continuous joints become revolute with limits of +-``CONTINUOUS_LIMIT``, so every
  joint has one coordinate (``nq == nv`` in both engines, joint ``i`` of the configuration is
  ``controlled_joints[i]``);
- ``package://`` mesh paths are resolved to absolute paths of the example-robot-data files, for
  visuals and collisions alike; meshes MuJoCo cannot read (DAE) are dropped. Collision elements
  stay (the PR2's 32 STL meshes and one box): MuJoCo collides their convex hulls (the sim gives
  them collision bits, ``sim.scenes.common.robot_mjspec``) and the controller measures distances
  to them (``controller.collision``); a collision mesh MuJoCo cannot read is dropped like a visual;
- degenerate inertias (missing, tiny mass, inertia violating the triangle inequality) are fixed;
- a ``<mujoco>`` compiler block keeps visuals, absolute mesh paths and fixed-joint links as bodies.

The spec (joint order, limits) is read back from the written text by :func:`spec_from_urdf`, so a
cached file and a freshly processed one give the same spec.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from robots.spec import (
    BASE_JOINTS,
    BASE_POSITION_LIMITS,
    BASE_VELOCITY_LIMITS,
    CONTINUOUS_LIMIT,
    RobotSpec,
)

#: Bumped whenever the processing below changes its output, so cached files are rebuilt.
PROCESSOR_VERSION = 4
#: Inertia floors applied to every link so both engines get a valid, positive-definite body.
MIN_MASS = 1e-3
MIN_INERTIA = 1e-6


@dataclass(frozen=True)
class RobotSource:
    """Where a robot's URDF lives in example-robot-data and which of its joints move."""

    relpath: str
    base_link: str
    torso: tuple[str, ...]
    arms: dict[str, tuple[str, ...]]
    tool_frames: dict[str, str]
    fixed_values: dict[str, float]

    @property
    def controlled(self) -> set[str]:
        """The torso and arm joints (the base joints are added by the processing)."""
        return set(self.torso) | {j for arm in self.arms.values() for j in arm}


def processor_fingerprint() -> str:
    """Everything besides the source text and registry entry that the output depends on."""
    return repr(
        (
            PROCESSOR_VERSION,
            BASE_JOINTS,
            BASE_POSITION_LIMITS,
            BASE_VELOCITY_LIMITS,
            CONTINUOUS_LIMIT,
            MIN_MASS,
            MIN_INERTIA,
        )
    )


# --- small rotation helpers (URDF rpy: R = Rz(yaw) Ry(pitch) Rx(roll)) -----------------------


def _rpy_to_matrix(rpy: np.ndarray) -> np.ndarray:
    """R = Rz(y) @ Ry(p) @ Rx(r), the URDF convention."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _matrix_to_rpy(R: np.ndarray) -> np.ndarray:
    """Inverse of :func:`_rpy_to_matrix` (pitch in [-pi/2, pi/2])."""
    p = math.asin(max(-1.0, min(1.0, -R[2, 0])))
    if abs(math.cos(p)) > 1e-9:
        r = math.atan2(R[2, 1], R[2, 2])
        y = math.atan2(R[1, 0], R[0, 0])
    else:  # gimbal lock: put everything in yaw
        r = 0.0
        y = math.atan2(-R[0, 1], R[1, 1])
    return np.array([r, p, y])


def _axis_angle(axis: np.ndarray, q: float) -> np.ndarray:
    """Rodrigues: R = I + sin q [a]x + (1 - cos q) [a]x^2 for the unit axis a."""
    a = axis / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(q) * K + (1 - math.cos(q)) * (K @ K)


def _vec(text: str | None, default: str = "0 0 0") -> np.ndarray:
    return np.array([float(v) for v in (text or default).split()])


def _fmt(v: np.ndarray) -> str:
    return " ".join(f"{x:.10g}" for x in v)


# --- processing --------------------------------------------------------------------------------


def _freeze_joint(joint: ET.Element, q: float) -> None:
    """Turn a movable joint into a fixed one at coordinate ``q`` (baked into its origin)."""
    jtype = joint.get("type")
    origin = joint.find("origin")
    if origin is None:
        origin = ET.SubElement(joint, "origin")
    xyz, rpy = _vec(origin.get("xyz")), _vec(origin.get("rpy"))
    axis = _vec(joint.find("axis").get("xyz") if joint.find("axis") is not None else "1 0 0")
    R0 = _rpy_to_matrix(rpy)
    if q != 0.0:
        if jtype in ("revolute", "continuous"):
            rpy = _matrix_to_rpy(R0 @ _axis_angle(axis, q))
        elif jtype == "prismatic":
            xyz = xyz + R0 @ (axis / np.linalg.norm(axis)) * q
    origin.set("xyz", _fmt(xyz))
    origin.set("rpy", _fmt(rpy))
    joint.set("type", "fixed")
    for tag in ("axis", "limit", "mimic", "dynamics", "safety_controller", "calibration"):
        for el in joint.findall(tag):
            joint.remove(el)


def _fix_inertial(link: ET.Element) -> None:
    """Give the link a positive mass and a positive-definite inertia obeying the triangle rule."""
    inertial = link.find("inertial")
    if inertial is None:
        inertial = ET.SubElement(link, "inertial")
        ET.SubElement(inertial, "origin", xyz="0 0 0", rpy="0 0 0")
        ET.SubElement(inertial, "mass", value=str(MIN_MASS))
    mass_el = inertial.find("mass")
    if mass_el is None:
        mass_el = ET.SubElement(inertial, "mass", value=str(MIN_MASS))
    mass = max(float(mass_el.get("value", "0")), MIN_MASS)
    mass_el.set("value", f"{mass:.10g}")
    inertia = inertial.find("inertia")
    if inertia is None:
        inertia = ET.SubElement(inertial, "inertia")
    names = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    v = {n: float(inertia.get(n, "0")) for n in names}
    full = np.array(
        [
            [v["ixx"], v["ixy"], v["ixz"]],
            [v["ixy"], v["iyy"], v["iyz"]],
            [v["ixz"], v["iyz"], v["izz"]],
        ]
    )
    ok = np.all(np.linalg.eigvalsh(full) > MIN_INERTIA)
    if ok:
        ev = np.linalg.eigvalsh(full)
        ok = ev[0] + ev[1] >= ev[2] * (1 + 1e-9)
    if not ok:
        d = np.maximum(np.diag(full), MIN_INERTIA)
        # triangle inequality for principal moments: each <= sum of the two others
        big = d.max()
        d = np.maximum(d, big / 2.0)
        v = {"ixx": d[0], "iyy": d[1], "izz": d[2], "ixy": 0.0, "ixz": 0.0, "iyz": 0.0}
    for n in names:
        inertia.set(n, f"{v[n]:.10g}")


def _resolve_meshes(robot: ET.Element, erd_robots: Path) -> None:
    """Make mesh paths absolute; drop visual and collision meshes MuJoCo cannot read."""
    prefix = "package://example-robot-data/robots/"
    for link in robot.findall("link"):
        for el in link.findall("visual") + link.findall("collision"):
            mesh = el.find("geometry/mesh")
            if mesh is None:
                continue
            fn = mesh.get("filename", "")
            if fn.startswith(prefix):
                path = erd_robots / fn[len(prefix) :]
            elif fn.startswith("package://"):
                path = erd_robots / fn.split("/", 3)[-1]
            else:
                path = Path(fn)
            if path.suffix.lower() != ".stl" or not path.is_file():
                link.remove(el)
                continue
            mesh.set("filename", str(path))


def _add_planar_base(robot: ET.Element, base_link: str) -> None:
    """Prepend world -> base_x (prismatic x) -> base_y (prismatic y) -> base_yaw (revolute z)."""
    links = [("world", False), ("base_x_link", True), ("base_y_link", True)]
    new: list[ET.Element] = []
    for name, massive in links:
        link = ET.Element("link", name=name)
        if massive:
            _fix_inertial(link)
        new.append(link)
    chain = [
        ("base_x", "prismatic", "world", "base_x_link", "1 0 0"),
        ("base_y", "prismatic", "base_x_link", "base_y_link", "0 1 0"),
        ("base_yaw", "revolute", "base_y_link", base_link, "0 0 1"),
    ]
    for name, jtype, parent, child, axis in chain:
        j = ET.Element("joint", name=name, type=jtype)
        ET.SubElement(j, "origin", xyz="0 0 0", rpy="0 0 0")
        ET.SubElement(j, "parent", link=parent)
        ET.SubElement(j, "child", link=child)
        ET.SubElement(j, "axis", xyz=axis)
        lo, hi = BASE_POSITION_LIMITS[name]
        ET.SubElement(
            j,
            "limit",
            lower=str(lo),
            upper=str(hi),
            effort="1000",
            velocity=str(BASE_VELOCITY_LIMITS[name]),
        )
        new.append(j)
    for i, el in enumerate(new):
        robot.insert(i, el)


def _sort_tree(robot: ET.Element, root: str) -> list[str]:
    """Rewrite links and joints in depth-first order, siblings sorted by joint name.

    Pinocchio visits sibling joints by name and MuJoCo in file order; writing the file in the
    sorted depth-first order makes both engines number the joints identically. Returns the names
    of the movable joints in that order.
    """
    children: dict[str, list[ET.Element]] = {}
    for j in robot.findall("joint"):
        children.setdefault(j.find("parent").get("link"), []).append(j)
    links = {link.get("name"): link for link in robot.findall("link")}
    ordered: list[ET.Element] = [links[root]]
    movable: list[str] = []

    def visit(link: str) -> None:
        for j in sorted(children.get(link, []), key=lambda e: e.get("name")):
            child = j.find("child").get("link")
            ordered.extend([j, links[child]])
            if j.get("type") != "fixed":
                movable.append(j.get("name"))
            visit(child)

    visit(root)
    for el in robot.findall("link") + robot.findall("joint"):
        robot.remove(el)
    robot.extend(ordered)
    return movable


def process_urdf(src: RobotSource, source_text: str, erd_robots: Path) -> str:
    """Process one robot's URDF text (see the module docstring); return the new text."""
    robot = ET.fromstring(source_text)
    controlled = src.controlled
    joints = {j.get("name"): j for j in robot.findall("joint")}
    for jname, j in joints.items():
        jtype = j.get("type")
        if jtype == "fixed":
            for tag in ("limit", "mimic"):
                for el in j.findall(tag):
                    j.remove(el)
            continue
        if jname in controlled:
            if jtype == "continuous":
                j.set("type", "revolute")
                lim = j.find("limit")
                if lim is None:
                    lim = ET.SubElement(j, "limit", effort="100", velocity="1")
                lim.set("lower", f"{-CONTINUOUS_LIMIT:.10g}")
                lim.set("upper", f"{CONTINUOUS_LIMIT:.10g}")
            for el in j.findall("mimic") + j.findall("safety_controller"):
                j.remove(el)
            continue
        mimic = j.find("mimic")
        if mimic is not None:
            leader = mimic.get("joint")
            q = src.fixed_values.get(leader, 0.0) * float(mimic.get("multiplier", "1")) + float(
                mimic.get("offset", "0")
            )
        else:
            q = src.fixed_values.get(jname, 0.0)
        _freeze_joint(j, q)
    for tr in robot.findall("transmission") + robot.findall("gazebo"):
        robot.remove(tr)
    _resolve_meshes(robot, erd_robots)
    for link in robot.findall("link"):
        _fix_inertial(link)
    _add_planar_base(robot, src.base_link)
    order = _sort_tree(robot, "world")
    mj = ET.Element("mujoco")
    ET.SubElement(mj, "compiler", discardvisual="false", strippath="false", fusestatic="false")
    robot.insert(0, mj)
    expected = set(BASE_JOINTS) | controlled
    if set(order) != expected:
        raise RuntimeError(
            f"{src.relpath}: movable joints {order} differ from controlled {sorted(expected)}"
        )
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


def spec_from_urdf(name: str, src: RobotSource, urdf_path: Path, text: str) -> RobotSpec:
    """The spec of a processed URDF: its movable joints in file order and their limits.

    Raises ValueError when ``text`` is not a processed URDF of ``src`` (a damaged cache file).
    """
    try:
        robot = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ValueError(f"{urdf_path}: not XML ({exc})") from exc
    expected = set(BASE_JOINTS) | src.controlled
    order: list[str] = []
    pos_limits: dict[str, tuple[float, float]] = {}
    vel_limits: dict[str, float] = {}
    try:
        for j in robot.findall("joint"):
            jname = j.get("name", "")
            if j.get("type") != "fixed":
                order.append(jname)
            if jname in expected:
                lim = j.find("limit")
                pos_limits[jname] = (float(lim.get("lower")), float(lim.get("upper")))
                vel_limits[jname] = float(lim.get("velocity"))
    except (AttributeError, TypeError) as exc:  # a joint without its limit element
        raise ValueError(f"{urdf_path}: a controlled joint has no limits ({exc})") from exc
    if set(order) != expected or len(order) != len(expected) or order[:3] != list(BASE_JOINTS):
        raise ValueError(f"{urdf_path}: movable joints {order} differ from {sorted(expected)}")
    return RobotSpec(
        name=name,
        urdf_path=urdf_path,
        base_joints=BASE_JOINTS,
        torso_joints=src.torso,
        arm_joints=dict(src.arms),
        controlled_joints=tuple(order),
        tool_frames=dict(src.tool_frames),
        position_limits=pos_limits,
        velocity_limits=vel_limits,
        fixed_joint_values=dict(src.fixed_values),
    )
