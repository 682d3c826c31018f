"""The realtime sim's command watchdog (issue 19, O3): with no fresh command for its timeout the
robot is brought to rest, the sim says so in its status and its log, and the next command moves
the robot again. A real `kbs sim --realtime` over a real Zenoh session on a free loopback port.
"""

from __future__ import annotations

import queue
import statistics
import time

import numpy as np
import pytest

from protocol import SimStatus, decode, keys

#: Joint speed under which the robot counts as at rest (rad/s or m/s).
REST = 1e-6
#: The watchdog's timeout in the realtime test (s): above the default 0.1 so that a loaded
#: machine's late commands (the test's own loop, 2 cores shared) do not trip it while commanding.
TIMEOUT = 0.25


def _moving_until_rest(sim, statuses, qd) -> float:
    """Command ``qd`` for 0.4 s, stop commanding; wall seconds from the last command to rest."""
    t_end = time.monotonic() + 0.4
    while time.monotonic() < t_end:
        st = sim.next_state()
        sim.command(st, qd)
        last_command = time.monotonic()
    assert np.max(np.abs(sim.next_state().qd)) > 0.05, "the commanded robot moves"
    while True:
        st = sim.next_state(timeout=5.0)
        if np.max(np.abs(st.qd)) < REST:
            stopped = time.monotonic() - last_command
            break
        assert time.monotonic() - last_command < 5.0, "the robot kept moving without commands"
    status = statuses.get(timeout=5.0)
    assert status.watchdog and f"no command for {TIMEOUT:.2f} s" in status.reason, status
    q_rest = st.q.copy()
    for _ in range(5):  # and it stays at rest
        st = sim.next_state()
        np.testing.assert_array_equal(st.q, q_rest)
    return stopped


def test_realtime_sim_brings_the_robot_to_rest_without_commands_and_resumes(start_sim) -> None:
    sim = start_sim(
        ["--scene", "pour", "--robot", "pr2", "--realtime", "--command-timeout", str(TIMEOUT)]
    )
    statuses: queue.Queue[SimStatus] = queue.Queue()
    sub = sim.session.declare_subscriber(
        keys.sim_status("pr2"), lambda s: statuses.put(decode(s.payload.to_bytes(), SimStatus))
    )
    try:
        st = sim.next_state()
        while not statuses.empty():  # the status at start: not engaged
            assert not statuses.get().watchdog
        qd = np.zeros(len(st.joint_names))
        qd[1] = 0.1  # base_y at 10 cm/s
        stops = []
        for _ in range(5):
            stops.append(_moving_until_rest(sim, statuses, qd))
            # the next command moves the robot again and clears the watchdog
            st = sim.next_state()
            sim.command(st, qd)
            released = statuses.get(timeout=5.0)
            assert not released.watchdog, released
        print(
            f"\nwatchdog stop time (last command -> joint speeds < {REST:g}), timeout {TIMEOUT} s: "
            f"median {statistics.median(stops) * 1000:.0f} ms, max {max(stops) * 1000:.0f} ms "
            f"over {len(stops)} stops"
        )
        # never before the timeout; the upper bound is the wall clock's under load, not the sim's
        assert all(TIMEOUT - 0.01 < s < 5.0 for s in stops), stops
    finally:
        sub.undeclare()
    code, err = sim.terminate()
    assert code == 0, err
    assert err.count("command watchdog at t=") == 5, err
    assert "robot released" in err


def test_lockstep_sim_has_no_watchdog(start_sim) -> None:
    """Lockstep waits for each command: a slow controller is no reason to stop the robot."""
    sim = start_sim(["--scene", "pour", "--robot", "pr2", "--command-timeout", "0.05"])
    st = sim.next_state()
    qd = np.zeros(len(st.joint_names))
    qd[1] = 0.1
    sim.command(st, qd)
    st = sim.next_state()
    time.sleep(0.3)  # far above the timeout
    sim.command(st, qd)
    st = sim.next_state()
    assert abs(st.qd[1] - 0.1) < 1e-9
    code, err = sim.terminate()
    assert code == 0 and "watchdog at" not in err, err


class _World:
    time = 1.0

    def __init__(self) -> None:
        self.held = 0

    def hold(self) -> None:
        self.held += 1


class _Pub:
    def __init__(self) -> None:
        self.sent: list[SimStatus] = []

    def put(self, payload: bytes) -> None:
        self.sent.append(decode(payload, SimStatus))


def _service(timeout: float = 0.1):
    """A SimService's watchdog alone, on a fake world and publisher (no bus, no MuJoCo)."""
    from sim.service import ServiceOptions, SimService

    svc = object.__new__(SimService)
    svc.world, svc.opts = _World(), ServiceOptions(robot="pr2", lockstep=False)
    svc.opts.command_timeout = timeout
    svc.seq, svc.done, svc.watchdog = 10, False, False
    svc._last_command, svc._seq_at_command = time.monotonic(), 10
    svc._status_pub = _Pub()
    return svc


def test_a_sim_slower_than_the_timeout_is_no_reason_to_hold_the_robot() -> None:
    """Under load one period can take more wall time than the timeout; a controller that
    answers every state must not be held: the watchdog also needs 2 unanswered states."""
    svc = _service()
    svc._last_command -= 0.3  # the last command is 0.3 s old, but came for the state now
    svc._watch_commands()
    svc.seq += 1  # one state published since: its command may still be on its way
    svc._watch_commands()
    assert not svc.watchdog and svc.world.held == 0
    svc.seq += 1  # two states and no command
    svc._watch_commands()
    assert svc.watchdog and svc.world.held == 1
    assert svc._status_pub.sent[-1].watchdog
    svc._last_command, svc._seq_at_command = time.monotonic(), svc.seq  # a command came
    svc._watch_commands()
    assert not svc.watchdog and not svc._status_pub.sent[-1].watchdog


def test_a_command_of_another_epoch_moves_nothing_and_answers_no_state(start_sim) -> None:
    """A command whose epoch is not the sim's (a foreign controller's, a replay) is ignored: in
    lockstep it does not answer the state (the sim waits for its own controller); before, any
    msgpack-valid command for the state's seq moved the robot."""
    sim = start_sim(["--scene", "pour", "--robot", "pr2"])
    st = sim.next_state()
    qd = np.zeros(len(st.joint_names))
    qd[1] = 0.1
    sim.command(st, qd, epoch="f" * 16)  # not this sim's
    with pytest.raises(AssertionError, match="no state from the sim"):
        sim.next_state(timeout=1.5)  # the sim still waits: the foreign command answered nothing
    sim.command(st, np.zeros_like(qd), epoch=st.epoch)  # its own controller's answer
    nxt = sim.next_state()
    assert nxt.seq == st.seq + 1 and abs(nxt.qd[1]) < 1e-6  # the foreign speed never applied
    code, err = sim.terminate()
    assert code == 0 and "ignored a command of epoch 'ffffffffffffffff'" in err, err
