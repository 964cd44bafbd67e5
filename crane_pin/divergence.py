"""Telling a diverged solver from what the crane did: RK4's stability limit for the crane's mechanical modes.

RK4 applied to y' = lambda y multiplies y in each step h by the stability polynomial

    R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24,   z = lambda h,

and is stable where |R(z)| <= 1: up to |z| = 2.785 on the negative real axis and 2 sqrt(2) = 2.828 on the imaginary
axis (Hairer & Wanner, Solving ODE II, section IV.2). For the crane, lambda are the eigenvalues of the Jacobian of
the mechanical states (the free coordinates and their velocities) at the start state; the bristle states are left
out, since rk4 integrates their stiff relaxation exponentially. A step dt above the smallest limit h_max of those
modes grows the fastest one by |R| > 1 a step, so whatever then stops the run (a joint reaching its limit, a
non-finite state) is the solver's doing, not the crane's.
"""

from __future__ import annotations

import numpy as np

from .system import System

__all__ = ["rk4_amplification", "rk4_stable_step", "rk4_diagnosis", "STABILITY_SLACK"]

STABILITY_SLACK = 1e-9
"""|R| up to 1 + this counts as stable: on the imaginary axis |R| = 1 - y^6/144 + ... rounds to 1 for small y."""

_RADII = np.linspace(0.0, 3.0, 30_001)[1:]  # |z| along a ray; the stability region lies inside |z| < 3


def rk4_amplification(z: np.ndarray) -> np.ndarray:
    """|R(z)|, the growth of a mode per RK4 step (module docstring).

    Args:
        z: lambda h, any shape (complex).

    Returns:
        |R(z)|, the same shape.
    """
    z = np.asarray(z, dtype=complex)
    return np.abs(1.0 + z * (1.0 + z * (0.5 + z * (1.0 / 6.0 + z / 24.0))))


def rk4_stable_step(eigenvalues: np.ndarray) -> tuple[float, complex | None]:
    """The largest step [s] for which RK4 keeps every decaying or oscillating mode from growing, and its mode.

    Modes that grow by themselves (Re lambda > 0: no step makes them decay) and rigid modes (lambda = 0) set no
    limit. The limit of one mode is the first |z| along its ray lambda / |lambda| where |R(z)| > 1, to 1e-4.

    Args:
        eigenvalues: lambda [1/s], shape (n,).

    Returns:
        (h_max [s], the mode lambda [1/s] that sets it), or (inf, None) when no mode limits the step.
    """
    values = np.asarray(eigenvalues, dtype=complex).reshape(-1)
    size = np.abs(values)
    limiting = values[(size > 0.0) & (values.real <= STABILITY_SLACK * size)]
    best, mode = float("inf"), None
    for value in limiting:
        growth = rk4_amplification(value / abs(value) * _RADII)
        unstable = np.flatnonzero(growth > 1.0 + STABILITY_SLACK)
        if unstable.size:
            step = float(_RADII[unstable[0] - 1] if unstable[0] else 0.0) / abs(value)
            if step < best:
                best, mode = step, complex(value)
    return best, mode


def rk4_diagnosis(system: System, t0: float, x0: np.ndarray, dt: float) -> str | None:
    """Why an rk4 run failed, when the reason is its step: dt above RK4's stability limit at the start state.

    Args:
        system: The system of the run.
        t0: The start time [s].
        x0: The start state.
        dt: rk4's step [s].

    Returns:
        ``rk4 diverged: dt=... s is above its stability limit ...`` (one line), or None when dt is within the limit
        (then the failure has another cause) or the limit cannot be computed.
    """
    layout = system.layout
    mechanical = slice(layout.dq.start, layout.v.stop)
    try:
        jacobian = np.asarray(system.jacobian(float(t0), np.asarray(x0, dtype=float)))[mechanical, mechanical]
        eigenvalues = np.linalg.eigvals(jacobian)
    except (ArithmeticError, ValueError, RuntimeError, np.linalg.LinAlgError):
        return None
    if not np.all(np.isfinite(eigenvalues)):
        return None
    limit, mode = rk4_stable_step(eigenvalues)
    if mode is None or dt <= limit:
        return None
    growth = float(rk4_amplification(np.array(mode * dt)))
    return (
        f"rk4 diverged: dt={dt:g} s is above its stability limit {limit:.3g} s for the crane's fastest mechanical "
        f"mode at the start (|lambda| = {abs(mode):.4g} 1/s, {abs(mode.imag) / (2.0 * np.pi):.3g} Hz; it grows "
        f"{growth:.3g}x a step), so what stopped the run is the solver's, not the crane's: give solver.dt below "
        f"{limit:.3g} s"
    )
