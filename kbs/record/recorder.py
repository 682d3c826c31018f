"""The recording of one run, fed the launcher's decoded bus messages (never the control loop).

The launcher's follower hands every message it counts to :meth:`Recorder.take`: states (50 Hz)
are buffered and sent as columns every ``FLUSH_STATES``, decisions, statuses and theory events are
logged as they come. Nothing here publishes on the bus or answers anything, so a lockstep run
is the same with or without a recording.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from kbs.record import CYCLE, SIM_TIME
from kbs.record.reasoning import ReasoningLog
from kbs.record.sinks import SERVING, RerunTarget, has_display, open_stream
from kbs.record.world import WorldLog, tilt_deg

log = logging.getLogger("kbs.record")

#: States buffered before they are sent (0.2 s of sim time at 50 Hz).
FLUSH_STATES = 10
#: Decisions kept waiting for their facts (which come by another route) before they are logged
#: without them.
WAIT_FOR_FACTS = 8


class Recorder:
    """One run's recording: ``take`` each message, ``close`` at the end."""

    def __init__(
        self,
        target: RerunTarget,
        robot: str,
        name: str,
        theories_dir: Path | None = None,
        say: Callable[[str], None] = print,
        rec: Any = None,
    ) -> None:
        import rerun as rr

        self.rr = rr
        self.rec = rec if rec is not None else open_stream(target, name, say)
        self.serving = target.web or (target.spawn and not has_display())
        self.world = WorldLog(self.rec, robot)
        self.reasoning = ReasoningLog(self.rec, theories_dir)
        self.cycle = 0
        self.goal: float | None = None
        self.source: str | None = None
        self._by_seq: dict[int, Any] = {}
        self._waiting: list[Any] = []
        self._plots: list[tuple[float, int, dict[str, float]]] = []
        self._t = 0.0
        self.counts = {"state": 0, "decision": 0, "status": 0, "event": 0}
        #: why the recording stopped early ("" while it goes on)
        self.failed = ""

    # -- messages ------------------------------------------------------------------------------

    def take(self, kind: str, msg: Any) -> None:
        """One decoded message of the run (``state``, ``facts``, ``decision``, ``status``,
        ``event``). A failure stops the recording (said once), never the run."""
        if self.failed:
            return
        try:
            getattr(self, f"_{kind}")(msg)
        except Exception as exc:  # noqa: BLE001 - a recording must not end a run
            self.failed = f"{type(exc).__name__}: {exc}"
            log.exception("recording stopped on a %s message", kind)

    def _state(self, st: Any) -> None:
        self.counts["state"] += 1
        self._t = float(st.t)
        self.world.add(st, self.cycle)
        if self.source is None:
            roles = st.scene.get("roles", st.scene)
            self.source = roles.get("source") or roles.get("board")
            if self.goal is None:
                goal = st.scene.get("goal", st.scene.get("params", {}).get("goal"))
                self.goal = float(goal) if goal else None
        plots = {
            f"plots/particles/{k}": float(st.measures[k])
            for k in ("in_destination", "spilled", "in_transit", "cubes_in_bowl")
            if k in st.measures
        }
        if self.goal is not None:
            plots["plots/particles/goal"] = self.goal
        if self.source in st.objects:
            plots["plots/source/tilt_deg"] = tilt_deg(st.objects[self.source])
        self._plots.append((self._t, self.cycle, plots))
        if len(self._plots) >= FLUSH_STATES:
            self.flush()

    def _facts(self, f: Any) -> None:
        self._by_seq[f.seq] = f
        while len(self._by_seq) > 64:
            self._by_seq.pop(next(iter(self._by_seq)))
        if f.goal:
            self.goal = float(next(iter(f.goal.values())))
        self._drain()

    def _decision(self, d: Any) -> None:
        self._waiting.append(d)
        self._drain()

    def _drain(self, force: bool = False) -> None:
        """Log the waiting decisions in order, each once its facts are in (or given up on)."""
        while self._waiting and (
            force
            or len(self._waiting) > WAIT_FOR_FACTS
            or self._waiting[0].facts_seq in self._by_seq
        ):
            d = self._waiting.pop(0)
            f = self._by_seq.get(d.facts_seq)
            self.cycle = max(self.cycle, d.facts_seq)
            self.counts["decision"] += 1
            self.reasoning.decision(d, None if f is None else dict(f.facts))
            ms = d.timing.get("total_ms")
            if ms is not None:
                self._scalar("plots/reasoner/decision_ms", d.t, d.facts_seq, float(ms))

    def _status(self, s: Any) -> None:
        self.counts["status"] += 1
        if "tick_ms" in s.timing:
            self._scalar("plots/controller/tick_ms", s.t, self.cycle, float(s.timing["tick_ms"]))
        if s.frames:
            self.world.task(s.t, self.cycle, s.frames)

    def _event(self, ev: Any) -> None:
        if ev.kind == "loaded":
            return
        self.counts["event"] += 1
        if ev.kind == "rejected":
            text = f"{ev.name} refused, still {ev.version or 'none'}"
        elif ev.kind == "swapped":
            text = f"{ev.name} swapped: {ev.previous or 'none'} -> {ev.version}"
        else:
            text = f"{ev.name} {ev.kind}"
        self.reasoning.event(self._t, self.cycle, ev.kind, text, list(ev.diagnostics))

    # -- output --------------------------------------------------------------------------------

    def _scalar(self, path: str, t: float, cycle: int, value: float) -> None:
        self.rec.set_time(SIM_TIME, duration=t)
        self.rec.set_time(CYCLE, sequence=cycle)
        self.rec.log(path, self.rr.Scalars(value))

    def flush(self) -> None:
        """Send the buffered states: the world's columns and the plots' columns."""
        rr = self.rr
        self.world.flush()
        plots, self._plots = self._plots, []
        if not plots:
            return
        paths = sorted({p for _, _, d in plots for p in d})
        for path in paths:
            rows = [(t, c, d[path]) for t, c, d in plots if path in d]
            times = [
                rr.TimeColumn(SIM_TIME, duration=np.array([r[0] for r in rows])),
                rr.TimeColumn(CYCLE, sequence=np.array([r[1] for r in rows])),
            ]
            cols = rr.Scalars.columns(scalars=np.array([r[2] for r in rows]))
            self.rec.send_columns(path, indexes=times, columns=cols)

    def summary(self) -> str:
        """What was recorded, in one line."""
        c = self.counts
        if self.failed:
            return f"recording stopped early ({self.failed}); kept what came before"
        return (
            f"recorded {c['state']} states, {c['decision']} decisions, {c['status']} statuses, "
            f"{c['event']} theory events"
        )

    def close(self) -> None:
        """Send everything still buffered and finish the stream (the file is complete after).

        A stream the web viewer is served from stays open (its server would stop with it)."""
        if not self.failed:
            self._drain(force=True)
            self.flush()
        self.rec.flush()
        if self.serving:
            SERVING.append(self.rec)
        else:
            self.rec.disconnect()
