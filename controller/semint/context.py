"""Everything a fact family may read in one reasoning cycle, and the memory kept between cycles."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from controller.semint.config import SemintConfig
from controller.semint.counts import Counts, count
from controller.semint.scene import Scene


@dataclass
class Memory:
    """What SEMINT remembers across cycles: past counts (flow, spilling) and cube distances."""

    counts: deque[Counts] = field(default_factory=lambda: deque(maxlen=32))
    outflow: deque[int] = field(default_factory=lambda: deque(maxlen=32))
    cube_distance: float | None = None
    #: Where each free gripper was first seen, along the board (m), for ``extended``.
    gripper_start: dict[str, float] = field(default_factory=dict)
    #: Last cycle's substance points in the source's own frame, for the particles leaving it.
    source_local: np.ndarray | None = None
    #: Last cycle's distance of the retained ball to the pouring corner (m), and whether it was
    #: approaching then (the hysteresis of ``approachesOpening``).
    ball_distance: float | None = None
    ball_time: float | None = None
    ball_approaching: bool = False
    #: Whether closeToOpening held last cycle (its hysteresis, measured from the rim).
    ball_close: bool = False
    #: Whether atRimLevel held last cycle (its hysteresis).
    ball_at_rim: bool = False
    #: Last cycle's depth of the ball below the opening's plane (m): whether it still sinks.
    ball_depth: float | None = None
    #: Whether ballLeads held last cycle (held until upright).
    ball_leads: bool = False


@dataclass
class Context:
    """One cycle: the scene, the thresholds, the memory of earlier cycles, lazy measurements."""

    scene: Scene
    config: SemintConfig
    memory: Memory

    _counts: Counts | None = field(default=None, init=False, repr=False)
    _outflow: int | None = field(default=None, init=False, repr=False)
    #: Per-cycle memo of derived geometry shared by several families (pouring point, tilt).
    cache: dict[str, object] = field(default_factory=dict, init=False, repr=False)

    @property
    def counts(self) -> Counts:
        """This cycle's substance counts (computed once, on first use)."""
        if self._counts is None:
            self._counts = count(self.scene, self.inside_source)
        return self._counts

    @property
    def previous(self) -> Counts | None:
        """The counts of the previous cycle, if any."""
        return self.memory.counts[-1] if self.memory.counts else None

    @property
    def src(self) -> str:
        return self.scene.source.name

    @property
    def dest(self) -> str:
        return self.scene.destination.name

    @property
    def outflow(self) -> int:
        """Points that left the source since the previous cycle (0 on the first cycle)."""
        if self._outflow is None:
            prev = self.previous
            out = self.counts.out_of_source
            self._outflow = max(0, out - prev.out_of_source) if prev else 0
        return self._outflow

    def recent_outflow(self, cycles: int) -> list[int]:
        """Outflow of the last ``cycles`` cycles (at least 1), oldest first, this one last."""
        past = list(self.memory.outflow)[-(cycles - 1) :] if cycles > 1 else []
        return [*past, self.outflow]

    @property
    def flow_rate(self) -> float:
        """Mean outflow per cycle over the last ``flow_window`` cycles, this one included."""
        recent = self.recent_outflow(max(1, self.config.flow_window))
        return sum(recent) / len(recent)

    @cached_property
    def source_local(self) -> np.ndarray:
        """This cycle's substance points in the source's own frame (z along its height axis).

        Computed once a cycle and shared: the counts' containment test, ``leaving`` and the
        memory for the next cycle all read it.
        """
        return self.scene.source.to_local(self.scene.points)

    @cached_property
    def inside_source(self) -> np.ndarray:
        """Mask of this cycle's substance points inside the source's volume (computed once)."""
        if len(self.scene.points) == 0:
            return np.zeros(0, dtype=bool)
        return self.scene.source.contains_local(self.source_local)

    def remember(self) -> None:
        """Store this cycle's measurements for the next one (call once, after the facts)."""
        self.memory.outflow.append(self.outflow)
        self.memory.counts.append(self.counts)
        self.memory.source_local = self.source_local
