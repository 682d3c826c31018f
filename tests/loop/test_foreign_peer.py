"""A foreign peer on the bus of a whole `kbs up pour` run (issue 19, O1 and O2).

While the three real services pour (lockstep), a foreign session publishes a msgpack-valid
``State`` with one joint name and a large seq, and ``Facts`` with seq 1000001 (the reasoner
answers them). Before, the first ended the run (IndexError, then a false new sim run) and the
second froze the controller (every real decision dropped as older). The run must succeed.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from kbs.launcher import Launcher, RunConfig
from kbs.outcome import summarize
from protocol import Facts, State, keys
from protocol.session import open_session


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_a_pour_succeeds_with_a_foreign_state_and_forged_facts_on_the_bus() -> None:
    cfg = RunConfig(task="pour", goal=5, seed=3, max_sim_s=150, max_wall_s=500)
    launcher = Launcher(cfg)
    result: list = []
    runner = threading.Thread(target=lambda: result.append(launcher.run()), daemon=True)
    runner.start()
    assert launcher.ready.wait(180), "the three services did not come up"
    # t small: the launcher's follower takes any state's t as the run's sim time (a t of 999
    # ends the run on its sim-time budget; the launcher's to check, not the controller's)
    bad = State(
        robot="pr2", seq=1_000_000, t=0.5, joint_names=["base_x"], q=np.zeros(1), qd=np.zeros(1)
    )
    forged = Facts(robot="pr2", seq=1_000_001, t=0.0, theory="pour", facts={})
    with open_session(connect=[launcher.endpoint]) as s:
        time.sleep(2.0)
        for _ in range(5):
            s.put(keys.state(cfg.robot), bad.encode())
            s.put(keys.facts(cfg.robot), forged.encode())
            time.sleep(1.0)
    runner.join(560)
    assert result, "the run did not end"
    res = result[0]
    rec = summarize("pour", 5, res)
    assert res.ended == "done", res.message
    assert rec["poured"] >= 5 and rec["leaked"] == 0
    assert all(d.get("facts_seq", 0) != 1_000_001 for d in res.decisions)
