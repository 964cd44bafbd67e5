"""``crane-pin info``: what a model, a scenario or a results file contains.

A model: bodies, joints, DOFs, crane elements. A scenario: its drives, load, solver and its model. A results file
(``simulate`` or ``loads``): the run (scenario, model, complete or where it stopped), the solver statistics, the
contact events, the ISO 2631-1 values, and every dataset with its shape and unit.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .model import CraneModel, load_model, shipped_model_path
from .results import Results, is_hdf5
from .scenario import Scenario, load_scenario

__all__ = ["contact_summary", "describe", "describe_model", "describe_results", "describe_scenario", "load_dofs",
           "stability_summary"]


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


def contact_summary(events: Sequence[Mapping[str, Any]]) -> list[str]:
    """One line per support that lifted off, the run's first lift-off flagged as a warning.

    For example "o3 lifted off at t = 7.628 s, landed at t = 8.932 s".

    Args:
        events: The run's attribute ``support_events`` (time [s], support, event).
    """
    by_support: dict[str, list[str]] = {}
    for event in events:
        words = "lifted off" if event["event"] == "lift-off" else "landed"
        by_support.setdefault(str(event["support"]), []).append(f"{words} at t = {float(event['time']):.3f} s")
    lines = [f"{name} {', '.join(parts)}" for name, parts in by_support.items()]
    lift = [e for e in events if e["event"] == "lift-off"]
    if lift:
        first = min(lift, key=lambda e: float(e["time"]))
        lines.insert(0, f"warning: support {first['support']} lifted off first at t = {float(first['time']):.3f} s "
                        f"({len(lift)} lift-offs in all)")
    return lines


def stability_summary(results: Results) -> list[str]:
    """The smallest static stability margin of a run and when (none without ``stability/margin``)."""
    if "stability/margin" not in results:
        return []
    margin = results["stability/margin"]
    worst = int(margin.argmin())
    return [f"stability: smallest margin {float(margin[worst]):.3g} at t = {float(results.time[worst]):.3f} s "
            "(restoring / overturning moment about the critical tipping line; < 1 tips)"]


def describe_results(results: Results) -> str:
    """A text summary of a results file.

    Args:
        results: The results (file-backed is enough: no dataset is read but ``time``).

    Returns:
        Several lines: the run, the solver statistics, the events, the comfort values, the datasets.
    """
    attrs = results.attrs
    time = results.time
    lines = [
        f"results {results.source}: scenario {attrs.get('scenario_name', '?')!r}, model "
        f"{attrs.get('model_source', '?')}, crane-pin {attrs.get('crane_pin_version', '?')}",
    ]
    span = f"{len(time)} samples, t = {float(time[0]):.6g} .. {float(time[-1]):.6g} s" if len(time) else "no samples"
    if "loads_mode" in attrs:
        lines.append(f"  inverse dynamics (crane-pin loads, mode {attrs['loads_mode']}): {span}")
    elif attrs.get("ended") == "tipped":  # docs/contact.md, "Tip-over"
        after = attrs.get("unphysical_after")
        rest = ("up to the event" if after is None else
                f"run on to the end (on_tipping = \"continue\"): nothing after t = {float(after):.3f} s is physical")
        when, since = float(attrs.get("tipping_time", "nan")), float(attrs.get("tipping_margin_since", "nan"))
        lines.append(f"  tipped over about {attrs.get('tipping_line', '?')} at t = {when:.3f} s (margin < 1 since "
                     f"t = {since:.3f} s): {span}, {rest}")
    elif attrs.get("complete", True):
        lines.append(f"  complete: {span}")
    else:
        lines.append(f"  incomplete: {span}; stopped: {attrs.get('stopped', 'unknown')}")
    stats: Any = attrs.get("solver_stats")
    if isinstance(stats, dict):
        lines.append(
            f"  solver {stats.get('method', attrs.get('method', '?'))}: {stats.get('steps', 0)} steps, "
            f"{stats.get('evaluations', 0)} evaluations, {stats.get('jacobians', 0)} Jacobians, "
            f"{stats.get('events', 0)} events; wall {float(stats.get('wall_time', float('nan'))):.3g} s, real-time "
            f"factor {float(stats.get('real_time_factor', float('nan'))):.3g}"
        )
        if stats.get("friction_iterations"):
            lines.append(
                f"  friction loop: {stats['friction_iterations']} iterations (at most "
                f"{stats.get('friction_max_iterations', 0)} in one evaluation), "
                f"{stats.get('friction_unconverged', 0)} trial states without a fixed point"
            )
    events: Any = attrs.get("support_events")
    lines.extend(f"  {line}" for line in [*contact_summary(events if isinstance(events, list) else []),
                                          *stability_summary(results)])
    comfort: Any = attrs.get("seat_comfort")
    if isinstance(comfort, dict) and "a_v" in comfort:
        lines.append(
            f"  ISO 2631-1 at {attrs.get('comfort_point', 'seat')!r}: a_wx {comfort['a_wx']:.3g}, a_wy "
            f"{comfort['a_wy']:.3g}, a_wz {comfort['a_wz']:.3g}, a_v {comfort['a_v']:.3g} m/s^2"
        )
    names = results.names()
    lines.append(f"  datasets ({len(names)}):")
    for name in names:
        units = results.dataset_attrs(name).get("units")
        if isinstance(units, (list, tuple)):
            distinct = sorted({str(u) for u in units if u})
            unit = f" [{', '.join(distinct)}]" if distinct else ""
        else:
            unit = f" [{units}]" if units else ""
        lines.append(f"    {name} {results.shape(name)}{unit}")
    return "\n".join(lines)


def describe(target: str) -> str:
    """Describe a URDF (path or shipped model name), a scenario (path or shipped name) or a results file (HDF5).

    Args:
        target: What to describe.

    Returns:
        The summary text.
    """
    path = Path(target)
    if path.suffix.lower() == ".urdf" or (path.suffix == "" and shipped_model_path(target).exists()):
        return describe_model(load_model(target))
    if is_hdf5(path):
        return describe_results(Results.open(path))
    return describe_scenario(load_scenario(target))
