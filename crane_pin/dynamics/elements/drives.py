"""Drives on joint coordinates: prescribed, flexible and force drives (PHYSICS.md section 5)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ...profiles import Profile

__all__ = ["Drive", "Drives", "DriveLoads", "evaluate_profiles"]

_SCALAR_BATCH = 4  # below this many times, scalar profile calls beat the vectorized ones


@dataclass(frozen=True)
class Drive:
    """One drive on a 1-DOF joint.

    Attributes:
        joint: Joint name.
        kind: "prescribed", "flexible" or "force".
        idx_q: Index of the joint in q.
        idx_v: Index of the joint in v.
        profile: The drive function: the joint position [rad] or [m] of prescribed and flexible drives (their
            reference), the force [N] or torque [N m] of force drives.
        stiffness: Drive stiffness k_d [N/m] or [N m/rad] (flexible).
        damping: Drive damping c_d [N s/m] or [N m s/rad] (flexible).
    """

    joint: str
    kind: str
    idx_q: int
    idx_v: int
    profile: Profile
    stiffness: float = 0.0
    damping: float = 0.0


def evaluate_profiles(profiles: Sequence[Profile], times: np.ndarray, *, at_rest: bool = False) -> np.ndarray:
    """Values, rates and second rates of several profiles at several times.

    Args:
        profiles: k profiles.
        times: b times [s].
        at_rest: Held at their values: the rates zero (the static equilibrium).

    Returns:
        Shape (3, b, k): value, rate, second rate.
    """
    if not profiles:
        return np.zeros((3, len(times), 0))
    if len(times) < _SCALAR_BATCH:  # scalar calls, one array at the end
        out = np.array([[profile(t) for profile in profiles] for t in times.tolist()]).transpose(2, 0, 1)
    else:
        out = np.empty((3, len(times), len(profiles)))
        for k, profile in enumerate(profiles):
            out[:, :, k] = profile.evaluate(times)
    if at_rest:
        out[1:] = 0.0
    return out


class DriveLoads(NamedTuple):
    """The flexible and force drives of one evaluation.

    Attributes:
        reference: Position, velocity and acceleration of the flexible drives' references, shape (3, b, nFl).
        error: q_dr - q and dq_dr/dt - dq/dt of the flexible drives, shape (2, b, nFl).
        flexible: Flexible drive loads [N] or [N m], shape (b, nFl).
        force: Force drive loads [N] or [N m], shape (b, nFo).
    """

    reference: np.ndarray
    error: np.ndarray
    flexible: np.ndarray
    force: np.ndarray


class Drives:
    """The drives of a scenario, grouped by kind, evaluated for a batch of b states; parameters only.

    prescribed:  q_j = q_dr(t)  (eliminated: q, v, a of the joint are known functions of time)
    flexible:    tau_j = k_d (q_dr(t) - q_j) + c_d (dq_dr/dt - dq_j/dt)
    force:       tau_j = F(t)
    """

    def __init__(self, drives: Sequence[Drive]) -> None:
        """Group the drives.

        Args:
            drives: The drives, at most one per joint.
        """
        self.all = tuple(drives)
        self.prescribed = tuple(d for d in self.all if d.kind == "prescribed")
        self.flexible = tuple(d for d in self.all if d.kind == "flexible")
        self.force = tuple(d for d in self.all if d.kind == "force")
        self.prescribed_v = np.array([d.idx_v for d in self.prescribed], dtype=int)
        self.prescribed_q = np.array([d.idx_q for d in self.prescribed], dtype=int)
        self.flexible_v = np.array([d.idx_v for d in self.flexible], dtype=int)
        self.flexible_q = np.array([d.idx_q for d in self.flexible], dtype=int)
        self.force_v = np.array([d.idx_v for d in self.force], dtype=int)
        self.k = np.array([d.stiffness for d in self.flexible])
        self.c = np.array([d.damping for d in self.flexible])
        self._prescribed_profiles = [d.profile for d in self.prescribed]
        self._flexible_profiles = [d.profile for d in self.flexible]
        self._force_profiles = [d.profile for d in self.force]

    def prescribed_motion(self, times: np.ndarray, *, at_rest: bool = False) -> np.ndarray:
        """Position, velocity and acceleration of the prescribed joints, shape (3, b, nP) (at_rest: v = a = 0)."""
        return evaluate_profiles(self._prescribed_profiles, times, at_rest=at_rest)

    def loads(self, times: np.ndarray, q: np.ndarray, v: np.ndarray, *, at_rest: bool = False) -> DriveLoads:
        """Flexible and force drive loads for the states (q, v), shapes (b, nq), (b, nv).

        at_rest: the flexible drives' references held at their values at ``times`` (dq_dr/dt = 0).
        """
        b = len(times)
        if self.flexible:
            reference = evaluate_profiles(self._flexible_profiles, times, at_rest=at_rest)
            error = np.stack([reference[0] - q[:, self.flexible_q], reference[1] - v[:, self.flexible_v]])
            flexible = self.k * error[0] + self.c * error[1]
        else:
            reference, error, flexible = np.zeros((3, b, 0)), np.zeros((2, b, 0)), np.zeros((b, 0))
        force = evaluate_profiles(self._force_profiles, times)[0] if self.force else np.zeros((b, 0))
        return DriveLoads(reference, error, flexible, force)

    def joint_torques(self, loads: DriveLoads, nv: int) -> np.ndarray:
        """The flexible and force drive loads as generalized forces, shape (b, nv)."""
        tau = np.zeros((loads.flexible.shape[0], nv))
        if self.flexible:
            tau[:, self.flexible_v] += loads.flexible
        if self.force:
            tau[:, self.force_v] += loads.force
        return tau

    def elastic_energy(self, loads: DriveLoads) -> np.ndarray:
        """Energy in the flexible drives' springs [J], shape (b,)."""
        if not self.flexible:
            return np.zeros(loads.flexible.shape[0])
        return 0.5 * np.sum(self.k * loads.error[0] ** 2, axis=-1)

    def dissipation(self, loads: DriveLoads) -> np.ndarray:
        """Power dissipated in the flexible drives' dampers [W], shape (b,)."""
        if not self.flexible:
            return np.zeros(loads.flexible.shape[0])
        return np.sum(self.c * loads.error[1] ** 2, axis=-1)

    def power(self, loads: DriveLoads, motion: np.ndarray, v: np.ndarray, prescribed_load: np.ndarray) -> np.ndarray:
        """Power the drives deliver [W], shape (b,).

        Prescribed: load * dq_dr/dt; flexible: tau * dq_dr/dt (the actuator moves the spring's reference end);
        force: F * dq/dt.
        """
        power = np.einsum("bk,bk->b", prescribed_load, motion[1])
        if self.flexible:
            power = power + np.sum(loads.flexible * loads.reference[1], axis=-1)
        if self.force:
            power = power + np.sum(loads.force * v[:, self.force_v], axis=-1)
        return power
