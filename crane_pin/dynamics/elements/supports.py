"""Flexible supports, tires and outrigger pads (seed 001 and seed 000; PHYSICS.md section 2, docs/contact.md).

A support is a point p on a body with a ground anchor g (its position at the reference configuration), in world
axes. A bilateral support (seed 001's legs) is a linear spring-damper,

    f = -K (r_p - g) - D dr_p/dt,   K = diag(kx, ky, kz) [N/m],  D = diag(cx, cy, cz) [N s/m].

A unilateral support (a tire or a pad) is a contact that never pulls and whose horizontal force is bounded by
friction, continuous in the state:

    normal:      delta = g_z - r_z (compression) [m],  f_n = max(0, kz delta + cz d(delta)/dt) if delta > 0, else 0
    tangential:  e = (r_xy - g_xy) - s  (s: how far the contact patch has slid, a state) [m]
                 f_t = -sat(k_xy e + c_xy v_xy, mu f_n),  sat(F, L) = F min(1, L / |F|)
                 ds/dt = e max(0, 1 - mu f_n / |k_xy e|) / tau_slip   (tau_slip = 1 ms)

The contact patch sticks (ds/dt = 0) while the spring force is within the friction limit and takes up the deflection
beyond it in tau_slip when the limit is reached (an elasto-plastic patch): sliding, the spring holds mu f_n and the
force is the friction limit; lifted (f_n = 0), the tire or pad springs back to no horizontal deflection; a pad that
lands again does not snap back to where it was. The rate stays bounded as f_n goes to zero (a LuGre drift
|v| e / e_max would grow without bound as e_max = mu f_n / k goes to zero).

The damping stops pushing when the total would pull, so f_n goes continuously to zero as the pad leaves (it jumps
by cz d(delta)/dt only at a touch-down with speed, which the integrators locate as an event); the tangential force
goes to zero with f_n. The contact function phi = min(kz delta, kz delta + cz d(delta)/dt) is > 0 exactly in contact:
its zeros are the lift-off and touch-down events.

Energy: the pad stores kz delta^2 / 2 (delta > 0) and k_xy e^2 / 2; it dissipates (f_n - kz delta) d(delta)/dt
(the damper, and the spring energy lost while the total is clipped) and -f_t . v - k e . de/dt (the sliding).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

__all__ = ["Supports", "SupportForces", "SLIP_TIME"]

SLIP_TIME = 1e-3  # [s] the contact patch takes up the deflection beyond the friction limit in this time


class SupportForces(NamedTuple):
    """The support forces of one evaluation (n supports; nu of them unilateral).

    The energy in the springs is not needed by x' and is computed from these on demand
    (:meth:`Supports.elastic_energy`).

    Attributes:
        force: World forces on the bodies [N], shape (b, n, 3).
        deflection: r_p - g [m], shape (b, n, 3).
        velocity: dr_p/dt [m/s], shape (b, n, 3).
        contact: Whether each support carries load, shape (b, n).
        contact_function: phi of each unilateral support (> 0 in contact) [N], shape (b, nu).
        slip_rate: ds/dt of the unilateral supports' contact patches [m/s], shape (b, nu, 2).
        patch_deflection: e = (r_xy - g_xy) - s of the unilateral supports [m], shape (b, nu, 2).
        dissipation: Power the supports dissipate [W], shape (b,).
    """

    force: np.ndarray
    deflection: np.ndarray
    velocity: np.ndarray
    contact: np.ndarray
    contact_function: np.ndarray
    slip_rate: np.ndarray
    patch_deflection: np.ndarray
    dissipation: np.ndarray


def _rows(index: np.ndarray) -> slice | np.ndarray:
    """A slice for contiguous indices (indexing with it gives a view), else the indices."""
    if len(index) and np.array_equal(index, np.arange(index[0], index[0] + len(index))):
        return slice(int(index[0]), int(index[0]) + len(index))
    return index


class Supports:
    """All supports of a model, evaluated together; parameters only (the slip of the pads is a state)."""

    def __init__(
        self,
        names: Sequence[str],
        anchors: np.ndarray,
        stiffness: np.ndarray,
        damping: np.ndarray,
        unilateral: np.ndarray,
        mu: np.ndarray | None = None,
    ) -> None:
        """Create the supports.

        Args:
            names: Support names, length n.
            anchors: Ground anchors g in world axes [m], shape (n, 3).
            stiffness: (kx, ky, kz) per support [N/m], shape (n, 3).
            damping: (cx, cy, cz) per support [N s/m], shape (n, 3).
            unilateral: Whether each support can lift off, shape (n,).
            mu: Friction coefficient of each support [-] (used by unilateral ones), shape (n,); default 0.6.
        """
        self.names = tuple(names)
        n = len(self.names)
        self.anchors = np.array(anchors, dtype=float).reshape(-1, 3)
        self.stiffness = np.array(stiffness, dtype=float).reshape(-1, 3)
        self.damping = np.array(damping, dtype=float).reshape(-1, 3)
        self.unilateral = np.array(unilateral, dtype=bool).reshape(-1)
        self.mu = np.full(n, 0.6) if mu is None else np.array(mu, dtype=float).reshape(-1)
        self.any_unilateral = bool(self.unilateral.any())
        self.pads = np.flatnonzero(self.unilateral)  # indices of the unilateral supports
        self.legs = np.flatnonzero(~self.unilateral)
        self.n_pads = len(self.pads)
        pads = self.pads
        self._k_t, self._c_t = self.stiffness[pads, :2], self.damping[pads, :2]
        self._k_n, self._c_n = self.stiffness[pads, 2], self.damping[pads, 2]
        self._neg_k_n, self._neg_c_n = -self._k_n, -self._c_n  # k delta = -k d_z exactly
        self._mu = self.mu[pads]
        self._inv_k_t = np.where(self._k_t > 0.0, 1.0 / np.where(self._k_t > 0.0, self._k_t, 1.0), 0.0)
        self._stiffness_legs, self._damping_legs = self.stiffness[self.legs], self.damping[self.legs]
        # the rows of the legs and pads: a slice when they are contiguous (a view instead of a copy)
        self._leg_rows, self._pad_rows = _rows(self.legs), _rows(self.pads)
        self._only_pads = self.n_pads == n

    def __len__(self) -> int:
        return len(self.names)

    def forces(self, position: np.ndarray, velocity: np.ndarray, slip: np.ndarray | None = None) -> SupportForces:
        """Support forces on the bodies for the given point kinematics.

        Args:
            position: World positions of the support points [m], shape (b, n, 3) for a batch of b states.
            velocity: World velocities of the support points [m/s], shape (b, n, 3).
            slip: How far the pads' contact patches have slid, s [m], shape (b, nu, 2) (default 0).

        Returns:
            The forces and what they were computed from.
        """
        deflection = position - self.anchors
        b = len(position)
        if not self.any_unilateral:
            force = -(self.stiffness * deflection + self.damping * velocity)
            dissipation = np.einsum("bnk,bnk,nk->b", velocity, velocity, self.damping)
            return SupportForces(force, deflection, velocity, np.ones((b, len(self)), dtype=bool), np.zeros((b, 0)),
                                 np.zeros((b, 0, 2)), np.zeros((b, 0, 2)), dissipation)
        force = np.empty_like(deflection)
        legs, pads = self._leg_rows, self._pad_rows
        leg_power = None
        if len(self.legs):
            d, v = deflection[:, legs], velocity[:, legs]
            force[:, legs] = -(self._stiffness_legs * d + self._damping_legs * v)
            leg_power = np.einsum("bnk,bnk,nk->b", v, v, self._damping_legs)
        d, v = deflection[:, pads], velocity[:, pads]
        # normal: compression delta = -d_z and its rate -v_z (the signs folded into the constants, exactly)
        d_z, v_z = d[..., 2], v[..., 2]
        spring = self._neg_k_n * d_z
        total = spring + self._neg_c_n * v_z
        phi = np.minimum(spring, total)
        touching = phi > 0.0
        normal = np.where(touching, total, 0.0)
        dissipation = ((spring - normal) * v_z * (d_z < 0.0)).sum(axis=-1)  # (f_n - k delta) d(delta)/dt, delta > 0
        if leg_power is not None:
            dissipation = leg_power + dissipation
        # tangential: the spring to the slid anchor and the damper, saturated at mu f_n
        e = d[..., :2] if slip is None else d[..., :2] - slip
        v_t = v[..., :2]
        spring_t = self._k_t * e
        raw = spring_t + self._c_t * v_t
        size = np.sqrt((raw * raw).sum(axis=-1) + 1e-300)
        limit = self._mu * normal
        scale = np.minimum(1.0, limit / size)
        tangential = -raw * scale[..., None]
        spring_size = np.sqrt((spring_t * spring_t).sum(axis=-1))
        # the patch slides by the deflection beyond the friction limit, in SLIP_TIME (all of it when lifted)
        excess = np.maximum(0.0, 1.0 - limit / np.maximum(spring_size, 1e-300))
        slip_rate = e * (excess / SLIP_TIME)[..., None]
        dissipation += -(tangential * v_t).sum(axis=(-2, -1)) - (spring_t * (v_t - slip_rate)).sum(axis=(-2, -1))
        if self._only_pads:
            force[..., :2] = tangential
            force[..., 2] = normal
            contact = touching
        else:
            force[:, pads, :2] = tangential
            force[:, pads, 2] = normal
            contact = np.ones((b, len(self)), dtype=bool)
            contact[:, pads] = touching
        return SupportForces(force, deflection, velocity, contact, phi, slip_rate, e, dissipation)

    def elastic_energy(self, state: SupportForces) -> np.ndarray:
        """Energy in the supports' springs [J], shape (b,).

        kx dx^2 / 2 + ky dy^2 / 2 + kz dz^2 / 2 per bilateral support; kz delta^2 / 2 (delta > 0) and k_xy e^2 / 2
        per unilateral one.
        """
        deflection = state.deflection
        if not self.any_unilateral:
            return 0.5 * np.einsum("bnk,bnk,nk->b", deflection, deflection, self.stiffness)
        stored = np.zeros(len(deflection))
        if len(self.legs):
            d = deflection[:, self._leg_rows]
            stored += 0.5 * np.einsum("bnk,bnk,nk->b", d, d, self._stiffness_legs)
        delta = -deflection[:, self._pad_rows, 2]
        stored += 0.5 * np.einsum("bn,bn,n->b", delta * (delta > 0.0), delta, self._k_n)
        e = state.patch_deflection
        stored += 0.5 * np.einsum("bnk,bnk,nk->b", e, e, self._k_t)
        return stored

    def dissipation(self, state: SupportForces) -> np.ndarray:
        """Power the supports dissipate [W], shape (b,)."""
        return state.dissipation
