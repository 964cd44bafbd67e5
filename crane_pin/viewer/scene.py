"""The replay's scene and animation: the model's visuals, ropes, supports and forces, frame by frame in Meshcat.

The visual geometry of the model is loaded with pinocchio's ``MeshcatVisualizer`` under the node
``/meshcat/model/visuals/<geometry name>``; the motion is one meshcat animation whose frame ``k`` shows the
configuration at the simulated time

    t_k = t_0 + k / fps,   k = 0 .. floor((t_end - t_0) fps),

so the clip plays in real time (1 s of clip = 1 s simulated). Between two samples ``t_i <= t_k < t_(i+1)`` of the
results the configuration is interpolated on the configuration manifold (``pin.interpolate``, a geodesic for
free-flyer and spherical joints, linear for revolute and prismatic joints):

    q(t_k) = interpolate(q_i, q_(i+1), (t_k - t_i) / (t_(i+1) - t_i)),

which is exact at every sample. Each geometry node of frame ``k`` carries the placement ``oMg = oMi(q(t_k)) iMg``
from ``pin.updateGeometryPlacements``. A grey ground box whose top is at z = 0, lighting without distance falloff and
a camera scaled to the reach of the model make a crane readable.

Beside the model (:class:`SceneExtras`, under ``/meshcat/crane-pin``): ropes and slings as lines between their end
points (a unit segment along x, placed at end A, turned onto ``B - A`` and scaled by ``|B - A|`` in every frame), the
supports as markers (the ground is lowered by the markers' diameter so that they show), and optionally one arrow per
support force, of length ``|f| n_s / W * FORCE_ARROW_PER_SHARE`` [m] (``W`` the weight of the whole model, ``n_s`` the
number of supports: a support that carries its even share of the weight draws 1.5 m). End points come from forward
kinematics of the frame configurations, so a rope always meets the bodies it joins.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import meshcat
import meshcat.geometry as mg
import numpy as np
import pinocchio as pin
from meshcat.animation import Animation
from pinocchio.visualize import MeshcatVisualizer

from crane_pin.errors import CranePinError, ResultsError, where
from crane_pin.model import CraneModel
from crane_pin.viewer.protocols import CommandSink, ResultsLike
from crane_pin.viewer.server import start_server

__all__ = [
    "MODEL_NODE",
    "EXTRAS_NODE",
    "PointRef",
    "SceneExtras",
    "frame_configurations",
    "frame_count",
    "ground_height",
    "replay",
    "scene_extras",
]

MODEL_NODE = "model"  # visuals live at /meshcat/model/visuals/<name>
GROUND_NODE = "ground"
GROUND_COLOR = 0x8C8C8C
GROUND_THICKNESS = 0.02  # [m]
GROUND_GAP = 0.001  # [m] top of the ground below z = 0, so that meshcat's grid (at z = 0) stays visible
SKY_TOP = [0.74, 0.82, 0.90]
SKY_BOTTOM = [0.97, 0.97, 0.97]
CAMERA_DIRECTION = np.array([0.9, -1.5, 0.8])  # world frame, from the target towards the camera
EXTRAS_NODE = "crane-pin"  # ropes, supports and forces live at /meshcat/crane-pin/...
ROPE_COLOR = 0x202020
SLING_COLOR = 0x8B4513
SUPPORT_COLOR = 0xC0392B
FORCE_COLOR = 0x1F6FD0
SUPPORT_MARKER = 0.08  # [m] marker radius
FORCE_ARROW_PER_SHARE = 1.5  # [m] arrow length of a support force equal to its even share of the weight
FORCE_HEAD = 0.12  # [m] length of an arrow's head


def frame_configurations(
    model: pin.Model, time: np.ndarray, q: np.ndarray, fps: float, *, source: str = "replay"
) -> tuple[np.ndarray, np.ndarray]:
    """Resample a trajectory to animation frames at ``fps`` frames per second of simulated time.

    Frame ``k`` is at ``t_k = t_0 + k / fps`` for ``k = 0 .. floor((t_end - t_0) fps)``; its configuration is
    ``pin.interpolate(model, q_i, q_(i+1), (t_k - t_i) / (t_(i+1) - t_i))`` with ``t_i <= t_k < t_(i+1)`` (exact at
    the samples, geodesic on SO(3)/SE(3) for free-flyer joints).

    Args:
        model: The pinocchio model whose configurations ``q`` are.
        time: Sample times [s], shape ``(n,)``, strictly increasing.
        q: Configurations, shape ``(n, nq)``.
        fps: Frames per second of simulated time [1/s], > 0.
        source: Label for error messages (the results file).

    Returns:
        ``(frame_times, frame_q)``: shapes ``(m,)`` [s] and ``(m, nq)``, ``m = floor((t_end - t_0) fps) + 1``.

    Raises:
        ResultsError: ``time`` or ``q`` has the wrong shape, is not finite, or ``time`` does not increase strictly.
        CranePinError: ``fps`` is not a finite positive number.
    """
    time = np.asarray(time, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    if not (math.isfinite(fps) and fps > 0.0):
        raise CranePinError(f"{where(source, 'replay', 'fps', fps)}: must be a finite number > 0")
    if time.ndim != 1 or time.shape[0] == 0:
        raise ResultsError(f"{where(source, 'dataset time', 'shape', time.shape)}: must be (n,) with n >= 1")
    if q.shape != (time.shape[0], model.nq):
        raise ResultsError(
            f"{where(source, 'dataset q', 'shape', q.shape)}: must be (n, nq) = ({time.shape[0]}, {model.nq})"
        )
    if not (np.all(np.isfinite(time)) and np.all(np.isfinite(q))):
        raise ResultsError(f"{source}: datasets time, q: must be finite")
    if np.any(np.diff(time) <= 0.0):
        raise ResultsError(f"{source}: dataset time: must increase strictly")
    n_frames = frame_count(float(time[0]), float(time[-1]), fps)
    frame_times = time[0] + np.arange(n_frames) / fps
    # a frame at (or, by rounding, a hair past) the last sample shows the last sample
    below = np.clip(np.searchsorted(time, frame_times, side="right") - 1, 0, time.shape[0] - 1)
    frame_q = np.empty((n_frames, model.nq))
    for k, (t, i) in enumerate(zip(frame_times, below, strict=True)):
        if i == time.shape[0] - 1:
            frame_q[k] = q[i]
        else:
            frame_q[k] = pin.interpolate(model, q[i], q[i + 1], (t - time[i]) / (time[i + 1] - time[i]))
    return frame_times, frame_q


def frame_count(t_start: float, t_end: float, fps: float) -> int:
    """Number of animation frames of a clip from ``t_start`` to ``t_end`` [s]: ``floor((t_end - t_start) fps) + 1``."""
    return int(math.floor((t_end - t_start) * fps + 1e-9)) + 1


@dataclass(frozen=True)
class PointRef:
    """A point fixed on a body: the pinocchio joint that moves it and its position in that joint's frame [m]."""

    joint: int
    local: np.ndarray

    def world(self, data: pin.Data) -> np.ndarray:
        """The point in the world [m] at the kinematics in ``data``."""
        return np.asarray(data.oMi[self.joint].act(self.local)) if self.joint > 0 else self.local


@dataclass(frozen=True)
class SceneExtras:
    """What the replay draws beside the model's geometry.

    Attributes:
        segments: Ropes and slings: ``(name, kind, end A, end B)``, kind ``"rope"`` or ``"sling"``.
        markers: Supports: ``(name, point)``.
        forces: Support forces: ``(name, point, force)``, force [N] in world axes at the sample times, ``(n, 3)``.
        weight: The share of the weight the arrows are scaled to [N]: the model's weight over the number of supports.
    """

    segments: tuple[tuple[str, str, PointRef, PointRef], ...] = ()
    markers: tuple[tuple[str, PointRef], ...] = ()
    forces: tuple[tuple[str, PointRef, np.ndarray], ...] = ()
    weight: float = 1.0

    @property
    def n_nodes(self) -> int:
        """Number of animated nodes (one per segment and marker, two per arrow: shaft and head)."""
        return len(self.segments) + len(self.markers) + 2 * len(self.forces)


def _segment_pose(a: np.ndarray, b: np.ndarray, axis: np.ndarray) -> tuple[np.ndarray, float]:
    """Placement (4x4, no scale) that turns ``axis`` onto ``b - a`` with its origin at ``a``, and ``|b - a|`` [m]."""
    delta = b - a
    length = float(np.linalg.norm(delta))
    rotation = (
        pin.Quaternion.FromTwoVectors(axis, delta / length).matrix() if length > 1e-12 else np.eye(3)
    )
    pose = np.eye(4)
    pose[:3, :3] = rotation
    pose[:3, 3] = a
    return pose, length


def _extras_nodes(extras: SceneExtras) -> tuple[list[str], list[str], list[str]]:
    """Node paths of the segments, markers and force arrows (arrows: shaft and head)."""
    base = f"{EXTRAS_NODE}"
    segments = [f"{base}/{kind}s/{name}" for name, kind, _, _ in extras.segments]
    markers = [f"{base}/supports/{name}" for name, _ in extras.markers]
    forces = [f"{base}/forces/{name}" for name, _, _ in extras.forces]
    return segments, markers, forces


def _load_extras(vis: meshcat.Visualizer, extras: SceneExtras) -> None:
    """The geometry of ropes (unit segments along x), support markers and force arrows (shaft along x, head along y)."""
    segments, markers, forces = _extras_nodes(extras)
    unit = mg.PointsGeometry(np.array([[0.0, 1.0], [0.0, 0.0], [0.0, 0.0]]))
    for node, (_, kind, _, _) in zip(segments, extras.segments, strict=True):
        color = ROPE_COLOR if kind == "rope" else SLING_COLOR
        vis[node].set_object(mg.Line(unit, mg.LineBasicMaterial(color=color, linewidth=2.0)))
    for node in markers:
        vis[node].set_object(mg.Sphere(SUPPORT_MARKER), mg.MeshLambertMaterial(color=SUPPORT_COLOR))
    for node in forces:
        vis[f"{node}/shaft"].set_object(mg.Line(unit, mg.LineBasicMaterial(color=FORCE_COLOR, linewidth=2.0)))
        head = mg.Cylinder(FORCE_HEAD, radiusTop=0.0, radiusBottom=0.4 * FORCE_HEAD)
        vis[f"{node}/head"].set_object(head, mg.MeshLambertMaterial(color=FORCE_COLOR))


def _extras_frame(
    extras: SceneExtras, data: pin.Data, forces: np.ndarray
) -> list[tuple[str, np.ndarray, list[float]]]:
    """``(node, placement 4x4, scale)`` of every extra node at the kinematics in ``data``.

    Args:
        extras: What to draw.
        data: Kinematics of the frame's configuration.
        forces: The support forces at the frame's time [N], shape ``(n_forces, 3)``.
    """
    segments, markers, arrows = _extras_nodes(extras)
    placed: list[tuple[str, np.ndarray, list[float]]] = []
    x_axis, y_axis = np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    for node, (_, _, end_a, end_b) in zip(segments, extras.segments, strict=True):
        pose, length = _segment_pose(end_a.world(data), end_b.world(data), x_axis)
        placed.append((node, pose, [max(length, 1e-9), 1.0, 1.0]))
    for node, (_, point) in zip(markers, extras.markers, strict=True):
        pose = np.eye(4)
        pose[:3, 3] = point.world(data)
        placed.append((node, pose, [1.0, 1.0, 1.0]))
    for node, (_, point), force in zip(arrows, [(n, p) for n, p, _ in extras.forces], forces, strict=True):
        start = point.world(data)
        tip = start + force * (FORCE_ARROW_PER_SHARE / extras.weight)
        pose, length = _segment_pose(start, tip, x_axis)
        placed.append((f"{node}/shaft", pose, [max(length - FORCE_HEAD, 1e-9), 1.0, 1.0]))
        head, _ = _segment_pose(start, tip, y_axis)  # meshcat's cylinder runs along y, centred
        head[:3, 3] = tip - head[:3, 1] * (FORCE_HEAD / 2)
        visible = 1.0 if length > FORCE_HEAD else 1e-9
        placed.append((f"{node}/head", head, [visible, visible, visible]))
    return placed


def _geometry_nodes(viz: MeshcatVisualizer, visual_model: pin.GeometryModel) -> list[str]:
    """The meshcat node path of every visual geometry, in geometry-id order."""
    return [viz.getViewerNodeName(obj, pin.GeometryType.VISUAL) for obj in visual_model.geometryObjects]


def _dress_scene(vis: meshcat.Visualizer, reach: float, ground_height: float = 0.0) -> None:
    """Ground, background, lights and camera for a model whose geometry stays within ``reach`` [m] of the origin.

    The ground's top is at ``ground_height`` [m] (where the supports stand).
    """
    half = max(5.0, 1.5 * reach)
    ground = vis[GROUND_NODE]
    ground.set_object(mg.Box([2.0 * half, 2.0 * half, GROUND_THICKNESS]), mg.MeshLambertMaterial(color=GROUND_COLOR))
    top = ground_height - GROUND_GAP - GROUND_THICKNESS / 2
    ground.set_transform(pin.SE3(np.eye(3), np.array([0.0, 0.0, top])).homogeneous)
    vis["/Background"].set_property("top_color", SKY_TOP)
    vis["/Background"].set_property("bottom_color", SKY_BOTTOM)
    # meshcat's point lights fade out at 10 m; a crane is larger: no falloff, placed above the scene
    height = 2.0 * max(reach, 1.0)
    for name, sign in (("PointLightNegativeX", 1.0), ("PointLightPositiveX", -1.0)):
        light = vis[f"/Lights/{name}/<object>"]
        light.set_property("distance", 0.0)
        light.set_property("position", [sign * height, sign * height, height])
    vis["/Lights/FillLight/<object>"].set_property("intensity", 0.5)
    # the camera lives in meshcat's y-up frame: world (x, y, z) is (x, z, -y) there
    eye = CAMERA_DIRECTION / np.linalg.norm(CAMERA_DIRECTION) * 1.4 * max(reach, 1.0)
    camera = vis["/Cameras/default/rotated/<object>"]
    camera.set_property("position", [eye[0], eye[2], -eye[1]])
    camera.set_property("far", float(max(100.0, 10.0 * reach)))


def replay(
    model: pin.Model,
    visual_model: pin.GeometryModel,
    time: np.ndarray,
    q: np.ndarray,
    *,
    window: CommandSink | None = None,
    fps: float = 30.0,
    zmq_url: str | None = None,
    source: str = "replay",
    ground_height: float = 0.0,
    extras: SceneExtras | None = None,
) -> meshcat.Visualizer:
    """Load a model's visual geometry into Meshcat and record the animation of ``q(t)``.

    Frames are at ``t_k = t_0 + k / fps`` of simulated time, configurations interpolated between samples (see
    :func:`frame_configurations`); the clip's frame rate is ``fps``, so it plays in real time. The animation is set
    with ``play=False``: :func:`view`'s page starts it (at ``#t=...``); meshcat's own controls play it too. The scene
    shows the configuration of frame 0 before playing. ``extras`` (ropes, supports, forces) follow the same frames:
    their end points by forward kinematics of the frame's configuration, the forces interpolated linearly in time.

    Args:
        model: The pinocchio model.
        visual_model: Its visual geometry (``pin.buildGeomFromUrdfString(model, urdf, pin.GeometryType.VISUAL)``).
        time: Sample times [s], shape ``(n,)``, strictly increasing.
        q: Configurations, shape ``(n, model.nq)``.
        window: Any object with ``send(cmd)``, e.g. a recorder in tests; then no server is started or contacted.
        fps: Animation frames per second of simulated time [1/s].
        zmq_url: Connect to a running meshcat server at this ZeroMQ address instead of starting one (ignored with
            ``window``). With neither, a server on 127.0.0.1 is started (:func:`start_server`).
        source: Label for error messages (the results file).
        ground_height: Height of the ground's top [m] (the lowest support point of a crane).
        extras: Ropes, slings, support markers and force arrows to draw (see :class:`SceneExtras`).

    Returns:
        The visualizer holding the scene: ``vis.url()`` for a server, ``vis.static_html()`` for a page.

    Raises:
        ResultsError: ``time`` or ``q`` is malformed (see :func:`frame_configurations`).
        CranePinError: ``fps`` is not positive, or the server cannot start.
    """
    frame_times, frame_q = frame_configurations(model, time, q, fps, source=source)
    extras = extras if extras is not None else SceneExtras()
    frame_forces = np.zeros((len(frame_times), len(extras.forces), 3))
    for k, (_, _, force) in enumerate(extras.forces):
        for axis in range(3):
            frame_forces[:, k, axis] = np.interp(frame_times, time, force[:, axis])
    if window is not None:
        vis = meshcat.Visualizer(window=window)
    elif zmq_url is not None:
        vis = meshcat.Visualizer(zmq_url=zmq_url)
    else:
        vis = start_server()
    viz = MeshcatVisualizer(model, None, visual_model)
    viz.initViewer(viewer=vis)
    viz.loadViewerModel(rootNodeName=MODEL_NODE)
    nodes = _geometry_nodes(viz, visual_model)
    _load_extras(vis, extras)
    data = model.createData()
    geometry_data = pin.GeometryData(visual_model)
    animation = Animation(default_framerate=fps)
    reach = 0.0
    for k, qk in enumerate(frame_q):
        pin.forwardKinematics(model, data, qk)
        pin.updateGeometryPlacements(model, data, visual_model, geometry_data)
        frame = animation.at_frame(vis, k)
        for node, placement in zip(nodes, geometry_data.oMg, strict=True):
            frame[node].set_transform(placement.homogeneous)
            reach = max(reach, float(np.linalg.norm(placement.translation)))
        for node, pose, scale in _extras_frame(extras, data, frame_forces[k]):
            frame[node].set_transform(pose)
            frame[node].set_property("scale", "vector3", scale)
    # frame 0 as the still pose; its transform also carries mesh scales, which the animation (position and
    # quaternion tracks) leaves untouched
    viz.display(frame_q[0])
    pin.forwardKinematics(model, data, frame_q[0])
    for node, pose, scale in _extras_frame(extras, data, frame_forces[0]):
        vis[node].set_transform(pose @ np.diag([*scale, 1.0]))
    _dress_scene(vis, reach, ground_height)
    vis.set_animation(animation, play=False)
    return vis


def scene_extras(
    crane: CraneModel, load: Any, results: ResultsLike, *, forces: bool = True, gravity: float = 9.81
) -> SceneExtras:
    """Ropes, slings, supports and (optionally) support-force arrows of a crane, for :func:`replay`.

    Args:
        crane: The model (with the load's bodies, if the scenario hangs one: :func:`crane_pin.rigging.attach_load`).
        load: The :class:`crane_pin.rigging.LoadBodies` of the load, or None.
        results: The results (``supports/<s>/force`` for the arrows).
        forces: Draw an arrow per support force found in the results.
        gravity: |g| [m/s^2] for the weight the arrows are scaled to.

    Returns:
        What to draw; the arrows are scaled to each support's even share of the model's weight.
    """
    links = crane.links
    segments: list[tuple[str, str, PointRef, PointRef]] = []

    def point(link: str, xyz: Any) -> PointRef:
        joint, local = crane.point_in_joint(link, (float(xyz[0]), float(xyz[1]), float(xyz[2])))
        return PointRef(joint, np.asarray(local, dtype=float))

    for rope in crane.tags.ropes:
        if load is not None and rope.name == load.rope.name:
            end_link, end_xyz = load.rope_end
        elif rope.link_b in links:
            end_link, end_xyz = rope.link_b, rope.xyz_b
        else:  # a rope to a load body the scenario does not hang
            continue
        segments.append((rope.name, "rope", point(rope.link_a, rope.xyz_a), point(end_link, end_xyz)))
    if load is not None and load.slings:
        for sling in load.slings:
            segments.append((sling.name, "sling", point("hook", (0.0, 0.0, 0.0)), point("load", sling.corner)))
    markers = tuple((spec.name, point(spec.link, spec.xyz)) for spec in crane.tags.supports)
    arrows = tuple(
        (name, ref, np.asarray(results[f"supports/{name}/force"], dtype=float))
        for name, ref in markers
        if forces and f"supports/{name}/force" in results
    )
    share = max(crane.total_mass * gravity / max(len(markers), 1), 1e-9)
    return SceneExtras(tuple(segments), markers, arrows, share)


def ground_height(crane: CraneModel, q: np.ndarray) -> float:
    """The lowest support point at configuration q [m] (0 without supports): where the crane stands."""
    supports = crane.tags.supports
    if not supports:
        return 0.0
    data = crane.pin_model.createData()
    pin.forwardKinematics(crane.pin_model, data, q)
    heights = []
    for support in supports:
        joint, local = crane.point_in_joint(support.link, support.xyz)
        heights.append(float(data.oMi[joint].act(local)[2]))
    return min(heights)
