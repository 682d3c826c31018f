"""Zenoh key expressions of the kbs bus, and validation of the names put into them.

Ids come before kinds (``kbs/<robot>/sim/state``), so one robot's traffic is ``kbs/<robot>/**``.
Names that end up inside a key are checked here: a ``/``, ``..``, ``*`` or ``$`` in a theory or
robot name would address other keys or wildcards, so such names are refused, never escaped.
"""

from __future__ import annotations

import re

ROOT = "kbs"
_NAME = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_\-]{0,63}$")


class BadName(ValueError):
    """A robot, theory or service name that cannot be used inside a key expression."""


def check_name(name: object, what: str = "name") -> str:
    """Return ``name`` if it is a safe single key chunk, else raise :class:`BadName`."""
    if not isinstance(name, str) or not _NAME.match(name):
        raise BadName(
            f"invalid {what} {name!r}: use 1-64 letters, digits, '_' or '-' "
            "(no '/', '..', wildcards or spaces)"
        )
    return name


def state(robot: str) -> str:
    """Sim state of one robot's world, published every control period."""
    return f"{ROOT}/{check_name(robot, 'robot')}/sim/state"


def command(robot: str) -> str:
    """Joint velocity command for one robot, published by its controller."""
    return f"{ROOT}/{check_name(robot, 'robot')}/sim/command"


def sim_status(robot: str) -> str:
    """The sim's own status of one robot's world (its command watchdog), on start and change."""
    return f"{ROOT}/{check_name(robot, 'robot')}/sim/status"


def facts(robot: str) -> str:
    """Qualitative facts of one robot's control loop, published on reasoning ticks."""
    return f"{ROOT}/{check_name(robot, 'robot')}/facts"


def decision(robot: str) -> str:
    """The reasoner's decision for one robot, answering its facts."""
    return f"{ROOT}/{check_name(robot, 'robot')}/decision"


def status(robot: str) -> str:
    """Controller status of one robot: phase, safe stop, outcome."""
    return f"{ROOT}/{check_name(robot, 'robot')}/controller/status"


REASONER = f"{ROOT}/reasoner"
THEORIES = f"{REASONER}/theories"
EVENTS = f"{REASONER}/events"


def theory(name: str) -> str:
    """One theory: get returns source and status, put of a new source hot-swaps it."""
    return f"{REASONER}/theory/{check_name(name, 'theory name')}"


def infer(name: str) -> str:
    """Remote inference with one named theory."""
    return f"{REASONER}/infer/{check_name(name, 'theory name')}"


def explain(name: str) -> str:
    """Explanation of one literal under one named theory."""
    return f"{REASONER}/explain/{check_name(name, 'theory name')}"


def swap(name: str) -> str:
    """Hot swap with a reply: the new version or the errors."""
    return f"{REASONER}/swap/{check_name(name, 'theory name')}"


def alive(role: str, ident: str) -> str:
    """Liveliness token of one service instance."""
    return f"{ROOT}/alive/{check_name(role, 'role')}/{check_name(ident, 'id')}"


def alive_any(role: str) -> str:
    """Key expression matching every liveliness token of a role."""
    return f"{ROOT}/alive/{check_name(role, 'role')}/*"
