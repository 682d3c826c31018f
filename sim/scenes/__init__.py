"""Scene builders, one module per scene: ``build_scene(name, robot, config, physics) -> World``."""

from __future__ import annotations

import dataclasses
import math

from sim.config import DrainConfig, PhysicsConfig, PourConfig, ScrapeConfig

SCENES: tuple[str, ...] = ("pour", "drain", "scrape")


def default_config(scene: str, **overrides):
    """The scene's config dataclass with the paper's defaults, fields overridden by keyword."""
    cls = {"pour": PourConfig, "drain": DrainConfig, "scrape": ScrapeConfig}.get(scene)
    if cls is None:
        raise ValueError(f"unknown scene {scene!r}; choose one of {', '.join(SCENES)}")
    return cls(**overrides)


def default_physics(scene: str) -> PhysicsConfig:
    """Solver settings per scene (measured, see BENCHMARKS.md "Sim").

    Pour and drain: CG, 30 iterations, tolerance 1e-5, 5 ms (fast, no leaks). Scrape: its light
    boxes creep on the board unless the solver converges, so 100 iterations and tolerance 1e-8
    (the scene has a handful of contacts, so this stays cheap).
    """
    if scene == "scrape":
        return PhysicsConfig(iterations=100, tolerance=1e-8)
    return PhysicsConfig()


#: The particles the default solver settings were measured to hold for (BENCHMARKS.md "Sim"):
#: at most this many, no smaller, no more slippery, no lighter.
EASY_PARTICLES = {"count": 140, "radius": 0.005, "friction": 1.0, "mass": 0.001}
#: The most CG iterations :func:`physics_for` asks for (the scraping scene's).
MAX_ITERATIONS = 100


def particle_load(config) -> float:
    """How much harder the scene's particles are for the solver than the default ones (>= 1).

    The product of the ratios that each make a contact solve harder to converge: more particles
    (more contacts), smaller ones (more contacts per volume), less friction and lighter ones
    (the same contact impulses move them more). 1.0 exactly within ``EASY_PARTICLES``.
    """
    p = getattr(config, "particles", None)
    if p is None:
        return 1.0
    e = EASY_PARTICLES
    return (
        max(1.0, p.count / e["count"])
        * max(1.0, e["radius"] / p.radius)
        * max(1.0, e["friction"] / p.friction)
        * max(1.0, e["mass"] / p.mass)
    )


def physics_for(scene: str, config=None) -> PhysicsConfig:
    """The solver settings for a scene config: :func:`default_physics`, with more CG
    iterations where its particles are harder (:func:`particle_load`; capped at
    ``MAX_ITERATIONS``). The default scenes get their default settings exactly.

    Measured (BENCHMARKS.md "Sim", scene files): with 30 iterations, 300 particles of 3.5 mm
    leak through the cup's wall while it pours, and 200 or more of friction 0.5 burst out of it
    while they settle; CG had not converged. More iterations hold them.
    """
    base = default_physics(scene)
    load = particle_load(config) if config is not None else 1.0
    if load <= 1.0:
        return base
    iterations = min(MAX_ITERATIONS, max(base.iterations, math.ceil(base.iterations * load)))
    return dataclasses.replace(base, iterations=iterations)


def build_scene(scene: str, robot: str, config=None, physics: PhysicsConfig | None = None):
    """Build, settle and return the :class:`sim.world.World` of ``scene`` for ``robot``
    (solver settings: ``physics``, else :func:`physics_for` the config)."""
    import importlib

    from robots import robot_spec

    cfg = config if config is not None else default_config(scene)
    module = importlib.import_module(f"sim.scenes.{scene}")
    return module.build(robot_spec(robot), cfg, physics or physics_for(scene, cfg))
