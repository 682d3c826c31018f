"""Bad input at every key, a flood and a fuzz: each gets an error reply or is dropped with a log
line, nothing reaches an internal error, and correct queries keep being answered."""

from __future__ import annotations

import collections
import random
import threading
import time

import msgpack
import pytest
import zenoh
from service_support import Reasoner, copy_theories, situation, wait_for

from protocol import (
    Decision,
    ErrorReply,
    ExplainRequest,
    Facts,
    InferReply,
    InferRequest,
    SwapReply,
    SwapRequest,
    TheoryInfo,
    TheoryList,
    decode,
    keys,
)
from protocol.session import payload_bytes

R = keys.REASONER
FACTS, PERFORM = situation(0)


def _pack(obj: object) -> bytes:
    return msgpack.packb(obj, use_bin_type=True)


def _infer(**fields: object) -> bytes:
    return _pack({"v": 1, "schema": "kbs.InferRequest", **fields})


def _decode_any(raw: bytes) -> object:
    """A reply as whichever protocol message its schema names (fails on anything else)."""
    schema = msgpack.unpackb(raw, raw=False)["schema"]
    cls = {m.SCHEMA: m for m in (ErrorReply, InferReply, SwapReply, TheoryInfo, TheoryList)}[schema]
    return decode(raw, cls)


def _still_answers(r: Reasoner) -> None:
    assert r.infer("pour", FACTS).result["perform"] == PERFORM


def _answered_despite_busy(r: Reasoner, timeout: float = 30.0) -> int:
    """A correct query, retried while the reasoner answers ``busy``; returns the retries."""
    deadline = time.monotonic() + timeout
    tries = 0
    while time.monotonic() < deadline:
        (raw,) = r.get(keys.infer("pour"), InferRequest(facts=FACTS).encode())
        msg = _decode_any(raw)
        if isinstance(msg, InferReply):
            assert msg.result["perform"] == PERFORM
            return tries
        assert msg.code == "busy"
        tries += 1
        time.sleep(0.01)
    raise AssertionError("a correct query was never answered during the flood")


@pytest.fixture(scope="module")
def target(tmp_path_factory: pytest.TempPathFactory):
    """One reasoner for the fault tests (its own, so floods do not disturb other modules)."""
    from service_support import Launcher

    base = tmp_path_factory.mktemp("faults")
    launcher = Launcher(base)
    try:
        yield launcher.start(copy_theories(base / "th", ("pour",)))
    finally:
        launcher.close()


BAD_REQUESTS = [
    (b"\xc1\xc1", "not_msgpack"),
    (b"", "not_msgpack"),
    (_pack([1, 2, 3]), "bad_message"),
    (_pack({"v": 2, "schema": "kbs.InferRequest", "facts": []}), "bad_version"),
    (_pack({"schema": "kbs.InferRequest", "facts": []}), "bad_version"),
    (_pack({"v": 1, "schema": "kbs.Facts", "facts": []}), "bad_schema"),
    (_infer(), "missing_field"),
    (_infer(facts="near(cup,bowl)"), "bad_field"),
    (_infer(facts=[1, 2]), "bad_field"),
    (_infer(facts=[], options=[]), "bad_field"),
    (_infer(facts=[], options={"ambiguity": "sometimes"}), "bad_field"),
    (_infer(facts=[], options={"team_defeat": "yes"}), "bad_field"),
    (_infer(facts=[], options={"nonsense": 1}), "bad_field"),
    (_infer(facts=["near(cup,"]), "bad_literal"),
    (_infer(facts=["?x(a)"]), "bad_literal"),
    (_infer(facts=["p(?x)"]), "bad_literal"),
    (_infer(facts=[""]), "bad_literal"),
    (_infer(facts=[], ask=["p(?x"]), "bad_literal"),
    (_infer(facts=["x"] * 100_001), "too_large"),
    (_infer(facts=["p(" * 5000]), "bad_literal"),
    (b"\x00" * (10 * 1024 * 1024), "too_large"),
]


def test_bad_payloads_on_infer_and_explain(target: Reasoner) -> None:
    for payload, code in BAD_REQUESTS:
        (raw,) = target.get(keys.infer("pour"), payload)
        err = decode(raw, ErrorReply)
        assert err.code == code, (payload[:60], err)
    explain_bad = [
        (_pack({"v": 1, "schema": "kbs.ExplainRequest"}), "missing_field"),
        (_pack({"v": 1, "schema": "kbs.ExplainRequest", "literal": 7}), "bad_field"),
        (ExplainRequest(literal="P_(").encode(), "bad_literal"),
        (ExplainRequest(literal="p(?x)").encode(), "bad_literal"),
        (ExplainRequest(literal="P_a", facts=["q("]).encode(), "bad_literal"),
        (b"junk", "not_msgpack"),
    ]
    for payload, code in explain_bad:
        (raw,) = target.get(keys.explain("pour"), payload)
        assert decode(raw, ErrorReply).code == code
    swap_bad = [
        (b"\xc1", "not_msgpack"),
        (_pack({"v": 0, "schema": "kbs.SwapRequest", "source": ""}), "bad_version"),
        (_pack({"v": 1, "schema": "kbs.SwapRequest"}), "missing_field"),
        (_pack({"v": 1, "schema": "kbs.SwapRequest", "source": 12}), "bad_field"),
        (SwapRequest(source="x" * (3 * 1024 * 1024)).encode(), "too_large"),
        (b"\x00" * (10 * 1024 * 1024), "too_large"),
    ]
    for payload, code in swap_bad:
        (raw,) = target.get(keys.swap("pour"), payload)
        assert decode(raw, ErrorReply).code == code
    target.session.put(keys.theory("pour"), b"\x00" * (10 * 1024 * 1024))
    # a 10 MB put crosses the bus slowly on a loaded machine: wait for it, do not time it
    wait_for(lambda: "ignored a put on kbs/reasoner/theory/pour: too_large" in target.log(), 60)
    _still_answers(target)
    (raw,) = target.get(keys.explain("pour"), ExplainRequest(literal="nothing(here)").encode())
    assert "not a literal" in decode(raw, InferReply).explanations["nothing(here)"]["text"]


def test_bad_names_at_every_key(target: Reasoner) -> None:
    names = ["a/b", "..", "../pour", "*", "**", "pour/..", "a b", "x" * 65, "-lead", "po$*"]
    for kind in ("infer", "explain", "swap", "theory"):
        for name in names:
            replies = target.get(f"{R}/{kind}/{name}", InferRequest(facts=[]).encode(), timeout=3)
            assert replies, (kind, name)
            for raw in replies:
                assert decode(raw, ErrorReply).code == "bad_name", (kind, name)
        for name in ("nope", "unknown_theory"):
            (raw,) = target.get(f"{R}/{kind}/{name}", InferRequest(facts=[]).encode())
            code = decode(raw, ErrorReply).code
            assert code == ("bad_schema" if kind == "swap" else "unknown_theory"), (kind, code)
    # a wildcard over several kinds: every queryable answers something well-formed
    for raw in target.get(f"{R}/**", InferRequest(facts=[]).encode()):
        _decode_any(raw)
    # puts on the theory key with bad names or payloads change nothing and are logged
    target.session.put(f"{R}/theory/a/b", SwapRequest(source="x: => P_y\n").encode())
    target.session.put(keys.theory("pour"), b"\xc1")
    target.session.put(keys.theory("pour"), _pack({"v": 1, "schema": "kbs.SwapRequest"}))
    wait_for(lambda: target.log().count("ignored a put on") >= 3)
    _still_answers(target)


def test_bad_facts_give_error_decisions(target: Reasoner) -> None:
    s = target.session
    sub = s.declare_subscriber(keys.decision("faulty"))
    time.sleep(0.3)
    bad = [
        b"\xc1",
        _pack({"v": 1, "schema": "kbs.Facts", "robot": "faulty"}),
        Facts(robot="faulty", seq=1, t=0.0, theory="../pour", facts={}).encode(),
        Facts(robot="faulty", seq=2, t=0.0, theory="pour", facts={"p(": None}).encode(),
        _pack(
            {
                "v": 1,
                "schema": "kbs.Facts",
                "robot": "faulty",
                "seq": "3",
                "t": 0.0,
                "theory": "pour",
                "facts": {},
            }
        ),
        b"\x00" * (10 * 1024 * 1024),
    ]
    try:
        for payload in bad:
            s.put(keys.facts("faulty"), payload)
            sample = wait_for(lambda: sub.try_recv())
            d = decode(payload_bytes(sample), Decision)
            assert d.error and d.perform == [] and d.robot == "faulty"
        s.put(
            keys.facts("faulty"),
            Facts(robot="faulty", seq=9, t=0.0, theory="pour", facts=dict.fromkeys(FACTS)).encode(),
        )
        d = decode(payload_bytes(wait_for(lambda: sub.try_recv())), Decision)
        assert d.error is None and d.perform == PERFORM and d.facts_seq == 9
        # a robot name that cannot be a key chunk of its own: dropped with a log line
        good = Facts(robot="a.b", seq=1, t=0.0, theory="pour", facts={}).encode()
        s.put("kbs/a..b/facts", good)
        wait_for(lambda: "dropped facts on kbs/a..b/facts" in target.log())
    finally:
        sub.undeclare()


def test_flood_is_answered_or_refused_as_busy(target: Reasoner) -> None:
    """3000 queries at once: each gets an answer or ``busy``; a correct query still gets through."""
    n = 3000
    replies: list[bytes] = []
    done = threading.Semaphore(0)
    lock = threading.Lock()

    def on_reply(reply: object) -> None:
        if reply.ok is not None:
            with lock:
                replies.append(payload_bytes(reply))

    payload = InferRequest(facts=FACTS).encode()
    for _ in range(n):
        target.session.get(
            keys.infer("pour"),
            payload=payload,
            handler=zenoh.handlers.Callback(on_reply, done.release),
            timeout=30,
        )
    _answered_despite_busy(target)  # a correct query gets through while the flood is served
    for _ in range(n):
        assert done.acquire(timeout=60)
    kinds = {"busy": 0, "ok": 0}
    for raw in replies:
        msg = _decode_any(raw)
        if isinstance(msg, ErrorReply):
            assert msg.code == "busy"
            kinds["busy"] += 1
        else:
            assert msg.result["perform"] == PERFORM
            kinds["ok"] += 1
    assert len(replies) == n and kinds["ok"] > 0
    _still_answers(target)


def _random_value(rng: random.Random, depth: int = 0) -> object:
    kind = rng.randrange(9 if depth < 3 else 6)
    if kind == 0:
        return None
    if kind == 1:
        return rng.choice([True, False])
    if kind == 2:
        return rng.randint(-(2**63), 2**63 - 1)
    if kind == 3:
        return rng.choice([0.5, -1e308, float("nan"), float("inf")])
    if kind == 4:
        alphabet = "abcp(),?-_ ~>=/*$.\\\"'\x00é"
        return "".join(rng.choice(alphabet) for _ in range(rng.randrange(12)))
    if kind == 5:
        return rng.randbytes(rng.randrange(8))
    if kind in (6, 7):
        return [_random_value(rng, depth + 1) for _ in range(rng.randrange(4))]
    return {
        rng.choice(
            ["v", "schema", "facts", "ask", "options", "literal", "source", "x"]
        ): _random_value(rng, depth + 1)
        for _ in range(rng.randrange(5))
    }


def _fuzz_payload(rng: random.Random, schema: str) -> bytes:
    mode = rng.randrange(4)
    if mode == 0:
        return rng.randbytes(rng.randrange(64))
    if mode == 1:
        return _pack(_random_value(rng))
    base: dict[str, object] = {
        "v": 1,
        "schema": schema,
        "facts": ["near(cup,bowl)"],
        "literal": "P_moveRight(cup)",
        "source": "r: => P_a\n",
        "ask": [],
        "options": {},
    }
    for key in rng.sample(sorted(base), rng.randrange(1, 4)):
        if rng.random() < 0.3:
            del base[key]
        else:
            base[key] = _random_value(rng)
    raw = _pack(base)
    if mode == 3 and raw:  # flip a byte of a nearly valid message
        i = rng.randrange(len(raw))
        raw = raw[:i] + bytes([rng.randrange(256)]) + raw[i + 1 :]
    return raw


def test_fuzz_every_key(target: Reasoner) -> None:
    rng = random.Random(20261213)
    gets = [
        (keys.infer("pour"), "kbs.InferRequest"),
        (keys.explain("pour"), "kbs.ExplainRequest"),
        (keys.swap("fuzz"), "kbs.SwapRequest"),
        (keys.theory("pour"), "kbs.InferRequest"),
        (keys.THEORIES, "kbs.InferRequest"),
    ]
    outcomes: collections.Counter[str] = collections.Counter()
    for i in range(2500):
        key, schema = gets[i % len(gets)]
        replies = target.get(key, _fuzz_payload(rng, schema), timeout=5)
        assert len(replies) == 1, (i, key)
        msg = _decode_any(replies[0])
        outcomes[msg.code if isinstance(msg, ErrorReply) else type(msg).__name__] += 1
        if i % 250 == 0:
            _still_answers(target)
    # the fuzz reaches past the decoder: field checks, literals, answers
    print(dict(outcomes))
    assert {"not_msgpack", "bad_field", "bad_literal", "InferReply", "TheoryList"} <= set(outcomes)
    s = target.session
    for _ in range(1000):  # puts and facts have no caller: error decisions or log lines
        s.put(keys.theory("fuzz"), _fuzz_payload(rng, "kbs.SwapRequest"))
        s.put(keys.facts("fz"), _fuzz_payload(rng, "kbs.Facts"))
    time.sleep(0.5)
    _still_answers(target)
    assert target.proc.poll() is None
    log = target.log()
    assert "internal error" not in log and "Traceback" not in log, log[-3000:]


def test_no_internal_errors_after_the_faults(target: Reasoner) -> None:
    log = target.log()
    assert "internal error" not in log and "Traceback" not in log, log[-3000:]
    _still_answers(target)
