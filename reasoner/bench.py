"""Reasoner benchmark: the families of Maher, Rock, Antoniou, Billington and Miller (2001), and the
control cycle.

Families, written in SPINdle's syntax to temporary files (n = number of rules, roughly):

- chain(n):  ``>> a_n`` and ``a_{i+1} => a_i``; every literal +d.
- circle(n): ``a_{i+1 mod n} => a_i``, no fact; every proof loops: with loop detection all -d.
- levels(n): ``=> a_i`` and ``a_{i+1} => -a_i`` for 0 <= i <= n, plus ``=> a_{n+1}``: a cascade of
  disputes; under ambiguity blocking a_i is +d exactly when n+1-i is even.
- teams(n):  every literal has two rules for it and two against, each of its rules superior to one
  rule against, recursively to depth n (facts at the leaves): +d only with team defeat.
- tree(n,k): a0 roots a k-branching tree of depth n, ``c1, ..., ck => x``; every literal +d.
- dag(n,k):  ``a_{i+1}, ..., a_{i+k} => a_i``, every literal used k times; every literal +d.

Each size runs end to end in a fresh subprocess (parse + ground + infer + JSON output of every
tag) under ambiguity blocking, team defeat and loop detection on; its peak memory is the child's
ru_maxrss. On the native engine the child takes the path ``kbs reason FILE --json`` takes there:
the compiled bulk path (``reasoner/bulk.py``), which reads every family's file. The control cycle
reasons 10,000 times on a generated pouring-sized theory (about 80 templates, 10 objects, facts
changing every cycle) with the control loop's defaults and reports the ground + infer time per
cycle.
"""

from __future__ import annotations

import argparse
import gc
import itertools
import json
import os
import random
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

FAMILIES = ("chain", "circle", "levels", "teams", "tree", "dag")
DEFAULT_SIZES = (1000, 10000, 100000)


# ---- generators --------------------------------------------------------------------------------


def gen_chain(n: int) -> list[str]:
    return [f">> a{n}"] + [f"r{i}: a{i + 1} => a{i}" for i in range(n)]


def gen_circle(n: int) -> list[str]:
    return [f"r{i}: a{(i + 1) % n} => a{i}" for i in range(n)]


def gen_levels(n: int) -> list[str]:
    out = []
    for i in range(n + 1):
        out.append(f"r{i}: => a{i}")
        out.append(f"s{i}: a{i + 1} => -a{i}")
    out.append(f"r{n + 1}: => a{n + 1}")
    return out


def gen_teams(depth: int) -> list[str]:
    out: list[str] = []
    counter = [1]
    frontier = [("a0", 0)]
    while frontier:
        x, d = frontier.pop()
        if d == depth:
            out.append(f">> {x}")
            continue
        kids = []
        for _ in range(4):
            kids.append(f"a{counter[0]}")
            counter[0] += 1
        out += [
            f"{x}_1: {kids[0]} => {x}",
            f"{x}_2: {kids[1]} => {x}",
            f"{x}_3: {kids[2]} => -{x}",
            f"{x}_4: {kids[3]} => -{x}",
            f"{x}_1 > {x}_3",
            f"{x}_2 > {x}_4",
        ]
        frontier += [(k, d + 1) for k in kids]
    return out


def gen_tree(depth: int, k: int = 3) -> list[str]:
    out: list[str] = []
    counter = [1]
    frontier = [("a0", 0)]
    while frontier:
        x, d = frontier.pop()
        if d == depth:
            out.append(f">> {x}")
            continue
        kids = [f"a{counter[0] + j}" for j in range(k)]
        counter[0] += k
        out.append(f"r_{x}: {', '.join(kids)} => {x}")
        frontier += [(c, d + 1) for c in kids]
    return out


def gen_dag(n: int, k: int = 3) -> list[str]:
    m = n * k
    out = [f"r{i}: {', '.join(f'a{i + j}' for j in range(1, k + 1))} => a{i}" for i in range(m + 1)]
    out += [f">> a{m + j}" for j in range(1, k + 1)]
    return out


def _closest_depth(size: int, lines_at) -> int:
    """The depth whose instance has the number of lines closest to ``size`` (log scale)."""
    import math

    return min(range(1, 16), key=lambda d: abs(math.log(lines_at(d) / size)))


def family_lines(family: str, size: int) -> list[str]:
    """Lines of a family instance with about ``size`` rules (facts and superiority included)."""
    if family == "chain":
        return gen_chain(size)
    if family == "circle":
        return gen_circle(size)
    if family == "levels":
        return gen_levels(max(1, size // 2))
    if family == "teams":  # 6 lines per inner node, one fact per leaf
        return gen_teams(_closest_depth(size, lambda d: (4**d - 1) // 3 * 6 + 4**d))
    if family == "tree":  # one rule per inner node, one fact per leaf
        return gen_tree(_closest_depth(size, lambda d: (3**d - 1) // 2 + 3**d), 3)
    if family == "dag":
        return gen_dag(max(1, (size - 4) // 3), 3)
    raise ValueError(f"unknown family {family!r}")


# ---- one end-to-end run (in a child process) ------------------------------------------


def _vm_hwm_kb() -> int:
    """This process's peak resident memory (VmHWM), which, unlike ru_maxrss, exec resets."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1])
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss


def _child_bulk(path: str, options, out_path: str | None, rss0: int) -> dict | None:
    """The run as ``kbs reason FILE --json`` makes it on the native engine: the compiled bulk
    path (``reasoner/bulk.py``); None where that path declines the file."""
    from reasoner import bulk

    c0 = time.process_time()
    t0 = time.perf_counter()
    theory = bulk.load([path])
    if isinstance(theory, str):
        return None
    t1 = time.perf_counter()
    if theory.reason([], options) is not None:
        return None
    t2 = time.perf_counter()
    with open(out_path or os.devnull, "w", encoding="utf-8") as fh:
        theory.write_json(fh)
    t3 = time.perf_counter()
    c1 = time.process_time()
    ground_rules, literals, plus_d, minus_d = theory.counts()
    tm = theory.timings()
    return {
        "lines": theory.rule_count,
        "literals": literals,
        "parse_s": t1 - t0,
        "reason_s": t2 - t1,
        "ground_ms": tm["ground_ms"],
        "infer_ms": tm["infer_ms"],
        "output_s": t3 - t2,
        "total_s": t3 - t0,
        "cpu_s": c1 - c0,
        "rss_start_kb": rss0,
        "peak_rss_kb": _vm_hwm_kb(),
        "plus_d": plus_d,
        "minus_d": minus_d,
        "engine": "native",
        "intake": "bulk",
    }


def _child(path: str, ambiguity: str, out_path: str | None, engine: str = "auto") -> dict:
    from reasoner import Options, bulk, load_theory

    rss0 = _vm_hwm_kb()
    if bulk.usable(Options(engine=engine)):
        fig = _child_bulk(path, Options(ambiguity=ambiguity, engine=engine), out_path, rss0)
        if fig is not None:
            return fig
    c0 = time.process_time()
    t0 = time.perf_counter()
    theory = load_theory([path])
    t1 = time.perf_counter()
    res = theory.reason([], options=Options(ambiguity=ambiguity, engine=engine))
    t2 = time.perf_counter()
    out = res.to_json()
    with open(out_path or os.devnull, "w", encoding="utf-8") as fh:
        res.write_json(out, fh)  # as `kbs reason --json` writes it
    t3 = time.perf_counter()
    c1 = time.process_time()
    return {
        "lines": theory.rule_count,
        "literals": len(res.literal_ids()),
        "parse_s": t1 - t0,
        "reason_s": t2 - t1,
        "ground_ms": res.timings["ground_ms"],
        "infer_ms": res.timings["infer_ms"],
        "output_s": t3 - t2,
        "total_s": t3 - t0,
        "cpu_s": c1 - c0,
        "rss_start_kb": rss0,
        "peak_rss_kb": _vm_hwm_kb(),
        "plus_d": len(out["+d"]),
        "minus_d": len(out["-d"]),
        "engine": res.stats()["engine"],
        "intake": "python",
    }


def run_family(
    family: str, size: int, workdir: Path, ambiguity: str = "blocking", engine: str = "auto"
) -> dict:
    """Generate, then reason end to end in a fresh interpreter; figures per rule."""
    path = workdir / f"{family}_{size}.dfl"
    path.write_text("\n".join(family_lines(family, size)) + "\n", encoding="utf-8")
    cmd = [sys.executable, "-m", "reasoner.bench", "--child", str(path), "--ambiguity", ambiguity]
    cmd += ["--engine", engine]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{family}({size}) failed: {proc.stderr.strip()[-2000:]}")
    fig = json.loads(proc.stdout.strip().splitlines()[-1])
    n = fig["lines"]
    fig.update(
        family=family,
        size=size,
        process_wall_s=wall,
        us_per_rule=fig["total_s"] / n * 1e6,
        cpu_us_per_rule=fig["cpu_s"] / n * 1e6,
        bytes_per_rule=(fig["peak_rss_kb"] - fig["rss_start_kb"]) * 1024 / n,
    )
    path.unlink()
    return fig


# ---- control cycle -----------------------------------------------------------------------------

DIRECTIONS = (
    ("leftOf", "moveLeft"),
    ("rightOf", "moveRight"),
    ("behind", "moveBack"),
    ("inFrontOf", "moveForward"),
    ("below", "moveDown"),
    ("farAbove", "moveDown"),
)


def pouring_theory() -> str:
    """A pouring-sized theory in the authors' style: ~80 templates, joins, negation, priority."""
    rules = [
        "t1: canContain(?x,?l), Thing(?l) => Container(?x)",
        "t2: Container(?x), Thing(?l), contains(?x,?l) => canPour(?x,?l)",
        "t3: canPour(?x,?l) => SourceRole(?x)",
        "t4: contains(?x,?l) => inside(?l,?x)",
        "t5: inside(?x,?y) => -outside(?x,?y)",
        "t6: near(?x,?y) => near(?y,?x)",
        "t7: Container(?s), Container(?d), SourceRole(?s), DestinationRole(?d), near(?s,?d), "
        "-goalReached(?d), hasOpeningWithin(?s,?d) => canPourTo(?s,?d)",
        "t8: canPourTo(?s,?d), -isTilted(?s) => P_increaseTilting(?s)",
        "t9: SourceRole(?s), DestinationRole(?d), -poursTo(?s,?d), canPourTo(?s,?d), "
        "-goalReached(?d) => P_increaseTilting(?s)",
        "t10: SourceRole(?s), DestinationRole(?d), poursTo(?s,?d), slowFlowFrom(?s,?d), "
        "-goalReached(?d) => P_increaseTilting(?s)",
        "t11: SourceRole(?s), DestinationRole(?d), poursTo(?s,?d), fastFlowFrom(?s,?d), "
        "-goalReached(?d) => P_decreaseTilting(?s)",
        "t12: SourceRole(?s), DestinationRole(?d), canPourTo(?s,?d), isTilted(?s) => "
        "Q_poursTo(?s,?d)",
        "t13: SourceRole(?s), DestinationRole(?d), -near(?s,?d) => P_moveTowards(?d)",
        "t14: SourceRole(?s), DestinationRole(?d), poursTo(?s,?d), isTilted(?s), goalReached(?d) "
        "=> P_decreaseTilting(?s)",
        "t15: SourceRole(?s), DestinationRole(?d), near(?s,?d), goalReached(?d) => "
        "-canPourTo(?s,?d)",
        "t16: SourceRole(?s), DestinationRole(?d), -canPourTo(?s,?d), -upright(?s) => "
        "P_decreaseTilting(?s)",
        "t17: SourceRole(?s), DestinationRole(?d), Thing(?l), hasOpeningWithin(?s,?d), "
        "-goalReached(?d), contains(?s,?l), isSpilling(?l) => P_decreaseTilting(?s)",
        "t18: SourceRole(?s), DestinationRole(?d), Thing(?l), poursTo(?s,?d), contains(?s,?l) "
        "=> pours(?s,?l)",
        "t19: SourceRole(?s), DestinationRole(?d), Thing(?l), poursTo(?s,?d), pours(?s,?l) => "
        "Q_movesUpIn(?l,?d)",
        "t20: SourceRole(?s), DestinationRole(?d), Thing(?l), poursTo(?s,?d), pours(?s,?l), "
        "movesUpIn(?l,?d) => Q_almostGoalReached(?d)",
        "t21: SourceRole(?s), DestinationRole(?d), poursTo(?s,?d), almostGoalReached(?d), "
        "-goalReached(?d) => P_decreaseTilting(?s)",
        "t22: SourceRole(?s), DestinationRole(?d), hasEdges(?s), poursTo(?s,?d), isTilted(?s), "
        "-goalReached(?d) => Q_aligned(?s,?d)",
        "t23: SourceRole(?s), DestinationRole(?d), hasEdges(?s), isTilted(?s), -aligned(?s,?d), "
        "-goalReached(?d) => P_rotateTowards(?s,?d)",
        "t24: SourceRole(?s), RetainedSubstanceRole(?b), closeToOpening(?b,?s) => "
        "P_decreaseTilting(?s)",
        "t25: SourceRole(?s), fewLeft(?s), DestinationRole(?d) => -canPourTo(?s,?d)",
        "t26: SourceRole(?s), DestinationRole(?d), above(?s,?d), near(?s,?d) => "
        "canTiltAbove(?s,?d)",
        "t27: canTiltAbove(?s,?d), -isTilted(?s), hasOpeningWithin(?s,?d) => readyToPour(?s,?d)",
        "t28: readyToPour(?s,?d), -goalReached(?d) => Q_contains(?s,particles)",
        "t29: contact(gripper,?b), supports(?b,?c) => P_pushTowards(?c)",
        "t30: movesTowards(?c,?d), DestinationRole(?d) => -P_pushTowards(?c)",
        "t21 > t10",
        "t25 > t7",
        "t15 > t7",
        "t30 > t29",
    ]
    n = 31
    for rel, prim in DIRECTIONS:
        rules.append(
            f"t{n}: Container(?s), Container(?d), SourceRole(?s), DestinationRole(?d), "
            f"-hasOpeningWithin(?s,?d), {rel}(?d,?s), -goalReached(?d) => P_{prim}(?s)"
        )
        rules.append(f"t{n + 1}: {rel}(?d,?s), hasOpeningWithin(?s,?d) => -P_{prim}(?s)")
        rules.append(f"t{n + 1} > t{n}")
        rules.append(f"t{n + 2}: {rel}(?d,?s), SourceRole(?s) => Q_{rel}(?d,?s)")
        n += 3
    # relational background, as an ontology part of a theory would have
    for k in range(n, 81):
        a, b = ("near", "above", "isTilted", "contains", "poursTo")[k % 5], f"rel{k}"
        if a == "isTilted":
            rules.append(f"t{k}: isTilted(?x), Container(?x) => {b}(?x)")
        else:
            rules.append(f"t{k}: {a}(?x,?y), Container(?x) => {b}(?x,?y)")
    return "\n".join(rules) + "\n"


def pouring_facts(rng: random.Random) -> list[str]:
    """One cycle's facts: roles and types, plus relations that flip from cycle to cycle."""
    src, dst = rng.choice([("cup", "bowl"), ("pot", "bowl"), ("bottle", "glass")])
    facts = [
        f"Container({src})",
        f"Container({dst})",
        "Thing(particles)",
        f"contains({src},particles)",
        f"SourceRole({src})",
        f"DestinationRole({dst})",
        "RetainedSubstanceRole(ball)",
        f"canContain({src},particles)",
        f"canContain({dst},particles)",
        "Container(glass)",
        "Container(cup)",
    ]
    facts.append(f"hasEdges({src})" if src == "pot" else f"-hasEdges({src})")
    for pred, args in (
        ("near", (src, dst)),
        ("hasOpeningWithin", (src, dst)),
        ("isTilted", (src,)),
        ("upright", (src,)),
        ("poursTo", (src, dst)),
        ("goalReached", (dst,)),
        ("above", (src, dst)),
        ("slowFlowFrom", (src, dst)),
        ("isSpilling", ("particles",)),
        ("almostGoalReached", (dst,)),
        ("movesUpIn", ("particles", dst)),
        ("aligned", (src, dst)),
    ):
        lit = f"{pred}({','.join(args)})"
        facts.append(lit if rng.random() < 0.5 else "-" + lit)
    for rel, _ in DIRECTIONS:
        if rng.random() < 0.3:
            facts.append(f"{rel}({dst},{src})")
    if rng.random() < 0.2:
        facts.append(f"closeToOpening(ball,{src})")
    if rng.random() < 0.1:
        facts.append(f"fewLeft({src})")
    return facts


#: the SEMINT relations between two objects and the properties of one, as pour.dfl reads them
CLUTTER_PAIRS = (
    "near", "hasOpeningWithin", "above", "farAbove", "leftOf", "rightOf", "behind", "inFrontOf",
    "poursTo", "slowFlowFrom", "fastFlowFrom", "aligned", "movesUpIn",
)  # fmt: skip
CLUTTER_PROPS = ("isTilted", "upright", "goalReached", "almostGoalReached", "hasEdges", "fewLeft")


def clutter_scene(n: int, rng: random.Random, density: float = 0.3) -> dict:
    """A table of ``n`` containers, ``c0`` pouring into ``c1``, the others related at ``density``.

    Between two objects other than the pair, each relation of :data:`CLUTTER_PAIRS` holds with
    probability ``density`` (as a positive fact; a false one is not sent), and so does each
    property of :data:`CLUTTER_PROPS` of one object. The pair's facts are sent with their sign.
    """
    objs = [f"c{i}" for i in range(n)]
    held = set()
    for a in objs[2:]:
        held |= {f"{u}({a})" for u in CLUTTER_PROPS if rng.random() < density}
    for a, b in itertools.permutations(objs, 2):
        if {a, b} != {"c0", "c1"}:
            held |= {f"{r}({a},{b})" for r in CLUTTER_PAIRS if rng.random() < density}
    pool = [f"{u}({a})" for a in objs[2:] for u in CLUTTER_PROPS] + [
        f"{r}({a},{b})"
        for a, b in itertools.permutations(objs, 2)
        if {a, b} != {"c0", "c1"}
        for r in CLUTTER_PAIRS
    ]
    return {"objects": objs, "held": held, "pool": pool}


def clutter_facts(scene: dict, rng: random.Random, flip: float = 0.01) -> list[str]:
    """One cycle: the scene with ``flip`` of its relations changed, the pair's state redrawn."""
    held, pool = scene["held"], scene["pool"]
    for _ in range(int(len(pool) * flip) + 1 if pool else 0):
        held ^= {rng.choice(pool)}
    facts = [f"Container({o})" for o in scene["objects"]]
    facts += ["Thing(particles)", "contains(c0,particles)", "SourceRole(c0)", "DestinationRole(c1)"]
    pair = [f"{u}({o})" for o in ("c0", "c1") for u in CLUTTER_PROPS]
    pair += [f"{r}({a},{b})" for a, b in (("c0", "c1"), ("c1", "c0")) for r in CLUTTER_PAIRS]
    facts += [f if rng.random() < 0.5 else "-" + f for f in pair]
    return facts + sorted(held)


def run_clutter(
    sizes: tuple[int, ...] = (2, 10, 20, 40, 100),
    cycles: int = 200,
    seed: int = 7,
    engine: str = "auto",
) -> list[dict]:
    """CPU per cycle of ``theories/pour.dfl`` on cluttered scenes, whole and goal-directed.

    The goal-directed cycle is the control loop's (``goals=("P_", "Q_")``); the whole one, what
    every cycle cost before it (run on a tenth of the cycles from 40 objects, it is slow).
    """
    from reasoner import Options, load_theory

    theory = load_theory([Path(__file__).resolve().parents[1] / "theories" / "pour.dfl"])
    theory.reuse = False  # what a cycle costs: a repeat is a replay's figure (``--replay``)
    opts = Options(engine=engine)
    out = []
    for n in sizes:
        rng = random.Random(seed + n)
        scene = clutter_scene(n, rng)
        sets = [clutter_facts(scene, rng) for _ in range(cycles)]
        row: dict = {"objects": n, "facts_per_cycle": round(sum(map(len, sets)) / len(sets), 1)}
        with _frozen():
            _clutter_modes(theory, opts, sets, n, cycles, row)
        out.append(row)
    return out


@contextmanager
def _frozen() -> Iterator[None]:
    """The bench's own precomputed fact lists out of the collector's sight while it measures.

    200 cycles of 40,000 facts are 8 million references a full collection would traverse
    inside some timed cycle (p99 at 100 objects: ~500 ms instead of ~80); a service holds one
    cycle's list. What reasoning builds afterwards is collected as usual, and the frozen
    objects go back to the collector after (nothing is leaked).
    """
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


def _clutter_modes(theory, opts, sets: list[list[str]], n: int, cycles: int, row: dict) -> None:
    """The whole and the goal-directed figures of one scene size, into ``row``."""
    for mode, goals in (("whole", None), ("goals", ("P_", "Q_"))):
        todo = sets if mode == "goals" or n < 40 else sets[: max(10, cycles // 10)]
        # plans and caches, as a running loop has them
        theory.reason(todo[0], opts, goals=goals)
        cpu = []
        rules = 0
        for facts in todo:
            c0 = time.thread_time()
            res = theory.reason(facts, opts, goals=goals)
            cpu.append(time.thread_time() - c0)
            rules = max(rules, len(res.concl.heads))
        cpu.sort()
        row[mode] = {
            "cycles": len(todo),
            "ground_rules": rules,
            "cpu_p50_ms": cpu[len(cpu) // 2] * 1e3,
            "cpu_p99_ms": cpu[min(len(cpu) - 1, int(len(cpu) * 0.99))] * 1e3,
        }


def run_control_cycle(cycles: int = 10000, seed: int = 7, engine: str = "auto") -> dict:
    """p50/p99 of Theory.reason (ground + infer) over changing facts, default Options."""
    from reasoner import Options, parse_theory_text

    opts = Options(engine=engine)
    theory = parse_theory_text(pouring_theory(), "pour_bench.dfl")
    theory.reuse = False  # every cycle computed, even one that repeats the last (rarely here)
    rng = random.Random(seed)
    fact_sets = [pouring_facts(rng) for _ in range(cycles)]
    times = []
    cpu = []
    ground_rules = 0
    for facts in fact_sets:
        c0 = time.thread_time()
        t0 = time.perf_counter()
        res = theory.reason(facts, opts)
        times.append(time.perf_counter() - t0)
        cpu.append(time.thread_time() - c0)
        ground_rules = max(ground_rules, len(res.concl.heads))
    times.sort()
    cpu.sort()
    return {
        "templates": len(theory.templates),
        "cycles": cycles,
        "facts_per_cycle": round(sum(len(f) for f in fact_sets) / cycles, 1),
        "max_ground_rules": ground_rules,
        "p50_ms": times[len(times) // 2] * 1e3,
        "p99_ms": times[int(len(times) * 0.99)] * 1e3,
        "max_ms": times[-1] * 1e3,
        "cpu_p50_ms": cpu[len(cpu) // 2] * 1e3,
        "cpu_p99_ms": cpu[int(len(cpu) * 0.99)] * 1e3,
    }


# ---- entry points ------------------------------------------------------------------------------


def add_bench_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``kbs bench reasoner`` (``--json`` is added by ``kbs bench`` itself)."""
    parser.add_argument(
        "--sizes",
        type=int,
        nargs="+",
        default=list(DEFAULT_SIZES),
        help="rule counts per family (default 1e3 1e4 1e5; up to 1e6)",
    )
    parser.add_argument("--families", nargs="+", choices=FAMILIES, default=list(FAMILIES))
    parser.add_argument("--cycles", type=int, default=10000, help="control cycles (default 10000)")
    parser.add_argument("--no-cycle", action="store_true", help="skip the control-cycle benchmark")
    parser.add_argument(
        "--clutter",
        type=int,
        nargs="*",
        metavar="N",
        help="only the cluttered-scene cycle of theories/pour.dfl, at N objects "
        "(default 2 10 20 40 100)",
    )
    parser.add_argument(
        "--replay",
        metavar="JOURNAL",
        help="only a journaled run's cycles (kbs up --journal) through the service's decision "
        "path, reusing repeated cycles and not; with --theory",
    )
    parser.add_argument(
        "--theory", nargs="+", metavar="FILE", help="the theory files the journaled run served"
    )
    parser.add_argument(
        "--engine",
        choices=("auto", "python", "native"),
        default="auto",
        help="inference engine (default auto: the compiled core where it is built)",
    )


def run_bench(args: argparse.Namespace) -> dict:
    """Run the families and the control cycle; print a table; return every figure."""
    if getattr(args, "replay", None):
        from reasoner.bench_replay import print_replay, run_replay

        if not args.theory:
            raise SystemExit("kbs bench reasoner: --replay needs --theory FILE ...")
        figures = run_replay(Path(args.replay), [Path(t) for t in args.theory], args.engine)
        print_replay(figures)
        return {"replay": figures}
    if args.clutter is not None:
        rows = run_clutter(tuple(args.clutter) or (2, 10, 20, 40, 100), engine=args.engine)
        print(f"{'objects':>7} {'facts':>7} {'whole p50':>10} {'p99':>8} {'rules':>6}  "
              f"{'goals p50':>10} {'p99':>8} {'rules':>6}  (CPU ms a cycle)")  # fmt: skip
        for r in rows:
            w, g = r["whole"], r["goals"]
            print(
                f"{r['objects']:>7} {r['facts_per_cycle']:>7.0f} {w['cpu_p50_ms']:>10.2f} "
                f"{w['cpu_p99_ms']:>8.2f} {w['ground_rules']:>6}  {g['cpu_p50_ms']:>10.2f} "
                f"{g['cpu_p99_ms']:>8.2f} {g['ground_rules']:>6}"
            )
        return {"clutter": rows}
    out: dict = {"families": [], "control_cycle": None}
    print(
        f"{'family':<8} {'size':>8} {'rules':>9} {'total s':>8} {'us/rule':>8} {'cpu us':>7} "
        f"{'parse':>6} {'reason':>6} {'output':>6} {'B/rule':>7}"
    )
    with tempfile.TemporaryDirectory(prefix="kbs-bench-") as tmp:
        for fam in args.families:
            for size in args.sizes:
                f = run_family(fam, size, Path(tmp), engine=args.engine)
                out["families"].append(f)
                print(
                    f"{fam:<8} {size:>8} {f['lines']:>9} {f['total_s']:>8.2f} "
                    f"{f['us_per_rule']:>8.1f} {f['cpu_us_per_rule']:>7.1f} "
                    f"{f['parse_s']:>6.2f} {f['reason_s']:>6.2f} "
                    f"{f['output_s']:>6.2f} {f['bytes_per_rule']:>7.0f}",
                    flush=True,
                )
    if not args.no_cycle:
        c = run_control_cycle(args.cycles, engine=args.engine)
        out["control_cycle"] = c
        print(
            f"control cycle: {c['templates']} templates, {c['facts_per_cycle']} facts/cycle, "
            f"up to {c['max_ground_rules']} ground rules: p50 {c['p50_ms']:.3f} ms, "
            f"p99 {c['p99_ms']:.3f} ms, max {c['max_ms']:.3f} ms over {c['cycles']} cycles "
            f"(thread CPU p50 {c['cpu_p50_ms']:.3f} ms, p99 {c['cpu_p99_ms']:.3f} ms)"
        )
    return out


def main(argv: list[str] | None = None) -> int:
    """``python -m reasoner.bench`` (the same options as ``kbs bench reasoner``)."""
    parser = argparse.ArgumentParser(
        prog="python -m reasoner.bench",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--child", help=argparse.SUPPRESS)
    parser.add_argument("--ambiguity", default="blocking", help=argparse.SUPPRESS)
    parser.add_argument("--out", help=argparse.SUPPRESS)
    parser.add_argument("--json", action="store_true", help="last stdout line: figures as JSON")
    add_bench_arguments(parser)
    args = parser.parse_args(argv)
    if args.child:
        print(json.dumps(_child(args.child, args.ambiguity, args.out, args.engine)))
        return 0
    figures = run_bench(args)
    if args.json:
        print(json.dumps(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
