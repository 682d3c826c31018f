"""The kbs bus: key expressions, msgpack messages with validation, Zenoh session helpers.

No robotics and no logic live here; every process imports this package and its own.

The names below are loaded when first used (PEP 562): ``codec`` and ``messages`` import numpy
(~0.2-0.3 s), which a command that only needs ``protocol.session``'s constants, such as ``kbs
reason`` building its parser, should not pay for.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from protocol import keys
    from protocol.codec import (
        MAX_PAYLOAD,
        SCHEMA_VERSION,
        Message,
        ProtocolError,
        decode,
        encode,
        pack_array,
        try_decode,
        unpack_array,
    )
    from protocol.messages import (
        Command,
        Decision,
        ErrorReply,
        ExplainRequest,
        Facts,
        InferReply,
        InferRequest,
        SimStatus,
        State,
        Status,
        SwapReply,
        SwapRequest,
        TheoryEvent,
        TheoryInfo,
        TheoryList,
    )

_CODEC = (
    "MAX_PAYLOAD", "SCHEMA_VERSION", "Message", "ProtocolError", "decode", "encode", "pack_array",
    "try_decode", "unpack_array",
)  # fmt: skip
_MESSAGES = (
    "Command", "Decision", "ErrorReply", "ExplainRequest", "Facts", "InferReply", "InferRequest",
    "SimStatus", "State", "Status", "SwapReply", "SwapRequest", "TheoryEvent", "TheoryInfo",
    "TheoryList",
)  # fmt: skip
_WHERE = {n: "protocol.codec" for n in _CODEC} | {n: "protocol.messages" for n in _MESSAGES}


def __getattr__(name: str) -> Any:
    """A public name of the package, imported from its module on first use."""
    if name == "keys":
        value: Any = importlib.import_module("protocol.keys")
    elif name in _WHERE:
        value = getattr(importlib.import_module(_WHERE[name]), name)
    else:
        raise AttributeError(f"module 'protocol' has no attribute {name!r}")
    globals()[name] = value
    return value


__all__ = [
    "MAX_PAYLOAD",
    "SCHEMA_VERSION",
    "Command",
    "Decision",
    "ErrorReply",
    "ExplainRequest",
    "Facts",
    "InferReply",
    "InferRequest",
    "Message",
    "ProtocolError",
    "SimStatus",
    "State",
    "Status",
    "SwapReply",
    "SwapRequest",
    "TheoryEvent",
    "TheoryInfo",
    "TheoryList",
    "decode",
    "encode",
    "keys",
    "pack_array",
    "try_decode",
    "unpack_array",
]
