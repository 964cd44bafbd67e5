"""Radau IIA (order 5) whose three stage evaluations per Newton iteration are one batched evaluation.

The 3-stage Radau IIA collocation method (Hairer & Wanner, Solving ODEs II, section IV.8; scipy's ``Radau``, which
this follows step for step: the same simplified Newton iteration on the transformed stage increments W = T^-1 Z
with one real and one complex LU of (mu/h) I - J, the same error estimate, filtered through the real LU, the same
step-size and Jacobian-reuse rules and dense output) solves, per step, for the stage values

    Z_i = h sum_j a_ij f(t + c_i h, y + Z_j),    i = 1, 2, 3.

Each Newton iteration evaluates f at the three stage states (t + c_i h, y + Z_i), which do not depend on each
other: they are independent given the iterate. A batched right-hand side evaluates them together, and for a crane
that costs about 1.5 single evaluations instead of 3 (the pinocchio passes run per state, the numpy glue once for
the batch). f at an accepted step's end point (the next step's start, which the error estimate needs) joins the
next step's first batch (4 states) instead of being a call of its own. Those are the only differences from scipy's
Radau in what is evaluated: the iterates, and so the solution, are the same up to the rounding of the batched
evaluation (with the same right-hand side, to the bit: tests/test_integrators.py).

The stepping itself is crane-pin's, as bdf.py's is for BDF: the same arithmetic in the same order as scipy's
(the method's constants are scipy's expressions, the norms the same dot and sqrt, the factorizations and solves
LAPACK's getrf/getrs, which scipy's lu_factor and lu_solve call), without scipy's per-step wrappers (OdeSolver.step,
the norm and dense-output classes, the argument handling of lu_factor/lu_solve) and without importing
scipy.integrate (0.2-0.25 s of a process's start-up).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.linalg.lapack import get_lapack_funcs

from .bdf import OneStepSolver, initial_step, rms_norm

__all__ = ["StageBatchedRadau", "RadauDenseOutput", "BatchRhs", "lapack_factor", "lapack_solve"]

BatchRhs = Callable[[np.ndarray, np.ndarray], np.ndarray]  # (times (k,), states (k, n)) -> derivatives (k, n)

# The method's constants, as scipy.integrate._ivp.radau writes them (the same expressions: the same bits).
_S6 = 6**0.5
_C = np.array([(4 - _S6) / 10, (4 + _S6) / 10, 1])  # the stage times c_i
_E = np.array([-13 - 7 * _S6, -13 + 7 * _S6, -1]) / 3  # the error estimate's weights
_MU_REAL = 3 + 3 ** (2 / 3) - 3 ** (1 / 3)  # the eigenvalues of A^-1: one real, a complex pair
_MU_COMPLEX = 3 + 0.5 * (3 ** (1 / 3) - 3 ** (2 / 3)) - 0.5j * (3 ** (5 / 6) + 3 ** (7 / 6))
_T = np.array([  # A^-1 = T diag(mu) T^-1, with the complex pair as a real 2 x 2 block
    [0.09443876248897524, -0.14125529502095421, 0.03002919410514742],
    [0.25021312296533332, 0.20412935229379994, -0.38294211275726192],
    [1, 1, 0]])
_TI = np.array([
    [4.17871859155190428, 0.32768282076106237, 0.52337644549944951],
    [-4.17871859155190428, -0.32768282076106237, 0.47662355450055044],
    [0.50287263494578682, -2.57192694985560522, 0.59603920482822492]])
_TI_REAL = _TI[0]
_TI_COMPLEX = _TI[1] + 1j * _TI[2]
_P = np.array([  # the collocation polynomial's coefficients (dense output)
    [13 / 3 + 7 * _S6 / 3, -23 / 3 - 22 * _S6 / 3, 10 / 3 + 5 * _S6],
    [13 / 3 - 7 * _S6 / 3, -23 / 3 + 22 * _S6 / 3, 10 / 3 - 5 * _S6],
    [1 / 3, -8 / 3, 10 / 3]])
_NEWTON_MAXITER = 6  # Newton iterations per collocation solve
_MIN_FACTOR = 0.2  # smallest step-size factor after a rejected step
_MAX_FACTOR = 10.0  # largest step-size factor after an accepted one
_EPS = float(np.finfo(float).eps)
TOO_SMALL_STEP = "Required step size is less than spacing between numbers."

_LAPACK: dict[Any, tuple[Any, Any]] = {}  # dtype -> (getrf, getrs)


def _lapack(array: np.ndarray) -> tuple[Any, Any]:
    """LAPACK's getrf and getrs for the array's type (d for float64, z for complex128), as scipy.linalg picks them."""
    pair = _LAPACK.get(array.dtype)
    if pair is None:
        pair = _LAPACK[array.dtype] = get_lapack_funcs(("getrf", "getrs"), (array,))
    return pair


def lapack_factor(matrix: np.ndarray, finite: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """P A = L U of a square matrix by LAPACK's getrf, overwriting it (what scipy's lu_factor returns).

    A singular matrix factors (info > 0, as lu_factor: its solves are then inf or nan, which Newton's test rejects).
    ``finite``: the caller has checked that the matrix is finite.

    Raises:
        ValueError: The matrix is not finite (scipy's check_finite).
    """
    if not finite and not np.isfinite(matrix).all():
        raise ValueError("array must not contain infs or NaNs")
    factor, pivots, _ = _lapack(matrix)[0](matrix, overwrite_a=1)
    return factor, pivots


def lapack_solve(factors: tuple[np.ndarray, np.ndarray], rhs: np.ndarray) -> np.ndarray:
    """The x of A x = rhs with A's :func:`lapack_factor` factors, by LAPACK's getrs (overwriting rhs, as lu_solve).

    Raises:
        ValueError: The right-hand side is not finite (scipy's check_finite).
    """
    if not np.isfinite(rhs).all():
        raise ValueError("array must not contain infs or NaNs")
    x, _ = _lapack(factors[0])[1](factors[0], factors[1], rhs, overwrite_b=1)
    return np.asarray(x)


def _predict_factor(h_abs: float, h_abs_old: float | None, error_norm: float, error_norm_old: float | None) -> float:
    """The step-size factor (error_norm)^-1/4, with Gustafsson's predictive control from the last step's error.

    factor = min(1, h/h_old (err_old/err)^(1/4)) err^(-1/4) (Hairer & Wanner II, IV.8, (8.19)); scipy's
    predict_factor (an error of 0: an infinite factor).
    """
    if error_norm_old is None or h_abs_old is None or error_norm == 0:
        multiplier = 1.0
    else:
        multiplier = h_abs / h_abs_old * (error_norm_old / error_norm) ** 0.25
    return min(1.0, multiplier) * (error_norm**-0.25 if error_norm > 0 else math.inf)


class RadauDenseOutput:
    """The collocation polynomial of the last step: y(t) = y_old + Q (x, x^2, x^3), x = (t - t_old) / h."""

    def __init__(self, t_old: float, t: float, y_old: np.ndarray, q: np.ndarray) -> None:
        self.t_old, self.t, self.h = t_old, t, t - t_old
        self.Q, self.y_old = q, y_old

    def __call__(self, t: Any) -> np.ndarray:
        """The states at times t: shape (n,) for a scalar t, (n, len(t)) for an array."""
        x = (np.asarray(t, dtype=float) - self.t_old) / self.h
        if x.ndim == 0:
            s = float(x)
            y = np.dot(self.Q, np.array([s, s * s, s * s * s]))  # (x, x^2, x^3) as scipy's cumprod forms them
            y += self.y_old
            return y
        powers = np.empty((3, *x.shape))
        powers[0] = x
        np.multiply(x, x, out=powers[1])
        np.multiply(powers[1], x, out=powers[2])
        y = np.dot(self.Q, powers)
        y += self.y_old[:, None]
        return y


class StageBatchedRadau(OneStepSolver):
    """scipy's Radau with the stage evaluations of each Newton iteration batched (module docstring).

    The interface is the part of scipy's OdeSolver that :class:`crane_pin.integrators.ScipyStepper` uses:
    ``step()`` (returns a message on failure), ``dense_output()``, and ``t``, ``y``, ``f``, ``t_old``, ``t_bound``,
    ``status``, ``h_abs``, ``h_abs_old``, ``error_norm_old``, ``fun``, ``njev``, ``nlu``.

    Attributes:
        batched_calls: Batched stage evaluations so far (3 or 4 states each).
        jacobian_rate: A step whose Newton iteration needed more than 2 iterations and converged slower than this
            rate gets a new Jacobian (scipy's and RADAU5's 1e-3).
    """

    jacobian_rate = 1e-3
    TOO_SMALL_STEP = TOO_SMALL_STEP

    def __init__(self, fun: Callable[[float, np.ndarray], np.ndarray], t0: float, y0: np.ndarray, t_bound: float,
                 *, fun_batch: BatchRhs, jac: Callable[[float, np.ndarray], np.ndarray], rtol: float = 1e-3,
                 atol: float | np.ndarray = 1e-6, max_step: float = math.inf,
                 first_step: float | None = None) -> None:
        """Start at (t0, y0) (scipy's Radau.__init__, forward in time, with a dense Jacobian function).

        Args:
            fun: f(t, y), shape (n,).
            t0: Start time [s].
            y0: Start state (n,).
            t_bound: End time [s] (>= t0).
            fun_batch: f of a batch: (times (k,), states (k, n)) -> (k, n).
            jac: The Jacobian df/dy (t, y) -> (n, n).
            rtol: Relative tolerance (at least 100 eps).
            atol: Absolute tolerance, scalar or (n,), >= 0.
            max_step: Largest step [s].
            first_step: First step [s], or None: the starting step of Hairer, Norsett & Wanner (I, II.4).
        """
        if t_bound < t0:
            raise ValueError(f"t_bound={t_bound!r} must not lie before t0={t0!r}")
        if not max_step > 0:
            raise ValueError("`max_step` must be positive.")
        self._fun, self._fun_batch, self._jac = fun, fun_batch, jac
        self.t, self.t_bound = float(t0), float(t_bound)
        self.t_old: float | None = None
        self.y = np.array(y0, dtype=float)
        self.n = self.y.size
        self.status = "running"
        self.nfev = self.njev = self.nlu = self.batched_calls = 0
        self.max_step = max_step
        self.rtol = max(float(rtol), 100 * _EPS)
        self.atol = np.asarray(atol, dtype=float)
        if self.atol.ndim > 0 and self.atol.shape != (self.n,):
            raise ValueError("`atol` has wrong shape.")
        if np.any(self.atol < 0):
            raise ValueError("`atol` must be positive.")
        self.f: np.ndarray | None = self.fun(self.t, self.y)
        if first_step is None:
            self.h_abs = initial_step(self.fun, self.t, self.y, self.f, self.t_bound, max_step, self.rtol, self.atol,
                                      order=3)
        else:
            if not 0 < first_step <= t_bound - t0:
                raise ValueError(f"first_step={first_step!r} must be positive and within the interval")
            self.h_abs = float(first_step)
        self.h_abs_old: float | None = None
        self.error_norm_old: float | None = None
        self.newton_tol = max(10 * _EPS / rtol, min(0.03, rtol**0.5))
        self.sol: RadauDenseOutput | None = None
        self.J = self.jac(self.t, self.y)
        self.I = np.identity(self.n)
        self.current_jac = True
        self.LU_real: tuple[np.ndarray, np.ndarray] | None = None
        self.LU_complex: tuple[np.ndarray, np.ndarray] | None = None
        self.y_old: np.ndarray | None = None
        self.Z: np.ndarray | None = None
        self._negated: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # (J, -J, J's diagonal)

    def fun(self, t: float, y: np.ndarray) -> np.ndarray:
        """f(t, y) as an array of floats, counted in nfev."""
        self.nfev += 1
        return np.asarray(self._fun(t, y), dtype=float)

    def jac(self, t: float, y: np.ndarray) -> np.ndarray:
        """The Jacobian at (t, y), counted in njev."""
        self.njev += 1
        jacobian = np.asarray(self._jac(t, y), dtype=float)
        if jacobian.shape != (self.n, self.n):
            raise ValueError(f"`jac` is expected to have shape {(self.n, self.n)}, but actually has "
                             f"{jacobian.shape}.")
        return jacobian

    def lu(self, matrix: np.ndarray, finite: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """LAPACK's LU of a Newton matrix, in place (:func:`lapack_factor`), counted in nlu."""
        self.nlu += 1
        return lapack_factor(matrix, finite)

    solve_lu = staticmethod(lapack_solve)

    def _factor(self, h: float, jacobian: np.ndarray) -> tuple[tuple[np.ndarray, np.ndarray],
                                                               tuple[np.ndarray, np.ndarray]]:
        """The LUs of the Newton matrices (mu_real / h) I - J and (mu_complex / h) I - J.

        Built from -J (kept per Jacobian) and J's diagonal: the entries of scipy's (mu / h) * I - J exactly (the
        off-diagonal 0 - J_ij, the diagonal mu / h - J_ii, a zero imaginary part off it), with fewer temporaries.
        They are finite if J is (checked once per Jacobian) and their diagonals are.

        Raises:
            ValueError: A matrix is not finite (scipy's lu_factor check).
        """
        if self._negated is None or self._negated[0] is not jacobian:
            if not np.isfinite(jacobian).all():
                raise ValueError("array must not contain infs or NaNs")
            self._negated = (jacobian, np.subtract(0.0, jacobian), jacobian.diagonal().copy())
        _, negated, diagonal = self._negated
        diagonal_real, diagonal_complex = _MU_REAL / h - diagonal, _MU_COMPLEX / h - diagonal
        if not (np.isfinite(diagonal_real).all() and np.isfinite(diagonal_complex).all()):
            raise ValueError("array must not contain infs or NaNs")
        real = negated.copy()
        real.ravel()[:: self.n + 1] = diagonal_real
        complex_ = negated.astype(complex)
        complex_.ravel()[:: self.n + 1] = diagonal_complex
        return self.lu(real, True), self.lu(complex_, True)

    def dense_output(self) -> RadauDenseOutput:
        """The interpolant of the last step (after at least one step)."""
        if self.t_old is None or self.sol is None:
            raise RuntimeError("Dense output is available after a successful step was made.")
        return self.sol

    def _solve_collocation(self, t: float, y: np.ndarray, h: float, z0: np.ndarray, scale: np.ndarray,
                           lu_real: Any, lu_complex: Any) -> tuple[bool, int, np.ndarray, float | None]:
        """Simplified Newton iteration on the collocation equations (scipy's solve_collocation_system).

        Without f(t, y) yet (the step's start: see :meth:`_step_impl`), the first batch evaluates it too.

        Returns:
            (converged, iterations, Z (3, n), the convergence rate or None).
        """
        m_real, m_complex = _MU_REAL / h, _MU_COMPLEX / h
        w = _TI.dot(z0)
        z = z0
        times = t + h * _C
        dw = np.empty_like(w)
        dw_norm_old: float | None = None
        rate: float | None = None
        tol = self.newton_tol
        for k in range(_NEWTON_MAXITER):
            self.batched_calls += 1
            if self.f is None:  # f at the step's start with the first stages: one batch of 4
                both = np.asarray(self._fun_batch(np.concatenate([[t], times]), np.vstack([y, y + z])), dtype=float)
                self.f, f = both[0], both[1:]
            else:
                f = np.asarray(self._fun_batch(times, y + z), dtype=float)  # the three stages at once
            if not np.isfinite(f).all():
                break
            dw[0] = lapack_solve(lu_real, f.T.dot(_TI_REAL) - m_real * w[0])
            dw_complex = lapack_solve(lu_complex, f.T.dot(_TI_COMPLEX) - m_complex * (w[1] + 1j * w[2]))
            dw[1], dw[2] = dw_complex.real, dw_complex.imag
            dw_norm = rms_norm(dw / scale)
            if dw_norm_old is not None:
                rate = dw_norm / dw_norm_old
            if rate is not None and (rate >= 1 or rate ** (_NEWTON_MAXITER - k) / (1 - rate) * dw_norm > tol):
                return False, k + 1, z, rate
            w += dw
            z = _T.dot(w)
            if dw_norm == 0 or rate is not None and rate / (1 - rate) * dw_norm < tol:
                return True, k + 1, z, rate
            dw_norm_old = dw_norm
        return False, _NEWTON_MAXITER, z, rate

    def _step_impl(self) -> tuple[bool, str | None]:
        """One step: scipy's Radau._step_impl with the batched collocation solve."""
        t, y = self.t, self.y
        atol, rtol = self.atol, self.rtol
        min_step = 10 * abs(np.nextafter(t, math.inf) - t)
        if self.h_abs > self.max_step:
            h_abs, h_abs_old, error_norm_old = self.max_step, None, None
        elif self.h_abs < min_step:
            h_abs, h_abs_old, error_norm_old = min_step, None, None
        else:
            h_abs, h_abs_old, error_norm_old = self.h_abs, self.h_abs_old, self.error_norm_old
        lu_real: tuple[np.ndarray, np.ndarray] | None
        lu_complex: tuple[np.ndarray, np.ndarray] | None
        jacobian, lu_real, lu_complex = self.J, self.LU_real, self.LU_complex
        current_jac = self.current_jac
        rejected = False
        while True:
            if h_abs < min_step:
                return False, TOO_SMALL_STEP
            t_new = t + h_abs
            if t_new - self.t_bound > 0:
                t_new = self.t_bound
            h = t_new - t
            h_abs = abs(h)
            z0 = np.zeros((3, y.shape[0])) if self.sol is None else self.sol(t + h * _C).T - y
            scale = atol + np.abs(y) * rtol
            converged = False
            while not converged:
                if lu_real is None or lu_complex is None:
                    lu_real, lu_complex = self._factor(h, jacobian)
                converged, n_iter, z, rate = self._solve_collocation(t, y, h, z0, scale, lu_real, lu_complex)
                if not converged:
                    if current_jac:
                        break
                    jacobian = self.jac(t, y)
                    current_jac = True
                    lu_real = lu_complex = None
            if not converged:
                h_abs *= 0.5
                lu_real = lu_complex = None
                continue
            assert lu_real is not None and self.f is not None
            y_new = y + z[-1]
            f = self.f  # (evaluated with the first batch of the step if it was not known)
            ze = z.T.dot(_E) / h
            error = lapack_solve(lu_real, f + ze)
            scale = atol + np.maximum(np.abs(y), np.abs(y_new)) * rtol
            error_norm = rms_norm(error / scale)
            safety = 0.9 * (2 * _NEWTON_MAXITER + 1) / (2 * _NEWTON_MAXITER + n_iter)
            if rejected and error_norm > 1:
                error = lapack_solve(lu_real, self.fun(t, y + error) + ze)
                error_norm = rms_norm(error / scale)
            if error_norm > 1:
                factor = _predict_factor(h_abs, h_abs_old, error_norm, error_norm_old)
                h_abs *= max(_MIN_FACTOR, safety * factor)
                lu_real = lu_complex = None
                rejected = True
                continue
            break
        recompute_jac = n_iter > 2 and rate is not None and rate > self.jacobian_rate
        factor = min(_MAX_FACTOR, safety * _predict_factor(h_abs, h_abs_old, error_norm, error_norm_old))
        if not recompute_jac and factor < 1.2:
            factor = 1
        else:
            lu_real = lu_complex = None
        # f at the new point (the Jacobian function ignores it) joins the next step's first batch
        if recompute_jac:
            jacobian = self.jac(t_new, y_new)
            current_jac = True
        else:
            current_jac = False
        self.h_abs_old, self.error_norm_old = self.h_abs, error_norm
        self.h_abs = h_abs * factor
        self.y_old, self.t, self.y, self.f, self.Z = y, t_new, y_new, None, z
        self.LU_real, self.LU_complex, self.current_jac, self.J = lu_real, lu_complex, current_jac, jacobian
        self.t_old = t
        self.sol = RadauDenseOutput(t, t_new, y, np.dot(z.T, _P))
        return True, None
