"""Pieces of the service that need no Zenoh: the facts slots and the log limiter."""

from __future__ import annotations

import logging

import pytest

import reasoner.service as service
from reasoner.service import LatestPerRobot, LogLimiter


def test_latest_facts_win_per_robot_and_robots_take_turns() -> None:
    slots = LatestPerRobot()
    assert not slots.put("a", b"a1")
    assert not slots.put("b", b"b1")
    assert slots.put("a", b"a2")  # replaced unanswered facts
    assert slots.put("a", b"a3")
    first = slots.take(timeout=0)
    second = slots.take(timeout=0)
    assert (first[0], first[1]) == ("a", b"a3") and (second[0], second[1]) == ("b", b"b1")
    assert slots.take(timeout=0) is None
    assert slots.skipped == {"a": 2}
    slots.close()
    assert slots.take(timeout=5) is None  # closed: returns at once


def test_log_limiter(monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture) -> None:
    now = [100.0]
    monkeypatch.setattr(service.time, "monotonic", lambda: now[0])
    limiter = LogLimiter(burst=3)
    with caplog.at_level(logging.WARNING, logger="kbs.reasoner.service"):
        for i in range(10):
            limiter.warn("t", "bad %d", i)
        limiter.warn("other", "another topic")
        assert [r.getMessage() for r in caplog.records] == [
            "bad 0",
            "bad 1",
            "bad 2",
            "another topic",
        ]
        now[0] += 1.5
        limiter.warn("t", "bad again")
    assert "7 more warnings like 't'" in caplog.records[-2].getMessage()
    assert caplog.records[-1].getMessage() == "bad again"


def test_query_reads_facts_files(tmp_path) -> None:
    from kbs.commands.query import read_facts

    (tmp_path / "a.json").write_text('["near(cup,bowl)", "-isTilted(cup)"]')
    (tmp_path / "b.json").write_text('{"near(cup,bowl)": 0.04, "-isTilted(cup)": null}')
    (tmp_path / "c.json").write_text('{"v": 1, "facts": {"near(cup,bowl)": 0.04}}')
    (tmp_path / "d.txt").write_text("# snapshot\nnear(cup,bowl)\n\n-isTilted(cup)  # tilt\n")
    (tmp_path / "e.json").write_text("[1, 2]")
    want = ["near(cup,bowl)", "-isTilted(cup)"]
    assert read_facts(str(tmp_path / "a.json")) == want
    assert read_facts(str(tmp_path / "b.json")) == want
    assert read_facts(str(tmp_path / "c.json")) == want[:1]
    assert read_facts(str(tmp_path / "d.txt")) == want
    with pytest.raises(ValueError):
        read_facts(str(tmp_path / "e.json"))
