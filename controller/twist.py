"""Motion primitives to a desired task-frame twist: the paper's eq. (1) and eq. (3).

The reasoner concludes primitives such as ``increaseTilting(cup)``. A per-task table (see
``controller/configs/*.toml``) maps each primitive name to one signed axis token of the Boolean set

    B = {x+, x-, y+, y-, z+, z-, t+, t-, r+, r-, p+, p-}

(several primitives may share a token; a token is 1 when any of them is active). Eq. (1) turns B
into the twist of the controlled frame in the common reference frame:

    v_d = alpha * (x+ - x-,  y+ - y-,  z+ - z-)
    w_d = n_t * (beta * t+ - gamma * t-) + n_z * beta * (r+ - r-)

and eq. (3), for a second frame (the scraping hand), pushes along a unit direction n_p:

    v_d2 = a * (p+ - p-) * n_p,   w_d2 = 0.

A table entry may scale its token, ``"t+*3"``: that primitive sets the token to 3 instead of 1,
i.e. tilts at 3 beta (a theory's fast or gentle variant of a paper primitive, e.g.
drain_precise's ``increaseTiltingFast``). When several active primitives share a token it takes
the largest of their values, so a gentle variant never slows the paper's primitive beside it.

A frame may turn back up about an axis taken from its own pose (``tilt_back_axis =
"n_t_then_upright"`` in the task config): while the net tilt command is negative it turns about
the fixed n_t as long as that lowers its tilt at least half as fast as turning straight up would,
and from there about

    n_b = (z_f x z) / |z_f x z|,

the axis whose positive rotation moves the frame's height axis z_f straight back to the vertical
z (d z_f / dt = n_b x z_f points up the great circle). About n_t the tilt falls at
((n_t x z_f) . z) / |z_f x z| per unit of rotation, 1 while z_f leans in the plane n_t tilts
in; a frame whose height axis has drifted out of that plane (a pot turned about its own axis
while tilted, a QP that tracks the rotation imperfectly) never comes upright about n_t: it
passes its nearest point and tips over on the other side. Retracing the path of the tilt about
n_t while it works keeps a pot's pouring corner where it was (turned straight up from 88
degrees, drain_precise's corner swung 60 degrees off the bowl and spilled).

Two tokens besides the paper's are accepted: ``w+`` moves along the horizontal unit vector from
the source towards the destination (for ``moveTowards``), and ``r~`` rotates about n_z with the
sign SEMINT measured (for ``rotateTowards``: turn the pouring corner towards the destination).
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

#: Every axis token a primitive table may use.
TOKENS: frozenset[str] = frozenset({f"{a}{s}" for a in "xyztrpw" for s in "+-"} | {"r~"})
_AXIS = re.compile(r"^\s*([a-z][+\-~])\s*(?:\*\s*([0-9]*\.?[0-9]+(?:[eE][+\-]?[0-9]+)?))?\s*$")
_NAME = re.compile(r"^\s*(?:P_)?([A-Za-z_][A-Za-z0-9_]*)\s*(?:\(.*\))?\s*$")


@dataclass(frozen=True)
class Gains:
    """Velocity gains of eq. (1) and (3): alpha m/s, beta and gamma rad/s, push m/s (paper 6.1)."""

    alpha: float = 0.02
    beta: float = 0.03
    gamma: float = 1.0
    push: float = 0.02


def primitive_name(primitive: str) -> str:
    """``"P_increaseTilting(cup)"`` or ``"increaseTilting(cup)"`` -> ``"increaseTilting"``."""
    m = _NAME.match(primitive)
    if not m:
        raise ValueError(f"not a primitive literal: {primitive!r}")
    return m.group(1)


@lru_cache(maxsize=256)
def parse_axis(entry: str) -> tuple[str, float]:
    """A primitive-table entry to its token and scale: ``"t-"`` -> ``("t-", 1.0)``,
    ``"t-*0.2"`` -> ``("t-", 0.2)``; ValueError for an unknown token or a scale that is not > 0.
    Cached: the tables are few and fixed, and boolean_set runs every control tick."""
    m = _AXIS.match(entry)
    if not m or m.group(1) not in TOKENS:
        tokens = sorted(TOKENS)
        raise ValueError(f"not an axis token: {entry!r} (use one of {tokens}, or TOKEN*SCALE)")
    scale = float(m.group(2)) if m.group(2) else 1.0
    if scale <= 0.0:
        raise ValueError(f"axis scale must be > 0: {entry!r}")
    return m.group(1), scale


def boolean_set(
    primitives: Iterable[str], table: Mapping[str, str]
) -> tuple[dict[str, float], list[str]]:
    """The Boolean set B of the active primitives, and the primitives the table does not know.

    B maps each token to 1.0 if any active primitive maps to it, else 0.0 (every token present);
    a scaled entry (``"t-*0.2"``) contributes its scale, and a token takes the largest contribution.
    """
    b = dict.fromkeys(TOKENS, 0.0)
    unknown: list[str] = []
    for p in primitives:
        try:
            entry = table.get(primitive_name(p))
        except ValueError:
            entry = None
        if entry is None:
            unknown.append(p)
        else:
            token, scale = parse_axis(entry)
            b[token] = max(b[token], scale)
    return b, unknown


def tilt_direction(source_xy: np.ndarray, destination_xy: np.ndarray) -> np.ndarray:
    """n_t: the axis whose positive rotation tips the source's opening towards the destination.

    Chosen once, from where the source starts, as a left or right tilt in the common frame (x
    forward, y left, z up): a rotation theta about axis a moves the up axis by theta * (a x z),
    so tipping towards d = +-y needs a = z x d, i.e. -x when the destination is on the left
    (+y) and +x when it is on the right.
    """
    dy = float(destination_xy[1] - source_xy[1])
    side = 1.0 if dy >= 0.0 else -1.0
    return np.cross([0.0, 0.0, 1.0], [0.0, side, 0.0])


def eq1_twist(
    b: Mapping[str, float],
    gains: Gains,
    n_t: np.ndarray,
    n_z: np.ndarray,
    towards: np.ndarray | None = None,
    rotate_sign: float = 0.0,
    n_back: np.ndarray | None = None,
) -> np.ndarray:
    """Eq. (1): desired twist (v, w) of the controlled frame in the common frame.

    ``towards`` is the horizontal unit vector source -> destination used by ``w+``/``w-``;
    ``rotate_sign`` (+1, -1 or 0) is the sign of the rotation ``r~`` asks for; ``n_back``, when
    given, is the axis a negative net tilt turns about (rate ``-tilt``) instead of ``-n_t``.
    """
    # Python floats: the same products and sums, in the same order, as the vector expressions
    # above (every step one IEEE operation either way), at a fifth of numpy's per-call cost
    alpha, beta = float(gains.alpha), float(gains.beta)
    v = [alpha * float(b["x+"] - b["x-"]), alpha * float(b["y+"] - b["y-"])]
    v.append(alpha * float(b["z+"] - b["z-"]))
    if towards is not None:
        k = alpha * float(b["w+"] - b["w-"])
        v = [
            vi + k * ti for vi, ti in zip(v, np.asarray(towards, dtype=float).tolist(), strict=True)
        ]
    r = float(b["r+"] - b["r-"] + b["r~"] * float(np.sign(rotate_sign)))
    tilt = float(beta * b["t+"] - gains.gamma * b["t-"])
    n_t_, n_z_ = np.asarray(n_t, float).tolist(), np.asarray(n_z, float).tolist()
    if n_back is not None and tilt < 0.0:
        n_t_, tilt = np.asarray(n_back, float).tolist(), -tilt
    w = [a * tilt + c * beta * r for a, c in zip(n_t_, n_z_, strict=True)]
    return np.array(v + w)


def tilt_back_axis(z_frame: np.ndarray, min_sin: float = 0.01) -> np.ndarray | None:
    """n_b: the unit axis turning the height axis ``z_frame`` straight back up (module doc).

    ``None`` within ``asin(min_sin)`` (0.6 degrees) of upright, where the axis is not defined
    well and the fixed n_t serves.
    """
    x, y, z = (float(c) for c in z_frame)
    # z_f x (0, 0, 1) = (y, -x, 0)
    s = (x * x + y * y) ** 0.5
    if s < min_sin * (x * x + y * y + z * z) ** 0.5:
        return None
    return np.array([y / s, -x / s, 0.0])


#: n_t serves a tilt back while it lowers the tilt at least this fraction of the straight rate.
TILT_BACK_MIN_RATE = 0.5


def n_t_tilt_back_rate(z_frame: np.ndarray, n_t: np.ndarray) -> float:
    """How fast turning back about n_t (a rotation about -n_t) lowers the tilt of ``z_frame``,
    per unit of rotation: 1 in n_t's plane, 0 at its nearest point to upright, negative past it.

    With the unit rotation -n_t, d z_f / dt = z_f x n_t, whose vertical part is
    (z_f x n_t)_z = x n_ty - y n_tx; the tilt theta (cos theta = z_f . z) falls at that over
    sin theta = |z_f x z|.
    """
    x, y, _ = (float(c) for c in z_frame)
    a, b, _ = (float(c) for c in n_t)
    s = (x * x + y * y) ** 0.5
    return 1.0 if s == 0.0 else (x * b - y * a) / s


def tilt_back_choice(
    z_frame: np.ndarray, n_t: np.ndarray, min_rate: float = TILT_BACK_MIN_RATE
) -> np.ndarray | None:
    """The axis a tilt back turns about: ``None`` (the fixed n_t) while it lowers the tilt at
    ``min_rate`` or more of the straight rate, else n_b (``tilt_back_axis``)."""
    if n_t_tilt_back_rate(z_frame, n_t) >= min_rate:
        return None
    return tilt_back_axis(z_frame)


def eq3_twist(b: Mapping[str, float], gains: Gains, n_p: np.ndarray) -> np.ndarray:
    """Eq. (3): desired twist of a second frame, pushing along the unit direction n_p."""
    v = gains.push * (b["p+"] - b["p-"]) * np.asarray(n_p, dtype=float)
    return np.concatenate([v, np.zeros(3)])
