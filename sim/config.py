"""Scene and physics parameters, with the paper's values as defaults.

Sources: ``docs/paper-parameters.md`` (particles of 5 mm radius, 140 in the pouring cup, 100 plus
one larger, higher-friction ball in the draining pot, start 50-100 cm from the destination,
friction 1 or 3, walls about 8.8 mm thick, cups about 16 cm tall, 50 Hz control). Lengths in
metres, masses in kilograms, times in seconds.
"""

from __future__ import annotations

from dataclasses import dataclass, field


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


@dataclass(frozen=True)
class CupConfig:
    """An open cylinder-like container of ``sides`` box walls and a round bottom."""

    inner_radius: float = 0.035
    height: float = 0.16
    wall: float = 0.0088
    sides: int = 8
    #: bottom plate, thicker than the walls: falling particles hit it fastest
    bottom: float = 0.03


@dataclass(frozen=True)
class ParticleConfig:
    """Spheres poured as the substance."""

    count: int = 140
    radius: float = 0.005
    mass: float = 0.001
    friction: float = 1.0


@dataclass(frozen=True)
class PourConfig:
    """The pouring scene: source cup in the right gripper, destination cup on the table."""

    seed: int = 0
    source: CupConfig = field(default_factory=CupConfig)
    destination: CupConfig = field(
        default_factory=lambda: CupConfig(inner_radius=0.05, height=0.12)
    )
    particles: ParticleConfig = field(default_factory=ParticleConfig)
    #: horizontal distance of the source from the destination at the start, drawn uniformly
    start_distance: tuple[float, float] = (0.5, 1.0)
    #: +1 source starts left of the destination (+y), -1 right, 0 drawn from the seed
    side: int = 0
    #: height of the source cup's bottom above the destination's rim at the start
    clearance: float = 0.08
    #: where the gripper holds the cup, as a fraction of its height from the bottom
    grasp_height: float = 0.6
    #: "cup" (the paper's pouring) or "bottle" (narrow-necked bottle into a wineglass)
    variant: str = "cup"
    goal: int = 40


@dataclass(frozen=True)
class DrainConfig:
    """Draining: a cuboid pot held in both PR2 grippers, 100 particles and one retained ball."""

    seed: int = 0
    #: inner half extents x (forward) and y (between the hands), and the inner depth (above the
    #: floor plate ``bottom``)
    pot_inner: tuple[float, float, float] = (0.06, 0.09, 0.07)
    wall: float = 0.0088
    particles: ParticleConfig = field(default_factory=lambda: ParticleConfig(count=100))
    bottom: float = 0.02
    ball_radius: float = 0.015
    ball_mass: float = 0.03
    ball_friction: float = 3.0
    destination: CupConfig = field(
        default_factory=lambda: CupConfig(inner_radius=0.09, height=0.10, sides=12)
    )
    start_distance: tuple[float, float] = (0.3, 0.5)
    side: int = 0
    clearance: float = 0.08
    goal: int = 70


@dataclass(frozen=True)
class ScrapeConfig:
    """Scraping: a cutting board held in one hand, sticky cubes, a bowl; the second hand pushes."""

    seed: int = 0
    #: board half extents: x across (width), y along (length, towards the bowl), z thickness
    board: tuple[float, float, float] = (0.09, 0.18, 0.008)
    cube_count: int = 4
    cube_half: float = 0.012
    cube_mass: float = 0.01
    #: adhesion actuator gain (N at control 1) per cube: mu (m g cos a + F) > m g sin a holds a
    #: 10 g cube with mu 0.6 up to a vertical board for F > 0.16 N
    adhesion_gain: float = 0.3
    bowl: CupConfig = field(
        default_factory=lambda: CupConfig(inner_radius=0.1, height=0.07, sides=12)
    )
    clearance: float = 0.06
    goal: int = 2


SceneConfig = PourConfig | DrainConfig | ScrapeConfig
