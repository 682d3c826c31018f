"""The pouring theories closed around a toy kinematic world: do they finish the task?

The situation tests check single snapshots. This checks the dynamics the snapshots cannot: fed
back through a world, does a theory get from the start pose to the goal and then stop (no
deadlock, no endless oscillation, no early stop)? The world is deliberately crude and is NOT the
MuJoCo simulation: a lip offset moved by the translation primitives, a tilt angle moved by the
tilting primitives at the paper's gains, an outflow that starts past an onset angle (later as the
cup empties) and grows with the angle, particles that fall for a few cycles and land in the bowl
or beside it. Facts are computed as SEMINT computes them: the same thresholds, and only the
families the task config (controller/configs/<task>.toml) computes always for that theory or the
theory queried last cycle, so the FWDMOD chain (Q_movesUpIn -> Q_almostGoalReached) is exercised.
"""

from __future__ import annotations

import functools
import math
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import pytest

import reasoner

HERE = Path(__file__).resolve().parents[2] / "theories"  # the theory files
DT = 0.1  # s per reasoning cycle (10 Hz)
ALPHA, BETA, GAMMA = 0.02, 0.03, 1.0  # eq. (1) gains, paper 6.1
TOTAL = 140  # particles in the cup (paper 6.2)
FALL_CYCLES = 3  # cycles a particle is in the air


@functools.cache
def _always(task: str, theory: str) -> frozenset[str]:
    from controller.config import load_task

    return frozenset(load_task(task).always_for(theory))


def computed_predicates(task: str, theory: str, queried: set[str]) -> set[str]:
    """What SEMINT sends this cycle (controller/semint/interpreter.py): the predicates the task
    config computes always for this theory, plus those queried last cycle that it knows."""
    from controller.semint.families import PREDICATES

    return set(_always(task, theory) | (queried & PREDICATES))


@dataclass
class ToyPour:
    """Cup and bowl reduced to the numbers the facts are made of."""

    goal: int
    off: list[float]  # destination centre minus pouring lip, (x forward, y left), m
    clearance: float  # cup bottom above the bowl rim, m
    tilt: float = 0.0  # deg
    in_src: int = TOTAL
    in_dest: int = 0
    spilled: int = 0
    carry: float = 0.0  # fractional outflow carried between cycles
    air: deque = field(default_factory=deque)  # (cycles left, count, lands in bowl)
    outflow_hist: list[int] = field(default_factory=list)
    prev_in_dest: int = 0
    prev_spilled: int = 0
    gain: float = 0.4  # particles per cycle per degree past the onset angle
    fall: int = FALL_CYCLES  # cycles a particle is in the air
    src: str = "cup"
    total: int = TOTAL
    held_back: int = 0  # particles that never leave (stuck behind the draining ball)

    def __post_init__(self) -> None:
        self.in_src = self.total

    @property
    def in_flight(self) -> int:
        return sum(n for _, n, _ in self.air)

    def over_bowl(self) -> bool:
        return math.hypot(*self.off) < 0.03

    def facts(self, run: set[str]) -> list[str]:
        """This cycle's literals, as SEMINT would send them: only the predicates in ``run``."""

        def lit(name: str, args: str, holds: bool) -> str | None:
            if name not in run:
                return None
            return f"{name}({args})" if holds else f"-{name}({args})"

        src = self.src
        out = [
            f"Container({src})",
            "Container(bowl)",
            "Thing(particles)",
            f"contains({src},particles)",
            f"SourceRole({src})",
            "DestinationRole(bowl)",
        ]
        dist = math.hypot(*self.off)
        out.append(lit("near", f"{src},bowl", dist <= 0.30))
        out.append(lit("hasOpeningWithin", f"{src},bowl", self.over_bowl()))
        dx, dy = self.off
        for name, holds in (
            ("inFrontOf", dx > 0.005),
            ("behind", dx < -0.005),
            ("leftOf", dy > 0.005),
            ("rightOf", dy < -0.005),
        ):
            if holds and name in run:  # directions are never sent negated
                out.append(f"{name}(bowl,{src})")
        out.append(lit("above", f"{src},bowl", self.clearance > 0.0))
        out.append(lit("farAbove", f"{src},bowl", self.clearance > 0.10))
        out.append(lit("isTilted", src, self.tilt >= 45.0))
        out.append(lit("upright", src, self.tilt <= 10.0))
        outflow = self.outflow_hist[-1] if self.outflow_hist else 0
        pouring = outflow > 0 and self.tilt > 10.0
        out.append(lit("poursTo", f"{src},bowl", pouring))
        rate = sum(self.outflow_hist[-3:]) / 3 if self.outflow_hist else 0.0
        if pouring and rate < 10 and "slowFlowFrom" in run:
            out.append(f"slowFlowFrom({src},bowl)")
        if pouring and rate > 10 and "fastFlowFrom" in run:
            out.append(f"fastFlowFrom({src},bowl)")
        new_spill = self.spilled - self.prev_spilled
        out.append(lit("isSpilling", "particles", new_spill > 0.2 * self.total))
        out.append(lit("goalReached", "bowl", self.in_dest >= self.goal))
        out.append(lit("almostGoalReached", "bowl", self.in_dest >= 0.8 * self.goal))
        out.append(lit("movesUpIn", "particles,bowl", self.in_dest > self.prev_in_dest))
        projected = self.in_dest + self.in_flight
        remaining = self.goal - projected
        out.append(lit("inFlight", "particles", self.in_flight > 0))
        out.append(lit("projectedGoalReached", "bowl", remaining <= 0))
        out.append(lit("nearGoal", "bowl", 0 < remaining <= max(3, 0.1 * self.goal)))
        return [f for f in out if f is not None]

    def onset(self) -> float:
        """Tilt (deg) at which particles start to leave: later as the source empties."""
        return 50.0 + 70.0 * (1.0 - self.in_src / self.total)

    def step(self, primitives: set[str]) -> None:
        """Advance one reasoning cycle under the active primitives (eq. 1, summed)."""
        on = {p.split("(", 1)[0] for p in primitives}
        vx = ALPHA * (("moveForward" in on) - ("moveBack" in on))
        vy = ALPHA * (("moveLeft" in on) - ("moveRight" in on))
        if "moveTowards" in on:
            d = math.hypot(*self.off) or 1.0
            vx += ALPHA * self.off[0] / d
            vy += ALPHA * self.off[1] / d
        self.off = [self.off[0] - vx * DT, self.off[1] - vy * DT]
        self.clearance += ALPHA * DT * (("moveUp" in on) - ("moveDown" in on))
        w = BETA * ("increaseTilting" in on) - GAMMA * ("decreaseTilting" in on)
        self.tilt = min(171.0, max(0.0, self.tilt + math.degrees(w * DT)))
        self.prev_in_dest, self.prev_spilled = self.in_dest, self.spilled
        # landing
        still: deque = deque()
        for left, n, into_bowl in self.air:
            if left <= 1:
                if into_bowl:
                    self.in_dest += n
                else:
                    self.spilled += n
            else:
                still.append((left - 1, n, into_bowl))
        self.air = still
        # outflow: onset later as the cup empties, rate grows with the angle past it
        self.carry += max(0.0, self.gain * (self.tilt - self.onset()))
        out = min(self.in_src - self.held_back, int(self.carry))
        self.carry -= out
        self.in_src -= out
        if out:
            self.air.append((self.fall, out, self.over_bowl()))
        self.outflow_hist.append(out)


@dataclass
class ToyDrain(ToyPour):
    """The pot of paper 6.3: a corner to turn to the bowl and a few particles that stay behind
    the ball, so a goal of 100 cannot be reached. The ball's roll to the rim is not modelled (the
    situation tests cover those rules): here it always stays clear of it."""

    src: str = "pot"
    total: int = 100
    held_back: int = 4
    corner_deg: float = 20.0  # angle from the pouring corner's direction to the bowl

    def facts(self, run: set[str]) -> list[str]:
        out = super().facts(run)
        out += ["hasEdges(pot)", "RetainedSubstanceRole(ball)"]
        if "aligned" in run:
            out.append(("" if abs(self.corner_deg) <= 3.0 else "-") + "aligned(corner,bowl)")
        if "closeToOpening" in run:
            out.append("-closeToOpening(ball,pot)")
        if "fewLeft" in run:
            out.append(("" if self.in_src < 6 else "-") + "fewLeft(pot)")
        return out

    def step(self, primitives: set[str]) -> None:
        if any(p.startswith("rotateTowards(") for p in primitives):
            turn = math.degrees(BETA * DT)
            self.corner_deg = math.copysign(max(0.0, abs(self.corner_deg) - turn), self.corner_deg)
        super().step(primitives)


def run_episode(
    theory_file: str,
    goal: int,
    off: tuple[float, float],
    clearance: float,
    gain: float = 0.4,
    fall: int = FALL_CYCLES,
    world_type: type = ToyPour,
):
    """Reason and step until 10 consecutive empty decisions (the authors' stop) or a budget."""
    theory = reasoner.load_theory([str(HERE / theory_file)])
    world = world_type(goal=goal, off=list(off), clearance=clearance, gain=gain, fall=fall)
    task = "drain" if world_type is ToyDrain else "pour"
    queried: set[str] = set()
    empty = 0
    for cycle in range(6000):
        run = computed_predicates(task, Path(theory_file).stem, queried)
        result = theory.reason(world.facts(run))
        queried = {q.split("(", 1)[0] for q in result.query}
        prims = set(result.perform)
        empty = 0 if prims else empty + 1
        if empty > 10 and world.in_flight == 0:
            return world, cycle
        world.step(prims)
    return world, None


STARTS = [((0.55, 0.35), -0.04), ((-0.3, -0.6), 0.02), ((0.7, -0.1), 0.15)]
#: (gain, fall): a gentle flow, and a bulky one whose particles stay longer in the air.
WORLDS = [(0.4, 3), (3.0, 8)]


#: every start in the gentle world, one in the bulky one
EPISODES = [(start, WORLDS[0]) for start in STARTS] + [(STARTS[1], WORLDS[1])]


@pytest.mark.parametrize(
    ("start", "world"), EPISODES, ids=["below-rim", "behind-right", "far-above", "bulky"]
)
@pytest.mark.parametrize("theory_file", ["pour.dfl", "pour_precise.dfl"])
@pytest.mark.parametrize("goal", [10, 40, 100])
def test_theory_finishes_the_pour(theory_file, goal, start, world):
    """From 50-100 cm away: reach the bowl, pour at least the goal, end upright and still."""
    w, cycles = run_episode(theory_file, goal, *start, *world)
    assert cycles is not None, f"never stopped: {w}"
    assert w.in_dest >= goal, f"stopped short: {w.in_dest} of {goal}"
    assert w.tilt <= 10.0, f"ended tilted at {w.tilt:.1f} deg"
    assert w.spilled == 0
    assert w.in_src > 0  # it stopped pouring: it did not just empty the cup


def test_precise_theory_overshoots_less():
    """With a bulky flow, counting the particles in flight removes the overshoot."""
    for goal in (10, 40, 100):
        faithful, _ = run_episode("pour.dfl", goal, *STARTS[0], 6.0, 10)
        precise, _ = run_episode("pour_precise.dfl", goal, *STARTS[0], 6.0, 10)
        over_f, over_p = faithful.in_dest - goal, precise.in_dest - goal
        assert 0 <= over_p <= 1 and over_p < over_f, (goal, over_f, over_p)


@pytest.mark.parametrize("theory_file", ["drain.dfl", "drain_precise.dfl"])
@pytest.mark.parametrize("goal", [10, 40, 70, 100])
def test_drain_finishes_and_turns_the_corner(theory_file, goal):
    """Draining ends at the goal, or for 100 by the few-left rule; the corner faces the bowl."""
    w, cycles = run_episode(theory_file, goal, *STARTS[1], 3.0, 5, ToyDrain)
    assert cycles is not None, f"never stopped: {w}"
    assert w.tilt <= 10.0
    # rotateTowards acts only while tilted: a short pour ends before the turn does
    assert abs(w.corner_deg) <= (3.0 if goal >= 40 else 19.0)
    if goal < 100:
        assert w.in_dest >= goal
    else:  # 4 particles stay behind the ball: the paper's run that needed the fewLeft rule
        assert w.in_src < 6 and w.in_dest < goal


def test_pouring_theory_alone_never_ends_a_full_drain():
    """Without drain.dfl's few-left rule a full drain never stops (the paper stopped it by hand)."""
    _, cycles = run_episode("pour.dfl", 100, *STARTS[1], 3.0, 5, ToyDrain)
    assert cycles is None
