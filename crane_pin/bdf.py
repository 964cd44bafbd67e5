"""Variable-order BDF (NDF) for the stiff cycles: scipy's algorithm, stepped without scipy's import and overhead.

The method is scipy.integrate.BDF's, step for step (Shampine & Reichelt, "The MATLAB ODE suite", SIAM J. Sci.
Comput. 18, 1997; Byrne & Hindmarsh, ACM TOMS 1, 1975): the numerical differentiation formulas of orders 1 to 5,
with kappa = (0, -0.1850, -1/9, -0.0823, -0.0415), a quasi-constant step size whose changes rescale the backward
differences D, Newton's iteration on (I - c J) dy = c f - psi - d with c = h / alpha_k (at most 4 iterations, the
rate test of Hairer & Wanner), the error estimate error_const_k d, and the order chosen among k - 1, k, k + 1 after
k + 1 steps of equal size. The same decisions in the same order give the same steps as scipy's (tests/test_bdf.py).

Two things differ, neither in the arithmetic of a step:

- the Newton matrix is factored and solved by the core's LU kernels (crane_pin/dynamics/linalg.py: partial
  pivoting, as LAPACK's getrf/getrs, 1-5 us for the 25 states of the forest crane against 7-17 us through
  scipy.linalg's wrappers);
- it is crane-pin's module, so a bdf run never imports scipy.integrate (0.2-0.25 s of a process's start-up, on
  top of the scipy.linalg that numba imports anyway), and the step's loop skips the generic solver's wrappers.

The interface is the part of scipy's OdeSolver that :class:`crane_pin.integrators.ScipyStepper` uses: ``step()``
(returns a message on failure), ``dense_output()``, and ``t``, ``y``, ``t_old``, ``t_bound``, ``status``,
``h_abs``, ``fun``, ``njev``, ``nlu``.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Any

import numpy as np

from .dynamics.linalg import NOT_FINITE_F, lu_factor_inplace, lu_solve_factored, newton_correction

__all__ = ["BDF", "BdfDenseOutput", "OneStepSolver", "initial_step", "rms_norm"]

MAX_ORDER = 5
NEWTON_MAXITER = 4
MIN_FACTOR = 0.2  # smallest step-size factor after a rejected step
MAX_FACTOR = 10.0  # largest step-size factor after an order decision
EPS = float(np.finfo(float).eps)
TOO_SMALL_STEP = "Required step size is less than spacing between numbers."

_KAPPA = np.array([0, -0.1850, -1 / 9, -0.0823, -0.0415, 0])
_GAMMA = np.hstack((0, np.cumsum(1 / np.arange(1, MAX_ORDER + 1))))  # gamma_k = sum_{j <= k} 1/j
_ALPHA = (1 - _KAPPA) * _GAMMA
_ERROR_CONST = _KAPPA * _GAMMA + 1 / np.arange(1, MAX_ORDER + 2)


def rms_norm(x: np.ndarray) -> float:
    """The RMS norm sqrt(x.x / n) of a C-contiguous array of any shape, as scipy's (np.linalg.norm(x) / sqrt(n)).

    The same operations as numpy's norm of the flattened array (one dot, one sqrt): the same bits.
    """
    x = x.ravel()
    return math.sqrt(float(x.dot(x))) / x.size**0.5


def initial_step(fun: Callable[[float, np.ndarray], np.ndarray], t0: float, y0: np.ndarray, f0: np.ndarray,
                 t_bound: float, max_step: float, rtol: float, atol: float | np.ndarray, order: int) -> float:
    """The first step of a method whose error is O(h^(order + 1)) (Hairer, Norsett & Wanner I, II.4; scipy's).

    h0 = 0.01 |y0| / |f0| (in the norm of the tolerances' scale), h1 = (0.01 / max(|f0|, |f1 - f0| / h0))^(1 / (order
    + 1)) from the change of f over an Euler step h0, and the step is min(100 h0, h1, the interval, max_step) [s].
    The same arithmetic as scipy's select_initial_step (forward in time).
    """
    interval = t_bound - t0
    if y0.size == 0:
        return math.inf
    if interval == 0.0:
        return 0.0
    scale = atol + np.abs(y0) * rtol
    d0, d1 = rms_norm(y0 / scale), rms_norm(f0 / scale)
    h0 = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
    h0 = min(h0, interval)
    f1 = np.asarray(fun(t0 + h0, y0 + h0 * f0), dtype=float)
    d2 = rms_norm((f1 - f0) / scale) / h0
    h1 = max(1e-6, h0 * 1e-3) if d1 <= 1e-15 and d2 <= 1e-15 else (0.01 / max(d1, d2)) ** (1 / (order + 1))
    return min(100 * h0, h1, interval, max_step)


def _difference_matrix(order: int, factor: float) -> np.ndarray:
    """R of a step-size change by factor: the backward differences of order <= order rescale as R U."""
    i = np.arange(1, order + 1)[:, None]
    j = np.arange(1, order + 1)
    m = np.zeros((order + 1, order + 1))
    m[1:, 1:] = (i - 1 - factor * j) / i
    m[0] = 1
    return np.cumprod(m, axis=0)


_UNIT = [_difference_matrix(order, 1) for order in range(MAX_ORDER + 1)]  # U = R(order, 1), constant


def _change_differences(d: np.ndarray, order: int, factor: float) -> None:
    """Rescale the differences D[:order + 1] in place to a step size changed by factor."""
    ru = _difference_matrix(order, factor).dot(_UNIT[order])
    d[: order + 1] = np.dot(ru.T, d[: order + 1])


class BdfDenseOutput:
    """The interpolating polynomial of the last step: y(t) = D_0 + sum_j D_j prod_{i<j} (t - t_i) / ((i + 1) h)."""

    def __init__(self, t_old: float, t: float, h: float, order: int, differences: np.ndarray) -> None:
        self.t_old, self.t = t_old, t
        self.order = order
        self.t_shift = t - h * np.arange(order)
        self.denom = h * (1 + np.arange(order))
        self.D = differences

    def __call__(self, t: Any) -> np.ndarray:
        """The states at times t: shape (n,) for a scalar t, (n, len(t)) for an array."""
        t = np.asarray(t, dtype=float)
        if t.ndim == 0:
            p = np.cumprod((t - self.t_shift) / self.denom)
            return np.dot(self.D[1:].T, p) + self.D[0]
        p = np.cumprod((t - self.t_shift[:, None]) / self.denom[:, None], axis=0)
        y = np.dot(self.D[1:].T, p)
        y += self.D[0, :, None]
        return y


class OneStepSolver(ABC):
    """What scipy's OdeSolver.step does around a method's ``_step_impl``: the status and the end of the interval.

    The one-step solvers of crane-pin (:class:`BDF`, crane_pin.radau.StageBatchedRadau) set ``t``, ``t_bound``,
    ``t_old``, ``n`` and ``status`` and implement ``_step_impl() -> (success, message)``.
    """

    t: float
    t_bound: float
    t_old: float | None
    n: int
    status: str

    @abstractmethod
    def _step_impl(self) -> tuple[bool, str | None]:
        """The method's step from (t, y): (success, None or the reason of a failure); t, y and t_old move on."""

    def step(self) -> str | None:
        """One step (scipy's OdeSolver.step): None, or the reason of a failure with status 'failed'."""
        if self.status != "running":
            raise RuntimeError("Attempt to step on a failed or finished solver.")
        if self.n == 0 or self.t == self.t_bound:
            self.t_old, self.t, self.status = self.t, self.t_bound, "finished"
            return None
        t = self.t
        success, message = self._step_impl()
        if not success:
            self.status = "failed"
        else:
            self.t_old = t
            if self.t - self.t_bound >= 0:
                self.status = "finished"
        return message


class BDF(OneStepSolver):
    """Implicit variable-order BDF (NDF) with a user Jacobian, dense matrices (module docstring)."""

    def __init__(self, fun: Callable[[float, np.ndarray], np.ndarray], t0: float, y0: np.ndarray, t_bound: float,
                 *, jac: Callable[[float, np.ndarray], np.ndarray], rtol: float = 1e-3,
                 atol: float | np.ndarray = 1e-6, max_step: float = math.inf,
                 first_step: float | None = None) -> None:
        """Start at (t0, y0).

        Args:
            fun: Right-hand side f(t, y) -> (n,).
            t0: Start time [s].
            y0: Start state (n,).
            t_bound: End time [s] (> t0).
            jac: Jacobian df/dy (t, y) -> (n, n).
            rtol: Relative tolerance (at least 100 eps).
            atol: Absolute tolerance, scalar or (n,), >= 0.
            max_step: Largest step [s].
            first_step: First step [s], or None: the starting step of Hairer, Norsett & Wanner (I, II.4).
        """
        self.t, self.t_bound = float(t0), float(t_bound)
        self.t_old: float | None = None
        self.y = np.array(y0, dtype=float)
        self.n = self.y.size
        if t_bound < t0:
            raise ValueError(f"t_bound={t_bound!r} must not lie before t0={t0!r}")
        self.fun = fun
        self.status = "running"
        self.njev = self.nlu = 0
        if not max_step > 0:
            raise ValueError("`max_step` must be positive.")
        self.max_step = max_step
        self.rtol = max(float(rtol), 100 * EPS)
        self.atol = np.asarray(atol, dtype=float)
        if self.atol.ndim > 0 and self.atol.shape != (self.n,):
            raise ValueError("`atol` has wrong shape.")
        if np.any(self.atol < 0):
            raise ValueError("`atol` must be positive.")
        f = np.asarray(fun(self.t, self.y), dtype=float)
        if first_step is None:
            self.h_abs = initial_step(self.fun, self.t, self.y, f, self.t_bound, self.max_step, self.rtol,
                                      self.atol, order=1)
        else:
            if not 0 < first_step <= t_bound - t0:
                raise ValueError(f"first_step={first_step!r} must be positive and within the interval")
            self.h_abs = float(first_step)
        self.newton_tol = max(10 * EPS / self.rtol, min(0.03, self.rtol**0.5))
        self.jac = jac
        self.J = np.asarray(jac(self.t, self.y), dtype=float)
        self.njev += 1
        if self.J.shape != (self.n, self.n):
            raise ValueError(f"`jac` is expected to have shape {(self.n, self.n)}, but actually has {self.J.shape}.")
        self.I = np.identity(self.n)
        self.D = np.empty((MAX_ORDER + 3, self.n))
        self.D[0] = self.y
        self.D[1] = f * self.h_abs
        self.order = 1
        self.n_equal_steps = 0
        self.LU: tuple[np.ndarray, np.ndarray] | None = None

    # ---------------------------------------------------------------------------------------------- linear algebra
    def lu(self, matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Factor the Newton matrix in place (a non-finite one raises ValueError, as scipy's lu_factor)."""
        self.nlu += 1
        if not np.isfinite(matrix).all():
            raise ValueError("array must not contain infs or NaNs")
        pivots = np.empty(self.n, dtype=np.int64)
        if not lu_factor_inplace(matrix, pivots):  # singular: solutions of nan, as LAPACK's inf/nan, which Newton's
            matrix[:] = np.nan  # test rejects (the step is halved)
        return matrix, pivots

    @staticmethod
    def solve_lu(factors: tuple[np.ndarray, np.ndarray], rhs: np.ndarray) -> np.ndarray:
        """Solve with the factors, in place of rhs (a non-finite rhs raises ValueError, as scipy's lu_solve)."""
        if not np.isfinite(rhs).all():
            raise ValueError("array must not contain infs or NaNs")
        lu_solve_factored(factors[0], factors[1], rhs.reshape(-1, 1))
        return rhs

    def _newton(self, t_new: float, y_predict: np.ndarray, c: float, psi: np.ndarray,
                factors: tuple[np.ndarray, np.ndarray], scale: np.ndarray) -> tuple[bool, int, np.ndarray, np.ndarray]:
        """Newton's iteration of the step: (converged, iterations, y_new, d = y_new - y_predict)."""
        d = np.zeros(self.n)
        y = y_predict.copy()
        dy_norm_old = None
        converged = False
        tol = self.newton_tol
        matrix, pivots = factors
        k = 0
        for k in range(NEWTON_MAXITER):  # noqa: B007 (k counts the iterations after the loop)
            f = np.asarray(self.fun(t_new, y), dtype=float)
            dy = np.empty(self.n)
            code = newton_correction(matrix, pivots, c, f, psi, d, dy)  # dy of (I - c J) dy = c f - psi - d
            if code == NOT_FINITE_F:
                break
            if code:  # (scipy's lu_solve's check)
                raise ValueError("array must not contain infs or NaNs")
            dy_norm = rms_norm(dy / scale)
            rate = None if dy_norm_old is None else dy_norm / dy_norm_old
            if rate is not None and (rate >= 1 or rate ** (NEWTON_MAXITER - k) / (1 - rate) * dy_norm > tol):
                break
            y += dy
            d += dy
            if dy_norm == 0 or rate is not None and rate / (1 - rate) * dy_norm < tol:
                converged = True
                break
            dy_norm_old = dy_norm
        return converged, k + 1, y, d

    # ---------------------------------------------------------------------------------------------- stepping
    def _step_impl(self) -> tuple[bool, str | None]:
        t, D, max_step = self.t, self.D, self.max_step
        min_step = 10 * abs(math.nextafter(t, math.inf) - t)
        if self.h_abs > max_step:
            h_abs = max_step
            _change_differences(D, self.order, max_step / self.h_abs)
            self.n_equal_steps = 0
        elif self.h_abs < min_step:
            h_abs = min_step
            _change_differences(D, self.order, min_step / self.h_abs)
            self.n_equal_steps = 0
        else:
            h_abs = self.h_abs
        atol, rtol, order = self.atol, self.rtol, self.order
        J, factors = self.J, self.LU
        current_jac = False
        while True:
            if h_abs < min_step:
                return False, TOO_SMALL_STEP
            t_new = t + h_abs
            if t_new - self.t_bound > 0:
                t_new = self.t_bound
                _change_differences(D, order, abs(t_new - t) / h_abs)
                self.n_equal_steps = 0
                factors = None
            h = t_new - t
            h_abs = abs(h)
            y_predict = np.add.reduce(D[: order + 1], axis=0)  # (np.sum's reduction without its wrapper)
            scale = atol + rtol * np.abs(y_predict)
            psi = np.dot(D[1 : order + 1].T, _GAMMA[1 : order + 1]) / _ALPHA[order]
            converged = False
            c = h / _ALPHA[order]
            while not converged:
                if factors is None:
                    factors = self.lu(self.I - c * J)
                converged, n_iter, y_new, d = self._newton(t_new, y_predict, c, psi, factors, scale)
                if not converged:
                    if current_jac:
                        break
                    J = np.asarray(self.jac(t_new, y_predict), dtype=float)
                    self.njev += 1
                    factors = None
                    current_jac = True
            if not converged:
                h_abs *= 0.5
                _change_differences(D, order, 0.5)
                self.n_equal_steps = 0
                factors = None
                continue
            safety = 0.9 * (2 * NEWTON_MAXITER + 1) / (2 * NEWTON_MAXITER + n_iter)
            scale = atol + rtol * np.abs(y_new)
            error_norm = rms_norm(_ERROR_CONST[order] * d / scale)
            if error_norm > 1:
                factor = max(MIN_FACTOR, safety * error_norm ** (-1 / (order + 1)))
                h_abs *= factor
                _change_differences(D, order, factor)
                self.n_equal_steps = 0  # (Newton converged: the factors stay)
                continue
            break
        self.n_equal_steps += 1
        self.t, self.y, self.h_abs, self.J, self.LU = t_new, y_new, h_abs, J, factors
        # D^{j+1} y_n = D^j y_n - D^j y_{n-1}, with d = D^{k+1} y_n
        D[order + 2] = d - D[order + 1]
        D[order + 1] = d
        for i in reversed(range(order + 1)):
            D[i] += D[i + 1]
        if self.n_equal_steps < order + 1:
            return True, None
        error_m_norm = rms_norm(_ERROR_CONST[order - 1] * D[order] / scale) if order > 1 else math.inf
        error_p_norm = rms_norm(_ERROR_CONST[order + 1] * D[order + 2] / scale) if order < MAX_ORDER else math.inf
        error_norms = np.array([error_m_norm, error_norm, error_p_norm])
        with np.errstate(divide="ignore"):
            factors_h = error_norms ** (-1 / np.arange(order, order + 3))
        order += int(np.argmax(factors_h)) - 1
        self.order = order
        factor = min(MAX_FACTOR, safety * float(np.max(factors_h)))
        self.h_abs *= factor
        _change_differences(D, order, factor)
        self.n_equal_steps = 0
        self.LU = None
        return True, None

    def dense_output(self) -> BdfDenseOutput:
        """The interpolant of the last step (after at least one step)."""
        if self.t_old is None:
            raise RuntimeError("Dense output is available after a successful step was made.")
        return BdfDenseOutput(self.t_old, self.t, self.h_abs, self.order, self.D[: self.order + 1].copy())
