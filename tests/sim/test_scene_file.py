"""Scene files and --set (sim/scene_file.py): every field settable, every mistake named where it is
(file:line or the --set argument) before anything starts, the default scene untouched."""

from __future__ import annotations

import dataclasses
import typing
from pathlib import Path

import pytest

from sim.config import DrainConfig, PourConfig, ScrapeConfig
from sim.scene_file import CONFIGS, SceneError, key_lines, load_scene, parse_value, schema


def problems(task: str, file: Path | None = None, sets: list[str] | None = None) -> list[str]:
    with pytest.raises(SceneError) as err:
        load_scene(task, file, sets or [])
    return err.value.problems


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "scene.toml"
    path.write_text(text)
    return path


def test_a_file_then_the_sets_override_nested_and_top_level_fields(tmp_path: Path) -> None:
    path = write(
        tmp_path,
        'task = "pour"\n'
        "start_distance = [0.3, 0.4]\n"
        "[destination]\n"
        "inner_radius = 0.08\n"
        "height = 0.1\n"
        "[particles]\n"
        "count = 60\n",
    )
    scene = load_scene("pour", path, ["particles.count=200", "variant=bottle", "side=-1"])
    cfg = scene.apply(PourConfig(seed=4))
    assert cfg.destination.inner_radius == 0.08 and cfg.destination.height == 0.1
    assert cfg.particles.count == 200  # the --set after the file wins
    assert cfg.start_distance == (0.3, 0.4) and cfg.variant == "bottle" and cfg.side == -1
    assert cfg.seed == 4 and cfg.source == PourConfig().source  # the rest as it was
    rec = scene.record()
    assert rec["file"] == str(path) and rec["set"][0] == "particles.count=200"
    assert rec["overrides"]["particles.count"] == 200
    assert rec["overrides"]["start_distance"] == [0.3, 0.4]
    args = scene.args()  # every checked value, so a child builds what was checked
    sets = [args[i + 1] for i in range(0, len(args), 2)]
    assert args[::2] == ["--set"] * len(sets)
    assert "start_distance=[0.3, 0.4]" in sets and 'variant="bottle"' in sets
    again = load_scene("pour", None, sets)
    assert again.apply(PourConfig(seed=4)) == cfg and again.values == scene.values


def test_an_inline_table_and_a_number_for_a_range(tmp_path: Path) -> None:
    path = write(
        tmp_path, "destination = { inner_radius = 0.07, sides = 12 }\nstart_distance = 1.1\n"
    )
    cfg = load_scene("pour", path).apply(PourConfig())
    assert cfg.destination.inner_radius == 0.07 and cfg.destination.sides == 12
    assert cfg.start_distance == (1.1, 1.1)


def test_nothing_given_changes_nothing() -> None:
    for task, cls in CONFIGS.items():
        assert load_scene(task).apply(cls()) == cls()


@pytest.mark.parametrize("cls", [PourConfig, DrainConfig, ScrapeConfig])
def test_every_field_but_the_seed_has_a_range_or_choices(cls: type) -> None:
    task = {PourConfig: "pour", DrainConfig: "drain", ScrapeConfig: "scrape"}[cls]
    for key, leaf in schema(task).items():
        assert {"range", "choices", "fixed"} & set(leaf.meta), key
        if "range" in leaf.meta:  # the default lies within its own range
            load_scene(task, None, [f"{key}={_toml(leaf.default)}"])


def _toml(value: typing.Any) -> str:
    if isinstance(value, tuple):
        return "[" + ", ".join(repr(v) for v in value) + "]"
    return f'"{value}"' if isinstance(value, str) else repr(value)


def test_an_unknown_key_names_the_line_and_the_nearest_key(tmp_path: Path) -> None:
    path = write(tmp_path, "# a wide bowl\n\n[destination]\nheight = 0.1\ninner_radus = 0.08\n")
    assert problems("pour", path) == [
        f"{path}:5: unknown key destination.inner_radus; did you mean destination.inner_radius?"
    ]
    assert problems("pour", sets=["particle.count=3"]) == [
        "--set particle.count=3: unknown key particle.count; did you mean particles.count?"
    ]
    assert "did you mean particles.count?" in problems("pour", sets=["count=3"])[0]


def test_a_wrong_type_names_the_line(tmp_path: Path) -> None:
    path = write(tmp_path, "[particles]\nfriction = 1\ncount = 2.5\n")
    assert problems("pour", path) == [
        f"{path}:3: particles.count = 2.5: an integer expected, not a number"
    ]
    assert problems("pour", sets=["particles.friction=high"]) == [
        "--set particles.friction=high: particles.friction = 'high': a number expected, "
        "not a string"
    ]
    assert "an array of 2 numbers expected" in problems("pour", sets=["start_distance=[1]"])[0]
    assert "is a table" in problems("pour", sets=["destination=3"])[0]


def test_a_value_out_of_its_physical_range_names_the_line(tmp_path: Path) -> None:
    path = write(tmp_path, "particles.radius = 0.001\n")
    assert problems("pour", path) == [
        f"{path}:1: particles.radius = 0.001: out of its range 0.0035 to 0.008 m"
    ]
    assert "out of its range" in problems("pour", sets=["destination.wall=0.001"])[0]
    got = problems("drain", sets=["pot_inner=[0.06, 0.2, 0.07]"])[0]
    assert "(element 2): out of its range 0.05 to 0.12 m" in got
    assert "one of 'cup', 'bottle'" in problems("pour", sets=["variant=jug"])[0]


def test_every_problem_is_reported_at_once(tmp_path: Path) -> None:
    path = write(tmp_path, 'task = "drain"\n[source]\nwall = 0.5\n')
    got = problems("pour", path, ["bogus.key=1", "particles.count"])
    assert got == [
        f"{path}:1: a scene for 'drain', but the task is 'pour'",
        "--set particles.count: KEY=VALUE expected (e.g. particles.count=200)",
        f"{path}:3: source.wall = 0.5: out of its range 0.004 to 0.02 m",
        "--set bogus.key=1: unknown key bogus.key",
    ]


def test_the_seed_is_the_commands_not_the_scenes() -> None:
    assert problems("pour", sets=["seed=3"]) == [
        "--set seed=3: seed is not a scene setting: --seed sets it"
    ]


def test_not_toml_and_no_file(tmp_path: Path) -> None:
    path = write(tmp_path, "[particles]\ncount = = 3\n")
    (got,) = problems("pour", path)
    assert got.startswith(f"{path}:2:") and "not TOML" in got
    (got,) = problems("pour", tmp_path / "missing.toml")
    assert "cannot read the scene file" in got


def test_what_only_the_whole_scene_tells_names_the_key_that_set_it(tmp_path: Path) -> None:
    assert problems("pour", sets=["goal=200"]) == ["--set goal=200: goal 200 > 140 particles"]
    path = write(tmp_path, "[particles]\ncount = 400\nradius = 0.008\n")
    (got,) = problems("pour", path)
    assert got.startswith(f"{path}:2:") and "cannot pack" in got
    (got,) = problems("drain", sets=["ball_radius=0.01", "particles.radius=0.006"])
    assert got.startswith("--set ball_radius=0.01:") and "not retained" in got
    assert (
        "do not fit on a board"
        in problems("scrape", sets=["cube_count=6", "board=[0.09, 0.1, 0.008]"])[0]
    )


def test_key_lines_follow_tables_dotted_keys_and_inline_tables() -> None:
    text = (
        '"task" = "pour"\n'
        "[destination]  # the bowl\n"
        "inner_radius = 0.07\n"
        "particles.count = 3\n"
        "[ particles ]\n"
        "x = { a = 1, b = 2 }\n"
    )
    lines = key_lines(text)
    assert lines["task"] == 1 and lines["destination.inner_radius"] == 3
    assert lines["destination.particles.count"] == 4
    assert lines["particles.x.b"] == 6


def test_set_values_read_as_toml_with_bare_words_as_strings() -> None:
    assert parse_value("0.07") == 0.07 and parse_value("200") == 200
    assert parse_value("[0.3, 0.5]") == [0.3, 0.5] and parse_value("bottle") == "bottle"
    assert parse_value('"cup"') == "cup" and parse_value("true") is True


def test_the_defaults_are_the_scenes_as_before() -> None:
    """The metadata changed no default (the benchmark tables depend on them)."""
    cup = PourConfig().source
    assert (cup.inner_radius, cup.height, cup.wall, cup.sides, cup.bottom) == (
        0.035,
        0.16,
        0.0088,
        8,
        0.03,
    )
    assert PourConfig().table_offset == 0.0 and DrainConfig().table_offset == 0.0
    assert dataclasses.asdict(DrainConfig().particles)["count"] == 100


@pytest.mark.parametrize("path", sorted((Path(__file__).parents[2] / "scenes").glob("*.toml")))
def test_the_shipped_scene_files_load(path: Path) -> None:
    import tomllib

    task = tomllib.loads(path.read_text())["task"]
    assert load_scene(task, path).values


def test_harder_particles_get_more_solver_iterations_and_the_default_scenes_none() -> None:
    from sim.config import PhysicsConfig
    from sim.scenes import MAX_ITERATIONS, default_physics, physics_for

    for task, cls in CONFIGS.items():
        assert physics_for(task, cls()) == default_physics(task)
    assert physics_for("pour", None) == PhysicsConfig()
    hard = load_scene("pour", None, ["particles.count=300", "particles.radius=0.0035"])
    got = physics_for("pour", hard.apply(PourConfig()))
    assert got.iterations == 92 and got.timestep == PhysicsConfig().timestep  # 30 * 300/140 * 5/3.5
    worst = ["particles.count=400", "particles.radius=0.0035", "particles.friction=0.5"]
    assert physics_for("pour", load_scene("pour", None, worst).apply(PourConfig())).iterations == (
        MAX_ITERATIONS
    )
