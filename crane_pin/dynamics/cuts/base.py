"""The cut joint: two frames A (on link_a) and B (on link_b) whose relative motion a closure restricts.

With d = r_B - r_A, the axes n1, n2 of A normal to its axis e_A, and the axis e_B of B (world vectors), a cut type
gives its closure equations Phi(q) = 0, their velocity rows C (C v = 0, from the frame Jacobians J in world-aligned
axes), the drift gamma (C a + gamma = 0, from the frames' accelerations at a = 0) and the wrench that a multiplier
lambda on its rows applies: C^T lambda is a force on B at r_B (and its opposite on A at r_A) from the position rows,
a moment on B (and its opposite on A) from the alignment rows.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ...urdf_ext import LoopSpec

__all__ = ["CutFrames", "CutGeometry", "CutJoint", "cross3"]


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """A x b of two 3-vectors (np.cross costs about 90 us on 3-vectors here)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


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
    """World geometry of a cut joint at one configuration.

    Attributes:
        d: r_B - r_A [m].
        n1: First normal of A's axis.
        n2: Second normal of A's axis.
        e_a: A's axis.
        e_b: B's axis.
    """

    d: np.ndarray
    n1: np.ndarray
    n2: np.ndarray
    e_a: np.ndarray
    e_b: np.ndarray


class CutJoint(ABC):
    """Base of the cut types: the rows of one closure. Each subclass gives the equations of its type."""

    rows = 0
    kind = ""

    def __init__(self, frames: CutFrames) -> None:
        """Set up the cut on its frames.

        Args:
            frames: The two frames of the cut.
        """
        self.frames = frames
        self.name = frames.spec.name

    @staticmethod
    def geometry(rotation_a: np.ndarray, translation_a: np.ndarray, rotation_b: np.ndarray,
                 translation_b: np.ndarray) -> CutGeometry:
        """The world geometry from the placements of A and B (oMf)."""
        return CutGeometry(translation_b - translation_a, rotation_a[:, 0], rotation_a[:, 1], rotation_a[:, 2],
                           rotation_b[:, 2])

    @abstractmethod
    def residual(self, g: CutGeometry) -> np.ndarray:
        """Phi of this cut, shape (rows,)."""

    @abstractmethod
    def jacobian(self, g: CutGeometry, jac_a: np.ndarray, jac_b: np.ndarray) -> np.ndarray:
        """C of this cut, shape (rows, nv), from the frame Jacobians of A and B (6, nv), world-aligned."""

    @abstractmethod
    def gamma(self, g: CutGeometry, velocity_a: np.ndarray, velocity_b: np.ndarray, acceleration_a: np.ndarray,
              acceleration_b: np.ndarray) -> np.ndarray:
        """dC/dt v of this cut, shape (rows,), from the frames' velocities and classical accelerations at a = 0.

        Args:
            g: The geometry.
            velocity_a: [v, w] of A, world-aligned.
            velocity_b: [v, w] of B.
            acceleration_a: Classical [a, alpha] of A at a = 0.
            acceleration_b: The same for B.
        """

    @abstractmethod
    def unit_wrench(self, g: CutGeometry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World force and moment on B per unit multiplier of each row, and the extra moment on A.

        Returns:
            force on B (rows, 3) [N], moment on B (rows, 3) [N m], extra moment on A (rows, 3) (planar rows:
            n_k x d, which vanishes at closure).
        """

    def wrench(self, g: CutGeometry, multipliers: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World force on B at r_B [N] and moment on B [N m] of the multipliers of all rows, shape (rows,)."""
        force, moment, _ = self.unit_wrench(g)
        return multipliers @ force, multipliers @ moment

    def assembly_error(self, g: CutGeometry) -> tuple[float, str]:
        """The largest violation of what the cut's type constrains, and which direction it is (the assembly check).

        The default is the largest |Phi| row; a planar cut also checks what its in-plane rows leave out.
        """
        phi = np.abs(self.residual(g))
        return float(phi.max()) if phi.size else 0.0, "closure"
