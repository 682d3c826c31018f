"""The robots kbs knows (their example-robot-data sources) and ``robot_spec(name)``."""

from __future__ import annotations

import sys
from functools import partial
from pathlib import Path

from robots import cache
from robots.spec import RobotSpec
from robots.urdf import RobotSource, process_urdf, processor_fingerprint, spec_from_urdf

_PR2_ARM = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "upper_arm_roll_joint",
    "elbow_flex_joint",
    "forearm_roll_joint",
    "wrist_flex_joint",
    "wrist_roll_joint",
)
_PR2_GRIP_OPEN = 0.45  # rad of the finger joints: about 8 cm between the pads

SOURCES: dict[str, RobotSource] = {
    "pr2": RobotSource(
        relpath="pr2_description/urdf/pr2.urdf",
        base_link="base_footprint",
        torso=("torso_lift_joint",),
        arms={
            "right": tuple("r_" + j for j in _PR2_ARM),
            "left": tuple("l_" + j for j in _PR2_ARM),
        },
        tool_frames={"right": "r_gripper_tool_frame", "left": "l_gripper_tool_frame"},
        fixed_values={
            "r_gripper_l_finger_joint": _PR2_GRIP_OPEN,
            "l_gripper_l_finger_joint": _PR2_GRIP_OPEN,
        },
    ),
    "tiago": RobotSource(
        relpath="tiago_description/robots/tiago.urdf",
        base_link="base_footprint",
        torso=("torso_lift_joint",),
        arms={"right": tuple(f"arm_{i}_joint" for i in range(1, 8))},
        tool_frames={"right": "hand_grasping_frame"},
        fixed_values={},
    ),
}

ROBOTS: tuple[str, ...] = tuple(SOURCES)


def robots_dir() -> Path:
    """Locate example-robot-data's ``robots/`` folder (installed by the cmeel wheel)."""
    candidates: list[Path] = []
    try:
        from importlib import metadata

        dist = metadata.distribution("example-robot-data")
        for f in dist.files or ():
            s = str(f)
            if s.endswith("pr2_description/urdf/pr2.urdf"):
                candidates.append(Path(str(dist.locate_file(f))).parents[2])
                break
    except Exception:  # fall back to globbing below
        pass
    for p in sys.path + [sys.prefix]:
        candidates.extend(Path(p).glob("cmeel.prefix/share/example-robot-data/robots"))
        candidates.extend(
            Path(p).glob("lib/python3*/site-packages/cmeel.prefix/share/example-robot-data/robots")
        )
    for c in candidates:
        if (c / "pr2_description").is_dir():
            return c.resolve()
    raise FileNotFoundError(
        "example-robot-data robots not found; install the 'example-robot-data' package"
    )


def _robots_version() -> str:
    """example-robot-data's version: which mesh files exist (and are kept) depends on it."""
    try:
        from importlib import metadata

        return metadata.version("example-robot-data")
    except Exception:  # not installed as a distribution (a source tree): the path still keys it
        return "unknown"


def robot_spec(name: str) -> RobotSpec:
    """The processed robot ``name`` ("pr2" or "tiago"), its URDF taken from or put in the cache.

    The file name keys the robot, the processor (version and limits), the registry entry, the
    example-robot-data folder and version (absolute mesh paths) and the source text, so a valid
    file of that name is exactly what processing would write again.
    """
    if name not in SOURCES:
        raise ValueError(f"unknown robot {name!r}; choose one of {', '.join(ROBOTS)}")
    src = SOURCES[name]
    erd = robots_dir()
    source_text = (erd / src.relpath).read_text()
    key = cache.cache_key(
        processor_fingerprint(), repr(src), str(erd), _robots_version(), source_text
    )
    return cache.cached(
        f"{name}-{key}.urdf",
        build=partial(process_urdf, src, source_text, erd),
        load=partial(spec_from_urdf, name, src),
    )
