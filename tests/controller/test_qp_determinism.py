"""The QP's answer depends on the problem only, not on what the process allocated before.

``data/drain_qp_318.npz`` is one QP of a drain run (seed 318, t = 33.8 s, the first tick after
the theory switched from tilting up to tilting back), recorded from a real run. Solved cold after
different heap histories, proxsuite's AVX2/AVX-512 builds gave two answers differing in the last
bits; the run then went two ways. kbs loads the baseline build (``controller.proxqp``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from controller.proxqp import BASELINE, build_of, proxsuite
from controller.qp import FullBodyQP
from controller.tasks import TaskRows

DATA = Path(__file__).parent / "data" / "drain_qp_318.npz"


def solve_after_heap_noise(seed: int) -> bytes:
    """Allocate and free arrays of random sizes, then solve the recorded QP cold; qdot's bytes."""
    rng = np.random.default_rng(seed)
    noise = [rng.normal(size=int(s)) for s in rng.integers(1, 4000, size=int(rng.integers(0, 40)))]
    kept = noise[::2]
    del noise
    z = np.load(DATA)
    qp = FullBodyQP(z["weights"])
    rows = TaskRows(A=z["A"], b=z["b"], slack_weight=z["slack_weight"])
    sol = qp.solve([rows], z["lower"], z["upper"])
    del kept  # held through the solve, so that the heap differs while it runs
    assert sol.status == "PROXQP_SOLVED"
    return sol.qdot.tobytes()


def test_recorded_qp_has_one_answer_whatever_the_heap():
    answers = {solve_after_heap_noise(seed) for seed in range(16)}
    assert len(answers) == 1


def test_the_baseline_build_is_loaded():
    assert build_of(proxsuite) == BASELINE


def test_a_proxsuite_imported_earlier_is_kept_and_said_so():
    """Imported before kbs chose, the package's own build stays (two builds cannot coexist)."""
    import subprocess
    import sys

    code = (
        "import logging, proxsuite; logging.basicConfig(); "
        "import controller.proxqp as P; print(P.build_of(P.proxsuite))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True
    )
    assert out.stdout.strip().startswith("proxsuite.proxsuite_pywrap")
    if out.stdout.strip() != BASELINE:  # a CPU with AVX2 or AVX-512: the package took that one
        assert "reruns of a seed may differ" in out.stderr
    else:
        assert "reruns" not in out.stderr
