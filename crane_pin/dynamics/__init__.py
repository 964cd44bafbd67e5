"""The dynamics core: pure functions of (t, x) over an explicit evaluation record.

- assembly.py: names -> indices, payload, rigging, loop closure at the start, coordinate partitioning (built once)
- workspace.py: the evaluation record and its preallocated arrays
- data_views.py: zero-copy views of pinocchio's per-joint arrays
- rigid_body.py: the pinocchio passes (kinematics, crba, rnea, reactions)
- elements/: force elements (supports, springs and ropes, drives, LuGre friction), parameters only
- forces.py: the element forces of a record, as joint wrenches and generalized forces
- solve.py: the reduced mass matrix, factored once per evaluation
- friction_loop.py: the friction-reaction fixed point (exact affine loop, Newton fallback, lagged option)
- cuts/: cut joints, one class per type on one base; the loops and their reactions
- outputs.py: samples, energies and reactions from a record
- system.py: System, the facade x -> x', Jacobian, samples, inverse dynamics
"""

from .state import EvaluationStats, StateLayout
from .system import System

__all__ = ["System", "StateLayout", "EvaluationStats"]
