"""``kbs bench controller``: its start pose is one a run could have (no robot shape within the
safety distance of its table), so the figures measure the dampers of a real approach."""

from __future__ import annotations

import argparse

import numpy as np
import pinocchio as pin

from controller.bench import _hold_pose, _scene, run_bench
from controller.collision import CollisionScene
from controller.config import load_task


def test_the_bench_starts_clear_of_its_table(pr2):
    c = load_task("pour").collision
    q = _hold_pose(pr2)
    pr2.update(q)
    cup_w = pr2.placement(pr2.tool_frames["right"]) * pin.SE3(np.eye(3), np.array([0.1, 0, 0]))
    bowl = cup_w.translation + np.array([0.05, 0.25, -0.25])
    scene, objects = _scene(cup_w, bowl, pr2.description.tool_frames["right"])
    cs = CollisionScene(pr2.description, scene, objects, q, c.pairs, c.influence, 16, (), c.safety)
    configured = {c.safety} | {p[2] for p in c.pairs if len(p) == 4}
    assert cs.pairs > 0 and set(np.unique(cs.safety)) <= configured  # none lowered at the start


def test_the_bench_reports_its_figures(capsys):
    out = run_bench(argparse.Namespace(ticks=20, robot="pr2", no_avoid=False, json=True))
    assert out["ticks"] == 20 and out["pairs"] > 0
    assert 0 < out["cpu_p50_ms"] <= out["cpu_p99_ms"]
    assert out["close_max"] < 16  # not every pair at once: the start is clear
