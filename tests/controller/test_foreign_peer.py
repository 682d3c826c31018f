"""A foreign peer on the bus during a real controller's run (issue 19, O1 and O2).

Real processes on loopback, as in ``test_safe_stop.py``: ``kbs controller`` (lockstep), the
doubles' kinematic sim and fixed reasoner (which echoes each facts' epoch, as the real one
does). A foreign session then publishes what broke runs before: a msgpack-valid ``State`` with
one joint name and a large seq (the controller raised IndexError, then took the next real state
for a new sim run), and ``Facts`` with seq 1000001 (their answer froze the controller: it
dropped every later real decision as older). The run must go on as if nothing came.
"""

from __future__ import annotations

import time

import numpy as np
from test_safe_stop import HERE, PY, Lines, moving, spawn, spawn_controller_and_sim, stop_all

from protocol import Facts, State, decode, keys
from protocol.session import free_port, loopback, open_session, payload_bytes


def forged_state() -> State:
    return State(
        robot="pr2",
        seq=1_000_000,
        t=999.0,
        joint_names=["base_x"],
        q=np.zeros(1),
        qd=np.zeros(1),
        scene={"roles": {"source": "cup", "destination": "bowl"}},
    )


def forged_facts() -> Facts:
    return Facts(robot="pr2", seq=1_000_001, t=0.0, theory="pour", facts={"SourceRole(cup)": None})


def test_a_foreign_state_and_forged_facts_change_nothing_in_a_run():
    p_reasoner, p_controller = free_port(), free_port()
    reasoner = controller = sim = None
    try:
        reasoner = spawn(
            [
                PY,
                str(HERE / "doubles" / "fake_reasoner.py"),
                "pr2",
                loopback(p_reasoner),
                "moveLeft(cup)",
            ]
        )
        assert reasoner.stdout.readline().strip() == "ready"
        controller, sim = spawn_controller_and_sim(p_reasoner, p_controller)
        out = Lines(sim)
        i = out.wait_for(moving, timeout=60)
        with open_session(connect=[loopback(p_reasoner)]) as s:
            seen: list[Facts] = []
            sub = s.declare_subscriber(
                keys.facts("pr2"), lambda m: seen.append(decode(payload_bytes(m), Facts))
            )
            time.sleep(1.0)  # linked to every peer (gossip)
            for _ in range(3):
                s.put(keys.state("pr2"), forged_state().encode())
                forged = forged_facts()
                s.put(keys.facts("pr2"), forged.encode())  # no epoch (an old or foreign peer)
                forged.epoch = next(f.epoch for f in seen if f.seq < 1000)  # sniffed: ours
                s.put(keys.facts("pr2"), forged.encode())
                time.sleep(0.3)
            sub.undeclare()
            at = len(out.lines)
            j = out.wait_for(moving, start=at + 20)  # still moving, 20 states on
        seqs = [int(line.split()[0]) for line in out.lines[i : j + 1]]
        assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))  # one command per state, in order
        assert all(moving(line) for line in out.lines[at : j + 1])  # never stopped meanwhile
        stop_all(sim)
        controller.terminate()
        assert controller.wait(timeout=10) == 0
        log = controller.stderr.read()
        assert "refused on kbs/pr2/sim/state" in log and "not this robot's controlled joints" in log
        assert "refused on kbs/pr2/decision" in log and "epoch '' is not this run's" in log
        assert "facts 1000001 were not sent in this epoch" in log
        assert "IndexError" not in log and "starting over" not in log and "failed" not in log
        assert "decision 1000001" not in log  # never taken
    finally:
        stop_all(sim, controller, reasoner)
