"""The reduced mass matrix T^T M T, factored once per evaluation (Cholesky) and solved for several right-hand sides.

One state (what scipy's integrators ask for) goes straight to LAPACK (dpotrf, dpotrs: about 3 us for the forest
crane, where numpy's solve costs 9 us of overhead); a batch uses numpy's stacked solve.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.linalg import lapack

from ..errors import SolverError

__all__ = ["ReducedSolve"]


class ReducedSolve:
    """Factor and solve T^T M T.

    Args:
        free: Indices of the free coordinates in v (T is a selection of them without loops).
        loops: Whether T has dependent rows (then T^T M T is formed by products).
    """

    def __init__(self, free: np.ndarray, loops: bool) -> None:
        self.free = np.asarray(free, dtype=int)
        self.loops = loops
        self._rows, self._cols = self.free[:, None], self.free[None, :]

    def reduced(self, mass: np.ndarray, transfer: np.ndarray) -> np.ndarray:
        """T^T M T, shape (b, nF, nF)."""
        if self.loops:
            return transfer.transpose(0, 2, 1) @ mass @ transfer
        return mass[:, self._rows, self._cols]

    def factor(self, mass: np.ndarray, transfer: np.ndarray, times: np.ndarray) -> Any:
        """The factor of T^T M T for every state of a batch.

        Raises:
            SolverError: If the reduced mass matrix is not positive definite (a degenerate model or state).
        """
        matrix = self.reduced(mass, transfer)
        if len(matrix) == 1 and len(self.free):
            factor, info = lapack.dpotrf(matrix[0], lower=False)
            if info != 0:
                raise SolverError(
                    f"t={float(times[0]):.6g} s: the mass matrix of the free coordinates is not positive definite "
                    f"(pivot {info}): a body without mass on a free joint, or a diverged state"
                )
            return factor
        return matrix

    def solve(self, factor: Any, rhs: np.ndarray) -> np.ndarray:
        """(T^T M T)^-1 rhs for rhs of shape (b, nF, k)."""
        if not len(self.free):
            return np.zeros(rhs.shape)
        if factor.ndim == 2:
            x, info = lapack.dpotrs(factor, rhs[0], lower=False)
            return x[None]
        try:
            return np.linalg.solve(factor, rhs)
        except np.linalg.LinAlgError as exc:
            raise SolverError(f"the mass matrix of the free coordinates is singular: {exc}") from exc
