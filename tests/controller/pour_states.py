"""Real ``protocol`` messages for the controller tests: the PR2 holding a cup of particles next to
a bowl, and the reasoner's decisions (importable from the tests: ``conftest.py`` puts this folder
on the path)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from protocol import Decision, State

ROBOT = "pr2"


def pour_scene() -> dict:
    """The scene description the sim publishes for the pouring scene: roles, containers, goal."""
    return {
        "roles": {"source": "cup", "destination": "bowl"},
        "containers": {
            "cup": {"kind": "cup", "rim_height": 0.16, "radius": 0.035, "sides": 8},
            "bowl": {"kind": "cup", "rim_height": 0.12, "radius": 0.05, "sides": 8},
        },
        "goal": 40,
    }


def make_state(model, q, seq, t, cup_pose, bowl_pos, in_bowl=0, lockstep=False):
    """State ``seq`` at sim time ``t``: 140 particles, ``in_bowl`` of them in the bowl."""
    rng = np.random.default_rng(seq)
    inside = rng.uniform(-0.8, 0.8, (140 - in_bowl, 3)) * [0.03, 0.03, 0.06] + [0, 0, 0.08]
    pts_cup = inside @ cup_pose.rotation.T + cup_pose.translation
    pts_bowl = rng.uniform(-0.8, 0.8, (in_bowl, 3)) * [0.04, 0.04, 0.04] + bowl_pos + [0, 0, 0.05]
    quat = pin.Quaternion(cup_pose.rotation)
    return State(
        robot=ROBOT,
        seq=seq,
        t=t,
        joint_names=list(model.joint_names),
        q=np.asarray(q, float),
        qd=np.zeros(model.nv),
        objects={
            "cup": {"pos": list(cup_pose.translation), "quat": [quat.w, quat.x, quat.y, quat.z]},
            "bowl": {"pos": list(bowl_pos), "quat": [1.0, 0.0, 0.0, 0.0]},
        },
        particles={"particles": np.vstack([pts_cup, pts_bowl]).astype(np.float32)},
        scene=pour_scene(),
        lockstep=lockstep,
    )


def decision(
    facts_seq, perform, query=(), rules=None, robot=ROBOT, error=None, epoch="", timing=None
):
    """The reasoner's decision on facts ``facts_seq`` of the controller's run ``epoch``."""
    return Decision(
        robot=robot,
        seq=facts_seq,
        t=0.0,
        facts_seq=facts_seq,
        theory="pour",
        version="v1",
        perform=list(perform),
        query=list(query),
        rules=rules or {},
        error=error,
        epoch=epoch,
        timing=timing or {},
    )
