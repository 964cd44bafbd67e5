"""The state vector's layout and the evaluation counters."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

__all__ = ["StateLayout", "EvaluationStats"]


@dataclass(frozen=True)
class StateLayout:
    """Slices of the state vector x = [dq_F, v_F, z, s, (N_lag), E_dissipated, W_drives, dq_D].

    The slices are computed once, on first use (the evaluations read them often).

    Attributes:
        n_free: Number of free coordinates nF.
        n_friction: Number of friction joints nf.
        lagged: Whether the lagged normal forces are states.
        n_dependent: Number of the loops' dependent coordinates nD.
        n_slip: Number of pad slip states (2 per unilateral support: world x, y).
    """

    n_free: int
    n_friction: int
    lagged: bool
    n_dependent: int = 0
    n_slip: int = 0

    @cached_property
    def dq(self) -> slice:
        """Configuration increments of the free coordinates."""
        return slice(0, self.n_free)

    @cached_property
    def v(self) -> slice:
        """Velocities of the free coordinates."""
        return slice(self.n_free, 2 * self.n_free)

    @cached_property
    def z(self) -> slice:
        """LuGre bristle states [m]."""
        return slice(2 * self.n_free, 2 * self.n_free + self.n_friction)

    @cached_property
    def slip(self) -> slice:
        """How far the contact patches of the unilateral supports have slid, (x, y) per support [m]."""
        return slice(self.z.stop, self.z.stop + self.n_slip)

    @cached_property
    def differentiated(self) -> int:
        """Number of leading states that the derivative depends on (the Jacobian's columns)."""
        return self.slip.stop

    @cached_property
    def normal(self) -> slice:
        """Lagged normal forces [N] (empty unless lagged)."""
        start = self.slip.stop
        return slice(start, start + (self.n_friction if self.lagged else 0))

    @cached_property
    def dissipated(self) -> int:
        """Index of the dissipated energy [J] (friction work and dampers)."""
        return self.normal.stop

    @cached_property
    def drive_work(self) -> int:
        """Index of the work done by the drives [J]."""
        return self.normal.stop + 1

    @cached_property
    def dependent(self) -> slice:
        """Start values of the loops' dependent coordinates (their Newton guess)."""
        start = self.normal.stop + 2
        return slice(start, start + self.n_dependent)

    @cached_property
    def size(self) -> int:
        """Length of x."""
        return self.dependent.stop

    @cached_property
    def offsets(self) -> np.ndarray:
        """The layout for the kernels (int64).

        [nF, z start, nf, slip start, n_slip, N_lag start, n_lag, E_dissipated, W_drives, dq_D start, nD].
        """
        normal = self.normal
        return np.array([self.n_free, self.z.start, self.n_friction, self.slip.start, self.n_slip, normal.start,
                         normal.stop - normal.start, self.dissipated, self.drive_work, self.dependent.start,
                         self.n_dependent], dtype=np.int64)


class EvaluationStats:
    """Counters of the right-hand side (solver statistics in the results file).

    The friction loop's counters are one array that its kernels add to (friction_loop.tally_counts): friction =
    [iterations, the most iterations of one evaluation, trial states without a fixed point, the largest change].
    """

    def __init__(self) -> None:
        self.evaluations = 0
        self.friction = np.zeros(4)

    @property
    def friction_iterations(self) -> int:
        """Iterations of the friction loop's fixed point (and Newton steps), summed over the evaluations."""
        return int(self.friction[0])

    @property
    def friction_max_iterations(self) -> int:
        """The most iterations of one evaluation."""
        return int(self.friction[1])

    @property
    def friction_unconverged(self) -> int:
        """Trial states without a fixed point (given the frictionless normal forces)."""
        return int(self.friction[2])

    @property
    def friction_max_residual(self) -> float:
        """The largest last change of the fixed point (relative)."""
        return float(self.friction[3])

    def as_dict(self) -> dict[str, Any]:
        """The counters as a plain dict."""
        return {"evaluations": self.evaluations, "friction_iterations": self.friction_iterations,
                "friction_max_iterations": self.friction_max_iterations,
                "friction_unconverged": self.friction_unconverged, "friction_max_residual": self.friction_max_residual}
