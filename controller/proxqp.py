"""proxsuite, loaded as its baseline (SSE2) build so that a QP's answer is a function of the QP.

proxsuite's wheel carries three builds of one extension and, on import, takes the widest the CPU
runs (AVX-512, then AVX2, then the baseline). The AVX2 and AVX-512 builds answer the very same
problem with results that differ in the last bits depending on the process's heap history (measured:
one recorded drain QP, solved cold in one process after different allocations, gave two answers
with either build, one answer with the baseline; ``tests/controller/test_qp_determinism.py``). The
contacts amplify such an ulp into a different run, so a seed did not always replay. The baseline
build is also no slower on these small dense problems (235 vs 282 us a solve, measured on a
recorded drain run).

The choice is made by hiding the package's CPU probe while it loads; if proxsuite was imported
before this module, the build already loaded stays (a warning says so).
"""

from __future__ import annotations

import logging
import sys
import types

log = logging.getLogger("kbs.controller")

#: The module proxsuite loads when no vector extension is reported.
BASELINE = "proxsuite.proxsuite_pywrap"


def _load() -> types.ModuleType:
    """Import proxsuite with its instruction-set probe answering 'none' (baseline build)."""
    probe_name = "proxsuite.instructionset"
    if "proxsuite" not in sys.modules:
        probe = types.ModuleType(probe_name)
        probe.has_AVX512F = probe.has_AVX2 = lambda: False  # type: ignore[attr-defined]
        real = sys.modules.get(probe_name)
        sys.modules[probe_name] = probe
        try:
            import proxsuite
        finally:
            if real is None:
                sys.modules.pop(probe_name, None)
            else:
                sys.modules[probe_name] = real
    else:
        import proxsuite
    loaded = build_of(proxsuite)
    if loaded != BASELINE:
        log.warning(
            "proxsuite was imported before kbs chose its build: %s is in use, so QP results "
            "may depend on the heap and reruns of a seed may differ",
            loaded,
        )
    return proxsuite


def build_of(module: types.ModuleType) -> str:
    """Name of the extension module proxsuite routes to ('' if it cannot tell)."""
    sub = getattr(module, "_submodule", None)
    return getattr(sub, "__name__", "") if sub is not None else ""


proxsuite = _load()
