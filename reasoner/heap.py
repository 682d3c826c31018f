"""The reasoner's heap after its theories change: collected once, then frozen out of the GC.

A served theory is millions of long-lived objects at 40,000 rules (five theories that include
``pour.dfl`` hold five copies), and every reasoning cycle promotes its ground program's objects
to the oldest generation before they die, so Python's full collections came every ~20 cycles and
each re-walked the whole library: 0.8-1.1 s pauses (measured at 40,000 rules: cycles of 0.1-0.2 s
with eleven such pauses in 200), which a realtime controller sees as a reasoner gone silent.
:func:`settle` collects what the theories just replaced left behind (they hold reference cycles:
~4,000 unreachable objects when the five default theories are dropped), then moves everything
alive into the permanent generation (``gc.freeze``), so full collections walk only what the
cycles since allocated (~10 ms at that size). Frozen objects are still freed by reference
counting; the next :func:`settle` unfreezes them first, so a replaced theory's cycles are
collected then and do not pile up over hot swaps.
"""

from __future__ import annotations

import gc
import logging
import time

log = logging.getLogger("kbs.reasoner")


def settle() -> float:
    """Collect everything, then freeze what is alive; returns the milliseconds it took."""
    t0 = time.perf_counter()
    gc.unfreeze()
    gc.collect()
    gc.freeze()
    ms = (time.perf_counter() - t0) * 1e3
    log.debug("heap settled: %d objects frozen in %.1f ms", gc.get_freeze_count(), ms)
    return ms
