"""Drive loads by inverse dynamics (``crane-pin loads``): of a results file, of a rigid motion, of a followed motion.

Three ways to get the motion (q, v, a, z) whose inverse dynamics gives the loads (docs/loads.md):

- ``from``: a recorded run (``simulate``'s results file): its q, v, a and lugre/z, as they are. No integration.
- ``rigid``: the driven joints follow their profiles (the scenario's, or a motion file's smoothing spline), and every
  passive coordinate is *held rigid*: the platform on its supports and the passive joints stay at the initial state
  (the static equilibrium, or the explicit start values) at rest, v_F = a_F = 0, the loops' dependent coordinates
  closed (System.rigid_motion); a load hung on a rope translates with the rope's upper end, keeping its initial
  offset from it (no sway, no bounce: the rope's length and tension stay static; a rigid load keeps its initial
  orientation). The bristle states are integrated along that motion (:func:`bristle_states`).
- ``follow``: a forward simulation that tracks the same drive profiles; its recorded motion, as for ``from``.

In every mode the loads come from the same batched inverse dynamics (System.inverse_outputs: rnea with the element
forces, the friction from the reactions with the normal forces solved in each evaluation, the loops' cut-joint
multipliers through the drive-load residual) and go into one results schema (:func:`loads_results`): time, q, v, a,
lugre/z, drives/<j>/load, joints/<j>/reaction, joints/<j>/normal_force, joints/<j>/friction, supports/<s>/force,
ropes and springs, with the units of a simulate results file.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
import pinocchio as pin

from . import __version__
from .errors import ResultsError
from .model import load_model_text
from .motion import DEFAULT_ORDER, DEFAULT_SMOOTH, Motion, SplineSegment, smoothing_spline
from .results import Results
from .scenario import DriveSpec, Scenario, load_scenario, loads_scenario
from .simulate import build_system, initial_state, output_dataset_attrs, sample_times, simulate
from .system import System

__all__ = [
    "BATCH",
    "MODES",
    "batched_inverse_outputs",
    "bristle_states",
    "drive_loads",
    "inverse_drive_loads",
    "loads_from",
    "loads_results",
    "motion_scenario",
    "rigid_motion",
]

BATCH = 2048
"""Samples per inverse-dynamics batch (numpy's per-call cost amortized; 1024 to 4096 run alike, bench/loads.py)."""
MODES = ("follow", "rigid")
_OWN_ATTRS = frozenset({"inverse_wall_time", "motion_wall_time", "max_load_difference", "motion_file", "motion_smooth",
                        "motion_order", "loads_source"})


# ------------------------------------------------------------------------------------------------ the inverse
def batched_inverse_outputs(system: System, times: np.ndarray, q: np.ndarray, v: np.ndarray, a: np.ndarray,
                            z: np.ndarray, *, batch: int = BATCH) -> dict[str, np.ndarray]:
    """System.inverse_outputs over a whole motion, ``batch`` samples at a time (arrays as for :func:`loads_results`).

    Returns:
        Dataset name -> array of shape (n, ...).
    """
    parts: list[dict[str, np.ndarray]] = []
    for start in range(0, len(times), batch):
        rows = slice(start, start + batch)
        parts.append(system.inverse_outputs(times[rows], q[rows], v[rows], a[rows], z[rows]))
    if len(parts) == 1:
        return parts[0]
    return {name: np.concatenate([part[name] for part in parts]) for name in parts[0]}


def loads_results(system: System, times: np.ndarray, q: np.ndarray, v: np.ndarray, a: np.ndarray, z: np.ndarray,
                  attrs: Mapping[str, Any], recorded: Results | None = None) -> Results:
    """The loads of a motion as a Results in the schema of every ``crane-pin loads`` mode (module docstring).

    Args:
        system: The system.
        times: Times [s], shape (n,).
        q: Configurations, shape (n, nq).
        v: Velocities, shape (n, nv).
        a: Accelerations, shape (n, nv).
        z: Bristle states [m], shape (n, nf).
        attrs: Attributes of the run.
        recorded: The run the motion was recorded in, if any: its drive loads are the cross-check.

    Returns:
        time, q, v, a, joints/<j>/{position,velocity,acceleration} of the 1-DOF joints and the datasets of
        System.inverse_outputs (lugre/z with friction), with the units and columns
        of a simulate results file. Attributes: ``attrs``, ``inverse_wall_time`` [s] (the inverse dynamics' wall
        time) and, with ``recorded``, ``max_load_difference``: the largest |recorded - inverse| drive load over the
        drives and samples [N] or [N m].
    """
    begin = time.perf_counter()
    outputs = batched_inverse_outputs(system, times, q, v, a, z)
    extra: dict[str, Any] = {"inverse_wall_time": time.perf_counter() - begin}
    if recorded is not None:
        extra["max_load_difference"] = _max_difference(recorded, outputs)
    arrays = {"time": times, "q": q, "v": v, "a": a}
    for ref in system.crane.joints.values():  # the 1-DOF joints' coordinates, as simulate writes them
        if ref.kind in ("revolute", "prismatic"):
            arrays[f"joints/{ref.name}/position"] = q[:, ref.idx_q]
            arrays[f"joints/{ref.name}/velocity"] = v[:, ref.idx_v]
            arrays[f"joints/{ref.name}/acceleration"] = a[:, ref.idx_v]
    arrays.update(outputs)
    units = output_dataset_attrs(system, list(arrays))  # (also the attributes of outputs a loads run has not)
    return Results(arrays, {**attrs, **extra}, {name: units[name] for name in arrays if name in units})


def _attrs(system: System, mode: str, **extra: Any) -> dict[str, Any]:
    """The attributes of a loads run: version, model and scenario texts (so that --from can rebuild it), mode."""
    scenario = system.scenario
    return {
        "crane_pin_version": __version__,
        "model": system.crane.urdf_text,
        "model_source": system.crane.source,
        "scenario": scenario.text,
        "scenario_name": scenario.name,
        "loads_mode": mode,
        "complete": True,
        **extra,
    }


def _max_difference(results: Results, loads: Mapping[str, np.ndarray]) -> float:
    """Largest |recorded - inverse| over every drive's load and sample [N] or [N m] (NaN: none recorded)."""
    difference = math.nan
    for key, load in loads.items():
        if key.startswith("drives/") and key in results and len(load):
            gap = float(np.max(np.abs(np.asarray(results[key]) - load)))
            difference = gap if math.isnan(difference) else max(difference, gap)
    return difference


# ------------------------------------------------------------------------------------------------ --from
def _recorded(results: Results, name: str, columns: int, what: str) -> np.ndarray:
    """A recorded (n, columns) dataset of a results file, checked against the rebuilt model."""
    if name not in results:
        raise ResultsError(f"{results.source}: dataset {name!r}: missing (loads --from needs the q, v, a and, with "
                           "friction, lugre/z of a simulate results file)")
    array = np.asarray(results[name], dtype=float)
    if array.ndim != 2 or array.shape[1] != columns:
        raise ResultsError(f"{results.source}: dataset {name!r}: shape {array.shape}, the model of its scenario has "
                           f"{columns} {what} (a results file of another model)")
    return array


def _system_of(results: Results) -> System:
    """The system of a results file, rebuilt from its stored URDF and scenario texts."""
    attrs = results.attrs
    text = attrs.get("scenario")
    if not isinstance(text, str) or not text:
        raise ResultsError(f"{results.source}: attribute 'scenario': missing (not a crane-pin simulate results file)")
    name = str(attrs.get("scenario_name", Path(results.source).stem))
    scenario = loads_scenario(text, name=name)
    crane = None
    if isinstance(attrs.get("model"), str):  # the URDF of the run, not the file as it is now
        source = str(attrs.get("model_source", scenario.model))
        path = Path(source) if Path(source).is_file() else None
        crane = load_model_text(str(attrs["model"]), source=source, path=path)
    return build_system(scenario, crane)


def _loads_of_run(results: Results, system: System, attrs: Mapping[str, Any]) -> Results:
    """The inverse dynamics of a recorded run's (q, v, a, z), with ``max_load_difference`` against its drive loads."""
    model = system.model
    names = list(system.crane.joints)
    recorded = results.dataset_attrs("q").get("joint_names") if "q" in results else None
    if isinstance(recorded, list) and recorded != names:
        raise ResultsError(f"{results.source}: dataset 'q': joints {', '.join(map(str, recorded))}; the model of its "
                           f"scenario has {', '.join(names)} (a results file of another model)")
    q = _recorded(results, "q", model.nq, "configuration coordinates")
    v = _recorded(results, "v", model.nv, "velocities")
    a = _recorded(results, "a", model.nv, "accelerations")
    n_friction = system.friction.n
    z = _recorded(results, "lugre/z", n_friction, "friction joints") if n_friction else np.zeros((len(q), 0))
    times = np.asarray(results.time, dtype=float)
    return loads_results(system, times, q, v, a, z, attrs, recorded=results)


def loads_from(source: Results | str | Path) -> Results:
    """The loads of a recorded run, by inverse dynamics of its q, v, a and lugre/z: no integration.

    The system is rebuilt from the URDF and scenario texts stored in the file's attributes.

    Args:
        source: A simulate results file (or its Results).

    Returns:
        The loads (:func:`loads_results`), the run's attributes plus ``loads_mode = "from"``, ``loads_source`` and
        ``max_load_difference`` (largest |recorded - inverse| drive load [N] or [N m]).

    Raises:
        ResultsError: The file is missing or not a results file, lacks q, v, a (or lugre/z with friction), or its
            arrays do not fit the model of its scenario.
    """
    results = source if isinstance(source, Results) else Results.open(source)
    system = _system_of(results)
    kept = {key: value for key, value in results.attrs.items() if key not in _OWN_ATTRS}  # (a loads file's own)
    return _loads_of_run(results, system, {**kept, **_attrs(system, "from", loads_source=results.source)})


# ------------------------------------------------------------------------------------------------ motion files
def motion_scenario(scenario: Scenario, motion: Motion, *, smooth: float = DEFAULT_SMOOTH,
                    order: int = DEFAULT_ORDER) -> Scenario:
    """The scenario with its prescribed drives following a motion file's smoothing splines, over its time range.

    Every driven (prescribed) joint gets a :class:`SplineSegment` profile whose position is the spline s(t) of the
    motion's samples (the start value is subtracted, the profile adds it back); the duration is the motion's last
    time. ``text`` stays the scenario's own (the motion is recorded in the loads' attributes).

    Args:
        scenario: The scenario.
        motion: The samples of every driven joint.
        smooth: r.m.s. deviation sigma allowed between samples and spline [rad] or [m].
        order: Degree of the spline.

    Raises:
        ScenarioError: A column that is not a driven joint, a driven joint without a column, too few samples.
    """
    base = build_system(scenario)  # the drives' start values: the reference configuration, loops closed
    driven = [drive.joint for drive in base.drives.prescribed]
    motion.check(driven, order)
    drives = dict(scenario.drives)
    start, stop = float(motion.times[0]), float(motion.times[-1])
    for k, joint in enumerate(motion.joints):
        spline = smoothing_spline(motion.times, motion.positions[:, k], smooth=smooth, order=order)
        origin = float(base.q_ref[base.crane.joints[joint].idx_q])
        drives[joint] = DriveSpec(joint=joint, kind="prescribed",
                                  segments=(SplineSegment(spline=spline, base=origin, start=start, stop=stop),))
    return scenario.replace(drives=MappingProxyType(drives), duration=stop)


def _motion_attrs(motion: Motion | None, smooth: float, order: int) -> dict[str, Any]:
    if motion is None:
        return {}
    return {"motion_file": motion.source, "motion_smooth": float(smooth), "motion_order": int(order)}


# ------------------------------------------------------------------------------------------------ --rigid
def bristle_states(system: System, times: np.ndarray, contact_velocity: np.ndarray) -> np.ndarray:
    """The LuGre bristle states along a given motion, z(t_0) = 0: the ODE in z alone, by exponential steps.

    dz/dt = v_c - lambda(v_c) z, lambda = sigma0 |v_c| / g(v_c) (JointFriction). Over each interval the contact
    velocity is held at the mean of its end values v_m, and the linear ODE is solved exactly:

        z_{i+1} = e^{-lambda h} z_i + (1 - e^{-lambda h}) v_m / lambda    (-> z_i + v_m h as lambda -> 0)

    exact at constant sliding speed (the steady state z = g(v) sign(v) / sigma0 is reached as in the forward run),
    second order otherwise, and stable for any stiffness (lambda h up to 1e5 at the telescope's speeds). The
    recurrence z_{i+1} = phi_i z_i + psi_i is a composition of affine maps, evaluated as a prefix scan in
    log2(n) vectorized passes (no Python loop over the samples).

    Args:
        system: The system (its friction element).
        times: Times [s], shape (n,), increasing.
        contact_velocity: v_c of each friction element [m/s], shape (n, nf).

    Returns:
        z [m], shape (n, nf).
    """
    friction = system.friction
    n = len(times)
    z = np.zeros((n, friction.n))
    if n < 2 or not friction.n:
        return z
    h = np.diff(times)[:, None]
    v_m = 0.5 * (contact_velocity[1:] + contact_velocity[:-1])
    x = friction.relaxation_rate(v_m) * h  # lambda h [-]
    phi = np.exp(-x)
    share = np.where(x > 1e-12, -np.expm1(-x) / np.where(x > 1e-12, x, 1.0), 1.0 - 0.5 * x)  # (1 - e^-x) / x
    psi = share * v_m * h
    shift = 1
    while shift < n - 1:  # (phi, psi)_i <- (phi, psi)_i o (phi, psi)_{i - shift}
        psi[shift:] = phi[shift:] * psi[:-shift] + psi[shift:]
        phi[shift:] = phi[shift:] * phi[:-shift]
        shift *= 2
    z[1:] = psi
    return z


def _contact_velocity(system: System, times: np.ndarray, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """v_c of each friction element along the motion [m/s], shape (n, nf).

    A joint's is r dq/dt; a cut joint's (a cylinder's rod eye) depends on the configuration: it is taken from an
    inverse-dynamics record at z = 0 (the kinematics fill the cut's rotation rows).
    """
    friction = system.friction
    if np.all(friction.idx_v >= 0):
        return friction.radius * v[:, friction.idx_v]
    out = np.empty((len(times), friction.n))
    for start in range(0, len(times), BATCH):
        rows = slice(start, start + BATCH)
        zero = np.zeros((len(times[rows]), friction.n))
        record = system.inverse_record(times[rows], q[rows], v[rows], a[rows], zero)
        assert record.bristles is not None
        out[rows] = record.bristles.contact_velocity
    return out


def _carry_load(system: System, initial: np.ndarray, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> None:
    """Move the load (and hook) with the rope's upper end, keeping the initial offset; in place on q, v, a.

    The upper end's world position p, velocity and classical acceleration come from the crane's motion (one
    forward kinematics per sample); the load's translation is its initial one plus p(t) - p(0), its velocity and
    acceleration those of the upper end; a rigid load keeps its initial orientation (no angular velocity).
    """
    load = system.assembly.load
    if load is None:
        return
    model = system.model
    joint, local = system.crane.point_in_joint(load.rope.link_a, load.rope.xyz_a)
    if joint == 0:  # hung from the world: nothing carries it
        return
    data = model.createData()
    n = len(q)
    rotation, origin = np.empty((n + 1, 3, 3)), np.empty((n + 1, 3))
    twist, spatial = np.empty((n + 1, 6)), np.empty((n + 1, 6))  # [linear, angular] in the joint's axes
    rest = np.zeros(model.nv)
    for i, (qi, vi, ai) in enumerate(zip((initial, *q), (rest, *v), (rest, *a), strict=True)):
        pin.forwardKinematics(model, data, qi, vi, ai)
        rotation[i], origin[i] = data.oMi[joint].rotation, data.oMi[joint].translation
        twist[i], spatial[i] = data.v[joint].vector, data.a[joint].vector
    arm = rotation @ local  # (n + 1, 3) world axes
    omega, alpha = (rotation @ twist[:, 3:, None])[..., 0], (rotation @ spatial[:, 3:, None])[..., 0]
    velocity = (rotation @ twist[:, :3, None])[..., 0] + np.cross(omega, arm)
    classical = spatial[:, :3] + np.cross(twist[:, 3:], twist[:, :3])  # the origin's, in the joint's axes
    acceleration = (rotation @ classical[..., None])[..., 0] + np.cross(alpha, arm) + np.cross(omega,
                                                                                              np.cross(omega, arm))
    p = origin + arm
    p0, p, dp, ddp = p[0], p[1:], velocity[1:], acceleration[1:]
    q0 = initial
    for name in system.assembly.load_joint_names:
        ref = system.crane.joints[name]
        iq, iv = ref.idx_q, ref.idx_v
        q[:, iq : iq + 3] = q0[iq : iq + 3] + (p - p0)
        if ref.kind == "free":  # free-flyer: v and a in the body's axes, the orientation held
            axes = pin.Quaternion(q0[iq + 3 : iq + 7]).matrix()
            q[:, iq + 3 : iq + 7] = q0[iq + 3 : iq + 7]
            v[:, iv : iv + 3], a[:, iv : iv + 3] = dp @ axes, ddp @ axes
            v[:, iv + 3 : iv + 6] = a[:, iv + 3 : iv + 6] = 0.0
        else:
            v[:, iv : iv + 3], a[:, iv : iv + 3] = dp, ddp


def _held(system: System, times: np.ndarray, x0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q, v, a of the state x0 at rest with the prescribed joints on their profiles (System.rigid_motion).

    Without loops, and with 1-DOF prescribed joints, the configuration is x0's with the prescribed coordinates
    replaced (q = q_ref + dq for a revolute or prismatic joint): built as arrays, without System.rigid_motion's
    kinematics pass per sample (a tenth of --rigid's time on the forest cycle); with loops the closure needs it.
    """
    drives = system.drives
    if not len(system.assembly.loops) and all(system.crane.joints[d.joint].nq == 1 for d in drives.prescribed):
        motion = drives.prescribed_motion(np.asarray(times, dtype=float))  # (3, n, nP)
        q = np.repeat(system.configuration(0.0, x0)[None, :], len(times), axis=0)
        v, a = np.zeros((len(times), system.model.nv)), np.zeros((len(times), system.model.nv))
        q[:, drives.prescribed_q], v[:, drives.prescribed_v], a[:, drives.prescribed_v] = motion
        return q, v, a
    n = len(times)
    q, v, a = np.empty((n, system.model.nq)), np.empty((n, system.model.nv)), np.empty((n, system.model.nv))
    for start in range(0, n, BATCH):
        rows = slice(start, start + BATCH)
        q[rows], v[rows], a[rows] = system.rigid_motion(times[rows], np.repeat(x0[None, :], len(times[rows]), axis=0))
    return q, v, a


def rigid_motion(system: System, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The held-rigid motion of a system's drive profiles at the times (module docstring): q, v, a and z.

    Args:
        system: The system; its prescribed drives give the driven joints' motion.
        times: Times [s], shape (n,).

    Returns:
        q (n, nq), v (n, nv), a (n, nv), z (n, nf).
    """
    layout = system.layout
    x0 = initial_state(system)[0]
    x0[layout.v] = 0.0  # at rest
    if system.friction.n:
        x0[layout.z] = 0.0
    n = len(times)
    q, v, a = _held(system, times, x0)
    if system.assembly.load is not None:
        _carry_load(system, system.configuration(0.0, x0), q, v, a)
    z = bristle_states(system, times, _contact_velocity(system, times, q, v, a)) if system.friction.n else (
        np.zeros((n, 0)))
    return q, v, a, z


# ------------------------------------------------------------------------------------------------ the modes
def drive_loads(
    scenario: Scenario | str | Path,
    overrides: Sequence[str] = (),
    *,
    mode: str = "follow",
    motion: Motion | None = None,
    smooth: float = DEFAULT_SMOOTH,
    order: int = DEFAULT_ORDER,
    method: str | None = None,
) -> Results:
    """The drive loads of a scenario's drive profiles, or of a motion file, held rigid or followed (docs/loads.md).

    Args:
        scenario: A Scenario, a scenario file or a shipped scenario name.
        overrides: ``key=value`` overrides.
        mode: ``"follow"`` (a forward simulation, then the inverse dynamics of its motion; with the attribute
            ``max_load_difference``: max |forward - inverse| drive load) or ``"rigid"`` (passive coordinates held
            rigid, no integration but the bristle states').
        motion: A motion file's samples: the driven joints follow its smoothing spline (else the scenario's
            profiles).
        smooth: With a motion: r.m.s. deviation sigma allowed between samples and spline [rad] or [m].
        order: With a motion: degree of the spline (3 or 5).
        method: Integrator of the follow mode (default: the scenario's).

    Returns:
        The loads (:func:`loads_results`); rigid: at the motion's sample times (or the scenario's output times),
        follow: at the scenario's output times over the motion's time range.
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario, overrides)
    extra = _motion_attrs(motion, smooth, order)
    run = motion_scenario(scenario, motion, smooth=smooth, order=order) if motion is not None else scenario
    if mode == "rigid":
        system = build_system(run)
        times = motion.times if motion is not None else sample_times(run.duration, run.output_rate)
        begin = time.perf_counter()
        q, v, a, z = rigid_motion(system, times)
        extra["motion_wall_time"] = time.perf_counter() - begin  # [s] the held motion and the bristle states
        return loads_results(system, times, q, v, a, z, _attrs(system, "rigid", **extra))
    system = build_system(run)
    x0, t_start = None, 0.0
    if motion is not None and motion.times[0] > 0.0:  # start at the motion's first sample, from its equilibrium
        x0, t_start = initial_state(system)[0], float(motion.times[0])
    forward = simulate(run, method=method, x0=x0, t_start=t_start)
    return _loads_of_run(forward, system, {**forward.attrs, **_attrs(system, "follow", **extra)})


def inverse_drive_loads(results: Results, scenario: Scenario | None = None) -> dict[str, np.ndarray]:
    """Drive loads of the prescribed drives by inverse dynamics of a recorded motion.

    Args:
        results: A results file's contents (time, q, v, a and, with friction, lugre/z).
        scenario: The scenario of the run (default: rebuilt from the scenario text stored in the results).

    Returns:
        Joint name -> drive load time series [N] or [N m], shape (n,).
    """
    system = build_system(scenario) if scenario is not None else _system_of(results)
    loads = _loads_of_run(results, system, {})
    return {drive.joint: loads[f"drives/{drive.joint}/load"] for drive in system.drives.prescribed}
