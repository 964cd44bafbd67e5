"""Points on bodies: world kinematics, and the external wrenches of forces applied at them.

Force elements (supports, springs, ropes) and output points all reduce to a set of points fixed in the frames of
pinocchio joints. For a point p (joint frame) on joint j with placement (R, t), spatial velocity (v, w) and spatial
acceleration (a_o, alpha) in the joint frame (pinocchio's data.oMi[j], data.v[j], data.a[j]):

    r = R p + t                                                         [m]
    dr/dt = R (v + w x p)                                               [m/s]
    d2r/dt2 = R (a_o + w x v + alpha x p + w x (w x p))                 [m/s^2]

A world force F at p is the joint-frame wrench (R^T F, p x R^T F) on joint j; the wrenches of all points on one joint
add up.

The one-point kernels (:func:`point_position`, :func:`point_velocity`, :func:`point_acceleration`,
:func:`add_point_wrench`) are the equations; the force elements' kernel (forces.py) calls them per point, and
:class:`PointSet`'s batch kernels loop them over the states of a batch and the points of the set.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from .jit import kernel

__all__ = ["PointSet", "cross_rows", "skew", "axis_frame", "point_position", "point_velocity", "point_acceleration",
           "joint_point_acceleration", "add_point_wrench"]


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


# ------------------------------------------------------------------------------------------------ one point
@kernel
def point_position(rotation: np.ndarray, translation: np.ndarray, local: np.ndarray, out: np.ndarray) -> None:
    """World position r = R p + t [m] of one point.

    Args:
        rotation: R of the point's joint, shape (3, 3).
        translation: t of the point's joint [m], shape (3,).
        local: p in the joint frame [m], shape (3,).
        out: r, shape (3,) (written).
    """
    p0, p1, p2 = local[0], local[1], local[2]
    for r in range(3):
        out[r] = rotation[r, 0] * p0 + rotation[r, 1] * p1 + rotation[r, 2] * p2 + translation[r]


@kernel
def point_velocity(rotation: np.ndarray, velocity: np.ndarray, local: np.ndarray, out: np.ndarray) -> None:
    """World velocity dr/dt = R (v + w x p) [m/s] of one point.

    Args:
        rotation: R of the point's joint, shape (3, 3).
        velocity: The joint's spatial velocity [v, w] in its frame [m/s, rad/s], shape (6,).
        local: p in the joint frame [m], shape (3,).
        out: dr/dt, shape (3,) (written).
    """
    p0, p1, p2 = local[0], local[1], local[2]
    w0, w1, w2 = velocity[3], velocity[4], velocity[5]
    u0 = velocity[0] + (w1 * p2 - w2 * p1)
    u1 = velocity[1] + (w2 * p0 - w0 * p2)
    u2 = velocity[2] + (w0 * p1 - w1 * p0)
    for r in range(3):
        out[r] = rotation[r, 0] * u0 + rotation[r, 1] * u1 + rotation[r, 2] * u2


@kernel
def joint_point_acceleration(velocity: np.ndarray, acceleration: np.ndarray, local: np.ndarray,
                             out: np.ndarray) -> None:
    """Classical acceleration of one point in its joint frame, a_o + w x v + alpha x p + w x (w x p) [m/s^2].

    Args:
        velocity: The joint's spatial velocity [v, w] in its frame, shape (6,).
        acceleration: The joint's spatial acceleration [a_o, alpha] in its frame [m/s^2, rad/s^2], shape (6,).
        local: p in the joint frame [m], shape (3,).
        out: The acceleration in the joint frame, shape (3,) (written).
    """
    p0, p1, p2 = local[0], local[1], local[2]
    v0, v1, v2 = velocity[0], velocity[1], velocity[2]
    w0, w1, w2 = velocity[3], velocity[4], velocity[5]
    b0, b1, b2 = acceleration[3], acceleration[4], acceleration[5]
    c0, c1, c2 = w1 * p2 - w2 * p1, w2 * p0 - w0 * p2, w0 * p1 - w1 * p0  # w x p
    out[0] = acceleration[0] + (w1 * v2 - w2 * v1) + (b1 * p2 - b2 * p1) + (w1 * c2 - w2 * c1)
    out[1] = acceleration[1] + (w2 * v0 - w0 * v2) + (b2 * p0 - b0 * p2) + (w2 * c0 - w0 * c2)
    out[2] = acceleration[2] + (w0 * v1 - w1 * v0) + (b0 * p1 - b1 * p0) + (w0 * c1 - w1 * c0)


@kernel
def point_acceleration(rotation: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray, local: np.ndarray,
                       out: np.ndarray) -> None:
    """Classical world acceleration d2r/dt2 = R (a_o + w x v + alpha x p + w x (w x p)) [m/s^2] of one point.

    Args:
        rotation: R of the point's joint, shape (3, 3).
        velocity: The joint's spatial velocity [v, w] in its frame, shape (6,).
        acceleration: The joint's spatial acceleration [a_o, alpha] in its frame [m/s^2, rad/s^2], shape (6,).
        local: p in the joint frame [m], shape (3,).
        out: d2r/dt2, shape (3,) (written).
    """
    joint_point_acceleration(velocity, acceleration, local, out)
    u0, u1, u2 = out[0], out[1], out[2]
    for r in range(3):
        out[r] = rotation[r, 0] * u0 + rotation[r, 1] * u1 + rotation[r, 2] * u2


@kernel
def add_point_wrench(rotation: np.ndarray, local: np.ndarray, force: np.ndarray, wrench: np.ndarray) -> None:
    """Add the joint-frame wrench (f, p x f), f = R^T F, of a world force F at one point.

    Args:
        rotation: R of the point's joint, shape (3, 3).
        local: p in the joint frame [m], shape (3,).
        force: F in world axes [N], shape (3,).
        wrench: The joint's wrench [f, m] [N, N m], shape (6,) (added to).
    """
    f0 = rotation[0, 0] * force[0] + rotation[1, 0] * force[1] + rotation[2, 0] * force[2]
    f1 = rotation[0, 1] * force[0] + rotation[1, 1] * force[1] + rotation[2, 1] * force[2]
    f2 = rotation[0, 2] * force[0] + rotation[1, 2] * force[1] + rotation[2, 2] * force[2]
    p0, p1, p2 = local[0], local[1], local[2]
    wrench[0] += f0
    wrench[1] += f1
    wrench[2] += f2
    wrench[3] += p1 * f2 - p2 * f1
    wrench[4] += p2 * f0 - p0 * f2
    wrench[5] += p0 * f1 - p1 * f0


# ------------------------------------------------------------------------------------------------ a set of points
@kernel
def point_positions(rotation: np.ndarray, translation: np.ndarray, slot: np.ndarray, local: np.ndarray,
                    out: np.ndarray) -> None:
    """World positions of every point of every state: out[i, k] = R_ij p_k + t_ij, j = slot[k] [m].

    Args:
        rotation: Joint rotations, shape (b, m, 3, 3).
        translation: Joint positions [m], shape (b, m, 3).
        slot: The joint (of the m) of each point, shape (n,).
        local: Points in their joint frames [m], shape (n, 3).
        out: Shape (b, n, 3) (written).
    """
    for i in range(out.shape[0]):
        for k in range(slot.shape[0]):
            point_position(rotation[i, slot[k]], translation[i, slot[k]], local[k], out[i, k])


@kernel
def point_velocities(rotation: np.ndarray, velocity: np.ndarray, slot: np.ndarray, local: np.ndarray,
                     out: np.ndarray) -> None:
    """World velocities of every point of every state [m/s]; velocity: joint velocities (b, m, 6), out (b, n, 3)."""
    for i in range(out.shape[0]):
        for k in range(slot.shape[0]):
            point_velocity(rotation[i, slot[k]], velocity[i, slot[k]], local[k], out[i, k])


@kernel
def point_accelerations(rotation: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray, slot: np.ndarray,
                        local: np.ndarray, out: np.ndarray) -> None:
    """Classical world accelerations of every point of every state [m/s^2]; acceleration (b, m, 6), out (b, n, 3)."""
    for i in range(out.shape[0]):
        for k in range(slot.shape[0]):
            j = slot[k]
            point_acceleration(rotation[i, j], velocity[i, j], acceleration[i, j], local[k], out[i, k])


@kernel
def point_wrenches(rotation: np.ndarray, slot: np.ndarray, local: np.ndarray, forces: np.ndarray,
                   out: np.ndarray) -> None:
    """Joint-frame wrenches of world forces at the points, summed per joint [N, N m].

    Args:
        rotation: Joint rotations, shape (b, m, 3, 3).
        slot: The joint (of the m) of each point, shape (n,).
        local: Points in their joint frames [m], shape (n, 3).
        forces: World forces at the points [N], shape (b, n, 3).
        out: Wrenches [f, m] on the m joints, shape (b, m, 6) (written).
    """
    for i in range(out.shape[0]):
        out[i] = 0.0
        for k in range(slot.shape[0]):
            add_point_wrench(rotation[i, slot[k]], local[k], forces[i, k], out[i, slot[k]])


class PointSet:
    """Points fixed in pinocchio joint frames, evaluated together for a batch of states (module docstring).

    The joint arrays are gathered per joint of :attr:`unique`: rotation (b, m, 3, 3), translation (b, m, 3),
    velocity and acceleration (b, m, 6) [linear, angular], m = len(unique); :attr:`slot` is the joint of each point
    among them. Joint 0 is the world: its points are fixed.
    """

    def __init__(self, joints: Sequence[int], local: np.ndarray) -> None:
        """Create the set.

        Args:
            joints: Pinocchio joint index of each point, length n.
            local: Point positions in their joint frames [m], shape (n, 3).
        """
        self.joints = np.asarray(joints, dtype=np.int64).reshape(-1)
        self.local = np.ascontiguousarray(np.array(local, dtype=float).reshape(-1, 3))
        self.n = len(self.joints)
        self.unique = np.unique(self.joints)
        self.slot = np.ascontiguousarray(np.searchsorted(self.unique, self.joints), dtype=np.int64)

    def world_positions(self, data: pin.Data) -> np.ndarray:
        """World positions of the points of one state, after forwardKinematics (through the accessors) [m], (n, 3)."""
        return np.array([data.oMi[int(j)].act(p) for j, p in zip(self.joints, self.local, strict=True)]).reshape(-1, 3)

    def positions(self, rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
        """World positions [m], shape (b, n, 3), from the joints' rotations (b, m, 3, 3) and positions (b, m, 3)."""
        out = np.empty((len(rotation), self.n, 3))
        point_positions(np.ascontiguousarray(rotation), np.ascontiguousarray(translation), self.slot, self.local, out)
        return out

    def velocities(self, rotation: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """World velocities [m/s], shape (b, n, 3), from the joints' rotations and spatial velocities (b, m, 6)."""
        out = np.empty((len(rotation), self.n, 3))
        point_velocities(np.ascontiguousarray(rotation), np.ascontiguousarray(velocity), self.slot, self.local, out)
        return out

    def accelerations(self, rotation: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray) -> np.ndarray:
        """Classical world accelerations [m/s^2], shape (b, n, 3), from the joints' spatial accelerations (b, m, 6)."""
        out = np.empty((len(rotation), self.n, 3))
        point_accelerations(np.ascontiguousarray(rotation), np.ascontiguousarray(velocity),
                            np.ascontiguousarray(acceleration), self.slot, self.local, out)
        return out

    def wrenches(self, rotation: np.ndarray, forces: np.ndarray) -> np.ndarray:
        """Joint-frame wrenches [f, m] of world forces at the points, summed per joint.

        Args:
            rotation: Joint rotations, shape (b, m, 3, 3).
            forces: World forces at the points [N], shape (b, n, 3).

        Returns:
            Wrenches on the joints of :attr:`unique`, shape (b, m, 6), [N] and [N m].
        """
        out = np.empty((len(rotation), len(self.unique), 6))
        point_wrenches(np.ascontiguousarray(rotation), self.slot, self.local, np.ascontiguousarray(forces, dtype=float),
                       out)
        return out
