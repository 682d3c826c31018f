"""A stretch of sim time cut out of a recording: its static data and the rows inside the window.

A viewer without a GPU (software WebGL) ingests a few seconds of a run a minute, so a stage deep
into a pour is out of reach on a whole recording; `kbs view FILE --window 50:56` opens only that
stretch. Rows keep their ids and times, so the cut reads exactly as the same rows of the whole.
"""

from __future__ import annotations

from pathlib import Path

#: The timeline the window is on (every temporal row of a kbs recording has it).
TIMELINE = "sim_time"


class CutError(ValueError):
    """A window that is not ``START:END`` in seconds, or a file that is not a recording."""


def parse_window(text: str) -> tuple[float, float]:
    """``"50:56"`` as (50.0, 56.0); either side may be left out (``":56"``, ``"50:"``)."""
    start, sep, end = text.partition(":")
    if not sep:
        raise CutError(f"window {text!r}: expected START:END in sim seconds, e.g. 50:56")
    try:
        lo = float(start) if start.strip() else 0.0
        hi = float(end) if end.strip() else float("inf")
    except ValueError:
        raise CutError(f"window {text!r}: START and END must be numbers of seconds") from None
    if not (lo >= 0.0 and hi > lo):  # also refuses NaN
        raise CutError(f"window {text!r}: needs 0 <= START < END")
    return lo, hi


def cut(src: Path, out: Path, start_s: float, end_s: float) -> dict[str, int]:
    """Write to ``out`` the static chunks of ``src`` and its rows with ``start_s <= sim_time <=
    end_s``; rows without sim time are left out. Returns the rows kept and dropped."""
    import pyarrow as pa
    import pyarrow.compute as pc
    from rerun.chunk import Chunk, LazyChunkStream, RrdReader

    reader = RrdReader(src)
    stores = reader.recordings()
    if not stores:
        raise CutError(f"{src}: no recording in the file")
    store = stores[0]
    lo, hi = pa.scalar(int(start_s * 1e9), pa.duration("ns")), None
    if end_s != float("inf"):
        hi = pa.scalar(int(end_s * 1e9), pa.duration("ns"))
    counts = {"static": 0, "kept": 0, "dropped": 0}
    kept: list[Chunk] = []
    for chunk in reader.stream():
        if chunk.is_static:
            counts["static"] += chunk.num_rows
            kept.append(chunk)
            continue
        batch = chunk.to_record_batch()
        if TIMELINE not in batch.schema.names:
            counts["dropped"] += chunk.num_rows
            continue
        times = batch.column(TIMELINE)
        mask = pc.greater_equal(times, lo)
        if hi is not None:
            mask = pc.and_(mask, pc.less_equal(times, hi))
        mask = pc.fill_null(mask, False)
        inside = batch.filter(mask)
        counts["dropped"] += batch.num_rows - inside.num_rows
        if inside.num_rows:
            counts["kept"] += inside.num_rows
            kept.extend(Chunk.from_record_batch(inside))
    LazyChunkStream.from_iter(kept).write_rrd(
        out, application_id=store.application_id, recording_id=store.recording_id
    )
    return counts
