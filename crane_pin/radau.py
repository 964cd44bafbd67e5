"""Radau IIA (order 5) whose three stage evaluations per Newton iteration are one batched evaluation.

The 3-stage Radau IIA collocation method (Hairer & Wanner, Solving ODEs II, section IV.8; scipy's ``Radau``, which
this follows step for step: the same simplified Newton iteration on the transformed stage increments W = T^-1 Z
with one real and one complex LU of (mu/h) I - J, the same error estimate, filtered through the real LU, the same
step-size and Jacobian-reuse rules and dense output) solves, per step, for the stage values

    Z_i = h sum_j a_ij f(t + c_i h, y + Z_j),    i = 1, 2, 3.

Each Newton iteration evaluates f at the three stage states (t + c_i h, y + Z_i), which do not depend on each
other: they are independent given the iterate. A batched right-hand side evaluates them together, and for a crane
that costs about 1.5 single evaluations instead of 3 (the pinocchio passes run per state, the numpy glue once for
the batch). With a Jacobian function, f at an accepted step's end point (the next step's start, which the error
estimate needs) joins the next step's first batch (4 states) instead of being a call of its own. Those are the only
differences from scipy's Radau: the iterates, and so the solution, are the same up to the rounding of the batched
evaluation.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.integrate import Radau
from scipy.integrate._ivp import radau as _radau
from scipy.integrate._ivp.common import norm

__all__ = ["StageBatchedRadau", "BatchRhs"]

BatchRhs = Callable[[np.ndarray, np.ndarray], np.ndarray]  # (times (k,), states (k, n)) -> derivatives (k, n)

_C, _E, _T, _TI = _radau.C, _radau.E, _radau.T, _radau.TI
_TI_REAL, _TI_COMPLEX = _radau.TI_REAL, _radau.TI_COMPLEX
_MU_REAL, _MU_COMPLEX = _radau.MU_REAL, _radau.MU_COMPLEX
_NEWTON_MAXITER, _MIN_FACTOR, _MAX_FACTOR = _radau.NEWTON_MAXITER, _radau.MIN_FACTOR, _radau.MAX_FACTOR


class StageBatchedRadau(Radau):
    """scipy's Radau with the stage evaluations of each Newton iteration batched (module docstring).

    Attributes:
        batched_calls: Batched stage evaluations so far (3 states each).
        jacobian_rate: A step whose Newton iteration needed more than 2 iterations and converged slower than this
            rate gets a new Jacobian (scipy's and RADAU5's 1e-3).
    """

    jacobian_rate = 1e-3

    def __init__(self, fun: Callable[[float, np.ndarray], np.ndarray], t0: float, y0: np.ndarray, t_bound: float,
                 *, fun_batch: BatchRhs, **options: Any) -> None:
        """Start the solver.

        Args:
            fun: f(t, y), shape (n,).
            t0: Start time.
            y0: Start state.
            t_bound: End time.
            fun_batch: f of a batch: (times (k,), states (k, n)) -> (k, n).
            **options: scipy Radau's options (rtol, atol, jac, max_step, first_step).
        """
        super().__init__(fun, t0, y0, t_bound, **options)
        self._fun_batch = fun_batch
        self.batched_calls = 0
        self.jac_provided = callable(options.get("jac"))

    def _solve_collocation(self, t: float, y: np.ndarray, h: float, z0: np.ndarray, scale: np.ndarray,
                           lu_real: Any, lu_complex: Any) -> tuple[bool, int, np.ndarray, float | None]:
        """Simplified Newton iteration on the collocation equations (scipy's solve_collocation_system).

        Without f(t, y) yet (the step's start: see :meth:`_step_impl`), the first batch evaluates it too.

        Returns:
            (converged, iterations, Z (3, n), the convergence rate or None).
        """
        state: Any = self
        m_real, m_complex = _MU_REAL / h, _MU_COMPLEX / h
        w = _TI.dot(z0)
        z = z0
        times = t + h * _C
        dw = np.empty_like(w)
        dw_norm_old = None
        rate = None
        for k in range(_NEWTON_MAXITER):
            self.batched_calls += 1
            if state.f is None:  # f at the step's start with the first stages: one batch of 4
                both = np.asarray(self._fun_batch(np.concatenate([[t], times]), np.vstack([y, y + z])), dtype=float)
                state.f, f = both[0], both[1:]
            else:
                f = np.asarray(self._fun_batch(times, y + z), dtype=float)  # the three stages at once
            if not np.all(np.isfinite(f)):
                break
            dw_real = self.solve_lu(lu_real, f.T.dot(_TI_REAL) - m_real * w[0])
            dw_complex = self.solve_lu(lu_complex, f.T.dot(_TI_COMPLEX) - m_complex * (w[1] + 1j * w[2]))
            dw[0], dw[1], dw[2] = dw_real, dw_complex.real, dw_complex.imag
            dw_norm = norm(dw / scale)
            if dw_norm_old is not None:
                rate = dw_norm / dw_norm_old
            if rate is not None and (rate >= 1 or rate ** (_NEWTON_MAXITER - k) / (1 - rate) * dw_norm
                                     > self.newton_tol):
                return False, k + 1, z, rate
            w += dw
            z = _T.dot(w)
            if dw_norm == 0 or rate is not None and rate / (1 - rate) * dw_norm < self.newton_tol:
                return True, k + 1, z, rate
            dw_norm_old = dw_norm
        return False, _NEWTON_MAXITER, z, rate

    def _step_impl(self) -> tuple[bool, str | None]:
        """One step: scipy's Radau._step_impl with the batched collocation solve."""
        state: Any = self  # scipy's solver attributes (untyped)
        t, y = state.t, state.y
        atol, rtol = state.atol, state.rtol
        min_step = 10 * np.abs(np.nextafter(t, state.direction * np.inf) - t)
        if state.h_abs > state.max_step:
            h_abs, h_abs_old, error_norm_old = state.max_step, None, None
        elif state.h_abs < min_step:
            h_abs, h_abs_old, error_norm_old = min_step, None, None
        else:
            h_abs, h_abs_old, error_norm_old = state.h_abs, state.h_abs_old, state.error_norm_old
        jacobian, lu_real, lu_complex = state.J, state.LU_real, state.LU_complex
        current_jac, jac = state.current_jac, state.jac
        rejected = False
        while True:
            if h_abs < min_step:
                return False, state.TOO_SMALL_STEP
            t_new = t + h_abs * state.direction
            if state.direction * (t_new - state.t_bound) > 0:
                t_new = state.t_bound
            h = t_new - t
            h_abs = np.abs(h)
            z0 = np.zeros((3, y.shape[0])) if state.sol is None else state.sol(t + h * _C).T - y
            scale = atol + np.abs(y) * rtol
            converged = False
            while not converged:
                if lu_real is None or lu_complex is None:
                    lu_real = state.lu(_MU_REAL / h * state.I - jacobian)
                    lu_complex = state.lu(_MU_COMPLEX / h * state.I - jacobian)
                converged, n_iter, z, rate = state._solve_collocation(t, y, h, z0, scale, lu_real, lu_complex)
                if not converged:
                    if current_jac:
                        break
                    jacobian = state.jac(t, y, state.f)
                    current_jac = True
                    lu_real = lu_complex = None
            if not converged:
                h_abs *= 0.5
                lu_real = lu_complex = None
                continue
            y_new = y + z[-1]
            f = state.f  # (evaluated with the first batch of the step if it was not known)
            ze = z.T.dot(_E) / h
            error = state.solve_lu(lu_real, f + ze)
            scale = atol + np.maximum(np.abs(y), np.abs(y_new)) * rtol
            error_norm = norm(error / scale)
            safety = 0.9 * (2 * _NEWTON_MAXITER + 1) / (2 * _NEWTON_MAXITER + n_iter)
            if rejected and error_norm > 1:
                error = state.solve_lu(lu_real, state.fun(t, y + error) + ze)
                error_norm = norm(error / scale)
            if error_norm > 1:
                factor = _radau.predict_factor(h_abs, h_abs_old, error_norm, error_norm_old)
                h_abs *= max(_MIN_FACTOR, safety * factor)
                lu_real = lu_complex = None
                rejected = True
                continue
            break
        recompute_jac = jac is not None and n_iter > 2 and rate is not None and rate > state.jacobian_rate
        factor = min(_MAX_FACTOR, safety * _radau.predict_factor(h_abs, h_abs_old, error_norm, error_norm_old))
        if not recompute_jac and factor < 1.2:
            factor = 1
        else:
            lu_real = lu_complex = None
        # f at the new point: with a Jacobian function (which ignores it) it joins the next step's first batch
        f_new = None if state.jac_provided else state.fun(t_new, y_new)
        if recompute_jac:
            jacobian = jac(t_new, y_new, f_new)
            current_jac = True
        elif jac is not None:
            current_jac = False
        state.h_abs_old, state.error_norm_old = state.h_abs, error_norm
        state.h_abs = h_abs * factor
        state.y_old, state.t, state.y, state.f, state.Z = y, t_new, y_new, f_new, z
        state.LU_real, state.LU_complex, state.current_jac, state.J = lu_real, lu_complex, current_jac, jacobian
        state.t_old = t
        state.sol = state._compute_dense_output()
        return True, None
