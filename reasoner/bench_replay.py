"""`kbs bench reasoner --replay JOURNAL --theory FILE...`: a real run's cycles, reused and not.

A journal (``kbs up --journal``) holds every cycle's facts as the controller sent them. Replaying
them through the reasoner service's decision path (``Theory.reason`` on the decision goals, then
the explanations of the primitives performed, as ``ReasonerHandlers`` does for each facts
message) measures what a cycle costs in a real run, where most cycles repeat the one before: once
with ``Theory.reuse`` off (every cycle grounded, inferred and explained) and once on, alternately,
each round on a freshly loaded theory. Thread CPU time, so other processes do not count.
"""

from __future__ import annotations

import json
import statistics
import time
from pathlib import Path

from reasoner import Options, load_theory
from reasoner.service_handlers import DECISION_GOALS, MAX_EXPLAINED


def read_journal(path: Path) -> list[list[str]]:
    """Every cycle's facts (their texts, in the order sent) of a ``kbs up --journal`` file."""
    cycles = []
    with path.open() as fh:
        for line in fh:
            if line.strip():
                cycles.append(list(json.loads(line)["facts"]))
    return cycles


def _round(paths: list[Path], cycles: list[list[str]], reuse: bool, engine: str) -> dict:
    """One pass over the cycles; CPU ms of the reasoning and of the whole decision per cycle."""
    theory = load_theory([str(p) for p in paths])
    theory.reuse = reuse
    opts = Options(engine=engine)
    reason_ms, decision_ms, reused = [], [], 0
    for facts in cycles:
        c0 = time.thread_time()
        result = theory.reason(facts, opts, goals=DECISION_GOALS)
        c1 = time.thread_time()
        for p in result.perform[:MAX_EXPLAINED]:
            result.explain("P_" + p).to_json()
        result.stats()
        c2 = time.thread_time()
        reason_ms.append((c1 - c0) * 1e3)
        decision_ms.append((c2 - c0) * 1e3)
        reused += result.reused
    return {"reason": reason_ms, "decision": decision_ms, "reused": reused}


def _summary(ms: list[float]) -> dict[str, float]:
    q = statistics.quantiles(ms, n=100)
    return {"mean_ms": statistics.fmean(ms), "p50_ms": q[49], "p99_ms": q[98]}


def run_replay(journal: Path, paths: list[Path], engine: str = "auto", rounds: int = 3) -> dict:
    """Figures of ``rounds`` passes each way, the two ways alternating."""
    cycles = read_journal(journal)
    if len(cycles) < 2:
        raise SystemExit(f"kbs bench reasoner: {journal} has {len(cycles)} cycles, need 2 or more")
    repeats = sum(a == b for a, b in zip(cycles[1:], cycles, strict=False))
    out: dict = {"journal": str(journal), "cycles": len(cycles), "repeats": repeats}
    runs: dict[bool, dict[str, list[float]]] = {
        False: {"reason": [], "decision": []},
        True: {"reason": [], "decision": []},
    }
    for _ in range(rounds):
        for reuse in (False, True):
            r = _round(paths, cycles, reuse, engine)
            runs[reuse]["reason"] += r["reason"]
            runs[reuse]["decision"] += r["decision"]
            if reuse:
                out["reused"] = r["reused"]
    for reuse, name in ((False, "recompute"), (True, "reuse")):
        out[name] = {part: _summary(runs[reuse][part]) for part in ("reason", "decision")}
    return out


def print_replay(f: dict) -> None:
    """The figures as a few lines."""
    print(
        f"replay of {f['journal']}: {f['cycles']} cycles, {f['repeats']} repeat the one before "
        f"({100 * f['repeats'] / f['cycles']:.0f} %), {f['reused']} reused"
    )
    for name in ("recompute", "reuse"):
        for part in ("reason", "decision"):
            s = f[name][part]
            print(
                f"  {name:<9} {part:<8} CPU mean {s['mean_ms']:.3f} ms  p50 {s['p50_ms']:.3f} ms  "
                f"p99 {s['p99_ms']:.3f} ms"
            )
