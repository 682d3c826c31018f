"""Reasoner outage mid-pour (issue 19, O4): kill -9 the reasoner, count what pours in 5 s.

A realtime ``kbs up`` run (the launcher's code, in this interpreter's environment: run it with
another checkout's Python to measure that checkout). Once ``--kill-at`` particles are in the
destination, the reasoner process gets SIGKILL; the sim's ground-truth measures are read at the
kill and ``--window`` seconds of sim time later (a loaded machine's sim runs slower than the
wall clock); the run is then interrupted. Prints one JSON line:

    .venv/bin/python scripts/outage.py --seed 4 --goal 40 --kill-at 5
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time

import zenoh

from kbs.launcher import Launcher, RunConfig
from protocol import State, keys, try_decode
from protocol.session import open_session, payload_bytes


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="pour")
    ap.add_argument("--seed", type=int, default=4)
    ap.add_argument("--goal", type=float, default=40)
    ap.add_argument("--kill-at", type=float, default=5, help="particles in the destination")
    ap.add_argument("--window", type=float, default=5.0, help="sim seconds measured after")
    ap.add_argument("--max-wall-s", type=float, default=300)
    args = ap.parse_args(argv)

    cfg = RunConfig(
        task=args.task,
        goal=args.goal,
        seed=args.seed,
        lockstep=False,
        max_sim_s=180,
        max_wall_s=args.max_wall_s,
    )
    launcher = Launcher(cfg, on_event=lambda e: None)
    runner = threading.Thread(target=launcher.run, daemon=True)
    runner.start()
    if not launcher.ready.wait(180):
        print(json.dumps({"error": "services did not come up"}))
        launcher.interrupt()
        return 2
    latest: dict[str, object] = {}
    with open_session(connect=[launcher.endpoint]) as s:
        sub = s.declare_subscriber(keys.state(cfg.robot), zenoh.handlers.RingChannel(1))
        deadline = time.monotonic() + args.max_wall_s
        killed_at = None
        before = after = None
        while time.monotonic() < deadline and runner.is_alive():
            sample = sub.handler.recv()
            st = try_decode(payload_bytes(sample), State)
            if not isinstance(st, State):
                continue
            latest = {"t": st.t, **st.measures}
            if killed_at is None and st.measures.get("in_destination", 0) >= args.kill_at:
                launcher.procs["reasoner"].send_signal(signal.SIGKILL)
                killed_at, before = time.monotonic(), dict(latest)
            if killed_at is not None and st.t - before["t"] >= args.window:
                after = dict(latest, wall_s=round(time.monotonic() - killed_at, 2))
                break
        sub.undeclare()
    launcher.interrupt()
    runner.join(60)
    if before is None or after is None:
        print(json.dumps({"error": "the run ended before the outage was measured", **latest}))
        return 1
    out = {
        "seed": args.seed,
        "goal": args.goal,
        "window_s": args.window,
        "at_kill": {k: before.get(k) for k in ("t", "in_destination", "spilled", "in_source")},
        "after": {
            k: after.get(k) for k in ("t", "wall_s", "in_destination", "spilled", "in_source")
        },
        "poured_during": after["in_destination"] - before["in_destination"],
        "spilled_during": after["spilled"] - before["spilled"],
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
