"""The states of a built system: the initial state, the state of (q, v, z), and the name of every component.

They read the assembly (names, indices, the reference configuration), which builds the layout of state.py: they sit
above both, so that the assembly's import of the layout makes no circle.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

if TYPE_CHECKING:
    from .assembly import Assembly

__all__ = ["initial_state", "state_from", "state_names"]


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
