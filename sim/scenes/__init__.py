"""Scene builders, one module per scene: ``build_scene(name, robot, config, physics) -> World``."""

from __future__ import annotations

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


def build_scene(scene: str, robot: str, config=None, physics: PhysicsConfig | None = None):
    """Build, settle and return the :class:`sim.world.World` of ``scene`` for ``robot``."""
    import importlib

    from robots import robot_spec

    cfg = config if config is not None else default_config(scene)
    module = importlib.import_module(f"sim.scenes.{scene}")
    return module.build(robot_spec(robot), cfg, physics or default_physics(scene))
