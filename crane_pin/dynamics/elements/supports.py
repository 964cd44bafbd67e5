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

The law of all supports of one state is the kernel :func:`support_law`; the element forces' kernel (forces.py) calls
it per state, and :meth:`Supports.forces` loops it over a batch (:func:`support_forces`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from ..jit import kernel

__all__ = ["Supports", "SupportForces", "SLIP_TIME", "SUPPORT_PARAMS", "support_law", "support_forces"]

SLIP_TIME = 1e-3  # [s] the contact patch takes up the deflection beyond the friction limit in this time
SUPPORT_PARAMS = 11  # per support: anchor g (3) [m], K (3) [N/m], D (3) [N s/m], mu [-], pad index (-1: bilateral)


class SupportForces(NamedTuple):
    """The support forces of one evaluation (n supports; nu of them unilateral).

    Attributes:
        force: World forces on the bodies [N], shape (b, n, 3).
        deflection: r_p - g [m], shape (b, n, 3).
        velocity: dr_p/dt [m/s], shape (b, n, 3).
        contact: Whether each support carries load, shape (b, n).
        contact_function: phi of each unilateral support (> 0 in contact) [N], shape (b, nu).
        slip_rate: ds/dt of the unilateral supports' contact patches [m/s], shape (b, nu, 2).
        patch_deflection: e = (r_xy - g_xy) - s of the unilateral supports [m], shape (b, nu, 2).
        dissipation: Power the supports dissipate [W], shape (b,).
        elastic_energy: Energy in the supports' springs [J], shape (b,) (:meth:`Supports.elastic_energy`).
    """

    force: np.ndarray
    deflection: np.ndarray
    velocity: np.ndarray
    contact: np.ndarray
    contact_function: np.ndarray
    slip_rate: np.ndarray
    patch_deflection: np.ndarray
    dissipation: np.ndarray
    elastic_energy: np.ndarray


@kernel
def _minimum(a: float, b: float) -> float:
    """np.minimum of two numbers: nan if either is nan (Python's min drops a nan second argument)."""
    if a != a or b != b:
        return a + b
    return a if a < b else b


@kernel
def _maximum(a: float, b: float) -> float:
    """np.maximum of two numbers: nan if either is nan."""
    if a != a or b != b:
        return a + b
    return a if a > b else b


@kernel
def support_law(position: np.ndarray, velocity: np.ndarray, slip: np.ndarray, params: np.ndarray,
                force: np.ndarray, deflection: np.ndarray, contact: np.ndarray, contact_function: np.ndarray,
                slip_rate: np.ndarray, patch_deflection: np.ndarray, sums: np.ndarray) -> None:
    """The forces of all supports of one state (the module docstring's law), with their power and energy.

    Bilateral: f = -K d - D v (d = r_p - g, v = dr_p/dt). Unilateral (pad u): delta = -d_z, f_n = kz delta + cz
    d(delta)/dt where phi = min(kz delta, f_n) > 0 (else 0), e = d_xy - s_u, f_t = -sat(k_xy e + c_xy v_xy, mu f_n),
    ds_u/dt = e max(0, 1 - mu f_n / |k_xy e|) / SLIP_TIME.

    Args:
        position: World positions r_p of the support points [m], shape (n, 3).
        velocity: Their world velocities [m/s], shape (n, 3).
        slip: How far the pads' contact patches have slid, s [m], shape (nu, 2).
        params: Per support (SUPPORT_PARAMS): g (3), K (3), D (3), mu, pad index u (-1: bilateral), shape (n, 11).
        force: World forces on the bodies [N], shape (n, 3) (written).
        deflection: d = r_p - g [m], shape (n, 3) (written).
        contact: Whether each support carries load, shape (n,) (written).
        contact_function: phi of each pad [N], shape (nu,) (written).
        slip_rate: ds/dt of each pad [m/s], shape (nu, 2) (written).
        patch_deflection: e of each pad [m], shape (nu, 2) (written).
        sums: [dissipated power [W], elastic energy [J]] of all supports, shape (2,) (written).
    """
    dissipation = 0.0
    elastic = 0.0
    for s in range(position.shape[0]):
        d0 = position[s, 0] - params[s, 0]
        d1 = position[s, 1] - params[s, 1]
        d2 = position[s, 2] - params[s, 2]
        deflection[s, 0], deflection[s, 1], deflection[s, 2] = d0, d1, d2
        v0, v1, v2 = velocity[s, 0], velocity[s, 1], velocity[s, 2]
        kx, ky, kz = params[s, 3], params[s, 4], params[s, 5]
        cx, cy, cz = params[s, 6], params[s, 7], params[s, 8]
        u = int(params[s, 10])
        if u < 0:  # bilateral: a spring-damper along each world axis
            force[s, 0] = -(kx * d0 + cx * v0)
            force[s, 1] = -(ky * d1 + cy * v1)
            force[s, 2] = -(kz * d2 + cz * v2)
            contact[s] = True
            dissipation += v0 * v0 * cx + v1 * v1 * cy + v2 * v2 * cz
            elastic += 0.5 * (d0 * d0 * kx + d1 * d1 * ky + d2 * d2 * kz)
            continue
        # normal: compression delta = -d_z and its rate -v_z (the signs folded into the constants, exactly)
        spring = -kz * d2
        total = spring + -cz * v2
        phi = _minimum(spring, total)
        touching = phi > 0.0
        normal = total if touching else 0.0
        contact_function[u] = phi
        contact[s] = touching
        if d2 < 0.0:  # (f_n - k delta) d(delta)/dt while compressed
            dissipation += (spring - normal) * v2
            elastic += 0.5 * (-d2) * (-d2) * kz
        # tangential: the spring to the slid anchor and the damper, saturated at mu f_n
        e0 = d0 - slip[u, 0]
        e1 = d1 - slip[u, 1]
        patch_deflection[u, 0], patch_deflection[u, 1] = e0, e1
        spring0, spring1 = kx * e0, ky * e1
        raw0, raw1 = spring0 + cx * v0, spring1 + cy * v1
        size = np.sqrt(raw0 * raw0 + raw1 * raw1 + 1e-300)
        limit = params[s, 9] * normal
        scale = _minimum(1.0, limit / size)
        tangential0, tangential1 = -raw0 * scale, -raw1 * scale
        spring_size = np.sqrt(spring0 * spring0 + spring1 * spring1)
        # the patch slides by the deflection beyond the friction limit, in SLIP_TIME (all of it when lifted)
        excess = _maximum(0.0, 1.0 - limit / _maximum(spring_size, 1e-300))
        rate = excess / SLIP_TIME
        rate0, rate1 = e0 * rate, e1 * rate
        slip_rate[u, 0], slip_rate[u, 1] = rate0, rate1
        force[s, 0], force[s, 1], force[s, 2] = tangential0, tangential1, normal
        dissipation += -(tangential0 * v0 + tangential1 * v1) - (spring0 * (v0 - rate0) + spring1 * (v1 - rate1))
        elastic += 0.5 * (e0 * e0 * kx + e1 * e1 * ky)
    sums[0] = dissipation
    sums[1] = elastic


@kernel
def support_forces(position: np.ndarray, velocity: np.ndarray, slip: np.ndarray, params: np.ndarray,
                   force: np.ndarray, deflection: np.ndarray, contact: np.ndarray, contact_function: np.ndarray,
                   slip_rate: np.ndarray, patch_deflection: np.ndarray, sums: np.ndarray) -> None:
    """:func:`support_law` for every state of a batch: the arguments with a first axis b (params: the same)."""
    for i in range(position.shape[0]):
        support_law(position[i], velocity[i], slip[i], params, force[i], deflection[i], contact[i],
                    contact_function[i], slip_rate[i], patch_deflection[i], sums[i])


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
        pad_index = np.full(n, -1.0)
        pad_index[self.pads] = np.arange(self.n_pads)
        # the kernel's parameters (SUPPORT_PARAMS per support)
        self.params = np.ascontiguousarray(
            np.column_stack([self.anchors, self.stiffness, self.damping, self.mu, pad_index]).reshape(n, SUPPORT_PARAMS)
        )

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
        b, n, nu = len(position), len(self), self.n_pads
        position = np.ascontiguousarray(position, dtype=float)
        velocity = np.ascontiguousarray(velocity, dtype=float)
        slip = np.zeros((b, nu, 2)) if slip is None else np.ascontiguousarray(slip, dtype=float).reshape(b, nu, 2)
        force, deflection, contact = np.empty((b, n, 3)), np.empty((b, n, 3)), np.empty((b, n), dtype=bool)
        phi, slip_rate, patch, sums = np.empty((b, nu)), np.empty((b, nu, 2)), np.empty((b, nu, 2)), np.empty((b, 2))
        support_forces(position, velocity, slip, self.params, force, deflection, contact, phi, slip_rate, patch, sums)
        return SupportForces(force, deflection, velocity, contact, phi, slip_rate, patch, sums[:, 0], sums[:, 1])

    def elastic_energy(self, state: SupportForces) -> np.ndarray:
        """Energy in the supports' springs [J], shape (b,).

        kx dx^2 / 2 + ky dy^2 / 2 + kz dz^2 / 2 per bilateral support; kz delta^2 / 2 (delta > 0) and k_xy e^2 / 2
        per unilateral one.
        """
        return state.elastic_energy

    def dissipation(self, state: SupportForces) -> np.ndarray:
        """Power the supports dissipate [W], shape (b,)."""
        return state.dissipation

