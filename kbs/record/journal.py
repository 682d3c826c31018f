"""A ``--journal`` file (JSON lines, one per reasoning cycle) converted to a Rerun recording.

Runs recorded before the Rerun recording existed can be looked at the same way: each line gives
a decision (primitives, queries, rules, version), the facts of its cycle and the sim's counts,
so ``reasoner/...`` and ``plots/particles/...`` are all there; ``world/...`` is not (a journal
has no states). Proofs are worked out from the theory files whose version the lines name.
"""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace
from typing import Any

from kbs.record import CYCLE, SIM_TIME
from kbs.record.reasoning import ReasoningLog

#: The keys every journal line has (``kbs.launcher._Follower._flush_journal``).
LINE_KEYS = {"t", "seq", "facts", "perform", "rules", "version", "measures"}


class JournalError(ValueError):
    """A file that is not a kbs journal (which line, and why)."""


def read_journal(path: Path) -> list[dict[str, Any]]:
    """The lines of a journal, each checked to be a journal line."""
    lines = []
    with path.open(encoding="utf-8", errors="replace") as fh:
        for n, text in enumerate(fh, 1):
            if not text.strip():
                continue
            try:
                line = json.loads(text)
            except json.JSONDecodeError as exc:
                raise JournalError(f"{path}:{n}: not JSON ({exc.msg})") from None
            if not isinstance(line, dict) or not LINE_KEYS <= set(line):
                missing = sorted(LINE_KEYS - set(line)) if isinstance(line, dict) else LINE_KEYS
                raise JournalError(f"{path}:{n}: not a journal line (missing {', '.join(missing)})")
            lines.append(line)
    if not lines:
        raise JournalError(f"{path}: no journal lines")
    return lines


def convert(journal: Path, out: Path, theories_dir: Path | None) -> int:
    """Write the recording of a journal to ``out``; returns the number of cycles."""
    import rerun as rr

    from kbs.record.layout import blueprint

    lines = read_journal(journal)
    rec = rr.RecordingStream("kbs", make_default=False)
    rec.send_recording_name(f"journal {journal.name}")
    out.parent.mkdir(parents=True, exist_ok=True)
    rec.set_sinks(rr.FileSink(str(out)), default_blueprint=blueprint())
    log = ReasoningLog(rec, theories_dir)
    for line in lines:
        d = SimpleNamespace(
            t=float(line["t"]),
            facts_seq=int(line["seq"]),
            theory="",
            version=line.get("version") or "",
            perform=list(line["perform"]),
            query=list(line.get("query", [])),
            rules=dict(line["rules"]),
            error=line.get("error"),
        )
        log.decision(d, dict(line["facts"]) if line["facts"] else None)
        rec.set_time(SIM_TIME, duration=d.t)
        rec.set_time(CYCLE, sequence=d.facts_seq)
        for key in ("in_destination", "spilled", "in_transit"):
            if key in line["measures"]:
                rec.log(f"plots/particles/{key}", rr.Scalars(float(line["measures"][key])))
    rec.flush()
    rec.disconnect()
    return len(lines)
