"""Cut-joint loop closures (PHYSICS.md section 6; seed 000: cut-joint technique, Lagrange multipliers).

A closed loop (a hydraulic cylinder: barrel, rod, and the rod eye on the boom) is cut at one joint. The cut joint
becomes equations Phi(q) = 0 between a frame A on link_a (at xyz_a, z axis = the loop axis) and a frame B on
link_b (at xyz_b, same orientation at closure); one class per cut type (spherical, revolute, planar) gives its rows.

The loops of a crane are planar, so a revolute cut has redundant rows; the rows that are independent at the start
configuration are kept (rank-revealing QR), and the coordinates that the loops fix (one per kept row) are chosen
among the free 1-DOF joints by QR with column pivoting: coordinate partitioning. The independent coordinates are
integrated; the dependent ones are solved by Newton's method in every evaluation, which keeps Phi at 1e-12.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin
import scipy.linalg

from ...errors import SolverError
from ...urdf_ext import LoopSpec
from ..data_views import DataViews
from ..points import axis_frame
from .base import CutFrames, CutGeometry, CutJoint
from .planar import PlanarCut
from .revolute import RevoluteCut
from .spherical import SphericalCut

__all__ = ["Loops", "CutFrames", "solve_closure", "CUT_TYPES", "CLOSURE_TOL"]

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
CLOSURE_TOL = 1e-12  # [m] or [rad]: the dependent coordinates are solved to this residual
RANK_TOL = 1e-9  # relative: rows (columns) with smaller pivots are redundant (unusable)
CUT_TYPES: dict[str, type[CutJoint]] = {"spherical": SphericalCut, "revolute": RevoluteCut, "planar": PlanarCut}


class Loops:
    """All loop closures of a model: residuals, Jacobians, gamma, and the cut-joint wrenches.

    Every method reads the frame placements of a Data through its :class:`DataViews` (after forwardKinematics and
    updateFramePlacements), and the frame Jacobians after computeJointJacobians.
    """

    def __init__(self, model: pin.Model, frames: Sequence[CutFrames]) -> None:
        """Set up the closures on a model whose cut frames were added already.

        Args:
            model: The system's pinocchio model (with the cut frames).
            frames: One entry per loop.
        """
        self.model = model
        self.loops = tuple(frames)
        self.cuts = tuple(CUT_TYPES[f.spec.type](f) for f in self.loops)
        self.names = tuple(f.spec.name for f in self.loops)
        self.offsets = np.cumsum([0] + [cut.rows for cut in self.cuts])
        self.n_rows = int(self.offsets[-1])
        self.kept = np.arange(self.n_rows)  # independent rows (set by select_rows)
        self._frame_ids = np.array([[f.frame_a, f.frame_b] for f in self.loops], dtype=int).reshape(-1, 2)

    def __len__(self) -> int:
        return len(self.loops)

    @staticmethod
    def add_frames(
        model: pin.Model, crane_links: dict[str, tuple[int, pin.SE3]], specs: Sequence[LoopSpec]
    ) -> list[CutFrames]:
        """Add the two cut frames of every loop to the model.

        Args:
            model: The system's model (modified: frames are appended).
            crane_links: Link name -> (joint index, placement of the link in the joint frame).
            specs: The loop tags.

        Returns:
            The frames of each loop.
        """
        out = []
        for spec in specs:
            ids, joints, locals_ = [], [], []
            rotation = axis_frame(spec.axis if spec.axis is not None else (0.0, 0.0, 1.0))
            for side, link, xyz in (("a", spec.link_a, spec.xyz_a), ("b", spec.link_b, spec.xyz_b)):
                joint, placement = crane_links[link]
                # z axis = the loop axis, given in link_a's frame (and, for a revolute cut, in link_b's too)
                local = placement * pin.SE3(rotation, np.asarray(xyz, dtype=float))
                frame = pin.Frame(f"loop:{spec.name}:{side}", joint, local, pin.FrameType.OP_FRAME)
                ids.append(model.addFrame(frame, False))
                joints.append(joint)
                locals_.append(np.array(local.translation))
            out.append(CutFrames(spec, ids[0], ids[1], joints[0], joints[1], locals_[0], locals_[1]))
        return out

    # ------------------------------------------------------------------------------------------- geometry
    def geometries(self, views: DataViews) -> list[CutGeometry]:
        """The world geometry of every cut, from the frame placements."""
        rotation, translation = views.frame_rotation, views.frame_translation
        return [
            CutJoint.geometry(rotation[a], translation[a], rotation[b], translation[b]) for a, b in self._frame_ids
        ]

    def residual(self, views: DataViews, geometries: list[CutGeometry] | None = None) -> np.ndarray:
        """All closure equations Phi, shape (n_rows,)."""
        geometries = self.geometries(views) if geometries is None else geometries
        if not self.cuts:
            return np.zeros(0)
        return np.concatenate([cut.residual(g) for cut, g in zip(self.cuts, geometries, strict=True)])

    def position_error(self, views: DataViews) -> np.ndarray:
        """|r_B - r_A| of every loop [m], shape (n_loops,) (the closure error reported as loops/<name>/residual)."""
        return np.array([np.linalg.norm(g.d) for g in self.geometries(views)])

    def jacobians(self, data: pin.Data, geometries: list[CutGeometry]) -> tuple[np.ndarray, np.ndarray]:
        """C (all rows, (n_rows, nv)) and the cut joints' rotation rows e_A . (w_B - w_A) ((n_loops, nv)).

        One pass over the frame Jacobians, after computeJointJacobians and updateFramePlacements.
        """
        model = self.model
        out = np.empty((self.n_rows, model.nv))
        rotation = np.empty((len(self.loops), model.nv))
        for k, (cut, g) in enumerate(zip(self.cuts, geometries, strict=True)):
            jac_a = pin.getFrameJacobian(model, data, cut.frames.frame_a, LWA)
            jac_b = pin.getFrameJacobian(model, data, cut.frames.frame_b, LWA)
            rotation[k] = g.e_a @ (jac_b[3:] - jac_a[3:])
            out[self.offsets[k] : self.offsets[k + 1]] = cut.jacobian(g, jac_a, jac_b)
        return out, rotation

    def gamma(self, data: pin.Data, geometries: list[CutGeometry]) -> np.ndarray:
        """Gamma = dC/dt v (all rows) after forwardKinematics(q, v, 0) and updateFramePlacements, shape (n_rows,)."""
        model = self.model
        out = np.empty(self.n_rows)
        for k, (cut, g) in enumerate(zip(self.cuts, geometries, strict=True)):
            frame_a, frame_b = cut.frames.frame_a, cut.frames.frame_b
            out[self.offsets[k] : self.offsets[k + 1]] = cut.gamma(
                g,
                pin.getFrameVelocity(model, data, frame_a, LWA).vector,
                pin.getFrameVelocity(model, data, frame_b, LWA).vector,
                pin.getFrameClassicalAcceleration(model, data, frame_a, LWA).vector,
                pin.getFrameClassicalAcceleration(model, data, frame_b, LWA).vector,
            )
        return out

    def unit_wrenches(self, geometries: list[CutGeometry]) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Per loop: world force and moment on B per unit multiplier of each of its rows, and the moment on A."""
        return [cut.unit_wrench(g) for cut, g in zip(self.cuts, geometries, strict=True)]

    def wrenches(self, geometries: list[CutGeometry], multipliers: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """World force and moment on body B of every loop for multipliers on the kept rows.

        Args:
            geometries: The cuts' geometry at the state.
            multipliers: lambda on the kept rows, shape (len(kept),).

        Returns:
            Per loop: (force on B at r_B [N], moment on B [N m]), world axes. A takes the opposite (plus, for planar
            rows, the moment (n x d) lambda of the rotating normals, which vanishes at closure).
        """
        full = np.zeros(self.n_rows)
        full[self.kept] = multipliers
        return [
            cut.wrench(g, full[self.offsets[k] : self.offsets[k + 1]])
            for k, (cut, g) in enumerate(zip(self.cuts, geometries, strict=True))
        ]

    def assembly_errors(self, views: DataViews) -> list[tuple[float, str]]:
        """Per loop: the largest violation of what its type constrains and its direction (after the assembly)."""
        return [cut.assembly_error(g) for cut, g in zip(self.cuts, self.geometries(views), strict=True)]

    # ------------------------------------------------------------------------------------------- partition
    def select_rows(self, jacobian: np.ndarray, columns: np.ndarray) -> None:
        """Keep the rows of C that are independent on the given columns (rank-revealing QR of C^T).

        Args:
            jacobian: C at the assembled configuration, shape (n_rows, nv).
            columns: Coordinates that may move (free and dependent ones).
        """
        sub = jacobian[:, columns]
        if sub.size == 0:
            self.kept = np.arange(0)
            return
        _, r, perm = scipy.linalg.qr(sub.T, pivoting=True, mode="economic")
        diag = np.abs(np.diag(r))
        rank = int(np.sum(diag > RANK_TOL * max(diag[0], 1e-300)))
        self.kept = np.sort(perm[:rank])

    def dependent_columns(self, jacobian: np.ndarray, candidates: np.ndarray) -> np.ndarray:
        """Coordinates the kept rows fix: QR with column pivoting of C_kept on the candidate columns.

        Raises:
            SolverError: If the loops cannot fix as many coordinates as they have independent rows.
        """
        sub = jacobian[np.ix_(self.kept, candidates)]
        _, r, perm = scipy.linalg.qr(sub, pivoting=True, mode="economic")
        diag = np.abs(np.diag(r))
        n = len(self.kept)
        if len(diag) < n or diag[n - 1] <= RANK_TOL * max(diag[0], 1e-300):
            raise SolverError(
                f"loops {', '.join(self.names)}: the closure equations do not determine {n} of the joint coordinates "
                "(a loop through prescribed joints only, or a singular configuration)"
            )
        return np.sort(candidates[perm[:n]])


def solve_closure(
    model: pin.Model,
    data: pin.Data,
    views: DataViews,
    loops: Loops,
    q_ref: np.ndarray,
    dq: np.ndarray,
    columns: np.ndarray,
    *,
    rows: np.ndarray | None = None,
    max_iter: int = 30,
    tol: float = CLOSURE_TOL,
) -> tuple[np.ndarray, float, int]:
    """Newton's method on Phi(integrate(q_ref, dq)) = 0 for the entries dq[columns] (least squares if not square).

    The Jacobian is computed at the start and reused while the residual contracts (a chord method: the start is
    the state's own dependent coordinates, close to the solution); it is recomputed when the contraction stalls.
    On return, data holds forwardKinematics, the frame placements and the joint Jacobians of the returned q.

    Args:
        model: The model.
        data: Scratch data.
        views: Views of data.
        loops: The closures.
        q_ref: Reference configuration.
        dq: Increments (modified in place on the given columns).
        columns: The unknowns (1-DOF joint coordinates).
        rows: The equations (default: the kept rows).
        max_iter: Iteration limit.
        tol: Residual tolerance [m] or [rad].

    Returns:
        (q, max |Phi| of the rows, iterations); a residual above tol means it did not close (the iteration limit,
        or a singular closure Jacobian).
    """
    rows = loops.kept if rows is None else rows
    residual, previous = np.inf, np.inf
    step_matrix: np.ndarray | None = None
    for iteration in range(max_iter + 1):
        q = pin.integrate(model, q_ref, dq)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        geometries = loops.geometries(views)
        phi = loops.residual(views, geometries)[rows]
        residual = float(np.max(np.abs(phi))) if phi.size else 0.0
        if residual <= tol or iteration == max_iter:
            return q, residual, iteration
        if step_matrix is None or residual > 0.25 * previous:  # (re)compute the Jacobian where it stopped paying
            jac = loops.jacobians(data, geometries)[0][np.ix_(rows, columns)]
            square = jac.shape[0] == jac.shape[1]  # coordinate partitioning: as many unknowns as independent rows
            try:
                step_matrix = np.linalg.inv(jac) if square else np.linalg.pinv(jac)
            except np.linalg.LinAlgError:  # a singular closure: not solved; the caller names the loop
                return q, residual, iteration
        previous = residual
        dq[columns] -= step_matrix @ phi
    return q, residual, max_iter
