"""SEMINT's geometric thresholds follow the scene's sizes (controller/semint/relative.py), and on
the default scenes they are exactly the configured floats (the benchmark runs depend on it)."""

from __future__ import annotations

import dataclasses

import pytest

from controller.config import load_task
from controller.semint.config import SemintConfig
from controller.semint.relative import REFERENCE, RELATIVE, relative_to_scene, sizes_of
from sim.scene_file import load_scene
from sim.scenes import build_scene, default_config
from sim.service import plain, scene_description


def described(task: str, sets: list[str] | None = None) -> dict:
    cfg = load_scene(task, None, sets or []).apply(default_config(task))
    return plain(scene_description(build_scene(task, "pr2", cfg)))


@pytest.mark.parametrize("task", ["pour", "drain", "scrape"])
def test_the_reference_sizes_are_the_default_scenes(task: str) -> None:
    assert sizes_of(described(task)) == REFERENCE[task]


@pytest.mark.parametrize("task", ["pour", "drain", "scrape"])
def test_on_the_default_scene_every_threshold_is_the_configured_float(task: str) -> None:
    scene = described(task)
    cfg = load_task(task)
    for theory in [task, *cfg.semint_by_theory]:
        configured = cfg.semint_for(theory)
        scaled, ratios = relative_to_scene(configured, scene, task)
        assert scaled == configured and all(r == 1.0 for r in ratios.values())
        for name in RELATIVE:  # bit for bit, not merely close
            assert getattr(scaled, name).hex() == getattr(configured, name).hex()


def test_a_wider_bowl_and_smaller_particles_scale_their_thresholds() -> None:
    scene = described("pour", ["destination.inner_radius=0.08", "particles.radius=0.0035"])
    base = SemintConfig()
    scaled, ratios = relative_to_scene(base, scene, "pour")
    assert ratios["destination_opening"] == pytest.approx(0.08 / 0.05)
    assert scaled.placement_tolerance_m == pytest.approx(0.005 * 0.08 / 0.05)
    assert scaled.leaving_lip_m == pytest.approx(0.015 * 0.0035 / 0.005)
    assert scaled.near_m == base.near_m  # the same source cup


def test_a_bigger_ball_in_a_shallower_pot_keeps_the_hysteresis_the_right_way_round() -> None:
    scene = described("drain", ["ball_radius=0.025", "pot_inner=[0.06, 0.09, 0.055]"])
    base = load_task("drain").semint_for("drain_precise")
    scaled, ratios = relative_to_scene(base, scene, "drain")
    assert scaled.at_rim_m == pytest.approx(base.at_rim_m * 0.025 / 0.015)
    assert ratios["source_depth"] == pytest.approx(0.055 / 0.07)
    assert scaled.at_rim_release_m >= scaled.at_rim_m


def test_sizes_the_state_does_not_give_leave_thresholds_as_configured() -> None:
    base = dataclasses.replace(SemintConfig(), near_m=0.4)
    scene = {"roles": {"source": "a", "destination": "b"}, "containers": {}}
    assert relative_to_scene(base, scene, "pour")[0] == base
    assert relative_to_scene(base, described("pour"), "my_task")[0] == base  # no reference
