"""The reduced mass matrix T^T M T, factored once per evaluation (Cholesky) and solved for several right-hand sides.

Two kernels over the batch: :func:`reduced_cholesky` forms T^T M T (a selection of M without loops) and factors it,
M_F = L L^T, per state; :func:`cholesky_solve` solves with the factors. :func:`cholesky_solve_state` serves the
kernels of the friction loop (friction_loop.py), which solve their columns inside their own kernel.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import SolverError
from .jit import kernel

__all__ = ["ReducedSolve", "cholesky_solve", "cholesky_solve_state", "reduced_cholesky"]


@kernel
def reduced_cholesky(mass: np.ndarray, transfer: np.ndarray, free: np.ndarray, loops: bool, shared: np.ndarray,
                     factor: np.ndarray) -> tuple[int, int]:
    """The Cholesky factors L of M_F = T^T M T = L L^T per state.

    Without loops T selects the free coordinates: M_F = M[free, free]. The upper triangle of M_F is read (as
    LAPACK's dpotrf with uplo = U). A state that shares state 0's configuration (shared != 0: a Jacobian's
    velocity and bristle columns, whose M and T are state 0's copies) takes state 0's factor.

    Args:
        mass: M [kg] or [kg m^2], (b, nv, nv), symmetric.
        transfer: T, (b, nv, nF) (read with loops only).
        free: Indices of the free coordinates in v, (nF,).
        loops: Whether T has dependent rows (then M_F is formed by products, (T^T M) T).
        shared: Per state what it shares with state 0 (RigidBody.kinematics), or (0,): nothing.
        factor: L, (b, nF, nF), written (lower triangle; the upper one is zero).

    Returns:
        (state, pivot) of the first state whose M_F is not positive definite (the order of its first leading minor
        that is not), or (-1, 0).
    """
    n = len(free)
    nv = mass.shape[1]
    reduced = np.empty((n, n))
    left = np.empty((n, nv))
    column = np.empty(n)
    for s in range(mass.shape[0]):
        if s > 0 and shared.shape[0] > 0 and shared[s] != 0:
            for i in range(n):
                for j in range(n):
                    factor[s, i, j] = factor[0, i, j]
            continue
        if loops:  # (T^T M) T, each entry summed in index order; T's zeros (most of it) add exact zeros: skipped
            left[:, :] = 0.0
            for u in range(nv):
                for i in range(n):
                    t = transfer[s, u, i]
                    if t != 0.0:
                        for v in range(nv):
                            left[i, v] += t * mass[s, u, v]
            reduced[:, :] = 0.0
            for v in range(nv):
                for j in range(n):
                    t = transfer[s, v, j]
                    if t != 0.0:
                        for i in range(n):
                            reduced[i, j] += left[i, v] * t
        else:
            for i in range(n):
                for j in range(n):
                    reduced[i, j] = mass[s, free[i], free[j]]
        lower = factor[s]
        lower[:, :] = 0.0
        for j in range(n):
            acc = reduced[j, j]
            for k in range(j):
                acc -= lower[j, k] * lower[j, k]
            if not acc > 0.0:  # also NaN
                return s, j + 1
            pivot = np.sqrt(acc)
            lower[j, j] = pivot
            for i in range(j + 1, n):
                column[i] = reduced[j, i]
            for k in range(j):
                l_jk = lower[j, k]
                for i in range(j + 1, n):
                    column[i] -= lower[i, k] * l_jk
            for i in range(j + 1, n):
                lower[i, j] = column[i] / pivot
    return -1, 0


@kernel
def cholesky_solve_state(lower: np.ndarray, rhs: np.ndarray) -> None:
    """Solve L L^T x = rhs in place for one state: L (nF, nF) from :func:`reduced_cholesky`, rhs (nF, k).

    Forward and back substitution, the k columns side by side.
    """
    n, m = lower.shape[0], rhs.shape[1]
    for i in range(n):
        for k in range(i):
            l_ik = lower[i, k]
            for c in range(m):
                rhs[i, c] -= l_ik * rhs[k, c]
        pivot = lower[i, i]
        for c in range(m):
            rhs[i, c] = rhs[i, c] / pivot
    for i in range(n - 1, -1, -1):
        for k in range(i + 1, n):
            l_ki = lower[k, i]
            for c in range(m):
                rhs[i, c] -= l_ki * rhs[k, c]
        pivot = lower[i, i]
        for c in range(m):
            rhs[i, c] = rhs[i, c] / pivot


@kernel
def cholesky_solve(lower: np.ndarray, rhs: np.ndarray, out: np.ndarray) -> None:
    """(L L^T)^-1 rhs per state: L (b, nF, nF), rhs (b, nF, k) -> out (b, nF, k)."""
    for s in range(rhs.shape[0]):
        for i in range(rhs.shape[1]):
            for c in range(rhs.shape[2]):
                out[s, i, c] = rhs[s, i, c]
        cholesky_solve_state(lower[s], out[s])


class ReducedSolve:
    """Factor and solve T^T M T.

    Args:
        free: Indices of the free coordinates in v (T is a selection of them without loops).
        loops: Whether T has dependent rows (then T^T M T is formed by products).
    """

    def __init__(self, free: np.ndarray, loops: bool) -> None:
        self.free = np.asarray(free, dtype=np.int64)
        self.loops = loops
        self._not_shared = np.zeros(0, dtype=np.int64)  # (every state its own configuration)
        self._factors: dict[int, np.ndarray] = {}  # per batch size: the factors' array (valid like the record's)

    def factor(self, mass: np.ndarray, transfer: np.ndarray, times: np.ndarray) -> Any:
        """The Cholesky factor L of T^T M T for every state of a batch, (b, nF, nF).

        Raises:
            SolverError: If the reduced mass matrix of a state is not positive definite (a degenerate model or state).
        """
        b = len(mass)
        factor = self._factors.get(b)
        if factor is None:
            if len(self._factors) > 8:  # a few batch sizes recur (1, the Jacobian's, the samples'); others are rare
                self._factors.clear()
            factor = self._factors[b] = np.zeros((b, len(self.free), len(self.free)))
        self.check(*reduced_cholesky(mass, transfer, self.free, self.loops, self._not_shared, factor), times)
        return factor

    @staticmethod
    def check(state: int, pivot: int, times: np.ndarray) -> None:
        """Raise if :func:`reduced_cholesky` found a state whose M_F is not positive definite (state >= 0).

        Raises:
            SolverError: Naming the state's time and the pivot.
        """
        if state >= 0:
            raise SolverError(
                f"t={float(times[state]):.6g} s: the mass matrix of the free coordinates is not positive definite "
                f"(pivot {pivot}): a body without mass on a free joint, or a diverged state"
            )

    def solve(self, factor: Any, rhs: np.ndarray) -> np.ndarray:
        """(T^T M T)^-1 rhs for rhs of shape (b, nF, k), a new array."""
        out = np.empty(rhs.shape)
        if not len(self.free):
            out[...] = 0.0
            return out
        cholesky_solve(factor, np.ascontiguousarray(rhs), out)
        return out
