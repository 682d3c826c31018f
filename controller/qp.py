"""The full-body QP of eq. (2), solved with proxsuite's dense solver, warm-started.

Variables s = (qdot, c): the n joint velocities (planar base, torso, arms) and one slack per task
row (m rows). With task rows A_i qdot = b_i stacked into A qdot = b:

    min_s   1/2 s^T H s,            H = diag(w_q, w_c, w_e)
    s.t.    A qdot + c = b           (every row may be violated, at cost w_c c^2)
            C qdot + e >= l_C        (collision avoidance, ``limits/collision.py``; e >= 0 at
                                      cost w_e e^2, w_e >> w_c: the task yields first)
            l <= qdot <= u           (joint velocity, position and acceleration limits)

with s = (qdot, c, e). Without inequality rows the problem (and its solver) is exactly the
equality-only one, so a run that never comes near anything solves the same QPs as before.

The slacks make every problem feasible whatever the twist and the limits; the joint weights w_q
say which joints should move (a heavy base moves only when the arm cannot do it alone), and the
slack weights w_c >> w_q make the tasks nearly exact whenever the limits allow.

proxsuite comes from :mod:`controller.proxqp` (its baseline build: the vectorised ones answer the
same QP differently depending on the heap, which made reruns of a seed differ).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from controller.limits.collision import InequalityRows
from controller.proxqp import proxsuite
from controller.tasks import TaskRows

#: Bound used for the slacks, which proxsuite needs as finite box entries.
_SLACK_BOX = 1.0e6
_WARM = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
_DIAGONAL = proxsuite.proxqp.dense.HessianType.Diagonal
#: The solved status's name, looked up instead of formatted every tick.
_STATUS = {proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED: "PROXQP_SOLVED"}


def _finite(*arrays: np.ndarray) -> bool:
    """Whether every entry is finite: a NaN or an infinity makes a sum NaN or infinite (a sum
    can also overflow to infinity, which only numbers beyond any joint speed reach), and one sum
    is a single pass where ``np.isfinite(x).all()`` makes a mask and reduces it."""
    return all(math.isfinite(np.add.reduce(a, axis=None)) for a in arrays)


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
        self._p = -1
        self._H_key: bytes = b""
        #: (m, p) -> the solver of that size with its matrices, kept when the size changes: the
        #: number of damper rows changes every few ticks, and a solver built anew is solved
        #: cold (~20 iterations against ~4), so coming back to a size warm-starts from that
        #: size's last result instead
        self._sized: dict[tuple[int, int], tuple] = {}

    _STATE = ("_solver", "_H_key", "_H", "_A", "_C", "_u_C", "_g", "_l_box", "_u_box")

    def _solver_for(self, m: int, p: int = 0) -> proxsuite.proxqp.dense.QP:
        """The solver for m task rows and p inequality rows, with its matrices; new ones only
        for a size not seen before."""
        if self._solver is not None and (m, p) != (self._m, self._p):
            self._sized[(self._m, self._p)] = tuple(getattr(self, a) for a in self._STATE)
            kept = self._sized.pop((m, p), None)
            if kept is not None:
                for a, v in zip(self._STATE, kept, strict=True):
                    setattr(self, a, v)
                self._m, self._p = m, p
        if self._solver is None or m != self._m or p != self._p:
            n = self.n
            k = n + m + p
            # H is diagonal (weights only): proxsuite then skips the dense Hessian products,
            # the same iterates to the bit and ~5 % less time a solve
            qp = proxsuite.proxqp.dense.QP(k, m, p, True, _DIAGONAL)
            qp.settings.eps_abs = self.eps_abs
            qp.settings.eps_rel = 0.0
            qp.settings.verbose = False
            self._solver, self._m, self._p, self._H_key = qp, m, p, b""
            self._H = np.zeros((k, k))
            self._H[np.arange(n), np.arange(n)] = self.w_q
            self._A = np.zeros((m, k))
            self._A[:, n : n + m] = np.eye(m)
            self._C = np.zeros((p, k)) if p else None
            if p:
                self._C[:, n + m :] = np.eye(p)
            self._u_C = np.full(p, _SLACK_BOX) if p else None
            self._g = np.zeros(k)
            self._l_box = np.full(k, -_SLACK_BOX)
            self._l_box[n + m :] = 0.0  # e >= 0
            self._u_box = np.full(k, _SLACK_BOX)
        return self._solver

    def solve(
        self,
        tasks: Sequence[TaskRows],
        lower: np.ndarray,
        upper: np.ndarray,
        inequalities: InequalityRows | None = None,
    ) -> QPSolution:
        """Joint velocities best realising ``tasks`` within ``lower <= qdot <= upper`` and,
        as far as their slacks allow, ``inequalities``."""
        n = self.n
        if not tasks:
            qdot = np.clip(np.zeros(n), lower, upper)
            return QPSolution(qdot=qdot, slack=np.zeros(0), status="no task", iterations=0)
        b = np.concatenate([t.b for t in tasks])
        w_c = np.concatenate([t.slack_weight for t in tasks])
        m = b.size
        ineq = inequalities if inequalities is not None and inequalities.lower.size else None
        p = 0 if ineq is None else ineq.lower.size
        if ineq is not None:
            w_c = np.concatenate([w_c, ineq.slack_weight])
        qp = self._solver_for(m, p)
        A, H, C = self._A, self._H, self._C
        l_C = None
        if ineq is not None:
            if ineq.C.shape != (p, n):
                raise ValueError(f"inequality rows have shape {ineq.C.shape}, expected ({p}, {n})")
            C[:, :n] = ineq.C
            l_C = np.asarray(ineq.lower, dtype=float)
            if not _finite(ineq.C, l_C):
                raise ValueError("inequality rows contain NaN or infinity")
        row = 0
        for t in tasks:
            k = t.b.size
            if t.A.shape != (k, n):
                raise ValueError(f"task rows have shape {t.A.shape}, expected ({k}, {n})")
            A[row : row + k, :n] = t.A
            row += k
        if not _finite(A[:, :n], b):
            raise ValueError("task rows contain NaN or infinity")
        key = w_c.tobytes()
        if key != self._H_key:
            H[np.arange(n, n + m + p), np.arange(n, n + m + p)] = w_c
        np.maximum(lower, -_SLACK_BOX, out=self._l_box[:n])
        np.minimum(upper, _SLACK_BOX, out=self._u_box[:n])
        if not self._H_key:
            qp.init(H, self._g, A, b, C, l_C, self._u_C, self._l_box, self._u_box)
            qp.solve()
            # Only now is there a previous result to warm-start from (asking earlier crashes).
            qp.settings.initial_guess = _WARM
        else:
            h = H if key != self._H_key else None
            qp.update(h, None, A, b, C, l_C, self._u_C, self._l_box, self._u_box)
            qp.solve()
        self._H_key = key
        x = qp.results.x
        info = qp.results.info
        status = _STATUS.get(info.status) or str(info.status).rsplit(".", 1)[-1]
        if status != "PROXQP_SOLVED" or not np.isfinite(x).all():
            # Should not happen (the slacks make every problem feasible); never pass garbage on.
            self._H_key = b""
            qdot = np.clip(np.zeros(n), lower, upper)
            return QPSolution(qdot=qdot, slack=np.zeros(m + p), status=status, iterations=0)
        # solver tolerance must not leak past a limit (np.clip's result, without its wrapper)
        qdot = np.minimum(np.maximum(x[:n], lower), upper)
        return QPSolution(qdot=qdot, slack=x[n:].copy(), status=status, iterations=int(info.iter))
