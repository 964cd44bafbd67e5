"""Physical checks on plain values: numbers in, a problem text (or None) out.

They know no model, no scenario and no file: the parsers that call them (:mod:`crane_pin.urdf_ext` for URDF
``<inertial>``, :mod:`crane_pin.scenario` for ``[payload]`` and ``[load]``) put the file, the element and the value in
front of the problem. So this module sits below both parsers; :mod:`crane_pin.validation`, which checks a scenario
against its model, sits above them.

- :func:`inertia_problem`: an inertia tensor is that of a body (positive definite, principal moments satisfying the
  triangle inequality I_3 <= I_1 + I_2).
- :func:`output_grid_problem`: a run's output samples can be counted, held and written (at most ``MAX_SAMPLES``),
  and there is a sample after the start (an output period no longer than the run).
- :func:`step_count_problem`: a step limit (rk4's dt, the adaptive methods' max_step) lets the run finish in at
  most ``MAX_STEPS`` steps.
- :func:`rtol_problem`: a relative tolerance that float64 steps can meet (``RTOL_FLOOR``).
- :func:`mass_ratio_problem`: a payload a crane can lift: at most ``MAX_MASS_RATIO`` times the crane's own mass.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = [
    "inertia_problem",
    "output_grid_problem",
    "step_count_problem",
    "rtol_problem",
    "mass_ratio_problem",
    "size_text",
    "TRIANGLE_TOLERANCE",
    "GRID_TOLERANCE",
    "MAX_SAMPLES",
    "MAX_STEPS",
    "RTOL_FLOOR",
    "MAX_MASS_RATIO",
]

TRIANGLE_TOLERANCE = 1e-9
"""Relative slack of the triangle inequality I_3 <= (I_1 + I_2) (1 + tol): decimal rounding of a thin rod's moments."""

GRID_TOLERANCE = 1e-9
"""Slack of the output grid [-]: duration x rate within this of an integer counts as that integer (as sample_times)."""

MAX_SAMPLES = 10**8
"""Most output samples of a run: the sample times alone take 0.8 GB of memory, the results 0.1-0.3 TB of disk."""

MAX_STEPS = 10**9
"""Most steps a step limit may force on a run. At the ~50 us of one evaluation, rk4's four per step take 55 h."""

RTOL_FLOOR = 100.0 * float(np.finfo(float).eps)
"""Smallest relative tolerance [-]: 100 machine epsilons, below which no float64 step meets it (scipy's floor)."""

MAX_MASS_RATIO = 1e6
"""Largest payload over the crane's own mass [-]: no crane lifts a million times its weight, and far above it the
mass matrix cannot hold both in float64's 16 digits (1e30 kg on the forest crane: "not positive definite")."""


def inertia_problem(inertia: Sequence[float]) -> str | None:
    """Why an inertia is not that of a body, or None if it is.

    A body's inertia about its centre of mass is positive definite, and its principal moments satisfy the triangle
    inequalities I_a <= I_b + I_c (each moment is an integral of r^2 - r_a^2, r_a^2 <= r_b^2 + r_c^2 ...).

    Args:
        inertia: (ixx, iyy, izz, ixy, ixz, iyz) [kg m^2].

    Returns:
        A short problem text naming the principal moments, or None.
    """
    ixx, iyy, izz, ixy, ixz, iyz = (float(value) for value in inertia)
    matrix = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    if not np.all(np.isfinite(matrix)):
        return "must be finite"
    moments = np.linalg.eigvalsh(matrix)  # ascending
    shown = ", ".join(f"{m:.6g}" for m in moments)
    if not moments[0] > 0.0:
        return f"not positive definite (principal moments {shown})"
    if moments[2] > (moments[0] + moments[1]) * (1.0 + TRIANGLE_TOLERANCE):
        return f"violates the triangle inequality I3 <= I1 + I2 of the principal moments ({shown})"
    return None


def _count(value: float) -> str:
    """A count for a message: ``2e+13``, or ``more than 1e308`` beyond the largest float."""
    return f"{value:.3g}" if math.isfinite(value) else "more than 1e308"


def _power(limit: float) -> str:
    """A power of ten for a message: ``1e8``."""
    return f"1e{round(math.log10(limit))}"


def size_text(size: float) -> str:
    """Bytes as a short text: ``2.1 GB`` (``more than 1e308 B`` beyond the largest float)."""
    if not math.isfinite(size):
        return "more than 1e308 B"
    for unit in ("B", "kB", "MB", "GB", "TB"):
        if abs(size) < 1000.0 or unit == "TB":
            return f"{size:.3g} {unit}"
        size /= 1000.0
    return f"{size:.3g} TB"


def output_grid_problem(duration: float, rate: float) -> str | None:
    """Why a run's output grid cannot be, or None: too many samples, or none after the start.

    The samples are at t = 0, 1/rate, ... up to the duration: floor(duration rate) + 1 of them.

    Args:
        duration: Simulated time [s], > 0.
        rate: Output samples per second [Hz], > 0.

    Returns:
        A short problem text naming the count or the period, or None.
    """
    intervals = duration * rate  # inf when it overflows
    if not intervals + 1.0 <= MAX_SAMPLES:
        return (
            f"{_count(intervals + 1.0)} output samples, more than {_power(MAX_SAMPLES)} (their times alone would take "
            f"{size_text(8.0 * intervals)} of memory); lower output_rate or duration"
        )
    if intervals < 1.0 - GRID_TOLERANCE:
        return (
            f"the output period 1/output_rate = {1.0 / rate:.6g} s is longer than the run: no sample after its start "
            f"(raise output_rate to at least {1.0 / duration:.6g} Hz)"
        )
    return None


def step_count_problem(duration: float, step: float) -> str | None:
    """Why a run cannot finish with steps of at most ``step``, or None.

    Args:
        duration: The time the steps must cover [s], > 0.
        step: The largest step [s], > 0 (rk4's dt, an adaptive method's max_step).

    Returns:
        A short problem text naming the step count, or None.
    """
    steps = duration / step  # inf when it overflows
    if not steps <= MAX_STEPS:
        return (
            f"{_count(steps)} steps over {duration:.6g} s, more than {_power(MAX_STEPS)}: the run cannot finish "
            f"({_power(MAX_STEPS)} steps already take days); give a step of at least {duration / MAX_STEPS:.3g} s"
        )
    return None


def rtol_problem(rtol: float) -> str | None:
    """Why a relative tolerance cannot be met, or None.

    Args:
        rtol: The adaptive methods' relative tolerance [-], > 0.

    Returns:
        A short problem text naming the floor, or None.
    """
    if rtol < RTOL_FLOOR:
        return (
            f"below {RTOL_FLOOR:.3g}, the smallest relative tolerance a float64 step can meet (100 machine "
            "epsilons); give at least that"
        )
    return None


def mass_ratio_problem(mass: float, crane_mass: float) -> str | None:
    """Why a payload is no load for a crane of ``crane_mass``, or None.

    Args:
        mass: The payload's mass [kg], >= 0.
        crane_mass: The crane's own mass [kg].

    Returns:
        A short problem text naming the ratio, or None.
    """
    if crane_mass > 0.0 and mass > MAX_MASS_RATIO * crane_mass:
        return (
            f"{mass / crane_mass:.3g} times the crane's own mass ({crane_mass:.6g} kg), more than "
            f"{_power(MAX_MASS_RATIO)}: no crane lifts that (and far above it, float64 cannot factor a mass "
            "matrix that holds both)"
        )
    return None
