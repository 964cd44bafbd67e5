"""Static equilibrium of the initial state (PHYSICS.md section 9).

At rest (v = 0, z = 0: friction carries nothing) with the drives at their initial values, the free coordinates
settle where the generalized forces balance:

    r(dq_F) = tau_F(q) - b_F(q) = 0,    b = rnea(q, 0, 0, f_ext)   (gravity minus element forces)

Newton's method with a central finite-difference Jacobian (nF is small: the base and the passive joints) and a
backtracking line search on |r|.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import SolverError
from .system import System

__all__ = ["Equilibrium", "static_equilibrium"]


@dataclass(frozen=True)
class Equilibrium:
    """The result of the static solve.

    Attributes:
        x: The equilibrium state, shape (layout.size,).
        residual: max |r| at the solution [N] or [N m].
        relative_residual: residual / total weight [-].
        iterations: Newton iterations taken.
    """

    x: np.ndarray
    residual: float
    relative_residual: float
    iterations: int


def _jacobian(system: System, dq: np.ndarray, step: float) -> np.ndarray:
    """Central differences of the residual, all 2 nF trial points evaluated as one batch."""
    n = len(dq)
    h = step * np.maximum(1.0, np.abs(dq))
    trial = np.repeat(dq[None, :], 2 * n, axis=0)
    trial[np.arange(n), np.arange(n)] += h
    trial[n + np.arange(n), np.arange(n)] -= h
    r = system.static_residuals(trial)
    return ((r[:n] - r[n:]) / (2.0 * h)[:, None]).T


def static_equilibrium(
    system: System, *, tol: float = 1e-11, max_iter: int = 50, fd_step: float = 1e-7
) -> Equilibrium:
    """Solve the static residual by Newton's method.

    Args:
        system: The system (its reference configuration is the guess).
        tol: Stop when max |r| <= tol * total weight [-].
        max_iter: Newton iteration limit.
        fd_step: Relative finite-difference step of the Jacobian [-].

    Returns:
        The equilibrium state and its residual.

    Raises:
        SolverError: If Newton's method does not converge (no equilibrium near the start: a mechanism that
            cannot hang still, e.g. a free joint without a restoring force).
    """
    x = system.initial_state()
    layout = system.layout
    dq = np.zeros(layout.n_free)
    scale = max(system.weight_scale, 1e-12)
    r = system.static_residuals(dq)[0]
    norm = float(np.max(np.abs(r))) if r.size else 0.0
    iterations = 0
    while norm > tol * scale and iterations < max_iter:
        iterations += 1
        jac = _jacobian(system, dq, fd_step)
        try:
            step = np.linalg.lstsq(jac, -r, rcond=1e-10)[0]  # neutral directions (a load's yaw) stay put
        except np.linalg.LinAlgError as exc:
            raise SolverError(f"static equilibrium: singular Jacobian ({exc})") from None
        factor = 1.0
        while True:
            trial = dq + factor * step
            r_trial = system.static_residuals(trial)[0]
            norm_trial = float(np.max(np.abs(r_trial)))
            if norm_trial < norm or factor < 1e-4:
                break
            factor *= 0.5
        dq, r, norm = trial, r_trial, norm_trial
    if not np.isfinite(norm) or norm > max(tol * scale, 1e-6 * scale):
        raise SolverError(
            f"static equilibrium: no convergence after {iterations} Newton iterations "
            f"(residual {norm:.3g}, {norm / scale:.3g} of the weight)"
        )
    x[layout.dq] = dq
    x = system.closed_state(0.0, x)  # the loops' dependent coordinates, solved
    return Equilibrium(x=x, residual=norm, relative_residual=norm / scale, iterations=iterations)
