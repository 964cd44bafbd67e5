"""Small dense linear algebra of the dynamics kernels: one Gaussian elimination for every small solve.

The friction loop's Newton steps, the loop closure's Newton steps and C_D^-1, and the free-flyers' exponential
Jacobians all solve small dense systems inside kernels; :func:`lu_solve_inplace` is the one elimination they call.
"""

from __future__ import annotations

import numpy as np

from .jit import kernel

__all__ = ["lu_solve_inplace"]


@kernel
def _eliminate(matrix: np.ndarray, rhs: np.ndarray) -> bool:
    """Solve matrix X = rhs in place for a 2-D rhs (m, r): rhs becomes X, matrix its LU factors.

    Gaussian elimination with partial pivoting (the largest |pivot| of the column, the first of equal ones), as
    LAPACK's getrf/getrs. Returns False, with the arrays partly overwritten, if a pivot is exactly zero.
    """
    m, r = matrix.shape[0], rhs.shape[1]
    for k in range(m):
        pivot_row, largest = k, abs(matrix[k, k])
        for i in range(k + 1, m):
            if abs(matrix[i, k]) > largest:
                pivot_row, largest = i, abs(matrix[i, k])
        if largest == 0.0:
            return False
        if pivot_row != k:
            for j in range(m):
                matrix[k, j], matrix[pivot_row, j] = matrix[pivot_row, j], matrix[k, j]
            for j in range(r):
                rhs[k, j], rhs[pivot_row, j] = rhs[pivot_row, j], rhs[k, j]
        for i in range(k + 1, m):
            factor = matrix[i, k] / matrix[k, k]
            for j in range(k + 1, m):
                matrix[i, j] -= factor * matrix[k, j]
            for j in range(r):
                rhs[i, j] -= factor * rhs[k, j]
    for k in range(m - 1, -1, -1):
        for j in range(r):
            value = rhs[k, j]
            for i in range(k + 1, m):
                value -= matrix[k, i] * rhs[i, j]
            rhs[k, j] = value / matrix[k, k]
    return True


@kernel
def lu_solve_inplace(matrix: np.ndarray, rhs: np.ndarray) -> bool:
    """Solve matrix x = rhs in place: rhs (m,) or (m, r) becomes x, matrix (m, m) is overwritten by its LU factors.

    Gaussian elimination with partial pivoting, as LAPACK's dgesv; a 1-D rhs must be contiguous (it is viewed as
    (m, 1)). Returns False (singular), with the arrays partly overwritten, if a pivot is exactly zero.
    """
    if rhs.ndim == 1:
        return _eliminate(matrix, rhs.reshape((rhs.shape[0], 1)))
    return _eliminate(matrix, rhs)
