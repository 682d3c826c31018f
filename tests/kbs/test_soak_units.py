"""`kbs soak`'s pure parts (issue 19, part 7): the fault schedule from the seed, the bad payloads
of a burst, the memory-growth rule and the report's aggregation. No process, no bus."""

from __future__ import annotations

import random

import protocol as p
from kbs.soak import (
    CRASH_AFTER_S,
    CRASH_FAULTS,
    FAULT_KINDS,
    FAULT_WINDOW_S,
    bad_payloads,
    build_report,
    memory_growth,
    schedule,
)


def test_the_schedule_is_a_pure_function_of_the_seed_and_the_episode() -> None:
    a = [schedule(7, i) for i in range(20)]
    assert a == [schedule(7, i) for i in range(20)]
    assert [schedule(7, 5)] == [a[5]]  # an episode's faults do not depend on having run others
    assert a != [schedule(8, i) for i in range(20)]


def test_each_episode_has_one_to_three_faults_in_time_order_and_at_most_one_crash_last() -> None:
    for seed in range(30):
        for i in range(10):
            faults = schedule(seed, i)
            assert 1 <= len(faults) <= 3
            assert all(f.kind in FAULT_KINDS for f in faults)
            times = [f.at_s for f in faults]
            assert times == sorted(times)
            crash = [f for f in faults if f.kind in CRASH_FAULTS]
            assert len(crash) <= 1
            if crash:
                assert faults[-1] is crash[0]
                others = [f.at_s for f in faults[:-1]]
                assert all(crash[0].at_s >= t + CRASH_AFTER_S - 1e-9 for t in others)
            for f in faults:
                assert FAULT_WINDOW_S[0] <= f.at_s
                assert (f.down_s > 0) == (f.kind == "reasoner_kill")


def test_the_first_episodes_of_a_seed_meet_every_kind_of_fault() -> None:
    for seed in range(10):
        kinds = {f.kind for i in range(5) for f in schedule(seed, i)}
        assert kinds == set(FAULT_KINDS), (seed, kinds)


def test_every_bad_payload_of_a_burst_is_refused_by_its_decoder() -> None:
    classes = {
        "facts": p.Facts,
        "decision": p.Decision,
        "command": p.Command,
        "state": p.State,
        "status": p.Status,
    }
    got = bad_payloads(random.Random(3), 300)
    assert len(got) == 300
    assert {k for k, _ in got} == set(classes)
    for kind, payload in got:
        assert isinstance(p.try_decode(payload, classes[kind]), p.ProtocolError)
    assert got == bad_payloads(random.Random(3), 300)


def _s(role: str, pid: int, episode: int, kb: int) -> dict:
    return {"t": 0.0, "role": role, "pid": pid, "episode": episode, "rss_kb": kb}


def test_memory_growth_of_the_reasoner_is_against_its_first_normal_episode_per_process() -> None:
    samples = [
        _s("reasoner", 1, 0, 1000),  # episode 0 crashed: not the baseline
        _s("reasoner", 1, 1, 100),
        _s("reasoner", 1, 1, 110),
        _s("reasoner", 1, 2, 120),  # +9.1 % over 110
        _s("reasoner", 2, 3, 300),  # restarted: its own baseline
        _s("reasoner", 2, 4, 320),
    ]
    m = memory_growth(samples, normal={1, 2, 3, 4})
    assert m["reasoner"]["baseline_kb"] == 110
    assert abs(m["reasoner"]["growth"] - (120 / 110 - 1)) < 1e-3
    assert m["reasoner"]["ok"]
    samples.append(_s("reasoner", 2, 4, 340))  # 340 / 300: +13 %
    m = memory_growth(samples, normal={1, 2, 3, 4})
    assert not m["reasoner"]["ok"]
    assert abs(m["reasoner"]["growth"] - (340 / 300 - 1)) < 1e-3


def test_memory_growth_of_sim_and_controller_compares_episode_peaks_of_normal_episodes() -> None:
    samples = [
        _s("sim", 10, 0, 500),
        _s("sim", 10, 0, 600),
        _s("sim", 11, 1, 50),  # killed early: not compared
        _s("sim", 12, 2, 650),  # +8.3 %
        _s("controller", 20, 0, 200),
        _s("controller", 22, 2, 230),  # +15 %
    ]
    m = memory_growth(samples, normal={0, 2})
    assert m["sim"]["baseline_kb"] == 600 and m["sim"]["ok"]
    assert abs(m["sim"]["growth"] - (650 / 600 - 1)) < 1e-3
    assert not m["controller"]["ok"]
    assert memory_growth([], normal=set())["sim"] == {
        "baseline_kb": None,
        "max_kb": None,
        "growth": None,
        "ok": True,
    }


def _ep(i: int, ended: str, faults: list[dict], crashed: str = "", right: bool = True) -> dict:
    return {
        "episode": i,
        "ended": ended,
        "crashed": crashed,
        "success": ended == "done",
        "faults": faults,
        "decisions_lost": 2 if faults else 0,
        "facts": 100,
        "counted_right": right,
    }


def test_the_report_aggregates_ends_faults_reactions_and_targets() -> None:
    kill = {"kind": "reasoner_kill", "verdict": "survived", "stop_s": 0.01, "resume_s": 3.0}
    kill2 = {"kind": "reasoner_kill", "verdict": "survived", "stop_s": 0.03, "resume_s": 5.0}
    eps = [
        _ep(0, "done", [kill]),
        _ep(1, "crashed", [{"kind": "sim_kill", "verdict": "reported"}], crashed="sim"),
        _ep(2, "done", [kill2, {"kind": "burst", "verdict": "not injected"}]),
        _ep(3, "done", []),
    ]
    rep = build_report(eps, [], minutes=2, seed=1)
    assert rep["episodes"] == 4 and rep["successes"] == 3
    assert rep["ended"] == {"done": 3, "crashed (sim)": 1}
    assert rep["faults"]["reasoner_kill"] == {"survived": 2}
    assert rep["faults_injected"] == 3
    assert rep["decisions_lost"] == 6 and rep["decisions_lost_clean_episodes"] == 0
    assert rep["safe_stops"]["stop_s"] == {"n": 2, "min": 0.01, "median": 0.02, "max": 0.03}
    assert rep["safe_stops"]["resume_s"]["median"] == 4.0
    assert rep["ok"]
    eps.append(_ep(4, "timeout", [{"kind": "burst", "verdict": "missed"}], right=False))
    rep = build_report(eps, [], minutes=2, seed=1)
    assert not rep["ok"]
    assert not rep["targets"]["every_fault_survived_or_reported"]
    assert rep["counted_wrongly"] == [4]


def test_a_launcher_given_a_reasoner_endpoint_starts_only_the_sim_and_the_controller(
    monkeypatch, tmp_path
) -> None:
    import kbs.launcher as launcher

    started: list[list[str]] = []

    class FakePopen:
        def __init__(self, cmd: list[str], **_kw: object) -> None:
            started.append(cmd)

    monkeypatch.setattr(launcher.subprocess, "Popen", FakePopen)
    ep = "tcp/127.0.0.1:1"
    own = launcher.Launcher(launcher.RunConfig(log_dir=tmp_path))
    own._start(ep)
    assert set(own.procs) == {"reasoner", "sim", "controller"}
    started.clear()
    theirs = launcher.Launcher(launcher.RunConfig(log_dir=tmp_path, reasoner_endpoint=ep))
    theirs._start(ep)
    assert set(theirs.procs) == {"sim", "controller"}
    assert all(cmd[cmd.index("--connect") + 1] == ep for cmd in started)


def test_a_survivable_fault_in_an_episode_the_soak_cut_short_is_judged_by_the_loop() -> None:
    from kbs.launcher import RunResult
    from kbs.soak import RAN_ON_STATUSES, _judge_fault

    class Swapped:
        kind, name, version, diagnostics = "swapped", "pour", "v2", []

    fault = {"kind": "good_swap", "at_s": 8.0, "injected": True, "wall": 100.0,
             "reply": {"ok": True, "version": "v2", "diagnostics": []}}  # fmt: skip
    events = [(101.0, Swapped())]
    cut = RunResult("interrupted", {}, {}, 80.0, 200.0, [], [])
    running = [(100.0 + 0.1 * k, "running", "") for k in range(RAN_ON_STATUSES)]
    assert _judge_fault(fault, cut, running, events)["verdict"] == "survived"
    # stopped safely at the end, or too few cycles after it: not shown to have run on
    stopped = running + [(102.0, "safe_stop", "no decision")]
    assert _judge_fault(fault, cut, stopped, events)["verdict"] == "missed"
    assert _judge_fault(fault, cut, running[:3], events)["verdict"] == "missed"
    # the statuses before the fault do not count
    before = [(w - 50.0, ph, why) for w, ph, why in running]
    assert _judge_fault(fault, cut, before, events)["verdict"] == "missed"
    # a timeout is no excuse either
    late = RunResult("timeout", {}, {}, 80.0, 200.0, [], [])
    assert _judge_fault(fault, late, running, events)["verdict"] == "missed"
