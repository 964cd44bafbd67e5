"""Cut joints: one class per cut type on one base, the loops of a model, and their closure."""

from .base import CutFrames, CutGeometry, CutJoint
from .loops import CLOSURE_TOL, CUT_TYPES, Loops, solve_closure
from .planar import PlanarCut
from .revolute import RevoluteCut
from .spherical import SphericalCut

__all__ = [
    "CutFrames", "CutGeometry", "CutJoint", "CLOSURE_TOL", "CUT_TYPES", "Loops", "solve_closure", "PlanarCut",
    "RevoluteCut", "SphericalCut",
]
