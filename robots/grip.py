"""How far a PR2 gripper is open, set on a MuJoCo spec of the processed URDF.

The processed URDF freezes the PR2's finger joints at ``registry._PR2_GRIP_OPEN`` (0.45 rad,
~8 cm between the pads: what holding the pouring cups needs). A scene whose hands hold a thin
wall (the draining pot's end walls, 8.8 mm) closes them onto it instead, or the open fingers
reach ~5.6 cm past the wall towards the other hand, and on a pot less than ~19 cm long the two
hands' finger tips overlap (the drain suite's small pot: 16 mm deep from the first step).

Each finger link hangs on the palm by a fixed joint turned by the opening angle theta about the
palm's z axis (the left finger +theta, the right -theta) and its tip link turns back by the same
angle, so the pads stay parallel; the pads' inner faces are ``gap(theta) = 2 (0.0914 sin theta +
c)`` apart, 0.0914 m the finger's length and c = -1.2 mm fitted to the tips' collision hulls
(within 1 mm from 0.05 to 0.45 rad: ``tests/robots/test_grip.py`` measures it with MuJoCo's
distance between the two tips). Pure Python: the spec (a ``mujoco.MjSpec``) is passed in.
"""

from __future__ import annotations

import math
from typing import Any

#: The finger link's length from its joint to the tip's joint (m), from the PR2 URDF.
FINGER_LENGTH = 0.0914
#: The pads' inner faces' offset beyond the tip joints (m): fitted to the hulls (module doc).
PAD_OFFSET = -0.0012
#: How much wider than the wall the fingers stay (m): the pads clear the wall by 5 mm a side.
WALL_MARGIN = 0.01

#: (body suffix, sign of theta) of the four bodies the opening turns.
_FINGERS = (("l_finger_link", 1.0), ("r_finger_link", -1.0),
            ("l_finger_tip_link", -1.0), ("r_finger_tip_link", 1.0))  # fmt: skip


def gap(theta: float) -> float:
    """Distance between the pads' inner faces at opening angle ``theta`` (rad)."""
    return 2.0 * (FINGER_LENGTH * math.sin(theta) + PAD_OFFSET)


def angle_for_gap(width: float) -> float:
    """The opening angle whose pads are ``width`` apart (m), within the fingers' reach."""
    s = (width / 2.0 - PAD_OFFSET) / FINGER_LENGTH
    if not 0.0 < s < 1.0:
        raise ValueError(f"a PR2 gripper cannot open to {width:.4f} m")
    return math.asin(s)


def angle_for_wall(thickness: float) -> float:
    """The opening that holds a wall of this thickness (m) with ``WALL_MARGIN`` to spare."""
    return angle_for_gap(thickness + WALL_MARGIN)


def set_opening(spec: Any, gripper: str, theta: float) -> None:
    """Turn the fingers of ``gripper`` (body prefix, e.g. ``"l_gripper"``) of a MuJoCo spec of
    the processed PR2 URDF to opening angle ``theta`` (rad), whatever they were frozen at."""
    half = 0.5 * theta
    for suffix, sign in _FINGERS:
        body = spec.body(f"{gripper}_{suffix}")
        if body is None:
            raise ValueError(f"the robot has no body {gripper}_{suffix}")
        body.quat = [math.cos(half), 0.0, 0.0, sign * math.sin(half)]


def apply_openings(spec: Any, openings: dict[str, float] | None) -> None:
    """:func:`set_opening` for each ``{gripper prefix: angle}`` (a scene's ``grip_opening``)."""
    for gripper, theta in (openings or {}).items():
        set_opening(spec, gripper, float(theta))
