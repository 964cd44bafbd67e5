"""Small dense linear algebra of the dynamics kernels: one Gaussian elimination for every small solve.

The friction loop's Newton steps, the loop closure's Newton steps and C_D^-1, and the free-flyers' exponential
Jacobians all solve small dense systems inside kernels; :func:`lu_solve_inplace` is the one elimination they call.
Its two halves, :func:`lu_factor_inplace` and :func:`lu_solve_factored`, also factor the BDF integrator's Newton
matrix once and solve with it several times (crane_pin/bdf.py: :func:`newton_correction`).
"""

from __future__ import annotations

import math

import numpy as np

from .jit import kernel

__all__ = ["lu_factor_inplace", "lu_solve_factored", "lu_solve_inplace", "newton_correction", "NOT_FINITE_F",
           "NOT_FINITE_RHS"]

NOT_FINITE_F, NOT_FINITE_RHS = 1, 2  # newton_correction's codes (0: solved)


@kernel
def lu_factor_inplace(matrix: np.ndarray, pivots: np.ndarray) -> bool:
    """Factor matrix (m, m) in place into P A = L U by Gaussian elimination with partial pivoting, as LAPACK's getrf.

    The largest |pivot| of each column is taken (the first of equal ones); the rows are swapped whole, so that the
    multipliers of L (unit diagonal, below it) and U (on and above it) end up in matrix, and row k was swapped
    with row pivots[k]. Returns False, with matrix partly overwritten, if a pivot is exactly zero (the pivots of the
    columns not reached are then k: no swap).
    """
    m = matrix.shape[0]
    for k in range(m):
        pivots[k] = k
    for k in range(m):
        pivot_row, largest = k, abs(matrix[k, k])
        for i in range(k + 1, m):
            if abs(matrix[i, k]) > largest:
                pivot_row, largest = i, abs(matrix[i, k])
        pivots[k] = pivot_row
        if largest == 0.0:
            return False
        if pivot_row != k:
            for j in range(m):
                matrix[k, j], matrix[pivot_row, j] = matrix[pivot_row, j], matrix[k, j]
        for i in range(k + 1, m):
            factor = matrix[i, k] / matrix[k, k]
            matrix[i, k] = factor
            for j in range(k + 1, m):
                matrix[i, j] -= factor * matrix[k, j]
    return True


@kernel
def lu_solve_factored(factors: np.ndarray, pivots: np.ndarray, rhs: np.ndarray) -> None:
    """Solve A X = rhs in place for a 2-D rhs (m, r), with A's factors from :func:`lu_factor_inplace` (getrs).

    The row swaps, then L y = P rhs forward and U x = y backward: the same operations in the same order as an
    elimination that carries rhs along, so both give the same bits.
    """
    m, r = factors.shape[0], rhs.shape[1]
    for k in range(m):
        p = pivots[k]
        if p != k:
            for j in range(r):
                rhs[k, j], rhs[p, j] = rhs[p, j], rhs[k, j]
    for k in range(m):
        for i in range(k + 1, m):
            factor = factors[i, k]
            for j in range(r):
                rhs[i, j] -= factor * rhs[k, j]
    for k in range(m - 1, -1, -1):
        for j in range(r):
            value = rhs[k, j]
            for i in range(k + 1, m):
                value -= factors[k, i] * rhs[i, j]
            rhs[k, j] = value / factors[k, k]


@kernel
def newton_correction(factors: np.ndarray, pivots: np.ndarray, c: float, f: np.ndarray, psi: np.ndarray,
                      d: np.ndarray, out: np.ndarray) -> int:
    """BDF's Newton correction dy of (I - c J) dy = c f - psi - d, with the factors of I - c J, into out (n,).

    The right-hand side is c f_i - psi_i - d_i in numpy's order of ``c * f - psi - d`` (the same bits), solved by
    :func:`lu_solve_factored`. Returns 0; NOT_FINITE_F if f is not finite (nothing is solved: Newton's iteration
    stops, as bdf.py's test of f did); NOT_FINITE_RHS if the right-hand side is not (scipy's lu_solve raises then).
    """
    n = f.shape[0]
    for i in range(n):
        if not math.isfinite(f[i]):
            return NOT_FINITE_F
    for i in range(n):
        value = c * f[i] - psi[i] - d[i]
        if not math.isfinite(value):
            return NOT_FINITE_RHS
        out[i] = value
    lu_solve_factored(factors, pivots, out.reshape((n, 1)))
    return 0


@kernel
def _eliminate(matrix: np.ndarray, rhs: np.ndarray) -> bool:
    """Solve matrix X = rhs in place for a 2-D rhs (m, r): rhs becomes X, matrix its LU factors (getrf, getrs).

    Returns False, with the arrays partly overwritten, if a pivot is exactly zero.
    """
    pivots = np.empty(matrix.shape[0], dtype=np.int64)
    if not lu_factor_inplace(matrix, pivots):
        return False
    lu_solve_factored(matrix, pivots, rhs)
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
