"""Round trips and refusals of the msgpack codec: every bad payload becomes a ProtocolError."""

from __future__ import annotations

import msgpack
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import protocol as p
from protocol import keys


def _state() -> p.State:
    return p.State(
        robot="pr2",
        seq=7,
        t=0.14,
        joint_names=["base_x", "base_y"],
        q=np.array([0.1, -0.2]),
        qd=np.zeros(2),
        objects={"cup": {"pos": [0.0, 0.1, 0.8], "quat": [1.0, 0.0, 0.0, 0.0]}},
        particles={"particles": np.arange(12, dtype=np.float32).reshape(4, 3)},
        measures={"in_source": 140.0},
    )


def test_state_round_trip_keeps_arrays_and_dtypes() -> None:
    s = p.decode(_state().encode(), p.State)
    assert s.seq == 7 and s.joint_names == ["base_x", "base_y"]
    np.testing.assert_array_equal(s.q, [0.1, -0.2])
    assert s.particles["particles"].dtype == np.float32
    np.testing.assert_array_equal(s.particles["particles"][3], [9, 10, 11])


@pytest.mark.parametrize(
    ("payload", "code"),
    [
        (b"\xc1\xc1not msgpack", "not_msgpack"),
        (msgpack.packb([1, 2, 3]), "bad_message"),
        (msgpack.packb({"v": 99, "robot": "r"}), "bad_version"),
        (msgpack.packb({"v": 1, "schema": "kbs.State"}), "bad_schema"),
        (msgpack.packb({"v": 1, "robot": "r", "seq": 1, "t": 0.0}), "missing_field"),
        (
            msgpack.packb(
                {
                    "v": 1,
                    "robot": "r",
                    "seq": "1",
                    "t": 0.0,
                    "state_seq": 1,
                    "joint_names": [],
                    "qd": p.pack_array([]),
                }
            ),
            "bad_field",
        ),
        (b"\x00" * (p.MAX_PAYLOAD + 1), "too_large"),
    ],
)
def test_bad_payloads_are_error_values(payload: bytes, code: str) -> None:
    err = p.try_decode(payload, p.Command)
    assert isinstance(err, p.ProtocolError) and err.code == code, err


def test_command_refuses_nan_huge_and_misshapen_speeds() -> None:
    for qd in ([np.nan], [1e6], [0.1, 0.2]):
        m = p.Command(robot="r", seq=1, t=0.0, state_seq=1, joint_names=["j"], qd=np.array(qd))
        assert isinstance(p.try_decode(m.encode(), p.Command), p.ProtocolError)


def test_forged_array_shape_is_refused() -> None:
    wire = _state().to_wire()
    wire["q"] = {"dtype": "<f8", "shape": [10**9], "data": b""}
    assert isinstance(p.try_decode(msgpack.packb(wire), p.State), p.ProtocolError)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(st.binary(max_size=256))
def test_random_bytes_never_raise(data: bytes) -> None:
    for cls in (p.State, p.Command, p.Facts, p.Decision, p.InferRequest, p.SwapRequest):
        assert isinstance(p.try_decode(data, cls), p.ProtocolError | cls)


@pytest.mark.parametrize("name", ["a/b", "..", "*", "**", "pour$", "", "x" * 65, "with space", 3])
def test_unsafe_names_are_refused(name: object) -> None:
    with pytest.raises(keys.BadName):
        keys.infer(name)  # type: ignore[arg-type]


def test_keys_put_ids_before_kinds() -> None:
    assert keys.state("pr2") == "kbs/pr2/sim/state"
    assert keys.decision("pr2") == "kbs/pr2/decision"
    assert keys.infer("pour_precise") == "kbs/reasoner/infer/pour_precise"
    assert keys.alive("reasoner", "main") == "kbs/alive/reasoner/main"


def test_state_contacts_round_trip_and_bad_ones_are_refused() -> None:
    """``State.contacts`` (issue 20): two body names, a kind, a depth in [0, 1] m."""
    good = {"robot": "r_forearm_link", "other": "table", "kind": "env", "depth": 0.004}
    s = _state()
    s.contacts = [good]
    assert p.decode(s.encode(), p.State).contacts == [good]
    for bad in (
        {**good, "kind": "friendly"},
        {**good, "depth": -0.001},
        {**good, "depth": 2.0},
        {**good, "depth": True},
        {**good, "other": ""},
        {"robot": "a", "other": "b", "kind": "self"},
    ):
        s.contacts = [bad]
        assert isinstance(p.try_decode(s.encode(), p.State), p.ProtocolError), bad
    s.contacts = [good] * (p.messages.MAX_CONTACTS + 1)
    assert isinstance(p.try_decode(s.encode(), p.State), p.ProtocolError)
