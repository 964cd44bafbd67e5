"""Loads hung on ropes (seed 000 and its companion paper, Materials 2022, 15, 8156; PHYSICS.md section 3).

A load is the job, not the crane: the scenario's [load] adds bodies to the crane's pinocchio model.

- ``point``: a lumped mass with 3 translational DOF (a translation joint on the world), on one rope.
- ``rigid`` with ``slings = 1``: a rigid box with 6 DOF (a free-flyer joint), on the rope at its top centre.
- ``rigid`` with ``slings = 4``: the same box on 4 slings (tension-only, EA / length) from its top corners to a
  hook, a point mass on the rope.

The rope of the load (``[load] rope``) must end on ``link_b = "load"`` in the URDF; with slings it ends on the hook.
The bodies are named ``load`` and ``hook`` (links of the extended model); their joints ``load_joint``,
``hook_joint``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from .errors import ScenarioError
from .model import CraneModel
from .scenario import Scenario
from .urdf_ext import LOAD_BODIES, RopeSpec

__all__ = ["LoadBodies", "attach_load", "Sling"]

POINT_RADIUS = 0.3  # [m] sphere that shows a lumped mass in the replay
HOOK_RADIUS = 0.12  # [m]


@dataclass(frozen=True)
class Sling:
    """One sling: a tension-only line from the hook to a point on the load.

    Attributes:
        name: Sling name (``<rope>_sling<k>``).
        corner: Attachment on the load, in the load frame [m].
        length: Unstretched length [m].
        stiffness: EA / length [N/m].
        damping: [N s/m].
    """

    name: str
    corner: tuple[float, float, float]
    length: float
    stiffness: float
    damping: float

    @property
    def drop(self) -> float:
        """Height of the hook above the corner when the sling hangs straight and unstretched [m].

        sqrt(L^2 - x_c^2 - y_c^2), factored as sqrt(L - d) sqrt(L + d) with d = hypot(x_c, y_c) so that no square
        overflows (NaN if the sling cannot reach the top's centre).
        """
        reach = math.hypot(self.corner[0], self.corner[1])
        return math.sqrt(self.length - reach) * math.sqrt(self.length + reach) if self.length >= reach else math.nan


@dataclass(frozen=True)
class LoadBodies:
    """What a load added to the model.

    Attributes:
        model: "point" or "rigid".
        rope: The rope the load hangs on.
        load_joint: Name of the load's joint.
        hook_joint: Name of the hook's joint, or None without slings.
        rope_end: (link, point in the link frame [m]) where the rope ends.
        slings: The slings (4 with a hook, else none).
        hang: Vertical distance from the rope end to the load frame's origin when hanging [m] (slings and the top
            centre of a rigid box), used to place the load below the rope at the start.
    """

    model: str
    rope: RopeSpec
    load_joint: str
    hook_joint: str | None
    rope_end: tuple[str, tuple[float, float, float]]
    slings: tuple[Sling, ...]
    hang: float


def _shape(name: str, joint: int, geometry: coal.CollisionGeometry, rgba: tuple[float, ...]) -> pin.GeometryObject:
    """A coloured primitive at the origin of a joint's body (the mesh arguments are empty)."""
    return pin.GeometryObject(name, joint, pin.SE3.Identity(), geometry, "", np.ones(3), True, np.array(rgba))


def attach_load(crane: CraneModel, scenario: Scenario) -> tuple[CraneModel, LoadBodies | None]:
    """The crane with the scenario's load bodies added (or the crane itself when there is no load).

    Args:
        crane: The crane as loaded from its URDF.
        scenario: The scenario whose [load] to attach.

    Returns:
        (extended model, description of the load) or (crane, None).

    Raises:
        ScenarioError: If the load names an unknown rope, or a rope that does not end on "load".
    """
    load = scenario.load
    if load is None:
        return crane, None
    source = str(scenario.path or scenario.name)
    ropes = {r.name: r for r in crane.tags.ropes}
    rope = ropes.get(load.rope)
    if rope is None:
        known = ", ".join(ropes) or "none"
        raise ScenarioError(f"{source}: [load] rope={load.rope!r}: the model has no such <crane:rope> (ropes: {known})")
    if rope.link_b not in LOAD_BODIES:
        raise ScenarioError(
            f"{source}: [load] rope={load.rope!r}: the rope ends on link {rope.link_b!r}, not on 'load'"
        )
    model = pin.Model(crane.pin_model)
    visual = pin.GeometryModel(crane.visual_model)
    slings: tuple[Sling, ...] = ()
    hook_joint = None
    if load.model == "point":
        joint = model.addJoint(0, pin.JointModelTranslation(), pin.SE3.Identity(), "load_joint")
        model.appendBodyToJoint(joint, pin.Inertia(load.mass, np.zeros(3), np.zeros((3, 3))), pin.SE3.Identity())
        model.addBodyFrame("load", joint, pin.SE3.Identity(), 0)
        shape: coal.CollisionGeometry = coal.Sphere(POINT_RADIUS)
        rope_end = ("load", tuple(rope.xyz_b))
        hang = 0.0
    else:
        assert load.inertia is not None
        ixx, iyy, izz, ixy, ixz, iyz = load.inertia
        inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        joint = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "load_joint")
        model.appendBodyToJoint(joint, pin.Inertia(load.mass, np.zeros(3), inertia), pin.SE3.Identity())
        model.addBodyFrame("load", joint, pin.SE3.Identity(), 0)
        shape = coal.Box(*load.box) if load.box is not None else coal.Sphere(POINT_RADIUS)
        top = 0.5 * load.box[2] if load.box is not None else 0.0  # without a box the rope holds the CoG
        if load.slings == 1:
            rope_end = ("load", (rope.xyz_b[0], rope.xyz_b[1], rope.xyz_b[2] + top))
            hang = top
        else:
            assert load.box is not None and load.sling_length is not None and load.sling_ea is not None
            assert load.hook_mass is not None
            half_x, half_y = 0.5 * load.box[0], 0.5 * load.box[1]
            diagonal = float(np.hypot(half_x, half_y))  # corner to the top's centre [m]
            if load.sling_length <= diagonal:
                raise ScenarioError(
                    f"{source}: [load] sling_length={load.sling_length!r}: shorter than half the diagonal of the box "
                    f"top ({diagonal:.6g} m)"
                )
            hook = model.addJoint(0, pin.JointModelTranslation(), pin.SE3.Identity(), "hook_joint")
            model.appendBodyToJoint(hook, pin.Inertia(load.hook_mass, np.zeros(3), np.zeros((3, 3))),
                                    pin.SE3.Identity())
            model.addBodyFrame("hook", hook, pin.SE3.Identity(), 0)
            hook_joint = "hook_joint"
            corners = [(sx * half_x, sy * half_y, top) for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1))]
            slings = tuple(
                Sling(f"{rope.name}_sling{k + 1}", corner, load.sling_length, load.sling_ea / load.sling_length,
                      rope.damping)
                for k, corner in enumerate(corners)
            )
            rope_end = ("hook", tuple(rope.xyz_b))
            hang = slings[0].drop + top
            visual.addGeometryObject(_shape("hook", hook, coal.Sphere(HOOK_RADIUS), (0.2, 0.2, 0.2, 1.0)))
    visual.addGeometryObject(_shape("load", joint, shape, (0.85, 0.55, 0.1, 1.0)))
    extended = CraneModel(
        source=crane.source, urdf_text=crane.urdf_text, description=crane.description, pin_model=model,
        visual_model=visual,
    )
    end = (rope_end[0], (float(rope_end[1][0]), float(rope_end[1][1]), float(rope_end[1][2])))
    return extended, LoadBodies(load.model, rope, "load_joint", hook_joint, end, slings, hang)
