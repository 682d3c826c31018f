"""Typed-bad values for every message of the bus: each is refused as a ProtocolError, never more.

Random bytes (``test_codec.py``) only exercise the msgpack layer. Here every field of every
message type gets values that are well-formed msgpack but wrong for that field: another type,
NaN and infinities, arrays whose shape lies about their data, sequence numbers and times out of
range, duplicate joint names. A decoder that let one through would hand a NaN or a forged
``seq`` to the controller or the reasoner (issue 19's first observations).
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from typing import Any

import msgpack
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import protocol as p
from protocol.codec import _hints


def _examples() -> list[p.Message]:
    """One valid message of every type on the bus."""
    return [
        p.State(
            robot="pr2",
            seq=7,
            t=0.14,
            joint_names=["base_x", "base_y"],
            q=np.array([0.1, -0.2]),
            qd=np.zeros(2),
            objects={"cup": {"pos": [0.0, 0.1, 0.8], "quat": [1.0, 0.0, 0.0, 0.0]}},
            particles={"particles": np.zeros((4, 3), dtype=np.float32)},
            measures={"in_source": 140.0},
        ),
        p.Command(robot="r", seq=1, t=0.0, state_seq=1, joint_names=["j"], qd=np.array([0.5])),
        p.Facts(robot="r", seq=2, t=0.1, theory="pour", facts={"near(cup,bowl)": 0.1, "a": None}),
        p.Decision(
            robot="r",
            seq=3,
            t=0.1,
            facts_seq=2,
            theory="pour",
            version="ab",
            perform=["moveRight(cup)"],
            query=[],
            rules={"moveRight(cup)": ["23"]},
        ),
        p.Status(robot="r", seq=4, t=0.2, phase="running", perform=["x"]),
        p.SimStatus(robot="r", seq=5, t=0.3, watchdog=True, reason="no command", command_age=0.2),
        p.InferRequest(facts=["a"], ask=["p(?x)"]),
        p.ExplainRequest(literal="a", facts=["b"]),
        p.InferReply(theory="pour", version="ab", result={"conclusions": {}}),
        p.ErrorReply(code="bad_field", message="x"),
        p.TheoryInfo(name="pour", version="ab", status="ok", error=None, rules=3),
        p.TheoryList(theories=[{"name": "pour"}]),
        p.SwapRequest(source="a => b"),
        p.SwapReply(name="pour", ok=True, version="cd"),
        p.TheoryEvent(name="pour", kind="swapped", version="cd"),
    ]


EXAMPLES = {type(m).__name__: m for m in _examples()}
_NAN, _INF = float("nan"), float("inf")


def _contains(values: list[Any], v: Any) -> bool:
    return any(x is v or (type(x) is type(v) and x == v) for x in values)


def _bad_values(hint: Any, good: Any) -> list[Any]:
    """Values a field of type ``hint`` (holding ``good``) must refuse, all valid msgpack."""
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        members = typing.get_args(hint)
        args = [a for a in members if a is not type(None)]
        # Only what no member of the union accepts (and None where the field is optional).
        first = _bad_values(args[0], good)
        common = [v for v in first if all(_contains(_bad_values(a, good), v) for a in args[1:])]
        return [v for v in common if not (v is None and type(None) in members)]
    if hint is float:
        return [_NAN, _INF, -_INF, "1.0", True, [1.0], {"x": 1.0}]
    if hint is int:
        return [1.5, "1", True, None, [1]]
    if hint is bool:
        return [1, "true", None, 0.0]
    if hint is str:
        return [1, None, b"\xff", ["a"], 2.5]
    if hint is np.ndarray:
        n = int(np.prod(good.shape)) if isinstance(good, np.ndarray) else 1
        shape = list(good.shape) if isinstance(good, np.ndarray) else [1]
        lying = dict(
            p.pack_array(np.zeros(n)), shape=[*shape[:-1], shape[-1] + 1] if shape else [1]
        )
        return [
            lying,  # a shape that claims more than the data holds
            dict(p.pack_array(np.zeros(n)), dtype="<c16"),  # a dtype we do not speak
            {"dtype": "<f8", "shape": [10**9], "data": b""},  # a forged huge shape
            [0.0] * n,  # a plain list, not an array map
            "array",
        ]
    if origin is list:
        (item,) = typing.get_args(hint) or (Any,)
        out: list[Any] = ["not a list", 3, {"a": 1}]
        if item is not Any:
            out += [[v] for v in _bad_values(item, None)[:2]]
        return out
    if origin is dict:
        _, val = typing.get_args(hint) or (str, Any)
        out = ["not a map", [1, 2], 7]
        if val is not Any:
            out += [{"k": v} for v in _bad_values(val, None)[:2]]
        return out
    return []


def _cases() -> list[tuple[str, str, Any]]:
    """(message type, field, bad value) for every field of every example."""
    cases = []
    for name, msg in EXAMPLES.items():
        hints = _hints(type(msg))
        for f in dataclasses.fields(msg):  # type: ignore[arg-type]
            for bad in _bad_values(hints[f.name], getattr(msg, f.name)):
                cases.append((name, f.name, bad))
    return cases


def _semantic_cases() -> list[tuple[str, str, Any]]:
    """Right types, wrong values: what only the messages' own checks can refuse."""
    big = 2**63
    out: list[tuple[str, str, Any]] = []
    for name in ("State", "Command", "Facts", "Decision", "Status", "SimStatus"):
        out += [(name, "seq", -1), (name, "seq", big), (name, "t", -0.1), (name, "t", 1e300)]
    out += [
        ("Command", "state_seq", -5),
        ("Decision", "facts_seq", big),
        ("Decision", "facts_seq", -2),  # -1 alone means "facts unread"
        ("State", "q", p.pack_array([_NAN, 0.0])),
        ("State", "qd", p.pack_array([0.0, _INF])),
        ("State", "q", p.pack_array([0.0])),  # one value for two joints
        ("State", "joint_names", ["base_x", "base_x"]),
        ("State", "joint_names", ["", "base_y"]),
        ("State", "particles", {"particles": p.pack_array(np.full((2, 3), _NAN, np.float32))}),
        ("State", "particles", {"particles": p.pack_array(np.zeros((2, 2), np.float32))}),
        ("State", "objects", {"cup": {"pos": [0.0, 0.0], "quat": [1.0, 0.0, 0.0, 0.0]}}),
        ("State", "objects", {"cup": {"pos": [0.0, 0.0, 0.0], "quat": [0.0, 0.0, 0.0, 0.0]}}),
        ("Command", "qd", p.pack_array([_NAN])),
        ("Command", "qd", p.pack_array([1e6])),
        ("Command", "joint_names", ["j", "k"]),  # two names, one speed
        ("Status", "phase", "dancing"),
        ("SimStatus", "command_age", -1.0),
        ("TheoryEvent", "kind", "exploded"),
    ]
    return out


def _wire_with(name: str, field: str, value: Any) -> bytes:
    wire = EXAMPLES[name].to_wire()
    wire[field] = value
    return msgpack.packb(wire, use_bin_type=True)


@pytest.mark.parametrize(("name", "field", "bad"), _cases() + _semantic_cases())
def test_a_bad_value_in_any_field_is_refused(name: str, field: str, bad: Any) -> None:
    cls = type(EXAMPLES[name])
    err = p.try_decode(_wire_with(name, field, bad), cls)
    assert isinstance(err, p.ProtocolError), f"{name}.{field} = {bad!r} was accepted: {err!r}"
    assert err.code in {"bad_field", "bad_message", "missing_field", "too_large"}
    assert field in err.message or name.lower() in err.message.lower()


def test_every_message_round_trips() -> None:
    """One valid example of each message type survives encode and decode unchanged."""
    exported = {
        n
        for n in p.__all__
        if isinstance(getattr(p, n), type) and issubclass(getattr(p, n), p.Message)
    }
    assert set(EXAMPLES) == exported - {"Message"}  # an example of every message type
    for msg in EXAMPLES.values():
        assert p.decode(msg.encode(), type(msg)).to_wire() == msg.to_wire()


_leaf = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(2**64), max_value=2**64 - 1),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
    st.binary(max_size=16),
)
_value = st.recursive(
    _leaf,
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4)
    ),
    max_leaves=12,
)


@settings(max_examples=400, deadline=None, derandomize=True)
@given(
    st.sampled_from(sorted(EXAMPLES)),
    st.data(),
)
def test_any_value_in_any_field_decodes_or_is_refused(name: str, data: st.DataObject) -> None:
    """Whatever a field holds, decoding gives a valid message or a ProtocolError, nothing else."""
    msg = EXAMPLES[name]
    fields = [f.name for f in dataclasses.fields(msg)]  # type: ignore[arg-type]
    wire = msg.to_wire()
    for f in data.draw(st.lists(st.sampled_from(fields), min_size=1, max_size=3, unique=True)):
        wire[f] = data.draw(_value)
    try:
        payload = msgpack.packb(wire, use_bin_type=True)
    except (OverflowError, ValueError):
        return  # not encodable as msgpack: no peer could send it
    out = p.try_decode(payload, type(msg))
    if isinstance(out, p.ProtocolError):
        return
    assert isinstance(out, type(msg))
    for f in dataclasses.fields(out):  # type: ignore[arg-type]
        v = getattr(out, f.name)
        if isinstance(v, float):
            assert math.isfinite(v), f"{name}.{f.name} let {v} through"
        if isinstance(v, np.ndarray) and v.dtype.kind == "f":
            assert np.all(np.isfinite(v)), f"{name}.{f.name} let a non-finite array through"


def test_an_error_decision_for_unread_facts_says_so_with_facts_seq_minus_one() -> None:
    d = dataclasses.replace(EXAMPLES["Decision"], facts_seq=p.Decision.UNREAD, error="not_msgpack")
    assert p.decode(d.encode(), p.Decision).facts_seq == -1
