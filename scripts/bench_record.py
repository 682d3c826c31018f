"""What recording a run costs: one lockstep pour with and without a Rerun recording, alternately.

For each run: wall time, the launcher's own CPU time (where the recorder works), the children's
CPU time, the controller's tick time (``Status.timing["tick_ms"]``, p50 and p99, taken from the
follower in both runs) and whether the journals are byte-identical.
Usage: .venv/bin/python scripts/bench_record.py [--pairs N] [--max-sim-s S] [--seed N] [--goal N]
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import tempfile
import time
from pathlib import Path

from kbs import launcher
from kbs.launcher import Launcher, RunConfig
from kbs.record.sinks import RerunTarget


def one(tmp: Path, name: str, record: bool, args: argparse.Namespace) -> dict:
    """One run; its wall, CPU, tick times and journal."""
    ticks: list[float] = []
    follower = launcher._Follower

    class Tapped(follower):  # also note each status's tick time, recording or not
        def __init__(self, cfg, on_event, tap=None):
            def both(kind, msg):
                if kind == "status" and "tick_ms" in msg.timing:
                    ticks.append(float(msg.timing["tick_ms"]))
                if tap is not None:
                    tap(kind, msg)

            super().__init__(cfg, on_event, tap=both)

    launcher._Follower = Tapped
    journal = tmp / f"{name}.jsonl"
    cfg = RunConfig(
        task="pour",
        goal=args.goal,
        seed=args.seed,
        max_sim_s=args.max_sim_s,
        journal=journal,
        log_dir=tmp,
        rerun=RerunTarget(save=tmp / f"{name}.rrd") if record else None,
    )
    self0 = resource.getrusage(resource.RUSAGE_SELF)
    kids0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.monotonic()
    result = Launcher(cfg).run()
    wall = time.monotonic() - t0
    self1 = resource.getrusage(resource.RUSAGE_SELF)
    kids1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    launcher._Follower = follower
    q = statistics.quantiles(ticks, n=100) if len(ticks) > 2 else [float("nan")] * 99
    return {
        "record": record,
        "ended": result.ended,
        "sim_s": round(result.sim_time, 2),
        "wall_s": round(wall, 1),
        "launcher_cpu_s": round(
            (self1.ru_utime + self1.ru_stime) - (self0.ru_utime + self0.ru_stime), 1
        ),
        "children_cpu_s": round(
            (kids1.ru_utime + kids1.ru_stime) - (kids0.ru_utime + kids0.ru_stime), 1
        ),
        "tick_ms_p50": round(q[49], 3),
        "tick_ms_p99": round(q[98], 3),
        "ticks": len(ticks),
        "journal": journal.read_bytes(),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--pairs", type=int, default=2)
    ap.add_argument("--max-sim-s", type=float, default=30.0)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--goal", type=float, default=5)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="kbs-bench-record-") as d:
        tmp = Path(d)
        rows = []
        for k in range(args.pairs):
            for record in (False, True):
                rows.append(one(tmp, f"{k}-{int(record)}", record, args))
        journals = {r.pop("journal") for r in rows}
        for r in rows:
            print(json.dumps(r))
        print(json.dumps({"journals_identical": len(journals) == 1}))


if __name__ == "__main__":
    main()
