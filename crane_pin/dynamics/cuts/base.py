"""The cut joint: two frames A (on link_a) and B (on link_b) whose relative motion a closure restricts.

With d = r_B - r_A, the axes n1, n2 of A normal to its axis e_A, and the axis e_B of B (world vectors), a cut type
gives its closure equations Phi(q) = 0, their velocity rows C (C v = 0, from the frame Jacobians J in world-aligned
axes), the drift gamma (C a + gamma = 0, from the frames' accelerations at a = 0) and the wrench that a multiplier
lambda on its rows applies: C^T lambda is a force on B at r_B (and its opposite on A at r_A) from the position rows,
a moment on B (and its opposite on A) from the alignment rows.

A cut type is data to the kernels of loops.py: its integer code (loops.CUT_CODES) and its number of rows, in one
table row per cut, so that one kernel evaluates every cut of every loop of a batch of states. The class of a type
documents its equations (the kernels follow them term by term) and checks its assembly.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np

from ...urdf_ext import LoopSpec

__all__ = ["CutFrames", "CutGeometry", "CutJoint", "dot_rows"]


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
    """World placements of the cut frames of b states: what the kernels read, and the cuts' geometry from them.

    Attributes:
        rotation: The frames' world rotations, (b, 2n, 3, 3), A and B of each loop in turn (C-contiguous).
        translation: Their world positions [m], (b, 2n, 3).

    The derived fields have the cuts of all states first, state-major: (b n, 3), the normals (b n, 2, 3).
    """

    rotation: np.ndarray
    translation: np.ndarray

    @property
    def r_a(self) -> np.ndarray:
        """A's position [m]."""
        return self.translation[:, 0::2].reshape(-1, 3)

    @property
    def r_b(self) -> np.ndarray:
        """B's position [m]."""
        return self.translation[:, 1::2].reshape(-1, 3)

    @property
    def d(self) -> np.ndarray:
        """r_B - r_A [m]."""
        return self.r_b - self.r_a

    @property
    def normals(self) -> np.ndarray:
        """The normals n1, n2 of A's axis (A's x and y axes), (b n, 2, 3)."""
        return self.rotation[:, 0::2, :, :2].swapaxes(-1, -2).reshape(-1, 2, 3)

    @property
    def n1(self) -> np.ndarray:
        """First normal of A's axis."""
        return self.rotation[:, 0::2, :, 0].reshape(-1, 3)

    @property
    def n2(self) -> np.ndarray:
        """Second normal of A's axis."""
        return self.rotation[:, 0::2, :, 1].reshape(-1, 3)

    @property
    def e_a(self) -> np.ndarray:
        """A's axis."""
        return self.rotation[:, 0::2, :, 2].reshape(-1, 3)

    @property
    def e_b(self) -> np.ndarray:
        """B's axis."""
        return self.rotation[:, 1::2, :, 2].reshape(-1, 3)


class CutJoint:
    """Base of the cut types: the rows of a closure of one type. Each subclass gives the equations of its type.

    Attributes:
        rows: Number of closure equations.
        kind: The type's name in <crane:loop type=...>.
    """

    rows: ClassVar[int] = 0
    kind: ClassVar[str] = ""

    def assembly_error(self, g: CutGeometry, phi: np.ndarray) -> list[tuple[float, str]]:
        """Per cut, the largest violation of what the cut's type constrains, and which direction it is.

        The default is the largest |Phi| row; a planar cut also checks what its in-plane rows leave out.

        Args:
            g: The geometry of the cuts of this type (one state).
            phi: Their closure equations, (k, rows).
        """
        size = np.abs(phi)
        return [(float(row.max()) if row.size else 0.0, "closure") for row in size]
