"""The cut joint: two frames A (on link_a) and B (on link_b) whose relative motion a closure restricts.

With d = r_B - r_A, the axes n1, n2 of A normal to its axis e_A, and the axis e_B of B (world vectors), a cut type
gives its closure equations Phi(q) = 0, their velocity rows C (C v = 0, from the frame Jacobians J in world-aligned
axes), the drift gamma (C a + gamma = 0, from the frames' accelerations at a = 0) and the wrench that a multiplier
lambda on its rows applies: C^T lambda is a force on B at r_B (and its opposite on A at r_A) from the position rows,
a moment on B (and its opposite on A) from the alignment rows.

A cut type evaluates all the cuts of its type at once: every array has the cuts first (k cuts), so that a crane's
loops cost a few numpy expressions per state, not a Python loop over cuts and rows.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ...urdf_ext import LoopSpec
from ..points import cross_rows

__all__ = ["CutFrames", "CutGeometry", "CutMotion", "CutJoint", "dot_rows"]


def dot_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dot product along the last axis, shape a.shape[:-1]."""
    return (a * b).sum(axis=-1)


@dataclass(frozen=True)
class CutFrames:
    """The two frames of one cut joint in the system's model.

    Attributes:
        spec: The <crane:loop> tag.
        frame_a: Frame index of A (on link_a).
        frame_b: Frame index of B (on link_b, or on the world).
        joint_a: Joint that moves A.
        joint_b: Joint that moves B.
        local_a: Position of A in joint_a's frame [m].
        local_b: Position of B in joint_b's frame [m].
    """

    spec: LoopSpec
    frame_a: int
    frame_b: int
    joint_a: int
    joint_b: int
    local_a: np.ndarray
    local_b: np.ndarray


class CutGeometry(NamedTuple):
    """World geometry of k cut joints at one configuration, fields of shape (k, 3) but the normals (k, 2, 3).

    Attributes:
        d: r_B - r_A [m].
        normals: The normals n1, n2 of A's axis (A's x and y axes).
        e_a: A's axis.
        e_b: B's axis.
        r_a: A's position [m].
        r_b: B's position [m].
    """

    d: np.ndarray
    normals: np.ndarray
    e_a: np.ndarray
    e_b: np.ndarray
    r_a: np.ndarray
    r_b: np.ndarray

    @property
    def n1(self) -> np.ndarray:
        """First normal of A's axis, (k, 3)."""
        return self.normals[:, 0]

    @property
    def n2(self) -> np.ndarray:
        """Second normal of A's axis, (k, 3)."""
        return self.normals[:, 1]

    def select(self, index: np.ndarray) -> CutGeometry:
        """The geometry of some of the cuts."""
        return CutGeometry(*(field[index] for field in self))


class CutMotion(NamedTuple):
    """Velocities and classical accelerations at a = 0 of the frames A and B of k cuts, world axes, (k, 3) each."""

    v_a: np.ndarray
    w_a: np.ndarray
    acc_a: np.ndarray
    alpha_a: np.ndarray
    v_b: np.ndarray
    w_b: np.ndarray
    acc_b: np.ndarray
    alpha_b: np.ndarray

    def select(self, index: np.ndarray) -> CutMotion:
        """The motion of some of the cuts."""
        return CutMotion(*(field[index] for field in self))


class CutJoint(ABC):
    """Base of the cut types: the rows of k closures of one type. Each subclass gives the equations of its type."""

    rows = 0
    kind = ""

    @staticmethod
    def geometry(rotation_a: np.ndarray, translation_a: np.ndarray, rotation_b: np.ndarray,
                 translation_b: np.ndarray) -> CutGeometry:
        """The world geometry from the placements of A and B (oMf), shapes (k, 3, 3) and (k, 3)."""
        return CutGeometry(translation_b - translation_a, rotation_a[:, :, :2].transpose(0, 2, 1), rotation_a[:, :, 2],
                           rotation_b[:, :, 2], translation_a, translation_b)

    @abstractmethod
    def residual(self, g: CutGeometry) -> np.ndarray:
        """Phi of the cuts, shape (k, rows)."""

    @abstractmethod
    def jacobian(self, g: CutGeometry, lin_a: np.ndarray, ang_a: np.ndarray, lin_b: np.ndarray,
                 ang_b: np.ndarray) -> np.ndarray:
        """C of the cuts, shape (k, rows, nv), from the frame Jacobians of A and B, world-aligned.

        Args:
            g: The geometry.
            lin_a: Linear rows of A's Jacobian, (k, nv, 3) (columns first).
            ang_a: Angular rows of A's Jacobian, (k, nv, 3).
            lin_b: Linear rows of B's Jacobian.
            ang_b: Angular rows of B's Jacobian.
        """

    @abstractmethod
    def gamma(self, g: CutGeometry, m: CutMotion) -> np.ndarray:
        """dC/dt v of the cuts, shape (k, rows), from the frames' velocities and classical accelerations at a = 0."""

    @abstractmethod
    def unit_wrench(self, g: CutGeometry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World force and moment on B per unit multiplier of each row, and the extra moment on A.

        Returns:
            force on B (k, rows, 3) [N], moment on B (k, rows, 3) [N m], extra moment on A (k, rows, 3) (planar
            rows: n_k x d, which vanishes at closure).
        """

    def assembly_error(self, g: CutGeometry) -> list[tuple[float, str]]:
        """Per cut, the largest violation of what the cut's type constrains, and which direction it is.

        The default is the largest |Phi| row; a planar cut also checks what its in-plane rows leave out.
        """
        phi = np.abs(self.residual(g))
        return [(float(row.max()) if row.size else 0.0, "closure") for row in phi]


def cross_normals(a: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """A x n for each cut's two normals, a (k, 3), normals (k, 2, 3): shape (k, 2, 3)."""
    return cross_rows(a[:, None, :], normals)
