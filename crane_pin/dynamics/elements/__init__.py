"""Force elements: parameters only, built from their specs; what they compute is returned, never stored.

- :class:`~.supports.Supports`: flexible supports and tires (spring-dampers at points, world axes).
- :class:`~.line_forces.LineForces`: springs, ropes and slings between two points.
- :class:`~.drives.Drives`: prescribed, flexible and force drives on joint coordinates.
- :class:`~.friction.JointFriction`: LuGre friction with normal forces from the joint reactions.
"""

from .drives import Drive, DriveLoads, Drives, evaluate_profiles
from .friction import SMOOTH_NORM_EPS, Bristles, FrictionJoint, JointFriction
from .line_forces import LineForces, LineState, ReeledLength
from .supports import SupportForces, Supports

__all__ = [
    "Drive", "DriveLoads", "Drives", "evaluate_profiles", "SMOOTH_NORM_EPS", "Bristles", "FrictionJoint",
    "JointFriction", "LineForces", "LineState", "ReeledLength", "SupportForces", "Supports",
]
