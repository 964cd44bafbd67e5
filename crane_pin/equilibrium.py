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

__all__ = ["Equilibrium", "PlatformSupports", "platform_equilibria", "static_equilibrium"]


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


# ---------------------------------------------------------------------------------------------------------------------
# The crane at a fixed configuration on its supports' springs: many equilibria at once (load charts)

PLATFORM_TOL = 1e-10
"""Newton's stop on the scaled residual: forces over the total weight, moments over weight x the supports' span."""
PLATFORM_MAX_ITER = 25
PLATFORM_MAX_TILT = 0.5
"""A Newton iterate tilted further than this [rad] has left the crane's standing branch: no equilibrium."""


def _rotations(phi: np.ndarray) -> np.ndarray:
    """Rodrigues' rotation matrices exp([phi]x), shape (n, 3, 3), of rotation vectors phi (n, 3) [rad]."""
    angle = np.linalg.norm(phi, axis=1)
    small = angle < 1e-8
    safe = np.where(small, 1.0, angle)
    a = np.where(small, 1.0 - angle**2 / 6.0, np.sin(angle) / safe)
    b = np.where(small, 0.5 - angle**2 / 24.0, (1.0 - np.cos(angle)) / safe**2)
    k = np.zeros((len(phi), 3, 3))
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -phi[:, 2], phi[:, 1], -phi[:, 0]
    k[:, 1, 0], k[:, 2, 0], k[:, 2, 1] = phi[:, 2], -phi[:, 1], phi[:, 0]
    return np.eye(3) + a[:, None, None] * k + b[:, None, None] * (k @ k)


@dataclass(frozen=True)
class PlatformSupports:
    """The supports of a crane's base, as the core's support law has them at rest (docs/contact.md).

    At rest (no damping, no slid contact patch) a support at world point r with ground anchor g carries

        f_z = kz delta (unilateral: max(0, kz delta)),   delta = g_z - r_z              [N]
        f_xy = -k_xy (r_xy - g_xy), bounded by mu f_z on a unilateral support            [N]

    Attributes:
        anchors: Ground anchors g = the support points at the reference placement [m], shape (s, 3).
        stiffness: (kx, ky, kz) per support [N/m], shape (s, 3).
        mu: Friction coefficients [-], shape (s,).
        unilateral: Which supports never pull, shape (s,).
    """

    anchors: np.ndarray
    stiffness: np.ndarray
    mu: np.ndarray
    unilateral: np.ndarray

    def forces(self, points: np.ndarray) -> np.ndarray:
        """The support forces on the base [N], shape (n, s, 3), at support points ``points`` (n, s, 3) [m]."""
        e = points - self.anchors
        force = -self.stiffness * e
        f_z = np.where(self.unilateral, np.maximum(force[..., 2], 0.0), force[..., 2])
        tangential = force[..., :2]
        size = np.linalg.norm(tangential, axis=-1)
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = np.where(self.unilateral & (size > self.mu * f_z), self.mu * f_z / np.where(size > 0, size, 1.0),
                             1.0)
        return np.concatenate([tangential * scale[..., None], f_z[..., None]], axis=-1)


def platform_equilibria(
    supports: PlatformSupports,
    gravity: np.ndarray,
    masses: np.ndarray,
    points: np.ndarray,
    guess: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Static equilibria of n rigid cranes (each at its configuration) on the same supports, solved together.

    Each crane is its base with everything on it held where the drives and the closed loops put it, carrying point
    weights m_k g at points c_k (the crane's centre of gravity, the payload at its load point). The base moves by
    the rigid motion x = (u, phi) from its reference placement (u [m], phi a rotation vector [rad], about the
    supports' centroid o): a point a goes to R(phi) (a - o) + o + u. The equilibrium is

        sum_s f_s + sum_k m_k g = 0,   sum_s (r_s - o - u) x f_s + sum_k (c_k - o - u) x m_k g = 0,

    the core's static equilibrium (:func:`static_equilibrium`) of a crane whose only compliance is its supports
    (drives prescribed, loops closed, hanging bodies and a rope's load hanging straight below their pivots).
    Newton's method on all n at once (forward-difference Jacobians, batched), with a backtracking line search.

    Args:
        supports: The supports' law.
        gravity: Gravity [m/s^2], shape (3,).
        masses: The point masses [kg], shape (n, k).
        points: Where they act at the reference placement [m], shape (n, k, 3).
        guess: Start values of x, shape (n, 6) (default: the reference placement sunk by the weight over the
            supports' total vertical stiffness, so that every support starts compressed).

    Returns:
        (x, shape (n, 6); support forces at x [N], shape (n, s, 3); converged, shape (n,): whether an equilibrium
        was found: none past the tipping load).
    """
    n = len(masses)
    origin = supports.anchors.mean(axis=0)
    span = max(float(np.ptp(supports.anchors[:, :2], axis=0).max()), 1e-3)
    weights = masses[..., None] * gravity  # (n, k, 3)
    scale = np.maximum(np.abs(masses).sum(axis=1) * float(np.linalg.norm(gravity)), 1e-12)[:, None]
    lever_points = points - origin
    anchors = supports.anchors - origin

    def residual(x: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        rotation = _rotations(x[:, 3:])
        support_lever = np.einsum("nij,sj->nsi", rotation, anchors)
        force = supports.forces(support_lever + origin + x[:, None, :3])
        weight_lever = np.einsum("nij,nkj->nki", rotation, lever_points[rows])
        total = force.sum(axis=1) + weights[rows].sum(axis=1)
        moment = np.cross(support_lever, force).sum(axis=1) + np.cross(weight_lever, weights[rows]).sum(axis=1)
        return np.concatenate([total, moment / span], axis=1) / scale[rows], force

    if guess is None:
        x = np.zeros((n, 6))
        x[:, 2] = (weights[..., 2].sum(axis=1)) / supports.stiffness[:, 2].sum()  # (g_z < 0: down)
    else:
        x = np.array(guess, dtype=float)
    every = np.arange(n)
    r, force = residual(x, every)
    norm = np.abs(r).max(axis=1)
    active = np.flatnonzero(norm > PLATFORM_TOL)
    step_h = 1e-7
    for _ in range(PLATFORM_MAX_ITER):
        if not len(active):
            break
        xa, ra = x[active], r[active]
        jac = np.empty((len(active), 6, 6))
        for j in range(6):
            trial = xa.copy()
            trial[:, j] += step_h
            jac[:, :, j] = (residual(trial, active)[0] - ra) / step_h
        try:
            step = np.linalg.solve(jac, -ra[..., None])[..., 0]
        except np.linalg.LinAlgError:  # a crane on fewer than three supports somewhere in the batch
            step = -np.einsum("nij,nj->ni", np.linalg.pinv(jac, rcond=1e-12), ra)
        factor = np.ones(len(active))
        improved = np.zeros(len(active), dtype=bool)
        waiting = np.arange(len(active))
        for _ in range(8):  # backtracking: each row takes its first step that lowers its residual
            rows = active[waiting]
            trial = xa[waiting] + factor[waiting, None] * step[waiting]
            rt, ft = residual(trial, rows)
            nt = np.abs(rt).max(axis=1)
            better = nt < norm[rows]
            took = rows[better]
            x[took], r[took], force[took], norm[took] = trial[better], rt[better], ft[better], nt[better]
            improved[waiting[better]] = True
            waiting = waiting[~better]
            if not len(waiting):
                break
            factor[waiting] *= 0.5
        stalled = ~improved
        tilted = np.linalg.norm(x[active, 3:], axis=1) > PLATFORM_MAX_TILT
        active = active[(norm[active] > PLATFORM_TOL) & ~stalled & ~tilted]
    converged = (norm <= PLATFORM_TOL) & (np.linalg.norm(x[:, 3:], axis=1) <= PLATFORM_MAX_TILT)
    return x, force, converged
