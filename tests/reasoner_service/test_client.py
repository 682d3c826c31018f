"""protocol/client.py against a real reasoner: the reply, or NoReply / RemoteError / BadReply."""

from __future__ import annotations

import pytest
from service_support import Reasoner, situation

from protocol import InferReply, InferRequest, TheoryList, keys
from protocol.client import BadReply, NoReply, RemoteError, call, open_client
from protocol.session import free_port, loopback


def test_call_returns_the_expected_reply(shared: Reasoner) -> None:
    facts, perform = situation(0)
    with open_client([shared.endpoint]) as s:
        reply = call(s, keys.infer("pour"), InferRequest(facts=facts), InferReply, 5.0)
        assert isinstance(reply, InferReply) and reply.result["perform"] == perform
        listing = call(s, keys.THEORIES, None, TheoryList, 5.0)
        assert {t["name"] for t in listing.theories} >= {"pour", "drain", "scrape"}


def test_error_replies_say_whether_the_request_was_wrong(shared: Reasoner) -> None:
    with open_client([shared.endpoint]) as s:
        with pytest.raises(RemoteError) as err:
            call(s, keys.infer("nope"), InferRequest(facts=[]), InferReply, 5.0)
        assert err.value.reply.code == "unknown_theory" and err.value.request_error
        assert str(err.value).startswith("unknown_theory: ")
        with pytest.raises(RemoteError) as err:
            call(s, keys.infer("broken"), InferRequest(facts=[]), InferReply, 5.0)
        assert err.value.request_error and err.value.reply.diagnostics  # file:line:col lines


def test_unreadable_reply_and_nobody_answering(shared: Reasoner) -> None:
    with open_client([shared.endpoint]) as s:
        # the theories list is not an InferReply: the reply comes but does not decode as one
        with pytest.raises(BadReply):
            call(s, keys.THEORIES, None, InferReply, 5.0)
    ep = loopback(free_port())
    with open_client([ep]) as s, pytest.raises(NoReply) as err:
        call(s, keys.THEORIES, None, TheoryList, 0.5)
    assert str(err.value) == f"no reasoner answered on {keys.THEORIES} within 0.5 s"
