"""The client side of the reasoner's queryables: one get with a timeout, the reply decoded.

``call`` sends a request (``InferRequest``, ``ExplainRequest``, ``SwapRequest`` or none) to a key
and returns the first reply of the expected type, or raises a :class:`ClientError`: nobody
answered (:class:`NoReply`), the reply did not decode (:class:`BadReply`), or the reasoner
answered with an ``ErrorReply`` (:class:`RemoteError`). Nothing here prints: the CLI
(``kbs query``, ``kbs theories``, ``kbs swap``) turns these into messages and exit codes.
"""

from __future__ import annotations

import contextlib
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, TypeVar

import msgpack

from protocol.codec import ProtocolError, try_decode
from protocol.messages import ErrorReply
from protocol.session import (
    REASONER_ENDPOINT,
    default_endpoints,
    encoding,
    open_session,
    payload_bytes,
)

if TYPE_CHECKING:
    from protocol.secure import Profile

T = TypeVar("T")

#: Error codes meaning "the request is wrong" (bad name, facts, source...), not "the service is".
REQUEST_ERRORS = frozenset(
    {
        "unknown_theory",
        "theory_error",
        "bad_literal",
        "bad_name",
        "bad_field",
        "missing_field",
        "too_large",
        "swap_disabled",
    }
)


class ClientError(Exception):
    """A request that got no usable answer; ``str()`` says why in one line."""


class NoReply(ClientError):
    """Nobody answered on the key within the timeout."""

    def __init__(self, key: str, timeout: float) -> None:
        super().__init__(f"no reasoner answered on {key} within {timeout:g} s")
        self.key, self.timeout = key, timeout


class BadReply(ClientError):
    """A reply came but did not decode as the expected message (nor as an ``ErrorReply``)."""

    def __init__(self, error: ProtocolError) -> None:
        super().__init__(f"unreadable reply: {error}")
        self.error = error


class RemoteError(ClientError):
    """The service answered with an ``ErrorReply`` (its code, message and diagnostics)."""

    def __init__(self, reply: ErrorReply) -> None:
        super().__init__(f"{reply.code}: {reply.message}")
        self.reply = reply

    @property
    def request_error(self) -> bool:
        """True when the request itself was wrong (``REQUEST_ERRORS``), not the service."""
        return self.reply.code in REQUEST_ERRORS


def decode_reply(payload: bytes, expected: type[T]) -> T | ErrorReply | ProtocolError:
    """The reply as ``expected`` or ``ErrorReply`` (by its schema), or a ``ProtocolError``."""
    try:
        schema = msgpack.unpackb(payload, raw=False).get("schema")
    except Exception:
        return ProtocolError("not_msgpack", "the reply is not msgpack")
    return try_decode(payload, ErrorReply if schema == ErrorReply.SCHEMA else expected)


def call(session: Any, key: str, message: Any, expected: type[T], timeout: float) -> T:
    """One get on ``key`` (with ``message`` as payload when not None): the ``expected`` reply.

    The first reply that decodes as ``expected`` or as an ``ErrorReply`` counts; undecodable
    replies are skipped while another may still come. Raises :class:`NoReply`,
    :class:`BadReply` or :class:`RemoteError`.
    """
    kwargs: dict[str, Any] = {"timeout": timeout}
    if message is not None:
        kwargs["payload"] = message.encode()
        kwargs["encoding"] = encoding(message.SCHEMA)
    unreadable: ProtocolError | None = None
    for reply in session.get(key, **kwargs):
        if getattr(reply, "ok", None) is None:
            continue
        msg = decode_reply(payload_bytes(reply), expected)
        if isinstance(msg, ErrorReply):
            raise RemoteError(msg)
        if isinstance(msg, expected):
            return msg
        unreadable = msg
    if unreadable is not None:
        raise BadReply(unreadable)
    raise NoReply(key, timeout)


def open_client(
    connect: Sequence[str] = (), config_file: str | None = None, secure: Profile | None = None
) -> contextlib.AbstractContextManager[Any]:
    """A client session (closes always): ``connect``, else ``REASONER_ENDPOINT`` when no config
    file or ``KBS_CONNECT``/``ZENOH_CONFIG`` says where the reasoner is; ``secure``: on that
    identity's secure profile."""
    listen, connect = default_endpoints(
        connect=connect, config_file=config_file, default_connect=REASONER_ENDPOINT
    )
    return open_session(listen=listen, connect=connect, config_file=config_file, secure=secure)
