"""The kbs bus: key expressions, msgpack messages with validation, Zenoh session helpers.

No robotics and no logic live here; every process imports this package and its own.
"""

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
