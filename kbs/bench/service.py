"""`kbs bench service`: the reasoner service measured from a client, over real Zenoh on loopback.

Starts a real ``kbs reasoner`` process on a free port with the pouring theory
(``theories/pour.dfl``, copied into a temporary folder so its file can be rewritten) and
measures, from this process:

- remote inference round trip (``kbs/reasoner/infer/pour`` get, two pouring situations' facts
  in turn), p50 / p99, and the same for the control loop's facts -> decision publish/subscribe
  round trip;
- throughput with 4 concurrent clients (one session each, back-to-back queries);
- swap-to-effect latency: from the end of a file write in the theory folder to the first
  decision that names the new version, while a controller-like client streams facts in
  lockstep (publish, wait for the decision, publish again).

Server-side reasoning time is reported beside the round trips, so the share of Zenoh is visible.
"""

from __future__ import annotations

import argparse
import re
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[2]


def add_bench_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``kbs bench service``."""
    parser.add_argument("--requests", type=int, default=2000, help="round trips (default 2000)")
    parser.add_argument(
        "--seconds", type=float, default=3.0, help="throughput run length (default 3)"
    )
    parser.add_argument("--clients", type=int, default=4, help="concurrent clients (default 4)")
    parser.add_argument("--swaps", type=int, default=10, help="swap-to-effect samples (default 10)")
    parser.add_argument("--theory", default=str(REPO / "theories" / "pour.dfl"), help="theory")


def _pct(values: list[float], q: float) -> float:
    """The q-quantile (0..1) of ``values``, nearest rank."""
    s = sorted(values)
    return s[min(len(s) - 1, max(0, round(q * (len(s) - 1))))]


def _summary(ms: list[float]) -> dict[str, float]:
    """p50, p99, mean, max and count of a list of milliseconds."""
    return {
        "p50_ms": round(_pct(ms, 0.5), 3),
        "p99_ms": round(_pct(ms, 0.99), 3),
        "mean_ms": round(statistics.fmean(ms), 3),
        "max_ms": round(max(ms), 3),
        "n": len(ms),
    }


def _facts() -> list[list[str]]:
    """The facts of two pouring situations (the paper's first snapshots,
    theories/tests/pour.toml). The benches alternate them, so that no request repeats the one
    before: the reasoner gives a repeat the last conclusions again (``Theory.reuse``), and these
    figures are of requests it must reason on."""
    from kbs.theory_tests import load_suite

    suite = load_suite(REPO / "theories" / "tests" / "pour.toml")
    sets = [list(s.facts) for s in suite.situations[:2]]
    assert sets[0] != sets[1]
    return sets


def _log(msg: str) -> None:
    """Progress on stderr (stdout carries the figures)."""
    print(f"[bench service] {msg}", file=sys.stderr, flush=True)


def _round_trips(session: Any, facts: list[list[str]], n: int) -> tuple[list[float], list[float]]:
    """``n`` infer gets back to back: client round trip and server infer+ground ms."""
    from protocol import InferReply, InferRequest, decode, keys
    from protocol.session import payload_bytes

    payloads = [InferRequest(facts=f).encode() for f in facts]
    querier = session.declare_querier(keys.infer("pour"), timeout=5.0)
    rtt, server = [], []
    try:
        for i in range(n + 100):
            t0 = time.perf_counter()
            replies = list(querier.get(payload=payloads[i % 2]))
            dt = (time.perf_counter() - t0) * 1e3
            reply = decode(payload_bytes(replies[0]), InferReply)
            if i >= 100:  # warm-up
                rtt.append(dt)
                st = reply.result["stats"]
                server.append(st["ground_ms"] + st["infer_ms"])
    finally:
        querier.undeclare()
    return rtt, server


def _decision_round_trips(session: Any, facts: list[list[str]], n: int) -> list[float]:
    """Facts published, decision received, ``n`` times (the control loop's lockstep cycle)."""
    from protocol import Decision, Facts, decode, keys
    from protocol.session import payload_bytes

    sub = session.declare_subscriber(keys.decision("bench"))
    pub = session.declare_publisher(keys.facts("bench"))
    time.sleep(0.3)
    out = []
    try:
        for seq in range(1, n + 101):
            these = dict.fromkeys(facts[seq % 2])
            msg = Facts(robot="bench", seq=seq, t=0.0, theory="pour", facts=these)
            t0 = time.perf_counter()
            pub.put(msg.encode())
            while True:
                d = decode(payload_bytes(sub.recv()), Decision)
                if d.facts_seq == seq:
                    break
            if seq > 100:
                out.append((time.perf_counter() - t0) * 1e3)
    finally:
        sub.undeclare()
        pub.undeclare()
    return out


def _throughput(
    endpoint: str, facts: list[list[str]], clients: int, seconds: float
) -> dict[str, Any]:
    """``clients`` threads with a session each, querying back to back for ``seconds``."""
    from protocol import InferRequest, keys
    from protocol.session import open_session

    payloads = [InferRequest(facts=f).encode() for f in facts]
    counts = [0] * clients
    lat: list[list[float]] = [[] for _ in range(clients)]
    start = threading.Barrier(clients + 1)
    stop = threading.Event()

    def client(k: int) -> None:
        """One client thread: back-to-back queries until told to stop."""
        with open_session(connect=[endpoint]) as s:
            querier = s.declare_querier(keys.infer("pour"), timeout=5.0)
            list(querier.get(payload=payloads[0]))
            start.wait()
            i = k
            while not stop.is_set():
                i += 1
                t0 = time.perf_counter()
                if list(querier.get(payload=payloads[i % 2])):
                    counts[k] += 1
                    lat[k].append((time.perf_counter() - t0) * 1e3)
            querier.undeclare()

    threads = [threading.Thread(target=client, args=(k,), daemon=True) for k in range(clients)]
    for t in threads:
        t.start()
    start.wait()
    t0 = time.perf_counter()
    time.sleep(seconds)
    stop.set()
    for t in threads:
        t.join(10)
    elapsed = time.perf_counter() - t0
    all_lat = [x for per in lat for x in per]
    return {
        "clients": clients,
        "queries_per_s": round(sum(counts) / elapsed, 1),
        "per_client_per_s": [round(c / elapsed, 1) for c in counts],
        **_summary(all_lat),
    }


def _swap_to_effect(session: Any, folder: Path, facts: list[list[str]], swaps: int) -> list[float]:
    """File write -> first decision naming a new version, while facts stream in lockstep."""
    from protocol import Decision, Facts, decode, keys
    from protocol.session import payload_bytes

    path = folder / "pour.dfl"
    original = path.read_text()
    sub = session.declare_subscriber(keys.decision("swapbench"))
    pub = session.declare_publisher(keys.facts("swapbench"))
    time.sleep(0.3)
    seq = 0
    out: list[float] = []

    def decide() -> Decision:
        """Publish the next facts and wait for their decision."""
        nonlocal seq
        seq += 1
        these = dict.fromkeys(facts[seq % 2])
        msg = Facts(robot="swapbench", seq=seq, t=0.0, theory="pour", facts=these)
        pub.put(msg.encode())
        while True:
            d = decode(payload_bytes(sub.recv()), Decision)
            if d.facts_seq == seq:
                return d

    try:
        for i in range(swaps):
            old = decide().version
            time.sleep(0.2)  # the previous write has settled
            path.write_text(original + f"\n# bench swap {i} {time.time()}\n")
            t0 = time.perf_counter()
            while True:
                d = decide()
                if d.version != old:
                    out.append((time.perf_counter() - t0) * 1e3)
                    break
                if time.perf_counter() - t0 > 10:
                    raise RuntimeError("the swap never took effect")
    finally:
        path.write_text(original)
        sub.undeclare()
        pub.undeclare()
    return out


def _swap_parse_ms(log_text: str) -> list[float]:
    """The reasoner's own parse-and-check time of each swap, from its log lines."""
    pattern = re.compile(r"swapped pour version \w+ \(\d+ rules, ([\d.]+) ms to parse and check")
    return [float(m.group(1)) for m in pattern.finditer(log_text)]


def run_bench(args: argparse.Namespace) -> dict[str, Any]:
    """Start a reasoner, measure, stop it; the figures as a dict."""
    from protocol.session import free_port, loopback, open_session, wait_alive

    tmp = Path(tempfile.mkdtemp(prefix="kbs-bench-service-"))
    folder = tmp / "theories"
    folder.mkdir()
    shutil.copy(args.theory, folder / "pour.dfl")
    endpoint = loopback(free_port())
    cmd = [sys.executable, "-m", "kbs.cli", "reasoner", "--theories", str(folder)]
    log = open(tmp / "reasoner.log", "w")  # noqa: SIM115 (closed in finally)
    proc = subprocess.Popen([*cmd, "--listen", endpoint], stderr=log, stdout=subprocess.DEVNULL)
    facts = _facts()
    try:
        with open_session(connect=[endpoint]) as session:
            if not wait_alive(session, "reasoner", timeout=30):
                raise RuntimeError(
                    f"the reasoner did not start: {(tmp / 'reasoner.log').read_text()}"
                )
            from reasoner import load_theory

            rules = load_theory([folder / "pour.dfl"]).rule_count
            _log(f"{args.requests} infer round trips")
            rtt, server = _round_trips(session, facts, args.requests)
            _log(f"{args.requests} facts -> decision round trips")
            loop = _decision_round_trips(session, facts, args.requests)
            _log(f"{args.clients} clients for {args.seconds:g} s")
            tput = _throughput(endpoint, facts, args.clients, args.seconds)
            _log(f"{args.swaps} swaps")
            swap = _swap_to_effect(session, folder, facts, args.swaps)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        log.close()
        parse_ms = _swap_parse_ms((tmp / "reasoner.log").read_text(errors="replace"))
        shutil.rmtree(tmp, ignore_errors=True)
    figures = {
        "theory": Path(args.theory).name,
        "rules": rules,
        "facts": len(facts[0]),
        "infer_round_trip": _summary(rtt),
        "server_reason_ms": _summary(server),
        "decision_round_trip": _summary(loop),
        "throughput": tput,
        "swap_to_effect": _summary(swap),
        "swap_parse_ms": _summary(parse_ms) if parse_ms else None,
    }
    _print(figures)
    return figures


def _print(f: dict[str, Any]) -> None:
    """The figures as a few readable lines on stdout."""
    r, d, t, s = (
        f["infer_round_trip"],
        f["decision_round_trip"],
        f["throughput"],
        f["swap_to_effect"],
    )
    print(f"theory {f['theory']}: {f['rules']} rules, {f['facts']} facts")
    print(
        f"infer round trip  p50 {r['p50_ms']} ms  p99 {r['p99_ms']} ms  "
        f"(server ground+infer p50 {f['server_reason_ms']['p50_ms']} ms)"
    )
    print(f"facts -> decision p50 {d['p50_ms']} ms  p99 {d['p99_ms']} ms")
    print(
        f"{t['clients']} clients: {t['queries_per_s']} queries/s, "
        f"p50 {t['p50_ms']} ms  p99 {t['p99_ms']} ms"
    )
    print(f"swap to effect    p50 {s['p50_ms']} ms  max {s['max_ms']} ms  ({s['n']} swaps)")
    if f["swap_parse_ms"]:
        print(f"  of which the reasoner's parse and check p50 {f['swap_parse_ms']['p50_ms']} ms")
