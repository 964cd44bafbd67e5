"""The state vector's layout and the evaluation counters."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

if TYPE_CHECKING:
    from .assembly import Assembly

__all__ = ["StateLayout", "EvaluationStats", "initial_state", "state_from", "state_names"]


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


def initial_state(assembly: Assembly) -> np.ndarray:
    """The state at the reference configuration: dq = 0, the scenario's start velocities, z = 0, shape (n,)."""
    asm = assembly
    x = np.zeros(asm.layout.size)
    for name, value in asm.scenario.initial.v.items():
        idx = asm.crane.joints[name].idx_v
        if idx in asm.free_position:
            x[asm.layout.v.start + asm.free_position[idx]] = float(value)
    return x


def state_from(assembly: Assembly, q: np.ndarray, v: np.ndarray, z: np.ndarray | None = None) -> np.ndarray:
    """The state of a configuration, velocities and bristle states (e.g. a sample of a results file).

    The energy integrals start at 0 and, with the lagged loop, the normal forces at 0 (updated after the first
    step).

    Args:
        assembly: The built system.
        q: Configuration, shape (nq,).
        v: Velocities, shape (nv,).
        z: Bristle states, shape (nf,) (default 0).

    Returns:
        x, shape (layout.size,).
    """
    asm, layout = assembly, assembly.layout
    dq = pin.difference(asm.model, asm.q_ref, np.asarray(q, dtype=float))
    x = np.zeros(layout.size)
    x[layout.dq] = dq[asm.free]
    x[layout.v] = np.asarray(v, dtype=float)[asm.free]
    if z is not None and asm.friction.n:
        x[layout.z] = z
    x[layout.dependent] = dq[asm.dependent]
    return x


def state_names(assembly: Assembly, pad_names: tuple[str, ...]) -> list[str]:
    """A name per state component (solver messages): dq[joint], v[joint], z[joint], slip[support.x], ...

    Args:
        assembly: The built system.
        pad_names: The unilateral supports' names (their slip states).
    """
    asm, layout = assembly, assembly.layout
    coordinate = {}
    for ref in asm.crane.joints.values():
        for k in range(ref.nv):
            coordinate[ref.idx_v + k] = ref.name if ref.nv == 1 else f"{ref.name}[{k}]"
    names = [f"dq[{coordinate[int(i)]}]" for i in asm.free] + [f"v[{coordinate[int(i)]}]" for i in asm.free]
    names += [f"z[{n}]" for n in asm.friction.names]
    names += [f"slip[{name}.{axis}]" for name in pad_names for axis in "xy"]
    names += [f"N_lagged[{n}]" for n in asm.friction.names][: layout.normal.stop - layout.normal.start]
    names += ["E_dissipated", "W_drives"] + [f"dq[{coordinate[int(i)]}]" for i in asm.dependent]
    return names


@dataclass
class EvaluationStats:
    """Counters of the right-hand side (solver statistics in the results file)."""

    evaluations: int = 0
    friction_iterations: int = 0
    friction_max_iterations: int = 0
    friction_unconverged: int = 0
    friction_max_residual: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        """The counters as a plain dict."""
        return dict(self.__dict__)
