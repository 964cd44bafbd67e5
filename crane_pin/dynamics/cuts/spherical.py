"""Spherical cut joint: d = 0 (3 rows)."""

from __future__ import annotations

from .base import CutJoint

__all__ = ["SphericalCut"]


class SphericalCut(CutJoint):
    """d = r_B - r_A = 0.

    Velocity rows C = J_B,lin - J_A,lin; drift gamma = a_B - a_A (classical accelerations at a = 0); the row k's
    multiplier is a force along the world axis k on B (its opposite on A), no moment.
    """

    rows = 3
    kind = "spherical"
