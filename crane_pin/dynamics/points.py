"""Points on bodies: vectorized world kinematics, and the external wrenches of forces applied at them.

Force elements (supports, springs, ropes) and output points all reduce to a set of points fixed in the frames of
pinocchio joints. A PointSet computes all of them for a batch of b states from the joint placements, velocities and
accelerations (read through :class:`~crane_pin.dynamics.data_views.DataViews`): one numpy expression over
(batch, point).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

__all__ = ["PointSet", "cross_rows", "skew", "axis_frame"]


def axis_frame(axis: Sequence[float] | np.ndarray) -> np.ndarray:
    """A right-handed orthonormal frame whose z axis is the given axis: columns (x, y, e), x x y = e, shape (3, 3)."""
    e = np.asarray(axis, dtype=float)
    e = e / np.linalg.norm(e)
    helper = np.array([1.0, 0.0, 0.0]) if abs(e[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = helper - np.dot(helper, e) * e
    x /= np.linalg.norm(x)
    y = np.array([e[1] * x[2] - e[2] * x[1], e[2] * x[0] - e[0] * x[2], e[0] * x[1] - e[1] * x[0]])
    return np.column_stack([x, y, e])


_LEVI_CIVITA = np.zeros((3, 3, 3))
_LEVI_CIVITA[0, 1, 2] = _LEVI_CIVITA[1, 2, 0] = _LEVI_CIVITA[2, 0, 1] = 1.0
_LEVI_CIVITA[0, 2, 1] = _LEVI_CIVITA[2, 1, 0] = _LEVI_CIVITA[1, 0, 2] = -1.0
_SMALL = 256  # elements of both factors below which one einsum call beats the slices


def cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product along the last axis (np.cross is several times slower on small arrays).

    Small factors (one state's rows): (a x b)_i = eps_ijk a_j b_k in one einsum call (about 2 us). Larger ones:
    a x b = a[(1, 2, 0)] b[(2, 0, 1)] - a[(2, 0, 1)] b[(1, 2, 0)] componentwise, the cyclic shifts read as slices
    of [a0, a1, a2, a0, a1] (one concatenation instead of two gathers per factor), which scales better.

    Args:
        a: Left factors, shape (..., 3).
        b: Right factors, shape (..., 3), broadcastable with a.

    Returns:
        a x b, shape (..., 3).
    """
    if a.size + b.size < _SMALL:
        return np.einsum("...j,...k,ijk->...i", a, b, _LEVI_CIVITA)
    a, b = np.concatenate((a, a[..., :2]), axis=-1), np.concatenate((b, b[..., :2]), axis=-1)
    return a[..., 1:4] * b[..., 2:5] - a[..., 2:5] * b[..., 1:4]


def skew(p: np.ndarray) -> np.ndarray:
    """[p]x with [p]x f = p x f, shape (..., 3, 3) for p of shape (..., 3)."""
    out = np.zeros((*p.shape[:-1], 3, 3))
    out[..., 0, 1], out[..., 0, 2] = -p[..., 2], p[..., 1]
    out[..., 1, 0], out[..., 1, 2] = p[..., 2], -p[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -p[..., 1], p[..., 0]
    return out


class PointSet:
    """Points fixed in pinocchio joint frames, evaluated together for a batch of states.

    For a point p (joint frame) on joint j with placement (R, t), spatial velocity (v, w) and spatial acceleration
    (a_o, alpha) in the joint frame (pinocchio's data.oMi[j], data.v[j], data.a[j]):

        r = R p + t                                                         [m]
        dr/dt = R (v + w x p)                                               [m/s]
        d2r/dt2 = R (a_o + w x v + alpha x p + w x (w x p))                 [m/s^2]

    A world force F at p is the joint-frame wrench (R^T F, p x R^T F) on joint j; the wrenches of all points on one
    joint add up. Joint 0 is the world: its points are fixed and its wrench is ignored.

    The joint arrays are gathered per joint of :attr:`unique`: rotation (b, m, 3, 3), translation (b, m, 3),
    velocity and acceleration (b, m, 6) [linear, angular], m = len(unique). The point rotations
    (:meth:`point_rotations`) are the rotations of the points' joints, (b, n, 3, 3): gathered once per evaluation
    for the positions, velocities and wrenches.
    """

    def __init__(self, joints: Sequence[int], local: np.ndarray) -> None:
        """Create the set.

        Args:
            joints: Pinocchio joint index of each point, length n.
            local: Point positions in their joint frames [m], shape (n, 3).
        """
        self.joints = np.asarray(joints, dtype=int).reshape(-1)
        self.local = np.array(local, dtype=float).reshape(-1, 3)
        self.n = len(self.joints)
        self.unique = np.unique(self.joints)
        self.slot = np.searchsorted(self.unique, self.joints)
        self._local_column = self.local[..., None]
        self._skew = skew(self.local)  # p x f = [p]x f, w x p = -[p]x w
        # [f_local; p x f_local] = lift @ f_local: the wrench of a joint-frame force at p
        self._lift = np.concatenate([np.broadcast_to(np.eye(3), (self.n, 3, 3)), self._skew], axis=1)
        # membership[k, i] = 1 if point i is on joint unique[k]: sums wrenches per joint in one product
        self._membership = (self.slot[None, :] == np.arange(len(self.unique))[:, None]).astype(float)
        # one joint per point, in order: the joint rows need no gather
        self._gather: slice | np.ndarray = slice(None) if np.array_equal(self.slot, np.arange(self.n)) else self.slot

    def world_positions(self, data: pin.Data) -> np.ndarray:
        """World positions of the points of one state, after forwardKinematics (through the accessors) [m], (n, 3)."""
        return np.array([data.oMi[int(j)].act(p) for j, p in zip(self.joints, self.local, strict=True)]).reshape(-1, 3)

    def point_rotations(self, rotation: np.ndarray) -> np.ndarray:
        """The rotations of the points' joints, (b, n, 3, 3), from the joint rotations (b, m, 3, 3)."""
        return rotation[:, self._gather]

    def positions(self, rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
        """World positions [m], shape (b, n, 3)."""
        return self.positions_at(rotation[:, self._gather], translation)

    def positions_at(self, point_rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
        """World positions [m] from the point rotations and the joint translations (b, m, 3), shape (b, n, 3)."""
        return (point_rotation @ self._local_column)[..., 0] + translation[:, self._gather]

    def velocities(self, rotation: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """World velocities [m/s], shape (b, n, 3)."""
        return self.velocities_at(rotation[:, self._gather], velocity)

    def velocities_at(self, point_rotation: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """World velocities [m/s] from the point rotations and the joint velocities (b, m, 6), shape (b, n, 3)."""
        motion = velocity[:, self._gather, :, None]
        local = motion[..., :3, :] - self._skew @ motion[..., 3:, :]
        return (point_rotation @ local)[..., 0]

    def accelerations(self, rotation: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray) -> np.ndarray:
        """Classical world accelerations [m/s^2], shape (b, n, 3)."""
        motion, accel = velocity[:, self.slot], acceleration[:, self.slot]
        w, p = motion[..., 3:], self.local
        local = accel[..., :3] + cross_rows(w, motion[..., :3]) + cross_rows(accel[..., 3:], p)
        local += cross_rows(w, cross_rows(w, p))
        return (rotation[:, self.slot] @ local[..., None])[..., 0]

    def wrenches(self, rotation: np.ndarray, forces: np.ndarray) -> np.ndarray:
        """Joint-frame wrenches [f, m] of world forces at the points, summed per joint.

        Args:
            rotation: Joint rotations, shape (b, m, 3, 3).
            forces: World forces at the points [N], shape (b, n, 3).

        Returns:
            Wrenches on the joints of :attr:`unique`, shape (b, m, 6), [N] and [N m].
        """
        return self.wrenches_at(rotation[:, self._gather], forces)

    def wrenches_at(self, point_rotation: np.ndarray, forces: np.ndarray) -> np.ndarray:
        """:meth:`wrenches` from the point rotations (:meth:`point_rotations`), shape (b, m, 6)."""
        local_force = (forces[..., None, :] @ point_rotation).transpose(0, 1, 3, 2)  # R^T F, (b, n, 3, 1)
        return self._membership @ (self._lift @ local_force)[..., 0]
