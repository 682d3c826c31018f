"""msgpack encoding of kbs messages, with validation that turns bad bytes into an error value.

Every message is a msgpack map with ``v`` (schema version) and ``schema`` (its type name).
Arrays travel as ``{"dtype": "<f4", "shape": [n, 3], "data": <bytes>}`` (little endian), so a
particle cloud is one memcpy on each side. :func:`decode` never lets an exception other than
:class:`ProtocolError` escape, so a callback thread can always answer or drop a bad payload.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types
import typing
from typing import Any, TypeVar

import msgpack
import numpy as np

#: Version of every message schema in this module; bump when a field changes meaning.
SCHEMA_VERSION = 1
#: Largest payload accepted by :func:`decode` (bytes). A 10 MB payload is refused, not parsed.
MAX_PAYLOAD = 4 * 1024 * 1024
#: Largest accepted array (elements), so a forged shape cannot allocate gigabytes.
MAX_ARRAY_ELEMENTS = 1_000_000
_DTYPES = {"<f4", "<f8", "<i4", "<i8", "|u1"}


class ProtocolError(ValueError):
    """A payload that is not a valid message: ``code`` for machines, the text for people."""

    def __init__(self, code: str, message: str) -> None:
        super().__init__(message)
        self.code = code
        self.message = message


def pack_array(a: np.ndarray | typing.Sequence[float], dtype: str = "<f8") -> dict[str, Any]:
    """Pack a numeric array as dtype, shape and raw little-endian bytes."""
    arr = np.ascontiguousarray(np.asarray(a, dtype=np.dtype(dtype)))
    return {"dtype": arr.dtype.str, "shape": list(arr.shape), "data": arr.tobytes()}


def unpack_array(obj: Any, field: str = "array") -> np.ndarray:
    """Unpack :func:`pack_array` output, checking dtype, shape and byte count."""
    if isinstance(obj, np.ndarray):
        return obj
    if not isinstance(obj, dict) or set(obj) != {"dtype", "shape", "data"}:
        raise ProtocolError("bad_field", f"{field}: expected an array map {{dtype, shape, data}}")
    dtype, shape, data = obj["dtype"], obj["shape"], obj["data"]
    if dtype not in _DTYPES:
        raise ProtocolError("bad_field", f"{field}: dtype {dtype!r} not one of {sorted(_DTYPES)}")
    if (
        not isinstance(shape, list)
        or len(shape) > 4
        or not all(isinstance(n, int) and 0 <= n <= MAX_ARRAY_ELEMENTS for n in shape)
    ):
        raise ProtocolError("bad_field", f"{field}: shape must be a list of at most 4 sizes")
    count = math.prod(shape)
    if count > MAX_ARRAY_ELEMENTS:
        raise ProtocolError("bad_field", f"{field}: {count} elements is too many")
    if not isinstance(data, bytes) or len(data) != count * np.dtype(dtype).itemsize:
        raise ProtocolError("bad_field", f"{field}: data length does not match shape and dtype")
    return np.frombuffer(data, dtype=np.dtype(dtype)).reshape(shape)


def _check(value: Any, hint: Any, field: str) -> Any:
    """Check ``value`` against a type hint, returning it converted (ints to floats, arrays)."""
    origin = typing.get_origin(hint)
    if hint is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(hint)
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _check(value, arg, field)
            except ProtocolError as exc:
                errors.append(exc.message)
        raise ProtocolError("bad_field", errors[0] if errors else f"{field}: unexpected null")
    if hint is np.ndarray:
        return unpack_array(value, field)
    if hint is bool:
        if not isinstance(value, bool):
            raise ProtocolError("bad_field", f"{field}: expected a boolean")
        return value
    if hint is int:
        if not isinstance(value, int) or isinstance(value, bool):
            raise ProtocolError("bad_field", f"{field}: expected an integer")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ProtocolError("bad_field", f"{field}: expected a number")
        if not math.isfinite(value):
            raise ProtocolError("bad_field", f"{field}: must be finite")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise ProtocolError("bad_field", f"{field}: expected a string")
        return value
    if origin is list:
        (item,) = typing.get_args(hint) or (Any,)
        if not isinstance(value, list | tuple):
            raise ProtocolError("bad_field", f"{field}: expected a list")
        return [_check(v, item, f"{field}[{i}]") for i, v in enumerate(value)]
    if origin is dict:
        _, val_t = typing.get_args(hint) or (str, Any)  # every map of the protocol has str keys
        if not isinstance(value, dict):
            raise ProtocolError("bad_field", f"{field}: expected a map")
        out = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise ProtocolError("bad_field", f"{field}: keys must be strings")
            out[k] = _check(v, val_t, f"{field}.{k}")
        return out
    raise TypeError(f"unsupported hint {hint!r} for {field}")  # a bug in a message class


def _to_wire(value: Any) -> Any:
    """Turn dataclass field values into msgpack-ready values (arrays packed)."""
    if isinstance(value, np.ndarray):
        return pack_array(value, value.dtype.newbyteorder("<").str)
    if isinstance(value, dict):
        return {k: _to_wire(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_to_wire(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


class Message:
    """Base of all bus messages: dataclasses with a ``SCHEMA`` name, encoded as msgpack maps."""

    SCHEMA: typing.ClassVar[str] = ""

    def to_wire(self) -> dict[str, Any]:
        """The msgpack-ready map of this message, with ``v`` and ``schema``."""
        body = {f.name: _to_wire(getattr(self, f.name)) for f in dataclasses.fields(self)}  # type: ignore[arg-type]
        return {"v": SCHEMA_VERSION, "schema": self.SCHEMA, **body}

    def encode(self) -> bytes:
        """msgpack bytes of this message."""
        return encode(self)

    def validate(self) -> None:
        """Extra semantic checks of a decoded message; raise :class:`ProtocolError`."""


M = TypeVar("M", bound=Message)


def encode(msg: Message) -> bytes:
    """Encode a message as msgpack bytes."""
    return msgpack.packb(msg.to_wire(), use_bin_type=True)


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    """The resolved field types of a message class (resolving them costs ~0.2 ms a call)."""
    return typing.get_type_hints(cls)


def from_wire(obj: Any, cls: type[M]) -> M:
    """Build and validate a message of type ``cls`` from a decoded msgpack map."""
    if not isinstance(obj, dict):
        raise ProtocolError(
            "bad_message", f"{cls.SCHEMA}: expected a map, got {type(obj).__name__}"
        )
    version = obj.get("v")
    if version != SCHEMA_VERSION:
        raise ProtocolError(
            "bad_version", f"{cls.SCHEMA}: schema version {version!r}, expected {SCHEMA_VERSION}"
        )
    schema = obj.get("schema", cls.SCHEMA)
    if schema != cls.SCHEMA:
        raise ProtocolError("bad_schema", f"expected a {cls.SCHEMA} message, got {schema!r}")
    hints = _hints(cls)
    kwargs: dict[str, Any] = {}
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        if f.name in obj:
            kwargs[f.name] = _check(obj[f.name], hints[f.name], f"{cls.SCHEMA}.{f.name}")
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ProtocolError("missing_field", f"{cls.SCHEMA}: missing field {f.name!r}")
    msg = cls(**kwargs)
    msg.validate()
    return msg


def decode(payload: bytes | bytearray | memoryview, cls: type[M]) -> M:
    """Decode msgpack bytes into a validated message, raising only :class:`ProtocolError`."""
    if len(payload) > MAX_PAYLOAD:
        raise ProtocolError("too_large", f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD}")
    try:
        obj = msgpack.unpackb(bytes(payload), raw=False, strict_map_key=True)
    except Exception as exc:  # msgpack raises several unrelated types on garbage
        raise ProtocolError("not_msgpack", f"payload is not msgpack: {exc}") from None
    try:
        return from_wire(obj, cls)
    except ProtocolError:
        raise
    except Exception as exc:  # a constructor or validate() tripped on odd but well-typed data
        raise ProtocolError("bad_message", f"{cls.SCHEMA}: {exc}") from None


def try_decode(payload: bytes | bytearray | memoryview, cls: type[M]) -> M | ProtocolError:
    """Like :func:`decode`, but return the error instead of raising it."""
    try:
        return decode(payload, cls)
    except ProtocolError as exc:
        return exc
