"""Zenoh configuration and sessions for kbs services: peer mode on loopback by default.

Default: peer mode, multicast scouting off, no router. A service that ``--listen``s on an
endpoint is the meeting point; others ``--connect`` to it, and Zenoh's gossip links the
connecting peers to each other. Gossip can only link peers that listen somewhere (a peer does
not route for others), so a service given no ``--listen`` listens on an ephemeral loopback port
(``DEFAULT_LISTEN``); measured here: without it, two peers connected to a third never see each
other's publications. For routers and several machines, pass a Zenoh config file with
``--zenoh-config`` or ``ZENOH_CONFIG``; ``--listen``/``--connect`` are added on top of it.
Environment defaults for containers: ``KBS_LISTEN`` and ``KBS_CONNECT`` (comma separated).

The reasoner is the well-known meeting point: told nothing, it listens on ``REASONER_ENDPOINT``
and the clients (``kbs query``, ``kbs theories``, ``kbs swap``) connect there. Every endpoint
default of kbs is defined here, once; the flags themselves are declared in ``kbs.commands.common``.

With ``--secure DIR`` (or ``KBS_SECURE_DIR``) a session is on the secure profile instead: TLS with
mutual authentication and access control by identity (``protocol.secure``).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import socket
from collections.abc import Iterator, Sequence
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from protocol.secure import Profile

ENV_CONFIG = "ZENOH_CONFIG"
ENV_LISTEN = "KBS_LISTEN"
ENV_CONNECT = "KBS_CONNECT"
MSGPACK = "application/msgpack"
#: Where a peer listens when told nothing: an ephemeral loopback port, so gossip can link it.
DEFAULT_LISTEN = "tcp/127.0.0.1:0"
#: The reasoner's well-known endpoint: where it listens, and clients connect, when told nothing.
REASONER_ENDPOINT = "tcp/127.0.0.1:7447"


#: Where ``free_port`` looks first: below the kernel's ephemeral range (Linux: 32768-60999).
FREE_PORT_RANGE = (20000, 32768)


def _ephemeral_low() -> int:
    """The lowest port the kernel hands out for outgoing connections and ``bind(0)``."""
    try:
        with open("/proc/sys/net/ipv4/ip_local_port_range") as f:
            return int(f.read().split()[0])
    except (OSError, ValueError, IndexError):
        return FREE_PORT_RANGE[1]


def free_port(tries: int = 64) -> int:
    """A TCP port on 127.0.0.1 that is free right now (for tests and the local launcher).

    Taken at random below the ephemeral range, where no outgoing connection or ``bind(0)`` (every
    peer's ``DEFAULT_LISTEN``) can take it between this call and the caller's bind: a port the
    kernel picked was once taken in that gap, and the reasoner started on it failed with
    "Address already in use". Falls back to the kernel's pick.
    """
    import random

    lo, hi = FREE_PORT_RANGE[0], min(FREE_PORT_RANGE[1], _ephemeral_low())
    pick = random.SystemRandom()  # not the seeded global generator of a test or a run
    for _ in range(tries if hi > lo else 0):
        port = pick.randrange(lo, hi)
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                continue
            return port
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def loopback(port: int) -> str:
    """The Zenoh endpoint of a TCP port on loopback."""
    return f"tcp/127.0.0.1:{port}"


def _split_env(name: str) -> list[str]:
    return [e.strip() for e in os.environ.get(name, "").split(",") if e.strip()]


def config_dict(
    listen: Sequence[str] = (),
    connect: Sequence[str] = (),
    timestamping: bool = False,
    secure: Profile | None = None,
) -> dict[str, Any]:
    """The JSON5 config of a kbs peer: given endpoints (or ``DEFAULT_LISTEN``), no multicast.

    With ``secure``, on that identity's secure profile (TLS endpoints, mTLS, access control).
    """
    cfg: dict[str, Any] = {
        "mode": "peer",
        "listen": {"endpoints": list(listen) or [DEFAULT_LISTEN]},
        "connect": {"endpoints": list(connect)},
        "scouting": {"multicast": {"enabled": False}},
        # No implicit shared memory: with it, every peer that sends a payload above 3 KiB (a
        # theory for a swap, a state) makes a 16 MiB pool in /dev/shm that each receiver maps
        # and keeps, a step of 16 MiB in the reasoner's resident memory per such peer (the
        # chaos soak's memory figures); loopback TCP carries kbs's payloads fast enough.
        "transport": {"shared_memory": {"enabled": False}},
    }
    if timestamping:
        cfg["timestamping"] = {"enabled": True}
    if secure is not None:
        from protocol.secure import apply

        cfg = apply(cfg, secure)
    return cfg


def make_config(
    listen: Sequence[str] = (),
    connect: Sequence[str] = (),
    config_file: str | None = None,
    timestamping: bool = False,
    secure: Profile | None = None,
) -> Any:
    """Build a ``zenoh.Config``: a config file (argument or ``ZENOH_CONFIG``) or the kbs default.

    Endpoints given here (or in ``KBS_LISTEN``/``KBS_CONNECT`` when none are given) are set on
    top of the file's; ``secure`` then puts the result on that secure profile.
    """
    import zenoh

    listen = list(listen) or _split_env(ENV_LISTEN)
    connect = list(connect) or _split_env(ENV_CONNECT)
    path = config_file or os.environ.get(ENV_CONFIG)
    if path:
        cfg = zenoh.Config.from_file(path)
        if listen:
            cfg.insert_json5("listen/endpoints", json.dumps(listen))
        if connect:
            cfg.insert_json5("connect/endpoints", json.dumps(connect))
        if timestamping:
            cfg.insert_json5("timestamping/enabled", "true")
        if secure is not None:
            from protocol.secure import apply_to_config

            apply_to_config(cfg, secure)
        return cfg
    return zenoh.Config.from_json5(json.dumps(config_dict(listen, connect, timestamping, secure)))


@contextlib.contextmanager
def open_session(
    listen: Sequence[str] = (),
    connect: Sequence[str] = (),
    config_file: str | None = None,
    timestamping: bool = False,
    secure: Profile | None = None,
) -> Iterator[Any]:
    """Open a Zenoh session and always close it (an unclosed session hangs the process at exit)."""
    import zenoh

    session = zenoh.open(make_config(listen, connect, config_file, timestamping, secure))
    try:
        yield session
    finally:
        with contextlib.suppress(Exception):
            session.close()


def default_endpoints(
    listen: Sequence[str] = (),
    connect: Sequence[str] = (),
    config_file: str | None = None,
    default_listen: str | None = None,
    default_connect: str | None = None,
) -> tuple[list[str], list[str]]:
    """The endpoints to open a session with: those given, else a role's default where it applies.

    ``default_listen`` (the reasoner's) applies when nothing configures the session at all: no
    endpoint, no config file, none of ``KBS_LISTEN``/``KBS_CONNECT``/``ZENOH_CONFIG``; a peer told
    to connect elsewhere is not the meeting point. ``default_connect`` (the clients') applies when
    no connect endpoint and no config file is given (here or in the environment): a client told
    only where to listen must still find the reasoner.
    """
    listen, connect = list(listen), list(connect)
    configured = bool(config_file or os.environ.get(ENV_CONFIG))
    env_connect = bool(os.environ.get(ENV_CONNECT))
    if default_listen and not (
        listen or connect or configured or env_connect or os.environ.get(ENV_LISTEN)
    ):
        listen = [default_listen]
    if default_connect and not (connect or configured or env_connect):
        connect = [default_connect]
    return listen, connect


def session_from_args(
    args: argparse.Namespace, default_listen: str | None = None
) -> contextlib.AbstractContextManager[Any]:
    """Open a session from a command's ``--listen/--connect/--zenoh-config/--secure`` arguments.

    ``default_listen``: see :func:`default_endpoints` (the reasoner passes ``REASONER_ENDPOINT``;
    the other services leave it to ``DEFAULT_LISTEN``).
    """
    config_file = getattr(args, "zenoh_config", None)
    listen, connect = default_endpoints(
        getattr(args, "listen", None) or (),
        getattr(args, "connect", None) or (),
        config_file,
        default_listen=default_listen,
    )
    from protocol.secure import profile_from_args

    return open_session(
        listen=listen, connect=connect, config_file=config_file, secure=profile_from_args(args)
    )


def encoding(schema: str) -> Any:
    """The Zenoh encoding of a kbs message: ``application/msgpack`` with the schema name."""
    import zenoh

    return zenoh.Encoding(MSGPACK).with_schema(schema)


def payload_bytes(sample_or_query: Any) -> bytes:
    """The payload of a sample, a query or a reply as bytes (empty when there is none)."""
    payload = getattr(sample_or_query, "payload", None)
    if payload is None:
        ok = getattr(sample_or_query, "ok", None)
        payload = getattr(ok, "payload", None) if ok is not None else None
    return payload.to_bytes() if payload is not None else b""


def alive_peers(session: Any, role: str, timeout: float = 0.5) -> list[str]:
    """Keys of the liveliness tokens of a role that are alive now (``kbs/alive/<role>/<id>``)."""
    from protocol import keys

    found: list[str] = []
    for reply in session.liveliness().get(keys.alive_any(role), timeout=timeout):
        ok = getattr(reply, "ok", None)
        if ok is not None:
            found.append(str(ok.key_expr))
    return found


def wait_alive(session: Any, role: str, timeout: float = 10.0, poll: float = 0.1) -> bool:
    """Wait until at least one service of ``role`` holds its liveliness token; False on timeout."""
    import time

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if alive_peers(session, role, timeout=min(0.5, max(poll, deadline - time.monotonic()))):
            return True
        time.sleep(poll)
    return False
