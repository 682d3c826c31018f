"""The reasoner service between real processes: queryables, the decision stream, several clients.

One shared reasoner (pour, drain, scrape and a broken file) answers the read-only tests.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import threading
import time

from service_support import PLACE, REPO, THEORIES, Reasoner, situation, situations, wait_for

from protocol import (
    Decision,
    ErrorReply,
    ExplainRequest,
    Facts,
    InferReply,
    InferRequest,
    TheoryInfo,
    TheoryList,
    decode,
    keys,
)
from protocol.session import open_session, payload_bytes


def _kbs_reason_json(*args: str) -> dict:
    out = subprocess.run(
        [sys.executable, "-m", "kbs.cli", "reason", *args, "--json"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    return json.loads(out.stdout.splitlines()[-1])


def _same_result(remote: dict, local: dict) -> None:
    """Equal but for the measured milliseconds."""
    timing = {"parse_ms", "ground_ms", "infer_ms"}
    assert set(remote) == set(local)
    for k in local:
        if k == "stats":
            assert set(remote[k]) == set(local[k])
            assert {a: b for a, b in remote[k].items() if a not in timing} == {
                a: b for a, b in local[k].items() if a not in timing
            }
        else:
            assert remote[k] == local[k], k


def test_list_and_get_with_a_broken_file_at_start_up(shared: Reasoner) -> None:
    (raw,) = shared.get(keys.THEORIES)
    infos = {t["name"]: t for t in decode(raw, TheoryList).theories}
    assert sorted(infos) == ["broken", "drain", "pour", "scrape"]
    for name in ("drain", "pour", "scrape"):
        t = infos[name]
        assert t["status"] == "ok" and t["error"] is None and t["rules"] > 0
        assert re.fullmatch(r"[0-9a-f]{12}", t["version"]) and t["loaded_at"] > 0
    assert infos["broken"]["status"] == "error" and infos["broken"]["version"] is None
    assert PLACE.match(infos["broken"]["error"]) and "broken.dfl:1:" in infos["broken"]["error"]
    assert len(infos["drain"]["files"]) == 2  # drain includes pour
    (raw,) = shared.get(keys.theory("pour"))
    pour = decode(raw, TheoryInfo)
    assert pour.source == (THEORIES / "pour.dfl").read_text()
    assert pour.version == infos["pour"]["version"]
    (raw,) = shared.get(keys.theory("nope"))
    assert decode(raw, ErrorReply).code == "unknown_theory"
    (raw,) = shared.get(keys.infer("broken"), InferRequest(facts=[]).encode())
    err = decode(raw, ErrorReply)
    assert err.code == "theory_error" and PLACE.match(err.diagnostics[0])


def test_infer_answers_what_kbs_reason_json_prints(shared: Reasoner) -> None:
    facts, perform = situation(2)
    asks = ["canPourTo(?s,bowl)", "near(?a,?b)"]
    reply = shared.infer("pour", facts, ask=asks, explain=True)
    args = [str(shared.folder / "pour.dfl")] + [f"--fact={f}" for f in facts]
    local = _kbs_reason_json(*args, *[f"--ask={a}" for a in asks])
    _same_result(reply.result, local)
    assert reply.result["perform"] == perform and reply.theory == "pour"
    assert sorted(reply.explanations) == perform
    for p in perform:
        assert (
            reply.explanations[p]["literal"] == f"P_{p}" and "+d" in reply.explanations[p]["tags"]
        )
    lit = f"P_{perform[0]}"
    (raw,) = shared.get(keys.explain("pour"), ExplainRequest(literal=lit, facts=facts).encode())
    ex = decode(raw, InferReply)
    local_ex = _kbs_reason_json(*args, f"--explain={lit}")["explanation"][0]
    assert ex.explanations[lit]["text"] == local_ex["text"]
    assert ex.explanations[lit]["nodes"] == local_ex["nodes"]


def test_infer_with_goals_is_kbs_reason_with_goals(shared: Reasoner) -> None:
    facts, perform = situation(2)
    facts = [*facts, "near(plate,fork)", "Container(plate)"]
    reply = shared.infer("pour", facts, goals=["P_", "Q_"])
    args = [str(shared.folder / "pour.dfl")] + [f"--fact={f}" for f in facts]
    local = _kbs_reason_json(*args, "--goals", "P_", "Q_")
    _same_result(reply.result, local)
    assert reply.result["perform"] == perform and reply.result["stats"]["grounding"] == "goals"
    assert not any("plate" in lit for lit in reply.result["+D"])
    for bad in (["P_("], ["x"] * 17):
        (raw,) = shared.get(keys.infer("pour"), InferRequest(facts=facts, goals=bad).encode())
        assert decode(raw, ErrorReply).code in ("bad_field", "too_large")


def test_semantics_options_are_applied(shared: Reasoner) -> None:
    facts, _ = situation(0)
    blocking = shared.infer("pour", facts, options={"ambiguity": "blocking", "team_defeat": False})
    local = _kbs_reason_json(
        str(THEORIES / "pour.dfl"),
        *[f"--fact={f}" for f in facts],
        "--ambiguity=blocking",
        "--team-defeat=off",
    )
    _same_result(blocking.result, local)


def test_the_engine_is_an_option_of_remote_inference(shared: Reasoner) -> None:
    """``engine`` picks the pure-Python or the compiled engine; the result is the same, and a
    name that is neither is a bad field, not a crash."""
    from reasoner.native import available

    facts, _ = situation(0)
    py = shared.infer("pour", facts, options={"engine": "python"})
    assert py.result["stats"]["engine"] == "python"
    if available():
        nat = shared.infer("pour", facts, options={"engine": "native"})
        assert nat.result["stats"]["engine"] == "native"
        for key in ("+D", "-D", "+d", "-d", "perform", "query"):
            assert nat.result[key] == py.result[key], key
    req = InferRequest(facts=facts, options={"engine": "fast"})
    (raw,) = shared.get(keys.infer("pour"), req.encode())
    assert decode(raw, ErrorReply).code == "bad_field"


def _facts(seq: int, theory: str, facts: list[str], robot: str = "r1", **kw: object) -> bytes:
    return Facts(
        robot=robot, seq=seq, t=seq * 0.1, theory=theory, facts=dict.fromkeys(facts), **kw
    ).encode()


def _next_decision(sub: object, timeout: float = 10.0) -> Decision:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        sample = sub.try_recv()
        if sample is not None:
            return decode(payload_bytes(sample), Decision)
        time.sleep(0.002)
    raise AssertionError("no decision")


def test_facts_stream_gets_decisions(shared: Reasoner) -> None:
    s = shared.session
    (raw,) = shared.get(keys.THEORIES)
    version = {t["name"]: t["version"] for t in decode(raw, TheoryList).theories}["pour"]
    sub = s.declare_subscriber(keys.decision("r1"))
    time.sleep(0.3)
    try:
        for seq, (facts, perform) in enumerate(situations()[:6], start=1):
            s.put(
                keys.facts("r1"), _facts(seq, "pour", facts, explain=seq == 2, conclusions=seq == 3)
            )
            d = _next_decision(sub)
            assert (d.robot, d.facts_seq, d.theory, d.version) == ("r1", seq, "pour", version)
            assert d.perform == perform and d.error is None and d.t == seq * 0.1
            assert sorted(d.rules) == perform and all(d.rules[p] for p in perform)
            assert d.timing["total_ms"] > 0 and "infer_ms" in d.timing
            assert (d.explanations is not None) == (seq == 2)
            if seq == 2:
                assert sorted(d.explanations) == perform
            if seq == 3:
                assert set(d.conclusions) == {"+D", "-D", "+d", "-d"}
                assert all(f"P_{p}" in d.conclusions["+d"] for p in perform)
        # the rule labels come from the explanation of each primitive
        facts, perform = situation(0)
        reply = shared.infer("pour", facts, explain=True)
        ex = reply.explanations[perform[0]]
        rule_nodes = {n["rule"] for n in ex["nodes"] if n["kind"] == "rule"}
        s.put(keys.facts("r1"), _facts(50, "pour", facts))
        d = _next_decision(sub)
        assert set(d.rules[perform[0]]) <= rule_nodes
        # an unknown theory, bad facts, undecodable bytes: an error and no primitive
        for seq, payload, code in [
            (51, _facts(51, "nope", facts), "unknown_theory"),
            (52, _facts(52, "pour", ["near(cup,"]), "bad_literal"),
            (53, _facts(53, "broken", facts), "theory_error"),
            (54, _facts(54, "pour", facts, robot="r2"), "bad_field"),
            (-1, b"\xc1 not msgpack", "not_msgpack"),
            (-1, _facts(55, "pour", facts)[:-3], "not_msgpack"),
        ]:
            s.put(keys.facts("r1"), payload)
            d = _next_decision(sub)
            assert d.facts_seq == seq and d.perform == [] and d.error.startswith(code), d.error
        assert "unknown theory 'nope'" in wait_for(
            lambda: "unknown theory 'nope'" in shared.log() and shared.log()
        )
        s.put(keys.facts("r1"), _facts(60, "pour", facts))
        assert _next_decision(sub).perform == perform
    finally:
        sub.undeclare()


def test_latest_facts_win_when_they_come_faster_than_inference(shared: Reasoner) -> None:
    s = shared.session
    facts, perform = situation(4)
    subs = {r: s.declare_subscriber(keys.decision(r)) for r in ("fast1", "fast2")}
    time.sleep(0.3)
    try:
        n = 300
        for seq in range(1, n + 1):
            for robot in subs:
                s.put(keys.facts(robot), _facts(seq, "pour", facts, robot=robot))
        for robot, sub in subs.items():
            seen: list[int] = []
            while not seen or seen[-1] != n:
                d = _next_decision(sub)
                assert d.perform == perform and d.robot == robot
                seen.append(d.facts_seq)
            assert seen == sorted(set(seen)), "decisions answer ever newer facts"
            assert len(seen) <= n
    finally:
        for sub in subs.values():
            sub.undeclare()


def test_several_clients_at_once(shared: Reasoner) -> None:
    cases = situations()
    errors: list[str] = []

    def client(k: int) -> None:
        with open_session(connect=[shared.endpoint]) as s:
            for i in range(20):
                facts, perform = cases[(k * 7 + i) % len(cases)]
                replies = list(
                    s.get(
                        keys.infer("pour"), payload=InferRequest(facts=facts).encode(), timeout=10
                    )
                )
                got = decode(payload_bytes(replies[0]), InferReply).result["perform"]
                if got != perform:
                    errors.append(f"client {k}: {got} != {perform}")

    threads = [threading.Thread(target=client, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert not errors and not any(t.is_alive() for t in threads)


def _decision_on(sub: object, seq: int, timeout: float = 60.0) -> Decision:
    """The decision on facts ``seq`` (a late one of an earlier test is passed over)."""
    deadline = time.monotonic() + timeout
    while True:
        d = _next_decision(sub, timeout=max(0.1, deadline - time.monotonic()))
        if d.facts_seq == seq:
            return d


def test_a_cluttered_scene_is_decided_from_its_goals(shared: Reasoner) -> None:
    """40 objects, ~9,000 facts a cycle: the decision is the whole theory's, from a few rules."""
    import random

    from reasoner import load_theory
    from reasoner.bench import clutter_facts, clutter_scene

    local = load_theory([THEORIES / "pour.dfl"])
    rng = random.Random(11)
    scene = clutter_scene(40, rng)
    sub = shared.session.declare_subscriber(keys.decision("r1"))
    time.sleep(0.3)
    try:
        for seq in range(200, 204):
            facts = clutter_facts(scene, rng)
            whole = local.reason(facts)
            shared.session.put(keys.facts("r1"), _facts(seq, "pour", facts))
            d = _decision_on(sub, seq)
            assert d.error is None, d.error
            assert (d.perform, d.query) == (whole.perform, whole.query)
            assert sorted(d.rules) == d.perform
            # asking for every conclusion grounds the whole theory again
        shared.session.put(keys.facts("r1"), _facts(210, "pour", facts, conclusions=True))
        d = _decision_on(sub, 210)
        assert sorted(d.conclusions["+d"]) == sorted(whole.to_json()["+d"])
    finally:
        sub.undeclare()
