"""Output samples from an evaluation record: the results datasets of ARCHITECTURE.md.

One function turns a record into every dataset; nothing here reads a previous evaluation. The joint reactions take
one rnea per state with all external wrenches (elements and cut joints); the output points and body CoGs, the energies
and the loop outputs take one forwardKinematics(q, v, a) per state.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from ..stability import SupportPolygon
from .points import PointSet

if TYPE_CHECKING:
    from .assembly import Assembly
    from .forces import ElementForces
    from .rigid_body import RigidBody
    from .workspace import Evaluation

__all__ = ["Outputs"]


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

    def sample(self, record: Evaluation) -> dict[str, np.ndarray]:
        """Every output quantity of the record's states, by results dataset name.

        Returns:
            Dataset name -> array whose first axis is the batch.
        """
        asm = self.assembly
        q, v, a = record.q, record.v, record.a
        passes = self.rigid.output_pass(record, self.joint_index)
        reactions = passes["reactions"]
        out: dict[str, np.ndarray] = {"q": q.copy(), "v": v.copy(), "a": a.copy()}
        for k, ref in enumerate(self.joints):
            out[f"joints/{ref.name}/reaction"] = reactions[:, k]
            if ref.kind in ("revolute", "prismatic"):
                out[f"joints/{ref.name}/position"] = q[:, ref.idx_q].copy()
                out[f"joints/{ref.name}/velocity"] = v[:, ref.idx_v].copy()
                out[f"joints/{ref.name}/acceleration"] = a[:, ref.idx_v].copy()
        out.update(self.friction_outputs(record))
        out.update(self.drive_outputs(record))
        out.update(self.element_outputs(record))
        if asm.load is not None:
            velocity = passes["velocity"][:, self.load_joints]
            out["energy/load_kinetic"] = 0.5 * np.einsum("bji,jik,bjk->b", velocity, self.load_inertia, velocity)
        out.update(self._point_outputs(passes))
        centres = self.body_points.positions(passes["rotation"][:, self.body_points.unique],
                                             passes["translation"][:, self.body_points.unique])
        if self.polygon.valid:
            out.update(self._stability(record, centres))
        out.update(self._energies(record, centres))
        if len(asm.loops):
            out.update(self._loop_outputs(record))
        return out

    def friction_outputs(self, record: Evaluation) -> dict[str, np.ndarray]:
        """joints/<j>/normal_force, joints/<j>/friction and lugre/z."""
        asm = self.assembly
        out: dict[str, np.ndarray] = {}
        for k, name in enumerate(asm.friction.names):
            out[f"joints/{name}/normal_force"] = record.normal[:, k].copy()
            out[f"joints/{name}/friction"] = record.friction_torque[:, k].copy()
        if asm.friction.n:
            out["lugre/z"] = record.states[:, asm.layout.z].copy()
        return out

    def drive_outputs(self, record: Evaluation) -> dict[str, np.ndarray]:
        """drives/<j>/load of every drive."""
        drives, drive = self.assembly.drives, record.drive
        assert drive is not None
        out: dict[str, np.ndarray] = {}
        for k, item in enumerate(drives.prescribed):
            out[f"drives/{item.joint}/load"] = record.drive_load[:, k].copy()
        for k, item in enumerate(drives.flexible):
            out[f"drives/{item.joint}/load"] = drive.flexible[:, k].copy()
        for k, item in enumerate(drives.force):
            out[f"drives/{item.joint}/load"] = drive.force[:, k].copy()
        return out

    def element_outputs(self, record: Evaluation) -> dict[str, np.ndarray]:
        """supports/<s>/force, springs/<s>/{tension,length}, ropes/<r>/{tension,length,sway}."""
        asm = self.assembly
        out: dict[str, np.ndarray] = {}
        if record.supports is not None:
            for k, name in enumerate(asm.supports.names):
                out[f"supports/{name}/force"] = record.supports.force[:, k].copy()
                out[f"supports/{name}/contact"] = record.supports.contact[:, k].copy()
        lines = record.lines
        if lines is not None:
            for k, name in enumerate(asm.lines.names):
                kind = "ropes" if asm.lines.tension_only[k] else "springs"
                out[f"{kind}/{name}/tension"] = lines.tension[:, k].copy()
                out[f"{kind}/{name}/length"] = lines.length[:, k].copy()
                if kind == "ropes":  # angles of the rope (upper end to lower end) to the vertical, in world x-z, y-z
                    u = lines.direction[:, k]
                    out[f"ropes/{name}/sway"] = np.stack([np.arctan2(u[:, 0], -u[:, 2]), np.arctan2(u[:, 1], -u[:, 2])],
                                                         1)
        return out

    @staticmethod
    def _kinematics(points: PointSet, passes: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World positions, velocities and accelerations of a point set from the output pass's joint arrays."""
        joints = points.unique
        rotation, velocity = passes["rotation"][:, joints], passes["velocity"][:, joints]
        return (points.positions(rotation, passes["translation"][:, joints]), points.velocities(rotation, velocity),
                points.accelerations(rotation, velocity, passes["acceleration"][:, joints]))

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
        asm = self.assembly
        points = asm.output_set
        rotation = passes["rotation"][:, points.unique]
        position, velocity, acceleration = self._kinematics(points, passes)
        n_points = len(asm.output_points)
        out: dict[str, np.ndarray] = {}
        link_rotation = rotation[:, points.slot[:n_points]] @ asm.point_axes
        for k, name in enumerate(asm.output_points):
            out[f"points/{name}/position"] = position[:, k]
            out[f"points/{name}/velocity"] = velocity[:, k]
            out[f"points/{name}/acceleration"] = acceleration[:, k]
            # in the axes of the point's link (the operator's seat turns with the column)
            out[f"points/{name}/acceleration_local"] = (acceleration[:, k, None, :] @ link_rotation[:, k])[:, 0]
        for k, name in enumerate(asm.output_bodies):
            out[f"bodies/{name}/com_position"] = position[:, n_points + k]
            out[f"bodies/{name}/com_velocity"] = velocity[:, n_points + k]
            out[f"bodies/{name}/com_acceleration"] = acceleration[:, n_points + k]
        return out

    def _energies(self, record: Evaluation, centres: np.ndarray) -> dict[str, np.ndarray]:
        """energy/{kinetic,potential,elastic,dissipated,drive_work} [J], each (b,).

        Kinetic 1/2 v^T M v, potential -sum_j m_j g . c_j over the bodies' centres of mass c_j (pinocchio's
        convention).
        """
        asm, states = self.assembly, record.states
        kinetic = 0.5 * np.einsum("bi,bij,bj->b", record.v, record.mass, record.v)
        potential = -np.einsum("bjk,jk->b", centres, self.weight)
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
        axes = record.cut_rotation[:, 0::2]  # (b, n, 3, 3): the cut frames on link_a
        wrench = np.concatenate([(force[..., None, :] @ axes)[..., 0, :], (moment[..., None, :] @ axes)[..., 0, :]],
                                axis=-1)
        gap = np.linalg.norm(geometries.d, axis=-1).reshape(record.batch, -1)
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
