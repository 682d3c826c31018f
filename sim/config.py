"""Scene and physics parameters, with the paper's values as defaults.

Sources: ``docs/paper-parameters.md`` (particles of 5 mm radius, 140 in the pouring cup, 100 plus
one larger, higher-friction ball in the draining pot, start 50-100 cm from the destination,
friction 1 or 3, walls about 8.8 mm thick, cups about 16 cm tall, 50 Hz control). Lengths in
metres, masses in kilograms, times in seconds.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


def bounded(default: Any, lo: Any, hi: Any, **kw: Any) -> Any:
    """A scene field settable from a scene file within [lo, hi] (``sim.scene_file`` checks it).

    For a tuple, numbers bound every element and tuples each its own; ``kw`` goes into the
    metadata too (``unit``; ``scalar``: a number stands for a tuple of that number).
    """
    return field(default=default, metadata={"range": (lo, hi), **kw})


def choice(default: Any, *choices: Any) -> Any:
    """A scene field settable from a scene file to one of ``choices``."""
    return field(default=default, metadata={"choices": choices})


def fixed(default: Any, why: str) -> Any:
    """A config field a scene file may not set (``why`` says what sets it instead)."""
    return field(default=default, metadata={"fixed": why})


@dataclass(frozen=True)
class PhysicsConfig:
    """Solver settings; the defaults are the measured choice documented in BENCHMARKS.md (Sim)."""

    timestep: float = 0.005
    solver: str = "CG"  # "CG" | "Newton" | "PGS"
    cone: str = "elliptic"  # "elliptic" | "pyramidal"
    iterations: int = 30
    tolerance: float = 1e-5
    ls_iterations: int = 50  # CG line-search iterations (MuJoCo's default)
    integrator: str = "implicitfast"
    condim: int = 4
    solref: tuple[float, float] = (0.01, 1.0)
    solimp: tuple[float, float, float] = (0.99, 0.99, 0.001)
    sleep: bool = True
    #: Joint armature of the robot: makes it a stiff, velocity-driven kinematic chain (see world).
    robot_armature: float = 100.0
    #: The robot's URDF collision geoms collide with the environment and the other arm (False:
    #: the robot touches nothing, as before issue 20; for comparisons).
    robot_collisions: bool = True
    #: ... and with the particles too (measured in BENCHMARKS.md "Robot collisions": off).
    robot_particles: bool = False


@dataclass(frozen=True)
class CupConfig:
    """An open cylinder-like container of ``sides`` box walls and a round bottom."""

    inner_radius: float = bounded(0.035, 0.02, 0.12, unit="m")
    height: float = bounded(0.16, 0.05, 0.30, unit="m")
    wall: float = bounded(0.0088, 0.004, 0.02, unit="m")
    sides: int = bounded(8, 6, 24)
    #: bottom plate, thicker than the walls: falling particles hit it fastest
    bottom: float = bounded(0.03, 0.01, 0.05, unit="m")


@dataclass(frozen=True)
class ParticleConfig:
    """Spheres poured as the substance."""

    count: int = bounded(140, 1, 400)
    radius: float = bounded(0.005, 0.0035, 0.008, unit="m")
    mass: float = bounded(0.001, 0.0005, 0.005, unit="kg")
    friction: float = bounded(1.0, 0.5, 3.0)


@dataclass(frozen=True)
class BottleConfig:
    """The ``bottle`` variant's source: a cup body with a shoulder and a narrow neck on top.

    Its inner radius, wall and bottom are the ``source`` cup's.
    """

    height: float = bounded(0.14, 0.08, 0.25, unit="m")
    neck_radius: float = bounded(0.015, 0.01, 0.03, unit="m")
    neck_height: float = bounded(0.05, 0.02, 0.10, unit="m")
    sides: int = bounded(12, 6, 24)


@dataclass(frozen=True)
class WineglassConfig:
    """The ``bottle`` variant's destination: a bowl on a stem (wall, bottom: ``destination``'s)."""

    inner_radius: float = bounded(0.04, 0.02, 0.08, unit="m")
    height: float = bounded(0.09, 0.05, 0.15, unit="m")
    sides: int = bounded(12, 6, 24)
    stem: float = bounded(0.1, 0.03, 0.15, unit="m")


#: The obstacle scenes ``--obstacles NAME`` chooses (``sim.scenes.obstacles``).
OBSTACLES = ("none", "between", "shelf", "clutter")


@dataclass(frozen=True)
class ObstacleConfig:
    """Static obstacles of the pouring scene (issue 20); ``kind`` is ``--obstacles NAME``.

    - ``between``: a tall bottle (a cylinder) standing on the table on the straight line from the
      source's start to the destination, ``bottle_at`` of the way from the destination;
    - ``shelf``: a board ``shelf_gap`` above the destination's rim, ``shelf_depth`` deep along the
      approach from the destination's edge on the source's side, ``shelf_width`` across;
    - ``clutter``: ``clutter_count`` more cups standing around the destination, their walls
      ``clutter_gap`` (seeded, uniform) from the destination's, off the approach line.
    """

    kind: str = choice("none", *OBSTACLES)
    bottle_radius: float = bounded(0.04, 0.01, 0.10, unit="m")
    bottle_height: float = bounded(0.25, 0.05, 0.50, unit="m")
    #: where on the line the bottle stands if it can: 0.35, not half way, where the PR2's idle
    #: left arm stands at many starts
    bottle_at: float = bounded(0.35, 0.2, 0.8)
    #: the least distance from the bottle to the robot's collision geoms and the held source at
    #: the start pose: the bottle slides along its line (in ``bottle_step`` steps, nearest
    #: ``bottle_at`` first, within bottle_at's bounds) to the first place that keeps it
    bottle_clear: float = bounded(0.05, 0.0, 0.2, unit="m")
    bottle_step: float = bounded(0.025, 0.005, 0.1)
    shelf_gap: float = bounded(0.12, 0.04, 0.30, unit="m")
    shelf_depth: float = bounded(0.30, 0.10, 0.50, unit="m")
    shelf_width: float = bounded(0.40, 0.10, 0.80, unit="m")
    shelf_thickness: float = bounded(0.02, 0.01, 0.05, unit="m")
    clutter_count: int = bounded(3, 1, 6)
    clutter_gap: tuple[float, float] = bounded((0.08, 0.12), 0.02, 0.30, unit="m", scalar=True)
    clutter: CupConfig = field(
        default_factory=lambda: CupConfig(inner_radius=0.04, height=0.10, sides=8)
    )


@dataclass(frozen=True)
class PourConfig:
    """The pouring scene: source cup in the right gripper, destination cup on the table."""

    seed: int = fixed(0, "--seed")
    source: CupConfig = field(default_factory=CupConfig)
    destination: CupConfig = field(
        default_factory=lambda: CupConfig(inner_radius=0.05, height=0.12)
    )
    particles: ParticleConfig = field(default_factory=ParticleConfig)
    #: horizontal distance of the source from the destination at the start, drawn uniformly
    start_distance: tuple[float, float] = bounded((0.5, 1.0), 0.3, 1.2, unit="m", scalar=True)
    #: +1 source starts left of the destination (+y), -1 right, 0 drawn from the seed
    side: int = choice(0, -1, 0, 1)
    #: height of the source cup's bottom above the destination's rim at the start
    clearance: float = bounded(0.08, 0.02, 0.20, unit="m")
    #: where the gripper holds the cup, as a fraction of its height from the bottom
    grasp_height: float = bounded(0.6, 0.3, 0.9)
    #: "cup" (the paper's pouring) or "bottle" (narrow-necked bottle into a wineglass)
    variant: str = choice("cup", "cup", "bottle")
    bottle: BottleConfig = field(default_factory=BottleConfig)
    wineglass: WineglassConfig = field(default_factory=WineglassConfig)
    #: the table (and the robot's start pose with it) this much higher than the default (m)
    table_offset: float = bounded(0.0, -0.15, 0.15, unit="m")
    goal: int = bounded(40, 1, 400)
    obstacles: ObstacleConfig = field(default_factory=ObstacleConfig)
    #: the PR2's idle left arm: "forward" (its joints at zero, straight out at shoulder height
    #: over the table, where it stands near the destination or on the approach when the source
    #: starts on the right: inside the shelf and the bottle at the start of 4 seeds in 10),
    #: "raised" (its hand up at the side, ``sim.scenes.pour.IDLE_LEFT``, 7.5 cm or more from the
    #: table and every obstacle), "auto": raised with obstacles, forward without (every table
    #: so far ran forward; it stays so that their reruns compare)
    idle_arm: str = choice("auto", "auto", "forward", "raised")


@dataclass(frozen=True)
class DrainConfig:
    """Draining: a cuboid pot held in both PR2 grippers, 100 particles and one retained ball."""

    seed: int = fixed(0, "--seed")
    #: inner half extents x (forward) and y (between the hands), and the inner depth (above the
    #: floor plate ``bottom``)
    pot_inner: tuple[float, float, float] = bounded(
        (0.06, 0.09, 0.07), (0.04, 0.05, 0.04), (0.10, 0.12, 0.12), unit="m"
    )
    wall: float = bounded(0.0088, 0.004, 0.02, unit="m")
    particles: ParticleConfig = field(default_factory=lambda: ParticleConfig(count=100))
    bottom: float = bounded(0.02, 0.01, 0.05, unit="m")
    ball_radius: float = bounded(0.015, 0.01, 0.03, unit="m")
    ball_mass: float = bounded(0.03, 0.005, 0.1, unit="kg")
    ball_friction: float = bounded(3.0, 0.5, 4.0)
    destination: CupConfig = field(
        default_factory=lambda: CupConfig(inner_radius=0.09, height=0.10, sides=12)
    )
    start_distance: tuple[float, float] = bounded((0.3, 0.5), 0.2, 1.0, unit="m", scalar=True)
    side: int = choice(0, -1, 0, 1)
    clearance: float = bounded(0.08, 0.02, 0.20, unit="m")
    #: the table (and the pot's start height with it) this much higher than the default (m)
    table_offset: float = bounded(0.0, -0.15, 0.15, unit="m")
    #: the PR2's torso lift at the start (m): at the other scenes' 0.1 its shoulders hang 1.2 cm
    #: over the table's board, at 0.25 they clear it by 5.5 cm and the upper arms the bowl by 5
    torso: float = bounded(0.25, 0.0, 0.31, unit="m")
    #: the grippers' fingers: ``open`` as the URDF freezes them (8 cm, as every draining table
    #: ran), or closed onto the end ``wall`` they hold (``robots/grip.py``; on a pot under ~19 cm
    #: long the two hands' open fingers overlap). Not the default yet: with it the wide and small
    #: pots spill more (BENCHMARKS.md "Generalization suites")
    grip: str = choice("open", "open", "wall")
    goal: int = bounded(70, 1, 400)


@dataclass(frozen=True)
class ScrapeConfig:
    """Scraping: a cutting board held in one hand, sticky cubes, a bowl; the second hand pushes."""

    seed: int = fixed(0, "--seed")
    #: board half extents: x across (width), y along (length, towards the bowl), z thickness
    board: tuple[float, float, float] = bounded(
        (0.09, 0.18, 0.008), (0.05, 0.10, 0.004), (0.15, 0.25, 0.02), unit="m"
    )
    cube_count: int = bounded(4, 1, 6)
    cube_half: float = bounded(0.012, 0.008, 0.02, unit="m")
    cube_mass: float = bounded(0.01, 0.002, 0.05, unit="kg")
    #: adhesion actuator gain (N at control 1) per cube: mu (m g cos a + F) > m g sin a holds a
    #: 10 g cube with mu 0.6 up to a vertical board for F > 0.16 N
    adhesion_gain: float = bounded(0.3, 0.05, 1.0, unit="N")
    bowl: CupConfig = field(
        default_factory=lambda: CupConfig(inner_radius=0.1, height=0.07, sides=12)
    )
    clearance: float = bounded(0.06, 0.02, 0.20, unit="m")
    #: the table (and the board's start height with it) this much higher than the default (m)
    table_offset: float = bounded(0.0, -0.15, 0.15, unit="m")
    goal: int = bounded(2, 1, 6)


SceneConfig = PourConfig | DrainConfig | ScrapeConfig
