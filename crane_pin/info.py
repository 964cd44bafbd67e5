"""``crane-pin info``: what a model or a scenario contains (bodies, joints, DOFs, elements, drives)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .model import CraneModel, load_model, shipped_model_path
from .scenario import Scenario, load_scenario

__all__ = ["describe", "describe_model", "describe_scenario", "load_dofs"]


def _vec(values: object) -> str:
    return "(" + ", ".join(f"{float(v):.6g}" for v in np.ravel(np.asarray(values, dtype=float))) + ")"


def describe_model(crane: CraneModel) -> str:
    """A text summary of a model.

    Args:
        crane: The loaded model.

    Returns:
        Several lines: DOFs, bodies with mass, joints, crane elements.
    """
    model, tags, description = crane.pin_model, crane.tags, crane.description
    lines = [
        f"model {crane.name!r} from {crane.source}",
        f"  base: {'floating (6 DOF)' if crane.floating else 'fixed'}; nq = {model.nq}, nv = {model.nv}; "
        f"total mass {crane.total_mass:.6g} kg",
        f"  bodies ({sum(1 for link in description.links.values() if link.mass > 0)} with mass):",
    ]
    for link in description.links.values():
        if link.mass > 0:
            lines.append(f"    {link.name}: mass {link.mass:.6g} kg, CoG {_vec(link.com)} m")
    lines.append(f"  joints ({len(crane.joints)}):")
    for ref in crane.joints.values():
        info = description.joints.get(ref.name)
        text = f"    {ref.name}: {ref.kind}, q[{ref.idx_q}], v[{ref.idx_v}]"
        if info is not None and ref.kind in ("revolute", "prismatic"):
            text += f", axis {_vec(info.axis)}, {info.parent} -> {info.child}"
            if info.lower is not None and info.upper is not None:
                text += f", limits [{info.lower:.6g}, {info.upper:.6g}]"
        lines.append(text)
    lines.append(f"  supports ({len(tags.supports)}):")
    for s in tags.supports:
        contact = f", unilateral, mu {s.mu:.6g}" if s.unilateral else ""  # mu bounds a unilateral pad's f_t only
        lines.append(
            f"    {s.name}: {s.link} at {_vec(s.xyz)} m, stiffness {_vec(s.stiffness)} N/m, "
            f"damping {_vec(s.damping)} N s/m{contact}"
        )
    lines.extend(_capacity_lines(crane))
    for sp in tags.springs:
        lines.append(f"  spring {sp.name}: {sp.link_a} -> {sp.link_b}, k {sp.stiffness:.6g} N/m, c {sp.damping:.6g}")
    for r in tags.ropes:
        lines.append(f"  rope {r.name}: {r.link_a} -> {r.link_b}, L0 {r.length:.6g} m, EA {r.ea:.6g} N")
    for loop in tags.loops:
        lines.append(f"  loop {loop.name}: {loop.type} cut joint {loop.link_a} -> {loop.link_b}")
    for p in tags.points:
        lines.append(f"  point {p.name}: {p.link} at {_vec(p.xyz)} m")
    if tags.frictions:
        lines.append(f"  friction (LuGre) in {len(tags.frictions)} joints, sets: {', '.join(tags.friction_sets)}")
        for f in tags.frictions:
            sets = ", ".join(f"{k}: mu_k {v[0]:g} mu_s {v[1]:g}" for k, v in f.coefficients.items())
            lines.append(f"    {f.joint}: sigma0 {f.sigma0:g} 1/m, sigma1 {f.sigma1:g} s/m, v_s {f.v_s:g} m/s; {sets}")
    return "\n".join(lines)


def _capacity_lines(crane: CraneModel) -> list[str]:
    """The drive capacities ``<crane:drive joint max_load min_load>``: the load range of each drive, with its unit.

    The unit follows from the joint: [N] for a prismatic joint (a cylinder's force), [N m] for a revolute one.
    """
    drives = crane.tags.drives
    if not drives:
        return []
    lines = [f"  drive capacities ({len(drives)}, <crane:drive>):"]
    for drive in drives:
        ref = crane.joints.get(drive.joint)
        kind = ref.kind if ref is not None else "joint"
        unit = "N" if kind == "prismatic" else "N m"
        lines.append(f"    {drive.joint} ({kind}): max_load {drive.max_load:.6g} {unit}, "
                     f"min_load {drive.min_load:.6g} {unit}")
    return lines


def describe_scenario(scenario: Scenario) -> str:
    """A text summary of a scenario and its model.

    Args:
        scenario: The loaded scenario.

    Returns:
        Several lines: the model summary, then duration, friction, payload, drives, solver.
    """
    crane = load_model(scenario.model)
    lines = [
        f"scenario {scenario.name!r} ({scenario.path})",
        f"  duration {scenario.duration:g} s, output {scenario.output_rate:g} Hz, "
        f"gravity {_vec(scenario.gravity)} m/s^2,"
        f" friction set {scenario.friction_set!r}, initial state: {scenario.initial.mode}",
    ]
    if scenario.payload is not None:
        p = scenario.payload
        lines.append(f"  payload on {p.link}: {p.mass:g} kg at {_vec(p.com)} m")
    lines.extend(_load_lines(scenario, crane))
    lines.append(f"  drives ({len(scenario.drives)}):")
    for name, drive in scenario.drives.items():
        segments = ", ".join(type(s).__name__.lower() + _segment_text(s) for s in drive.segments)
        extra = f", k {drive.stiffness:g}, c {drive.damping:g}" if drive.kind == "flexible" else ""
        lines.append(f"    {name}: {drive.kind}{extra}: {segments}")
    s = scenario.solver
    lines.append(f"  solver {s.method}: rtol {s.rtol:g}, atol {s.atol:g}, dt {s.dt:g} s (rk4), "
                 f"friction loop {s.friction_loop}")
    return "\n".join(lines) + "\n" + describe_model(crane)


def load_dofs(scenario: Scenario) -> dict[str, int]:
    """The bodies a scenario's ``[load]`` adds to the model and their degrees of freedom.

    Args:
        scenario: The scenario.

    Returns:
        ``{"load": 3}`` for a point mass, ``{"load": 6}`` for a rigid body on one rope, ``{"load": 6, "hook": 3}``
        for a rigid body on 4 slings from a hook (a point mass); empty without a load.
    """
    load = scenario.load
    if load is None:
        return {}
    if load.model == "point":
        return {"load": 3}
    return {"load": 6, "hook": 3} if load.slings == 4 else {"load": 6}


def _load_lines(scenario: Scenario, crane: CraneModel) -> list[str]:
    """The ``[load]`` of a scenario: body, rope, hook and slings, and the DOF count of crane plus load."""
    dofs = load_dofs(scenario)
    added = sum(dofs.values())
    lines = [f"  degrees of freedom: nv = {crane.pin_model.nv} (model) + {added} (load) = {crane.pin_model.nv + added}"]
    load = scenario.load
    if load is None:
        return lines + ["  load: none"]
    shape = f", box {_vec(load.box)} m" if load.box is not None else ""
    inertia = f", inertia {_vec(load.inertia)} kg m^2" if load.inertia is not None and load.model == "rigid" else ""
    kind = "point mass (3 DOF)" if load.model == "point" else "rigid body (6 DOF)"
    lines.append(f"  load: {kind}, {load.mass:g} kg{shape}{inertia}, on rope {load.rope!r}")
    if "hook" in dofs:
        lines.append(
            f"    hook: point mass (3 DOF), {load.hook_mass:g} kg, at the rope's end; 4 slings to the box's top "
            f"corners, length {load.sling_length:g} m, EA {load.sling_ea:g} N each"
        )
    else:
        lines.append("    slings: none (the rope holds the load " + (
            "at its centre of mass)" if load.model == "point" or load.box is None else "at the top centre)"))
    return lines


def _segment_text(segment: object) -> str:
    fields = [f"{k} {v:g}" for k, v in vars(segment).items() if isinstance(v, float) and not k.startswith("_")]
    return f"({', '.join(fields)})" if fields else ""


def describe(target: str) -> str:
    """Describe a URDF (path or shipped model name) or a scenario (path or shipped name).

    Args:
        target: What to describe.

    Returns:
        The summary text.
    """
    path = Path(target)
    if path.suffix.lower() == ".urdf" or (path.suffix == "" and shipped_model_path(target).exists()):
        return describe_model(load_model(target))
    return describe_scenario(load_scenario(target))
