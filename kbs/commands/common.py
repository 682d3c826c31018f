"""What the kbs commands share: parent parsers for the flags several take, and the client adapter.

A command module lists the parents it takes in ``parents()``; ``kbs.cli`` builds its subparser
from them, then the module's ``add_arguments`` adds its own flags. Each shared flag is declared
here once, so its spelling, type and help are the same in every command; a default that differs
between commands for a reason is a parameter, and the command says why. Endpoint defaults live in
``protocol.session`` (only the help text here names them). Not a command itself: ``kbs.cli``
lists the command modules.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path
from typing import Any, TypeVar

from protocol.session import ENV_CONFIG, REASONER_ENDPOINT

T = TypeVar("T")

#: The robots every command that builds or drives one accepts.
ROBOTS = ("pr2", "tiago")
#: The format of every service's log lines (set up once, in ``kbs.cli.main``).
LOG_FORMAT = "%(asctime)s %(name)s %(levelname)s %(message)s"
#: Accepted ``--log-level`` names (any case).
LOG_LEVELS = ("DEBUG", "INFO", "WARNING", "ERROR", "CRITICAL")


def _parent() -> argparse.ArgumentParser:
    """An empty parent parser (no -h of its own: the command's parser has it)."""
    return argparse.ArgumentParser(add_help=False)


def zenoh_parent(
    listen: str | None = "a free loopback port", connect: str = "a peer or router"
) -> argparse.ArgumentParser:
    """``--listen EP``, ``--connect EP`` (both repeatable), ``--zenoh-config FILE``, and the secure
    profile's ``--secure DIR`` and ``--identity NAME`` (``protocol.secure``).

    ``listen`` says in the help where the command listens when not told (None: no ``--listen``,
    for a client); ``connect`` what it connects to. The defaults themselves are in protocol.session.
    """
    p = _parent()
    g = p.add_argument_group("Zenoh")
    if listen is not None:
        g.add_argument(
            "--listen",
            action="append",
            metavar="EP",
            help=f"endpoint to listen on (default: {listen})",
        )
    g.add_argument("--connect", action="append", metavar="EP", help=f"endpoint of {connect}")
    g.add_argument(
        "--zenoh-config", metavar="FILE", help=f"Zenoh config file (default: ${ENV_CONFIG})"
    )
    from protocol.secure import add_secure_arguments

    add_secure_arguments(g)
    return p


def client_parent() -> argparse.ArgumentParser:
    """The flags of a reasoner client: ``--connect``, ``--zenoh-config`` and ``--timeout S``."""
    zenoh = zenoh_parent(listen=None, connect=f"a reasoner (default {REASONER_ENDPOINT})")
    p = argparse.ArgumentParser(add_help=False, parents=[zenoh])
    p.add_argument(
        "--timeout", type=float, default=5.0, metavar="S", help="seconds to wait (default 5)"
    )
    return p


def clock_parent(default: bool | None, waits_for: str = "command") -> argparse.ArgumentParser:
    """``--lockstep`` / ``--realtime``: one ``lockstep`` flag, ``default`` when neither is given.

    ``--lockstep``: each step waits for its ``waits_for`` (the sim for the command on its state,
    the controller for the decision on its facts), so a run is the same for the same seed.
    ``--realtime``: the wall clock paces it and the latest one applies. ``default`` None leaves
    the choice to the command (``kbs up``: lockstep unless ``--view``). A pair rather than
    ``BooleanOptionalAction``: ``--realtime`` is the documented spelling of "not lockstep", and a
    third spelling (``--no-lockstep``) would add nothing.
    """
    if default is None:
        marks = (" (default without --view)", " (default with --view)")
    else:
        marks = (" (default)", "") if default else ("", " (default)")
    p = _parent()
    mode = p.add_mutually_exclusive_group()
    mode.add_argument(
        "--lockstep",
        dest="lockstep",
        action="store_true",
        default=default,
        help=f"wait for the {waits_for} of each step before going on{marks[0]}",
    )
    mode.add_argument(
        "--realtime",
        dest="lockstep",
        action="store_false",
        default=default,
        help=f"never wait: follow the wall clock, using the latest {waits_for}{marks[1]}",
    )
    return p


def logging_parent() -> argparse.ArgumentParser:
    """``--log-level LEVEL`` (default INFO) and ``-v/--verbose`` (the same as DEBUG).

    Both set ``log_level``; ``kbs.cli.main`` sets logging up from it before the command runs.
    """
    p = _parent()
    g = p.add_argument_group("logging")
    g.add_argument(
        "--log-level",
        type=str.upper,
        choices=LOG_LEVELS,
        default="INFO",
        metavar="LEVEL",
        help=f"log level: {', '.join(LOG_LEVELS)} (default INFO)",
    )
    g.add_argument(
        "-v",
        "--verbose",
        dest="log_level",
        action="store_const",
        const="DEBUG",
        default="INFO",
        help="debug logging (--log-level DEBUG)",
    )
    return p


def robot_parent() -> argparse.ArgumentParser:
    """``--robot pr2|tiago`` (default pr2, the paper's robot)."""
    p = _parent()
    p.add_argument("--robot", default="pr2", choices=ROBOTS, help="robot model (default pr2)")
    return p


def id_parent() -> argparse.ArgumentParser:
    """``--id NAME`` (default 0): the instance id in a service's liveliness token."""
    p = _parent()
    p.add_argument("--id", default="0", help="instance id of the liveliness token (default 0)")
    return p


def episode_parent() -> argparse.ArgumentParser:
    """The flags of a closed-loop run (``kbs up``, ``kbs demo``, ``kbs eval``): theory, budgets."""
    from kbs.launcher import REPO

    p = _parent()
    p.add_argument("--theory", help="theory name (default: the task's own)")
    p.add_argument(
        "--theories",
        type=Path,
        default=REPO / "theories",
        help="folder of *.dfl theories the reasoner serves (default: theories/)",
    )
    p.add_argument(
        "--max-sim-s",
        type=float,
        help="sim-time budget of a run (s) (default: pour 180, drain 600, scrape 180)",
    )
    p.add_argument("--max-wall-s", type=float, default=1800.0, help="wall-time budget of a run (s)")
    return p


def scene_parent() -> argparse.ArgumentParser:
    """``--scene FILE`` and ``--set KEY=VALUE`` (repeatable): the scene as data (sim/scene_file.py).

    The file first, then each ``--set`` in order; checked by :func:`scene_from_args` before
    anything starts.
    """
    p = _parent()
    g = p.add_argument_group("scene")
    g.add_argument(
        "--scene",
        metavar="FILE",
        help="scene file (TOML): fields of the task's scene config, e.g. [destination] "
        "inner_radius = 0.07 (README, 'Scenes as data')",
    )
    g.add_argument(
        "--set",
        dest="set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="set one scene field by its dotted key, after the file, e.g. --set "
        "particles.count=200 (repeatable)",
    )
    g.add_argument(
        "--obstacles",
        metavar="NAME",
        help="obstacle scene of the pouring task: between, shelf, clutter (sim/scenes/"
        "obstacles.py); the same as --set obstacles.kind=NAME, after the other sets",
    )
    return p


def scene_from_args(command: str, task: str, args: argparse.Namespace) -> Any:
    """The checked scene of ``--scene``/``--set`` (None when neither is given), or exit code 2
    with every problem printed (file:line or the ``--set`` argument)."""
    from sim.scene_file import SceneError, load_scene

    file, sets = getattr(args, "scene", None), list(getattr(args, "set", None) or [])
    if getattr(args, "obstacles", None):
        sets.append(f'obstacles.kind="{args.obstacles}"')
    if file is None and not sets:
        return None
    try:
        return load_scene(task, file, sets)
    except SceneError as exc:
        for problem in exc.problems:
            print(problem, file=sys.stderr)
        return fail(command, 2, f"bad scene ({len(exc.problems)} problem(s))")


def add_on_off(
    parser: argparse.ArgumentParser,
    flag: str,
    what: str,
    default: str | None = "on",
) -> None:
    """A switch spelled ``FLAG on|off`` (the documented spelling of the reasoner's switches).

    ``default`` None: not given means not sent (a client leaves it to the reasoner).
    """
    shown = "the reasoner's" if default is None else default
    parser.add_argument(
        flag, choices=("on", "off"), default=default, help=f"{what} (default: {shown})"
    )


def add_toggle(parser: argparse.ArgumentParser, flag: str, what: str, default: bool = True) -> None:
    """A ``--FLAG/--no-FLAG`` switch (``BooleanOptionalAction``), ``default`` when not given."""
    parser.add_argument(
        flag,
        action=argparse.BooleanOptionalAction,
        default=default,
        help=f"{what} (default: {'on' if default else 'off'})",
    )


def inference_parent(local: bool) -> argparse.ArgumentParser:
    """Facts, questions and reasoning options of ``kbs reason`` (local) and ``kbs query``.

    Locally the options default to the reasoner's defaults; remotely (``local`` False) an option
    not given is not sent, and the reasoner's own default applies.
    """
    p = _parent()
    p.add_argument(
        "--fact",
        action="append",
        default=[],
        metavar="LITERAL",
        help="a strict fact for this run, e.g. 'near(cup,bowl)'; a negated one as "
        "--fact=-isTilted(cup) (repeatable)",
    )
    p.add_argument(
        "--ask",
        metavar="PATTERN",
        action="append",
        default=[],
        help="pattern query with ?variables, e.g. 'canPourTo(?s,cup)' (repeatable)",
    )
    p.add_argument(
        "--explain",
        metavar="LITERAL",
        action="append",
        default=[],
        help="explain why LITERAL has its tags (repeatable)",
    )
    p.add_argument(
        "--ambiguity",
        choices=("blocking", "propagating"),
        default="propagating" if local else None,
        help="ambiguity blocking or propagating (default: "
        + ("propagating)" if local else "the reasoner's)"),
    )
    add_on_off(p, "--team-defeat", "team defeat", "on" if local else None)
    add_on_off(p, "--well-founded", "well-founded loop detection", "on" if local else None)
    p.add_argument(
        "--engine",
        choices=("auto", "python", "native"),
        default="auto" if local else None,
        help="inference engine: the compiled core (native, built by scripts/setup.sh where Rust "
        "is present), the pure-Python reference, or auto (native where built; default"
        + (")" if local else ": the reasoner's)"),
    )
    p.add_argument(
        "--goals",
        nargs="+",
        metavar="PREFIX",
        help="ground only what the literals whose predicate starts with a PREFIX depend on "
        "(--goals P_ Q_: a decision's part; other literals are then left out)",
    )
    p.add_argument(
        "--json", action="store_true", help="print one JSON object (the same for reason and query)"
    )
    return p


def setup_logging(args: argparse.Namespace) -> None:
    """Log to stderr at ``--log-level`` for a command that takes it (the services).

    The other commands set up nothing, as before: their warnings go to stderr bare.
    """
    level = getattr(args, "log_level", None)
    if level:
        logging.basicConfig(level=level, format=LOG_FORMAT, stream=sys.stderr)


def fail(command: str, code: int, message: str) -> int:
    """Print ``kbs COMMAND: message`` on stderr and return the exit code."""
    print(f"kbs {command}: {message}", file=sys.stderr)
    return code


def ask(
    command: str, session: Any, key: str, message: Any, expected: type[T], timeout: float
) -> T | int:
    """:func:`protocol.client.call` with the CLI's error handling: the reply, or an exit code.

    Nobody answering and unreadable replies exit 1 (reported); an ``ErrorReply`` prints its
    diagnostics and exits 2 when the request was wrong, 1 otherwise.
    """
    from protocol.client import ClientError, RemoteError, call

    try:
        return call(session, key, message, expected, timeout)
    except RemoteError as exc:
        for d in exc.reply.diagnostics:
            print(d, file=sys.stderr)
        return fail(command, 2 if exc.request_error else 1, str(exc))
    except ClientError as exc:
        return fail(command, 1, str(exc))


def open_client(args: argparse.Namespace) -> Any:
    """The client session of a command's ``--connect``/``--zenoh-config``/``--secure`` (always
    closes)."""
    from protocol.client import open_client as _open
    from protocol.secure import profile_from_args

    return _open(args.connect or (), args.zenoh_config, profile_from_args(args))
