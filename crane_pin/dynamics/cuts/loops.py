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
from typing import NamedTuple

import numpy as np
import pinocchio as pin
import scipy.linalg

from ...errors import SolverError
from ...urdf_ext import LoopSpec
from ..data_views import DataViews
from ..points import axis_frame, cross_rows, skew
from .base import CutFrames, CutGeometry, CutJoint, CutMotion, dot_rows
from .planar import PlanarCut
from .revolute import RevoluteCut
from .spherical import SphericalCut

__all__ = ["Loops", "CutFrames", "Placements", "placement_pass", "solve_closure", "solve_closure_batch", "CUT_TYPES",
           "CLOSURE_TOL"]

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
CLOSURE_TOL = 1e-12  # [m] or [rad]: the dependent coordinates are solved to this residual
RANK_TOL = 1e-9  # relative: rows (columns) with smaller pivots are redundant (unusable)
CUT_TYPES: dict[str, type[CutJoint]] = {"spherical": SphericalCut, "revolute": RevoluteCut, "planar": PlanarCut}


class Loops:
    """All loop closures of a model: residuals, Jacobians, gamma, and the cut-joint wrenches.

    Every method reads the frame placements of a Data through its :class:`DataViews` (after forwardKinematics and
    updateFramePlacements), the frame Jacobians from data.J after computeJointJacobians, and gamma from the joints'
    velocities and accelerations after forwardKinematics(q, v, 0). The cuts of one type are evaluated together.
    """

    def __init__(self, model: pin.Model, frames: Sequence[CutFrames]) -> None:
        """Set up the closures on a model whose cut frames were added already.

        Args:
            model: The system's pinocchio model (with the cut frames).
            frames: One entry per loop.
        """
        self.model = model
        self.loops = tuple(frames)
        self.cuts = tuple(CUT_TYPES[f.spec.type]() for f in self.loops)
        self.names = tuple(f.spec.name for f in self.loops)
        self.offsets = np.cumsum([0] + [cut.rows for cut in self.cuts])
        self.n_rows = int(self.offsets[-1])
        self.kept = np.arange(self.n_rows)  # independent rows (set by select_rows)
        n = len(self.loops)
        self._frame_ids = np.array([[f.frame_a, f.frame_b] for f in self.loops], dtype=int).reshape(-1)
        self._joints = np.array([[f.joint_a, f.joint_b] for f in self.loops], dtype=int).reshape(-1)
        self._local = np.array([[f.local_a, f.local_b] for f in self.loops], dtype=float).reshape(-1, 3)
        self._local_skew = skew(-self._local)  # w x r = [-r]x w
        # the columns of v that move each frame (its joint's support): a frame's Jacobian is data.J on them
        support = np.zeros((2 * n, model.nv))
        for k, joint in enumerate(self._joints):
            for j in model.supports[int(joint)][1:]:
                ref = model.joints[j]
                support[k, ref.idx_v : ref.idx_v + ref.nv] = 1.0
        self._support = support[:, :, None]  # (2n, nv, 1): the Jacobian's columns first
        # the cuts by type: (the type, its loops, the rows of each of its loops (k, rows))
        self._groups = []
        for kind in dict.fromkeys(cut.kind for cut in self.cuts):
            index = np.array([k for k, cut in enumerate(self.cuts) if cut.kind == kind], dtype=int)
            cut = self.cuts[int(index[0])]
            rows = self.offsets[index][:, None] + np.arange(cut.rows)[None, :]
            self._groups.append((cut, index, rows, len(index) == n))
        self._row_loops = (np.repeat(np.arange(n), np.diff(self.offsets))[None, :] == np.arange(n)[:, None]).astype(
            float)  # (n, n_rows): which loop each row belongs to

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
    # The batched methods take the cut frames' placements of b states, (b, 2n, 3, 3) and (b, 2n, 3) with A and B
    # of each loop in turn, and return arrays with the states first. The single-state methods read a Data.
    def geometry_batch(self, frame_rotation: np.ndarray, frame_translation: np.ndarray) -> CutGeometry:
        """The world geometry of every cut of b states: fields (b * n, ...), state-major."""
        b, n = len(frame_rotation), len(self.loops)
        rotation = frame_rotation.reshape(b, n, 2, 3, 3)
        translation = frame_translation.reshape(b, n, 2, 3)
        return CutJoint.geometry(rotation[:, :, 0].reshape(-1, 3, 3), translation[:, :, 0].reshape(-1, 3),
                                 rotation[:, :, 1].reshape(-1, 3, 3), translation[:, :, 1].reshape(-1, 3))

    def _part(self, geometries: CutGeometry, index: np.ndarray, every: bool) -> CutGeometry:
        """The geometry of the cuts of one type (all of them as they are, when every cut is of that type)."""
        if every:
            return geometries
        n = len(self.loops)
        b = len(geometries.d) // n
        return geometries.select((np.arange(b)[:, None] * n + index[None, :]).reshape(-1))

    def residual_batch(self, geometries: CutGeometry) -> np.ndarray:
        """All closure equations Phi of b states, shape (b, n_rows)."""
        b = len(geometries.d) // max(len(self.loops), 1)
        out = np.empty((b, self.n_rows))
        for cut, index, rows, every in self._groups:
            out[:, rows.reshape(-1)] = cut.residual(self._part(geometries, index, every)).reshape(b, -1)
        return out

    def jacobians_batch(self, geometries: CutGeometry, joint_jacobian: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """C of b states ((b, n_rows, nv)) and the cut joints' rotation rows e_A . (w_B - w_A) ((b, n_loops, nv)).

        The frames' world-aligned Jacobians from data.J (joint_jacobian, (b, 6, nv): world axes, the velocity of
        the point at the origin): J_lin = J_O,lin + J_ang x r_frame.
        """
        n, nv = len(self.loops), self.model.nv
        b = len(joint_jacobian)
        columns = joint_jacobian.swapaxes(1, 2)[:, None] * self._support  # (b, 2n, nv, 6)
        position = np.stack([geometries.r_a, geometries.r_b], axis=1).reshape(b, 2 * n, 1, 3)
        linear = columns[..., :3] + cross_rows(columns[..., 3:], position)
        angular = columns[..., 3:]
        out = np.empty((b, self.n_rows, nv))
        for cut, index, rows, every in self._groups:
            k = len(index)
            a, c = 2 * index, 2 * index + 1
            part = cut.jacobian(self._part(geometries, index, every), linear[:, a].reshape(b * k, nv, 3),
                                angular[:, a].reshape(b * k, nv, 3), linear[:, c].reshape(b * k, nv, 3),
                                angular[:, c].reshape(b * k, nv, 3))
            out[:, rows.reshape(-1)] = part.reshape(b, -1, nv)
        rotation = dot_rows(geometries.e_a.reshape(b, n, 1, 3), angular[:, 1::2] - angular[:, 0::2])
        return out, rotation

    def gamma_batch(self, geometries: CutGeometry, velocity: np.ndarray, acceleration: np.ndarray,
                    rotation: np.ndarray) -> np.ndarray:
        """Gamma = dC/dt v of b states, shape (b, n_rows), from the frames' joints after forwardKinematics(q, v, 0).

        The frames' velocities and classical accelerations from their joints' (local axes, r the frame's position
        in its joint frame): v_r = v + w x r, a_r = a + alpha x r + w x v_r, turned into world axes.

        Args:
            geometries: The cuts' geometry of the b states.
            velocity: Spatial velocities [v, w] of the frames' joints (:attr:`frame_joints`), (b, 2n, 6).
            acceleration: Their spatial accelerations at a = 0, (b, 2n, 6).
            rotation: Their world rotations, (b, 2n, 3, 3).
        """
        b = len(velocity)
        w = velocity[..., 3:]
        turned = self._local_skew @ np.stack([w, acceleration[..., 3:]], axis=-1)  # (b, 2n, 3, 2): w x r, alpha x r
        v_r = velocity[..., :3] + turned[..., 0]
        a_r = acceleration[..., :3] + turned[..., 1] + cross_rows(w, v_r)
        world = rotation @ np.stack([v_r, w, a_r, acceleration[..., 3:]], axis=-1)  # (b, 2n, 3, 4)
        motion = world.transpose(3, 0, 1, 2)  # (4, b, 2n, 3)
        out = np.empty((b, self.n_rows))
        for cut, index, rows, every in self._groups:
            a, c = 2 * index, 2 * index + 1
            side_a = motion[:, :, a].reshape(4, -1, 3)
            side_b = motion[:, :, c].reshape(4, -1, 3)
            m = CutMotion(*side_a, *side_b)
            out[:, rows.reshape(-1)] = cut.gamma(self._part(geometries, index, every), m).reshape(b, -1)
        return out

    def unit_wrenches_batch(self, geometries: CutGeometry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World force and moment on B per unit multiplier of every row, and the extra moment on A, (b, n_rows, 3)."""
        b = len(geometries.d) // max(len(self.loops), 1)
        force, moment_b, moment_a = (np.empty((b, self.n_rows, 3)) for _ in range(3))
        for cut, index, rows, every in self._groups:
            flat = rows.reshape(-1)
            parts = cut.unit_wrench(self._part(geometries, index, every))
            for out, part in zip((force, moment_b, moment_a), parts, strict=True):
                out[:, flat] = part.reshape(b, -1, 3)
        return force, moment_b, moment_a

    def wrenches_batch(self, geometries: CutGeometry, multipliers: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World force on B at r_B [N] and moment on B [N m] of every loop of b states, each (b, n_loops, 3).

        Args:
            geometries: The cuts' geometry of the b states.
            multipliers: lambda on the kept rows, shape (b, len(kept)). A takes the opposite (plus, for planar
                rows, the moment (n x d) lambda of the rotating normals, which vanishes at closure).
        """
        full = np.zeros((len(multipliers), self.n_rows))
        full[:, self.kept] = multipliers
        force, moment, _ = self.unit_wrenches_batch(geometries)
        return self._row_loops @ (full[..., None] * force), self._row_loops @ (full[..., None] * moment)

    @property
    def frame_joints(self) -> np.ndarray:
        """The joints of the cut frames, A and B of each loop in turn, shape (2n,)."""
        return self._joints

    @property
    def frame_ids(self) -> np.ndarray:
        """The cut frames, A and B of each loop in turn, shape (2n,)."""
        return self._frame_ids

    def geometries(self, views: DataViews) -> CutGeometry:
        """The world geometry of every cut of the state in a Data (the loops first), from its frame placements."""
        ids = self._frame_ids
        return self.geometry_batch(views.frame_rotation[ids][None], views.frame_translation[ids][None])

    def residual(self, views: DataViews, geometries: CutGeometry | None = None) -> np.ndarray:
        """All closure equations Phi of the state in a Data, shape (n_rows,)."""
        return self.residual_batch(self.geometries(views) if geometries is None else geometries)[0]

    def position_error(self, views: DataViews) -> np.ndarray:
        """|r_B - r_A| of every loop [m], shape (n_loops,) (the closure error reported as loops/<name>/residual)."""
        d = self.geometries(views).d
        return np.sqrt(dot_rows(d, d))

    def jacobians(self, data: pin.Data, geometries: CutGeometry) -> tuple[np.ndarray, np.ndarray]:
        """C ((n_rows, nv)) and the rotation rows ((n_loops, nv)) after computeJointJacobians, updateFramePlacements."""
        jac, rotation = self.jacobians_batch(geometries, data.J[None])
        return jac[0], rotation[0]

    def gamma(self, views: DataViews, geometries: CutGeometry) -> np.ndarray:
        """Gamma (all rows) after forwardKinematics(q, v, 0) and updateFramePlacements, shape (n_rows,)."""
        joints = self._joints
        return self.gamma_batch(geometries, views.v[joints][None], views.a[joints][None],
                                views.rotation[joints][None])[0]

    def assembly_errors(self, views: DataViews) -> list[tuple[float, str]]:
        """Per loop: the largest violation of what its type constrains and its direction (after the assembly)."""
        geometries = self.geometries(views)
        out: list[tuple[float, str]] = [(0.0, "")] * len(self.loops)
        for cut, index, _, every in self._groups:
            for k, error in zip(index, cut.assembly_error(self._part(geometries, index, every)), strict=True):
                out[int(k)] = error
        return out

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


class Placements(NamedTuple):
    """What one placement pass (computeJointJacobians, updateFramePlacements) leaves in a Data, for b states.

    Attributes:
        frame_rotation: The cut frames' world rotations, (b, 2n, 3, 3).
        frame_translation: Their world positions [m], (b, 2n, 3).
        jacobian: data.J, the joints' Jacobians in world axes, (b, 6, nv).
        joint_rotation: The world rotations of every joint, (b, njoints, 3, 3).
        joint_translation: Their world positions [m], (b, njoints, 3).
    """

    frame_rotation: np.ndarray
    frame_translation: np.ndarray
    jacobian: np.ndarray
    joint_rotation: np.ndarray
    joint_translation: np.ndarray

    @staticmethod
    def empty(b: int, n_frames: int, model: pin.Model) -> Placements:
        """Arrays for b states."""
        nj = model.njoints
        return Placements(np.empty((b, n_frames, 3, 3)), np.empty((b, n_frames, 3)), np.empty((b, 6, model.nv)),
                          np.empty((b, nj, 3, 3)), np.empty((b, nj, 3)))


def placement_pass(model: pin.Model, data: pin.Data, views: DataViews, loops: Loops, q: np.ndarray,
                   out: Placements, rows: np.ndarray) -> None:
    """Per state: computeJointJacobians(q) and updateFramePlacements, the results into out at rows.

    Args:
        model: The model.
        data: Scratch data (holds the last state's kinematics on return).
        views: Views of data.
        loops: The closures (their frames).
        q: Configurations, (len(rows), nq).
        out: Where to write.
        rows: Indices into out.
    """
    ids = loops.frame_ids
    for k, i in enumerate(rows):
        pin.computeJointJacobians(model, data, q[k])
        pin.updateFramePlacements(model, data)
        out.frame_rotation[i] = views.frame_rotation[ids]
        out.frame_translation[i] = views.frame_translation[ids]
        out.jacobian[i] = data.J
        out.joint_rotation[i] = views.rotation
        out.joint_translation[i] = views.translation


def solve_closure_batch(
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
) -> tuple[np.ndarray, np.ndarray, np.ndarray, Placements]:
    """Newton's method on Phi(integrate(q_ref, dq)) = 0 for the entries dq[:, columns] of b states at once.

    Each iteration makes one placement pass per state that has not closed, then the residuals, the Jacobians and
    the steps of all of them as arrays (a least-squares step if the system is not square). A state whose Jacobian
    is singular stops where it is.

    Args:
        model: The model.
        data: Scratch data.
        views: Views of data.
        loops: The closures.
        q_ref: Reference configuration.
        dq: Increments, (b, nv) (modified in place on the given columns).
        columns: The unknowns (1-DOF joint coordinates).
        rows: The equations (default: the kept rows).
        max_iter: Iteration limit.
        tol: Residual tolerance [m] or [rad].

    Returns:
        q (b, nq); max |Phi| of the rows (b,) (above tol: not closed); iterations (b,); the placements of the
        returned q.
    """
    rows = loops.kept if rows is None else rows
    b = len(dq)
    q = np.empty((b, model.nq))
    residual = np.full(b, np.inf)
    iterations = np.zeros(b, dtype=int)
    placements = Placements.empty(b, 2 * len(loops), model)
    active = np.arange(b)
    square = len(rows) == len(columns)
    for iteration in range(max_iter + 1):
        for i in active:
            q[i] = pin.integrate(model, q_ref, dq[i])
        placement_pass(model, data, views, loops, q[active], placements, active)
        geometries = loops.geometry_batch(placements.frame_rotation[active], placements.frame_translation[active])
        phi = loops.residual_batch(geometries)[:, rows]
        size = np.abs(phi).max(axis=1) if phi.size else np.zeros(len(active))
        residual[active], iterations[active] = size, iteration
        going = ~(size <= tol)
        if iteration == max_iter or not going.any():
            break
        jac = loops.jacobians_batch(geometries, placements.jacobian[active])[0][going][:, rows][:, :, columns]
        step, solved = _newton_steps(jac, phi[going], square)
        active = active[going][solved]
        dq[active[:, None], columns[None, :]] -= step[solved]
    return q, residual, iterations, placements


def _newton_steps(jac: np.ndarray, phi: np.ndarray, square: bool) -> tuple[np.ndarray, np.ndarray]:
    """J^-1 phi (least squares if J is not square) of a stack, and which of them could be solved."""
    solved = np.ones(len(jac), dtype=bool)
    if not square:
        return (np.linalg.pinv(jac) @ phi[..., None])[..., 0], solved
    try:
        return np.linalg.solve(jac, phi[..., None])[..., 0], solved
    except np.linalg.LinAlgError:  # one of them is singular: solve one by one, the singular ones stop
        step = np.zeros_like(phi)
        for k in range(len(jac)):
            try:
                step[k] = np.linalg.solve(jac[k], phi[k])
            except np.linalg.LinAlgError:
                solved[k] = False
        return step, solved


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
    """Newton's method on Phi(integrate(q_ref, dq)) = 0 for the entries dq[columns] of one state.

    :func:`solve_closure_batch` for one state. On return, data holds the joint Jacobians and the frame placements
    of the returned q.

    Args:
        model: The model.
        data: Scratch data.
        views: Views of data.
        loops: The closures.
        q_ref: Reference configuration.
        dq: Increments, (nv,) (modified in place on the given columns).
        columns: The unknowns (1-DOF joint coordinates).
        rows: The equations (default: the kept rows).
        max_iter: Iteration limit.
        tol: Residual tolerance [m] or [rad].

    Returns:
        (q, max |Phi| of the rows, iterations); a residual above tol means it did not close (the iteration limit,
        or a singular closure Jacobian).
    """
    batch = np.array(dq, dtype=float)[None]
    q, residual, iterations, _ = solve_closure_batch(model, data, views, loops, q_ref, batch, columns, rows=rows,
                                                     max_iter=max_iter, tol=tol)
    dq[:] = batch[0]
    return q[0], float(residual[0]), int(iterations[0])
