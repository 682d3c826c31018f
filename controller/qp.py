"""The full-body QP of eq. (2), solved with proxsuite's dense solver, warm-started.

Variables s = (qdot, c): the n joint velocities (planar base, torso, arms) and one slack per task
row (m rows). With task rows A_i qdot = b_i stacked into A qdot = b:

    min_s   1/2 s^T H s,            H = diag(w_q, w_c)
    s.t.    A qdot + c = b           (every row may be violated, at cost w_c c^2)
            l <= qdot <= u           (joint velocity, position and acceleration limits)

The slacks make every problem feasible whatever the twist and the limits; the joint weights w_q
say which joints should move (a heavy base moves only when the arm cannot do it alone), and the
slack weights w_c >> w_q make the tasks nearly exact whenever the limits allow.

proxsuite comes from :mod:`controller.proxqp` (its baseline build: the vectorised ones answer the
same QP differently depending on the heap, which made reruns of a seed differ).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from controller.proxqp import proxsuite
from controller.tasks import TaskRows

#: Bound used for the slacks, which proxsuite needs as finite box entries.
_SLACK_BOX = 1.0e6
_WARM = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT


@dataclass(frozen=True)
class QPSolution:
    """Joint velocities, slacks (task violations), and the solver's status and iterations."""

    qdot: np.ndarray
    slack: np.ndarray
    status: str
    iterations: int


class FullBodyQP:
    """Eq. (2) for a fixed number of joints, reusing one proxsuite solver per problem size."""

    def __init__(self, joint_weights: np.ndarray, eps_abs: float = 1e-8) -> None:
        self.w_q = np.asarray(joint_weights, dtype=float)
        if self.w_q.ndim != 1 or np.any(self.w_q <= 0):
            raise ValueError("joint weights must be a vector of positive numbers")
        self.n = self.w_q.size
        self.eps_abs = eps_abs
        self._solver: proxsuite.proxqp.dense.QP | None = None
        self._m = -1
        self._H_key: bytes = b""

    def _solver_for(self, m: int) -> proxsuite.proxqp.dense.QP:
        """The solver for m task rows, with its matrices; new ones only when m changes."""
        if self._solver is None or m != self._m:
            n = self.n
            qp = proxsuite.proxqp.dense.QP(n + m, m, 0, True)
            qp.settings.eps_abs = self.eps_abs
            qp.settings.eps_rel = 0.0
            qp.settings.verbose = False
            self._solver, self._m, self._H_key = qp, m, b""
            self._H = np.zeros((n + m, n + m))
            self._H[np.arange(n), np.arange(n)] = self.w_q
            self._A = np.zeros((m, n + m))
            self._A[:, n:] = np.eye(m)
            self._g = np.zeros(n + m)
            self._l_box = np.full(n + m, -_SLACK_BOX)
            self._u_box = np.full(n + m, _SLACK_BOX)
        return self._solver

    def solve(self, tasks: Sequence[TaskRows], lower: np.ndarray, upper: np.ndarray) -> QPSolution:
        """Joint velocities best realising ``tasks`` within ``lower <= qdot <= upper``."""
        n = self.n
        if not tasks:
            qdot = np.clip(np.zeros(n), lower, upper)
            return QPSolution(qdot=qdot, slack=np.zeros(0), status="no task", iterations=0)
        b = np.concatenate([t.b for t in tasks])
        w_c = np.concatenate([t.slack_weight for t in tasks])
        m = b.size
        qp = self._solver_for(m)
        A, H = self._A, self._H
        row = 0
        for t in tasks:
            k = t.b.size
            if t.A.shape != (k, n):
                raise ValueError(f"task rows have shape {t.A.shape}, expected ({k}, {n})")
            A[row : row + k, :n] = t.A
            row += k
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(b))):
            raise ValueError("task rows contain NaN or infinity")
        key = w_c.tobytes()
        if key != self._H_key:
            H[np.arange(n, n + m), np.arange(n, n + m)] = w_c
        np.maximum(lower, -_SLACK_BOX, out=self._l_box[:n])
        np.minimum(upper, _SLACK_BOX, out=self._u_box[:n])
        if not self._H_key:
            qp.init(H, self._g, A, b, None, None, None, self._l_box, self._u_box)
            qp.solve()
            # Only now is there a previous result to warm-start from (asking earlier crashes).
            qp.settings.initial_guess = _WARM
        else:
            h = H if key != self._H_key else None
            qp.update(h, None, A, b, None, None, None, self._l_box, self._u_box)
            qp.solve()
        self._H_key = key
        x = qp.results.x
        status = str(qp.results.info.status).rsplit(".", 1)[-1]
        if status != "PROXQP_SOLVED" or not np.all(np.isfinite(x)):
            # Should not happen (the slacks make every problem feasible); never pass garbage on.
            self._H_key = b""
            qdot = np.clip(np.zeros(n), lower, upper)
            return QPSolution(qdot=qdot, slack=np.zeros(m), status=status, iterations=0)
        qdot = np.clip(x[:n], lower, upper)  # solver tolerance must not leak past a limit
        return QPSolution(
            qdot=qdot, slack=np.array(x[n:]), status=status, iterations=int(qp.results.info.iter)
        )
