"""Output samples from an evaluation record: the results datasets of ARCHITECTURE.md.

One function turns a record into every dataset; nothing here reads a previous evaluation. The joint reactions are
those of rnea with all external wrenches (elements and cut joints); they, and the joints' placements, velocities and
accelerations that the output points, the body CoGs and the energies take, come from the evaluation's bias rnea
(kept for the samples) in one kernel call over the batch, with no pinocchio call (RigidBody.output_pass; without
constant motion subspaces, forwardKinematics(q, v, a) and rnea per state), and then a few kernels over the batch:

    r = R p + t,   dr/dt = R (v + w x p),   d2r/dt2 = R (a_o + w x v + alpha x p + w x (w x p))    (points, CoGs)
    T = 1/2 v^T M v,   V = -sum_j m_j g . c_j,   T_load = 1/2 nu^T I nu                           (energies)

for a point p fixed in a joint frame with placement (R, t), spatial velocity (v, w) and acceleration (a_o, alpha)
(pinocchio's data.oMi, data.v, data.a in the joint frame).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from ..stability import SupportPolygon
from .jit import kernel
from .points import PointSet, joint_point_acceleration, point_acceleration, point_position, point_velocity

if TYPE_CHECKING:
    from .assembly import Assembly
    from .forces import ElementForces
    from .rigid_body import RigidBody
    from .workspace import Evaluation

__all__ = ["Outputs"]


@kernel
def point_kinematics(placement: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray, joints: np.ndarray,
                     local: np.ndarray, axes: np.ndarray, position: np.ndarray, world_velocity: np.ndarray,
                     world_acceleration: np.ndarray, axes_acceleration: np.ndarray) -> None:
    """World positions [m], velocities [m/s] and classical accelerations [m/s^2] of points, (b, n, 3) each.

    The one-point kernels of points.py, with R and t read from the oMi buffer (R[r, c] = box[3 c + r], t = box[9:]).

    Args:
        placement: The joints' oMi buffers of the states, (b, nj, 12) (DataViews.placement).
        velocity: The joints' spatial velocities (b, nj, 6), joint frames.
        acceleration: The joints' spatial accelerations (b, nj, 6), joint frames.
        joints: Each point's joint, (n,).
        local: Each point's position in its joint frame [m], (n, 3).
        axes: The first k points' link axes in their joint frames, (k, 3, 3).
        position: r, written.
        world_velocity: dr/dt, written.
        world_acceleration: d2r/dt2, written.
        axes_acceleration: The first k points' accelerations in their link axes A^T R^T d2r/dt2, (b, k, 3), written.
    """
    g = np.empty(3)
    for i in range(position.shape[0]):
        for n in range(len(joints)):
            j = joints[n]
            box = placement[i, j]
            rotation, translation = box[:9].reshape((3, 3)).T, box[9:12]
            nu, dnu = velocity[i, j], acceleration[i, j]
            point_position(rotation, translation, local[n], position[i, n])
            point_velocity(rotation, nu, local[n], world_velocity[i, n])
            point_acceleration(rotation, nu, dnu, local[n], world_acceleration[i, n])
            if n < axes.shape[0]:
                joint_point_acceleration(nu, dnu, local[n], g)
                for c in range(3):
                    axes_acceleration[i, n, c] = axes[n, 0, c] * g[0] + axes[n, 1, c] * g[1] + axes[n, 2, c] * g[2]


@kernel
def body_energies(placement: np.ndarray, joints: np.ndarray, local: np.ndarray, weight: np.ndarray, v: np.ndarray,
                  mass: np.ndarray, velocity: np.ndarray, load_joints: np.ndarray, load_inertia: np.ndarray,
                  centres: np.ndarray, kinetic: np.ndarray, potential: np.ndarray, load_kinetic: np.ndarray) -> None:
    """The bodies' centres of mass c_j = R p_j + t (b, n, 3) [m] and the energies [J], (b,) each.

    kinetic = 1/2 v^T M v; potential = -sum_j (m_j g) . c_j (weight (n, 3) [N]); load_kinetic = 1/2 sum over the
    load joints of nu^T I nu (nu their spatial velocities, I their spatial inertias (k, 6, 6)).
    """
    nv = v.shape[1]
    mass_v = np.empty(nv)
    for i in range(centres.shape[0]):
        energy = 0.0
        for n in range(len(joints)):
            box = placement[i, joints[n]]
            point_position(box[:9].reshape((3, 3)).T, box[9:12], local[n], centres[i, n])
            for r in range(3):
                energy -= centres[i, n, r] * weight[n, r]
        potential[i] = energy
        for r in range(nv):  # M v: the rows' sums side by side, each over c in order
            mass_v[r] = 0.0
        for c in range(nv):
            v_c = v[i, c]
            for r in range(nv):
                mass_v[r] += mass[i, r, c] * v_c
        energy = 0.0
        for r in range(nv):
            energy += v[i, r] * mass_v[r]
        kinetic[i] = 0.5 * energy
        energy = 0.0
        for m in range(len(load_joints)):
            nu = velocity[i, load_joints[m]]
            for r in range(6):
                row = 0.0
                for c in range(6):
                    row += load_inertia[m, r, c] * nu[c]
                energy += nu[r] * row
        load_kinetic[i] = 0.5 * energy


@kernel
def cut_wrenches(force: np.ndarray, moment: np.ndarray, cut_rotation: np.ndarray, gap_vector: np.ndarray,
                 wrench: np.ndarray, gap: np.ndarray) -> None:
    """Each loop's cut-joint wrench on B in the axes of its frame on A, and |r_B - r_A| [m].

    Args:
        force: World force on B [N], (b, n, 3).
        moment: World moment on B [N m], (b, n, 3).
        cut_rotation: The cut frames' rotations, A and B of each loop in turn, (b, 2n, 3, 3).
        gap_vector: r_B - r_A, (b n, 3), state-major.
        wrench: [R_A^T F, R_A^T M], (b, n, 6), written.
        gap: |r_B - r_A|, (b, n), written.
    """
    b, n = force.shape[0], force.shape[1]
    for i in range(b):
        for k in range(n):
            axes = cut_rotation[i, 2 * k]
            f, m = force[i, k], moment[i, k]
            for c in range(3):
                wrench[i, k, c] = axes[0, c] * f[0] + axes[1, c] * f[1] + axes[2, c] * f[2]
                wrench[i, k, 3 + c] = axes[0, c] * m[0] + axes[1, c] * m[1] + axes[2, c] * m[2]
            d = gap_vector[i * n + k]
            gap[i, k] = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])


class Outputs:
    """The output datasets of an assembly, computed from evaluation records."""

    def __init__(self, assembly: Assembly, rigid: RigidBody, forces: ElementForces) -> None:
        """Index the outputs.

        Args:
            assembly: The built system.
            rigid: Its pinocchio passes.
            forces: Its element forces.
        """
        self.assembly, self.rigid, self.forces = assembly, rigid, forces
        crane = assembly.crane
        self.joints = list(crane.joints.values())
        self.joint_index = np.array([ref.index for ref in self.joints], dtype=int)
        model = assembly.model
        self.load_joints = [crane.joints[name].index for name in assembly.load_joint_names]
        # The bodies' centres of mass (one per pinocchio joint with mass, load bodies included): the stability
        supports = assembly.supports
        heavy = [j for j in range(1, model.njoints) if model.inertias[j].mass > 0.0]
        self.body_mass = np.array([model.inertias[j].mass for j in heavy])
        self.body_points = PointSet(heavy, np.array([model.inertias[j].lever for j in heavy]).reshape(-1, 3))
        self.polygon = SupportPolygon(supports.anchors[supports.pads], model.gravity.linear)
        self.pad_names = tuple(supports.names[k] for k in supports.pads)
        self.weight = self.body_mass[:, None] * model.gravity.linear  # [N] per body
        self.load_inertia = np.array([model.inertias[j].matrix() for j in self.load_joints]).reshape(-1, 6, 6)
        self._load_joints = np.array(self.load_joints, dtype=np.int64)
        self._body_joints = np.ascontiguousarray(self.body_points.joints, dtype=np.int64)
        self._body_local = np.ascontiguousarray(self.body_points.local, dtype=float)
        points = assembly.output_set
        self._point_joints = np.ascontiguousarray(points.joints, dtype=np.int64)
        self._point_local = np.ascontiguousarray(points.local, dtype=float)
        self._point_axes = np.ascontiguousarray(assembly.point_axes, dtype=float).reshape(-1, 3, 3)

    def sample(self, record: Evaluation) -> dict[str, np.ndarray]:
        """Every output quantity of the record's states, by results dataset name.

        Returns:
            Dataset name -> array whose first axis is the batch.
        """
        asm = self.assembly
        q, v, a = record.q.copy(), record.v.copy(), record.a.copy()  # (the datasets of a joint are views of these)
        passes = self.rigid.output_pass(record, self.joint_index)
        reactions = passes["reactions"]
        out: dict[str, np.ndarray] = {"q": q, "v": v, "a": a}
        for k, ref in enumerate(self.joints):
            out[f"joints/{ref.name}/reaction"] = reactions[:, k]
            if ref.kind in ("revolute", "prismatic"):
                out[f"joints/{ref.name}/position"] = q[:, ref.idx_q]
                out[f"joints/{ref.name}/velocity"] = v[:, ref.idx_v]
                out[f"joints/{ref.name}/acceleration"] = a[:, ref.idx_v]
        out.update(self.friction_outputs(record))
        out.update(self.drive_outputs(record))
        out.update(self.element_outputs(record))
        out.update(self._point_outputs(passes))
        b = record.batch
        centres = np.empty((b, len(self._body_joints), 3))
        kinetic, potential, load_kinetic = np.empty(b), np.empty(b), np.empty(b)
        body_energies(passes["placement"], self._body_joints, self._body_local, self.weight, record.v, record.mass,
                      passes["velocity"], self._load_joints, self.load_inertia, centres, kinetic, potential,
                      load_kinetic)
        if asm.load is not None:
            out["energy/load_kinetic"] = load_kinetic
        if self.polygon.valid:
            out.update(self._stability(record, centres))
        out.update(self._energies(record, kinetic, potential))
        if len(asm.loops):
            out.update(self._loop_outputs(record))
        return out

    def inverse(self, record: Evaluation) -> dict[str, np.ndarray]:
        """The load datasets of an inverse-dynamics record (System.inverse_record), shapes as in a results file.

        drives/<j>/load, joints/<j>/reaction, normal_force and friction, supports/<s>/force, ropes and springs.
        """
        if len(self.assembly.loops):  # the total wrenches hold the cut-joint wrenches of the multipliers
            reactions = self.rigid.rnea(record, record.a, record.total_wrench, joints=self.joint_index)
        else:
            reactions = record.joint_reactions[:, self.joint_index]
        out: dict[str, np.ndarray] = {}
        for k, ref in enumerate(self.joints):
            out[f"joints/{ref.name}/reaction"] = reactions[:, k]
        out.update(self.friction_outputs(record))
        out.update(self.drive_outputs(record))
        out.update(self.element_outputs(record))
        return out

    def friction_outputs(self, record: Evaluation) -> dict[str, np.ndarray]:
        """joints/<j>/normal_force, joints/<j>/friction and lugre/z.

        Each dataset of a kind is a view of one copy of the record's array (one copy per kind, not per element).
        """
        asm = self.assembly
        out: dict[str, np.ndarray] = {}
        normal, friction = record.normal.copy(), record.friction_torque.copy()
        for k, name in enumerate(asm.friction.names):
            out[f"joints/{name}/normal_force"] = normal[:, k]
            out[f"joints/{name}/friction"] = friction[:, k]
        if asm.friction.n:
            out["lugre/z"] = record.states[:, asm.layout.z].copy()
        return out

    def drive_outputs(self, record: Evaluation) -> dict[str, np.ndarray]:
        """drives/<j>/load of every drive."""
        drives, drive = self.assembly.drives, record.drive
        assert drive is not None
        out: dict[str, np.ndarray] = {}
        for items, loads in ((drives.prescribed, record.drive_load), (drives.flexible, drive.flexible),
                             (drives.force, drive.force)):
            if items:
                copied = loads.copy()
                for k, item in enumerate(items):
                    out[f"drives/{item.joint}/load"] = copied[:, k]
        return out

    def element_outputs(self, record: Evaluation) -> dict[str, np.ndarray]:
        """supports/<s>/force, springs/<s>/{tension,length}, ropes/<r>/{tension,length,sway}."""
        asm = self.assembly
        out: dict[str, np.ndarray] = {}
        if record.supports is not None:
            force, contact = record.supports.force.copy(), record.supports.contact.copy()
            for k, name in enumerate(asm.supports.names):
                out[f"supports/{name}/force"] = force[:, k]
                out[f"supports/{name}/contact"] = contact[:, k]
        lines = record.lines
        if lines is not None and len(asm.lines.names):
            tension, length, u = lines.tension.copy(), lines.length.copy(), lines.direction
            # angles of each rope (upper end to lower end) to the vertical, in world x-z and y-z, (b, n, 2)
            sway = np.stack([np.arctan2(u[..., 0], -u[..., 2]), np.arctan2(u[..., 1], -u[..., 2])], -1)
            for k, name in enumerate(asm.lines.names):
                kind = "ropes" if asm.lines.tension_only[k] else "springs"
                out[f"{kind}/{name}/tension"] = tension[:, k]
                out[f"{kind}/{name}/length"] = length[:, k]
                if kind == "ropes":
                    out[f"ropes/{name}/sway"] = sway[:, k]
        return out

    def _stability(self, record: Evaluation, centres: np.ndarray) -> dict[str, np.ndarray]:
        """The stability datasets.

        stability/margin (restoring over overturning moment about the critical tipping line), stability/tipping_line
        (its index in the dataset attribute ``tipping_lines``) and stability/min_support_force (the smallest normal
        force of the unilateral supports [N]).
        """
        margin, edge = self.polygon.margin(self.body_mass, centres, np.zeros_like(centres))  # weights only
        assert record.supports is not None
        normal = record.supports.force[:, self.assembly.supports.pads, 2]
        return {"stability/margin": margin, "stability/tipping_line": edge,
                "stability/min_support_force": normal.min(axis=1)}

    def _point_outputs(self, passes: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """points/<p>/{position,velocity,acceleration,acceleration_local}, bodies/<l>/com_{position,...}."""
        asm = self.assembly
        b, n, n_points = len(passes["placement"]), len(self._point_joints), len(asm.output_points)
        position, velocity, acceleration = np.empty((b, n, 3)), np.empty((b, n, 3)), np.empty((b, n, 3))
        local = np.empty((b, n_points, 3))  # in the point's link axes (the operator's seat turns with the column)
        point_kinematics(passes["placement"], passes["velocity"], passes["acceleration"], self._point_joints,
                         self._point_local, self._point_axes, position, velocity, acceleration, local)
        out: dict[str, np.ndarray] = {}
        for k, name in enumerate(asm.output_points):
            out[f"points/{name}/position"] = position[:, k]
            out[f"points/{name}/velocity"] = velocity[:, k]
            out[f"points/{name}/acceleration"] = acceleration[:, k]
            out[f"points/{name}/acceleration_local"] = local[:, k]
        for k, name in enumerate(asm.output_bodies):
            out[f"bodies/{name}/com_position"] = position[:, n_points + k]
            out[f"bodies/{name}/com_velocity"] = velocity[:, n_points + k]
            out[f"bodies/{name}/com_acceleration"] = acceleration[:, n_points + k]
        return out

    def _energies(self, record: Evaluation, kinetic: np.ndarray, potential: np.ndarray) -> dict[str, np.ndarray]:
        """energy/{kinetic,potential,elastic,dissipated,drive_work} [J], each (b,).

        Kinetic 1/2 v^T M v, potential -sum_j m_j g . c_j over the bodies' centres of mass c_j (pinocchio's
        convention), both from :func:`body_energies`.
        """
        asm, states = self.assembly, record.states
        elastic = self.forces.elastic_energy(record)
        bristle = np.zeros(len(states))
        if asm.friction.n:
            bristle = asm.friction.bristle_energy(states[:, asm.layout.z], record.normal)
        return {
            "energy/kinetic": kinetic,
            "energy/potential": potential,
            "energy/elastic": elastic + bristle,
            "energy/dissipated": states[:, asm.layout.dissipated] - bristle,
            "energy/drive_work": states[:, asm.layout.drive_work].copy(),
        }

    def _loop_outputs(self, record: Evaluation) -> dict[str, np.ndarray]:
        """The loop datasets.

        loops/<name>/force: the cut joint's wrench [f, m] on link_b in the axes of the cut frame on link_a;
        loops/<name>/residual: |r_B - r_A| [m].
        """
        loops = self.assembly.loops
        geometries = loops.geometry_batch(record.cut_rotation, record.cut_translation)
        force, moment = loops.wrenches_batch(geometries, record.multipliers)  # (b, n, 3), world axes
        b, n = record.batch, len(loops)
        wrench, gap = np.empty((b, n, 6)), np.empty((b, n))
        cut_wrenches(np.ascontiguousarray(force), np.ascontiguousarray(moment), record.cut_rotation,
                     np.ascontiguousarray(geometries.d), wrench, gap)
        out = {}
        for k, name in enumerate(loops.names):
            out[f"loops/{name}/force"] = wrench[:, k]
            out[f"loops/{name}/residual"] = gap[:, k]
        return out

    def dataset_attrs(self) -> Mapping[str, Mapping[str, Any]]:
        """Per-dataset attributes of the results (column names)."""
        asm = self.assembly
        names = list(asm.crane.joints)
        attrs: dict[str, dict[str, Any]] = {"q": {"joint_names": names}, "v": {"joint_names": names},
                                            "a": {"joint_names": names}}
        if asm.friction.n:
            attrs["lugre/z"] = {"joint_names": list(asm.friction.names)}
        if self.polygon.valid:
            support_names = asm.supports.names
            attrs["stability/tipping_line"] = {
                "tipping_lines": [f"{support_names[asm.supports.pads[a]]}-{support_names[asm.supports.pads[b]]}"
                                  for a, b in self.polygon.edges]
            }
        return attrs
