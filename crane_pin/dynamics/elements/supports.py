"""Flexible supports and tires: 3D linear spring-dampers along the global axes (seed 001; PHYSICS.md section 2)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

__all__ = ["Supports", "SupportForces"]


class SupportForces(NamedTuple):
    """The support forces of one evaluation.

    Attributes:
        force: World forces on the bodies [N], shape (b, n, 3).
        deflection: r_p - g [m], shape (b, n, 3).
        velocity: dr_p/dt [m/s], shape (b, n, 3).
        contact: Whether each support carries load, shape (b, n).
    """

    force: np.ndarray
    deflection: np.ndarray
    velocity: np.ndarray
    contact: np.ndarray


class Supports:
    """All supports of a model, evaluated together; parameters only.

    Each support is a point p on a body with a ground anchor g. Force on the body at p, in world axes:

        f = -K (r_p - g) - D dr_p/dt,   K = diag(kx, ky, kz) [N/m],  D = diag(cx, cy, cz) [N s/m]

    A unilateral support (tire, outrigger pad) that would pull (f_z < 0) transmits nothing, horizontally included.
    """

    def __init__(
        self,
        names: Sequence[str],
        anchors: np.ndarray,
        stiffness: np.ndarray,
        damping: np.ndarray,
        unilateral: np.ndarray,
    ) -> None:
        """Create the supports.

        Args:
            names: Support names, length n.
            anchors: Ground anchors g in world axes [m], shape (n, 3).
            stiffness: (kx, ky, kz) per support [N/m], shape (n, 3).
            damping: (cx, cy, cz) per support [N s/m], shape (n, 3).
            unilateral: Whether each support can lift off, shape (n,).
        """
        self.names = tuple(names)
        self.anchors = np.array(anchors, dtype=float).reshape(-1, 3)
        self.stiffness = np.array(stiffness, dtype=float).reshape(-1, 3)
        self.damping = np.array(damping, dtype=float).reshape(-1, 3)
        self.unilateral = np.array(unilateral, dtype=bool).reshape(-1)
        self.any_unilateral = bool(self.unilateral.any())

    def __len__(self) -> int:
        return len(self.names)

    def forces(self, position: np.ndarray, velocity: np.ndarray) -> SupportForces:
        """Support forces on the bodies for the given point kinematics.

        Args:
            position: World positions of the support points [m], shape (b, n, 3) for a batch of b states.
            velocity: World velocities of the support points [m/s], shape (b, n, 3).

        Returns:
            The forces and what they were computed from.
        """
        deflection = position - self.anchors
        force = -(self.stiffness * deflection + self.damping * velocity)
        if self.any_unilateral:
            lifted = self.unilateral & (force[..., 2] < 0.0)
            force[lifted] = 0.0
            return SupportForces(force, deflection, velocity, ~lifted)
        return SupportForces(force, deflection, velocity, np.ones(force.shape[:-1], dtype=bool))

    def elastic_energy(self, state: SupportForces) -> np.ndarray:
        """Spring energy of the supports in contact [J], shape (b,)."""
        return 0.5 * np.einsum("bnk,bnk,nk,bn->b", state.deflection, state.deflection, self.stiffness,
                               state.contact)

    def dissipation(self, state: SupportForces) -> np.ndarray:
        """Power dissipated by the dampers of the supports in contact [W], shape (b,)."""
        if not self.any_unilateral:
            return np.einsum("bnk,bnk,nk->b", state.velocity, state.velocity, self.damping)
        return np.einsum("bnk,bnk,nk,bn->b", state.velocity, state.velocity, self.damping, state.contact)
