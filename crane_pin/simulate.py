"""The driver: Scenario -> Results, with output samples, progress, and what was computed kept on interruption."""

from __future__ import annotations

import contextlib
import inspect
import math
import shutil
import signal
import sys
import threading
import time
import types
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__
from .checks import size_text, step_count_problem
from .comfort import SeatComfort
from .dynamics.jit import compile_notice
from .equilibrium import static_equilibrium
from .errors import CranePinError, ResultsError, ScenarioError, SolverError
from .model import CraneModel, load_model
from .results import Results, ResultsWriter, check_output, deferred_signals
from .scenario import DEFAULT_COMFORT_POINT, DEFAULT_PAYLOAD_BODY, Scenario, load_scenario
from .stability import TipOver, TippingMonitor
from .system import System
from .validation import LIMIT_TOLERANCE, check_drive_limits, check_initial_limits, check_payload_mass

__all__ = [
    "simulate",
    "build_system",
    "initial_state",
    "tolerances",
    "SimulationInterrupted",
    "Terminated",
    "termination_as_interrupt",
    "sample_times",
    "output_dataset_attrs",
    "comfort_point",
    "payload_body",
    "DEFAULT_MEMORY_LIMIT",
]


class SimulationInterrupted(CranePinError):
    """A run stopped early (Ctrl-C, SIGTERM, SIGHUP or a solver failure); ``results`` holds what was computed.

    Attributes:
        results: The samples up to the stop (``attrs["complete"]`` is False).
        path: The file they were written to (``out.partial.h5``), or None for a run without ``output``.
        signum: The signal that stopped the run (``signal.SIGINT`` for Ctrl-C), or None for a solver failure.
    """

    def __init__(self, message: str, results: Results, path: Path | None = None, signum: int | None = None) -> None:
        super().__init__(message)
        self.results = results
        self.path = path
        self.signum = signum


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP, raised like Ctrl-C's KeyboardInterrupt so that a run saves what it computed.

    Attributes:
        signum: The signal number.
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@contextlib.contextmanager
def termination_as_interrupt() -> Iterator[None]:
    """While the block runs, SIGTERM (what batch schedulers send) and SIGHUP raise :class:`Terminated`.

    A run then stops the way Ctrl-C stops it: the samples so far are saved (``out.partial.h5``) and the command
    exits with 128 + the signal number (143, 129). Outside the main thread this does nothing.

    Yields:
        Nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def terminate(signum: int, frame: object) -> None:
        raise Terminated(signum)

    signums = [getattr(signal, name) for name in ("SIGTERM", "SIGHUP") if hasattr(signal, name)]
    previous = {signum: signal.signal(signum, terminate) for signum in signums}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def build_system(scenario: Scenario, crane: CraneModel | None = None) -> System:
    """Load the scenario's model (unless given), check the scenario against it, and build the system.

    The first build in a process after an install compiles the dynamics kernels and says so on stderr, with the
    time it took (crane_pin/dynamics/jit.py).

    Checks before the System is built (one-line errors naming the file, the key and the value): the ``[initial]``
    values within the joint limits, a payload or load a crane can lift, and the ``[outputs]`` point and body names.
    After it is built (the drives' start values are those of the assembled configuration): every drive reference
    within its joint's limits over the run.

    Raises:
        ScenarioError: A check fails.
        ModelError: The model cannot be loaded.
    """
    crane = crane if crane is not None else load_model(scenario.model)
    check_initial_limits(scenario, crane)
    check_payload_mass(scenario, crane)
    _check_output_names(scenario, crane)
    with compile_notice():  # the first run after an install compiles the kernels: say so, with the time
        system = System(crane, scenario)
        x0 = system.initial_state()  # the kernels of the outputs, the Jacobian and the events too
        system.sample(0.0, x0)
        system.jacobian(0.0, x0)
        if system.has_events:
            system.switching_functions(0.0, x0)
    starts = {
        name: float(system.q_ref[crane.joints[name].idx_q])
        for name, spec in scenario.drives.items()
        if spec.kind != "force" and name in crane.joints and crane.joints[name].nq == 1
    }
    check_drive_limits(scenario, crane, starts)
    return system


def comfort_point(scenario: Scenario, crane: CraneModel) -> str | None:
    """The <crane:point> evaluated after ISO 2631-1: ``[outputs] comfort_point``, else ``seat`` if the model has it."""
    if scenario.comfort_point is not None:
        return scenario.comfort_point
    points = {p.name for p in crane.tags.points}
    return DEFAULT_COMFORT_POINT if DEFAULT_COMFORT_POINT in points else None


def payload_body(scenario: Scenario, crane: CraneModel) -> str | None:
    """The link of the payload figure: ``[outputs] payload_body``, else ``trunk`` if the model has it."""
    if scenario.payload_body is not None:
        return scenario.payload_body
    return DEFAULT_PAYLOAD_BODY if DEFAULT_PAYLOAD_BODY in crane.description.links else None


def _check_output_names(scenario: Scenario, crane: CraneModel) -> None:
    """``[outputs] comfort_point`` names a written <crane:point>, ``payload_body`` a link (or a load body)."""
    source = scenario.source_of("outputs", "comfort_point")
    points = [p.name for p in crane.tags.points]
    name = scenario.comfort_point
    if name is not None:
        if name not in points:
            raise ScenarioError(
                f"{source}: [outputs] comfort_point={name!r}: no such <crane:point> in {crane.source} "
                f"(points: {', '.join(points) or 'none'})"
            )
        if scenario.outputs_points is not None and name not in scenario.outputs_points:
            raise ScenarioError(f"{source}: [outputs] comfort_point={name!r}: not in [outputs] points")
    body = scenario.payload_body
    bodies = [*crane.description.links, *(("load", "hook") if scenario.load is not None else ())]
    if body is not None and body not in bodies:
        raise ScenarioError(
            f"{scenario.source_of('outputs', 'payload_body')}: [outputs] payload_body={body!r}: no such link in "
            f"{crane.source} (links: {', '.join(bodies)})"
        )


def initial_state(system: System) -> tuple[np.ndarray, dict[str, Any]]:
    """The initial state of the scenario: a static equilibrium or the explicit start values.

    Returns:
        (x0, attributes describing how it was found, for the results file).
    """
    if system.scenario.initial.mode == "explicit":
        x0 = system.initial_state()
        _check_start_limits(system, x0)
        return x0, {"initial_mode": "explicit"}
    try:
        equilibrium = static_equilibrium(system)
    except SolverError as exc:  # a payload past the pose's tipping load says so (crane_pin/charts.py)
        from .charts import start_past_tipping

        raise (start_past_tipping(system) or exc) from None
    _check_start_limits(system, equilibrium.x)
    return equilibrium.x, {
        "initial_mode": "equilibrium",
        "equilibrium_residual": equilibrium.residual,
        "equilibrium_relative_residual": equilibrium.relative_residual,
        "equilibrium_iterations": equilibrium.iterations,
    }


def _check_start_limits(system: System, x0: np.ndarray) -> None:
    """The joints that move by themselves start within their limits (the limit events need a sign change).

    Raises:
        ScenarioError: Naming the joint, where the start state puts it, and its limits.
    """
    asm = system.assembly
    if not len(asm.limited_q):
        return
    q = system.configuration(0.0, x0)[asm.limited_q]
    outside = np.flatnonzero((q < asm.lower - LIMIT_TOLERANCE) | (q > asm.upper + LIMIT_TOLERANCE))
    if outside.size:
        j = int(outside[0])
        scenario, name = system.scenario, asm.limited_names[j]
        mode = scenario.initial.mode
        if mode == "equilibrium":
            how, fix = "the static equilibrium puts", ("nothing holds it inside: a joint without a drive settles where "
                                                       "gravity and the elements put it (give it a drive)")
        else:  # a joint left at its zero, or a dependent joint where the loops close
            how, fix = "the start state puts", "give it a start value within them (initial.q)"
        raise ScenarioError(
            f"{scenario.source_of('initial')}: [initial] mode = {mode!r}: {how} joint {name!r} at {float(q[j]):.6g}, "
            f"outside its limits [{asm.lower[j]:g}, {asm.upper[j]:g}] ({system.crane.source}); {fix}"
        )


def _check_step_limit(scenario: Scenario, method: str, t_start: float) -> None:
    """The method's step limit (rk4's dt, the adaptive methods' max_step) lets the run finish.

    Raises:
        ScenarioError: Naming the key, its value and the step count.
    """
    key, step = ("dt", scenario.solver.dt) if method == "rk4" else ("max_step", scenario.solver.max_step)
    problem = None if step is None else step_count_problem(scenario.duration - t_start, step)
    if problem is not None:
        raise ScenarioError(
            f"{scenario.source_of('solver', key)}: [solver] {key}={step!r} s with method={method!r}: {problem}"
        )


def tolerances(system: System, atol: float) -> np.ndarray:
    """Per-component absolute tolerances.

    Bristle states are tiny (the sliding steady state is g(v)/sigma0, 1e-8 m for the telescope): their tolerance
    is atol * 1e5 * mu_k / sigma0 [m], i.e. 1e-3 of the kinetic steady state at atol = 1e-8.
    Energies are large [J]: atol * 1e6. The lagged normal forces change only between steps.
    """
    layout = system.layout
    tol = np.full(layout.size, float(atol))
    if system.friction.n:
        tol[layout.z] = atol * 1e5 * system.friction.mu_k.clip(min=1e-3) / system.friction.sigma0
        tol[layout.normal] = 1e6
    tol[layout.dissipated] = atol * 1e6
    tol[layout.drive_work] = atol * 1e6
    return tol


def sample_times(duration: float, rate: float, start: float = 0.0) -> np.ndarray:
    """Output times start, start + 1/rate, ... up to duration (included when it falls on the grid) [s]."""
    n = int(math.floor((duration - start) * rate + 1e-9)) + 1
    first = round(start * rate)
    if abs(first - start * rate) < 1e-9:  # on the grid of a run from t = 0: the very same sample times
        return (first + np.arange(n)) / rate
    return start + np.arange(n) / rate


def _joint_columns(system: System) -> dict[str, tuple[list[str], list[str], list[str], list[str]]]:
    """Per pinocchio joint (the loads' included): labels and units of its q and of its v components."""
    model = system.model
    out: dict[str, tuple[list[str], list[str], list[str], list[str]]] = {}
    for index in range(1, model.njoints):
        joint, name = model.joints[index], str(model.names[index])
        kind = joint.shortname()
        if kind == "JointModelFreeFlyer":
            out[name] = (["x", "y", "z", "qx", "qy", "qz", "qw"], ["m"] * 3 + ["-"] * 4,
                         ["x", "y", "z", "rx", "ry", "rz"], ["m"] * 3 + ["rad"] * 3)
        elif kind == "JointModelTranslation":
            out[name] = (["x", "y", "z"], ["m"] * 3, ["x", "y", "z"], ["m"] * 3)
        elif "RUB" in kind:  # continuous: (cos, sin)
            out[name] = (["cos", "sin"], ["-", "-"], [""], ["rad"])
        elif joint.nq == 1 and ("Revolute" in kind or kind.startswith("JointModelR")):
            out[name] = ([""], ["rad"], [""], ["rad"])
        elif joint.nq == 1 and ("Prismatic" in kind or kind.startswith("JointModelP")):
            out[name] = ([""], ["m"], [""], ["m"])
        else:
            out[name] = ([str(i) for i in range(joint.nq)], [""] * joint.nq,
                         [str(i) for i in range(joint.nv)], [""] * joint.nv)
    return out


def _labels(joint: str, parts: list[str]) -> list[str]:
    return [joint if not part else f"{joint}/{part}" for part in parts]


def _rate(unit: str, power: int) -> str:
    """``m`` -> ``m/s`` (power 1) or ``m/s^2`` (power 2); dimensionless stays empty."""
    if not unit or unit == "-":
        return "" if not unit else f"1/s{'^2' if power == 2 else ''}"
    return f"{unit}/s" if power == 1 else f"{unit}/s^2"


_VECTOR = ["x", "y", "z"]
_WRENCH = ["fx", "fy", "fz", "mx", "my", "mz"]
_WRENCH_UNITS = ["N", "N", "N", "N m", "N m", "N m"]
_LEAF_UNITS: dict[tuple[str, str], tuple[str | list[str], list[str] | None]] = {  # (group, leaf) -> units, labels
    ("points", "position"): ("m", _VECTOR), ("points", "velocity"): ("m/s", _VECTOR),
    ("points", "acceleration"): ("m/s^2", _VECTOR), ("points", "acceleration_local"): ("m/s^2", _VECTOR),
    ("bodies", "com_position"): ("m", _VECTOR), ("bodies", "com_velocity"): ("m/s", _VECTOR),
    ("bodies", "com_acceleration"): ("m/s^2", _VECTOR),
    ("supports", "force"): ("N", _VECTOR), ("supports", "contact"): ("-", None),  # contact: 1 carries load, 0 lifted
    ("springs", "tension"): ("N", None), ("springs", "length"): ("m", None),
    ("ropes", "tension"): ("N", None), ("ropes", "length"): ("m", None), ("ropes", "sway"): ("rad", ["x", "y"]),
    ("loops", "force"): (_WRENCH_UNITS, _WRENCH), ("loops", "residual"): ("m", None),
    ("joints", "reaction"): (_WRENCH_UNITS, _WRENCH), ("joints", "normal_force"): ("N", None),
}


_FLAT_UNITS = {  # datasets outside the per-element groups
    "stability/margin": "-",  # restoring over overturning moment about the critical tipping line
    "stability/tipping_line": "-",  # an index into the attribute tipping_lines
    "stability/min_support_force": "N",
}


def output_dataset_attrs(system: System, names: Sequence[str]) -> dict[str, dict[str, Any]]:
    """Per-dataset attributes of a run's results: the System's (joint names) plus ``units`` and ``columns``.

    ``units`` is one unit string for the dataset, or one per component (q of a free body: m and -, a wrench: N and
    N m); ``columns`` labels the components (``q``: ``j2``, ``root_joint/qw``; vectors: ``x, y, z``). The CSV export
    names its columns from them (``q/j2 [rad]``). Documented in docs/results.md.

    Args:
        system: The system that produced the samples.
        names: The dataset paths of the run.

    Returns:
        Attributes by dataset path.
    """
    attrs: dict[str, dict[str, Any]] = {name: dict(value) for name, value in system.dataset_attrs().items()}
    joints = _joint_columns(system)
    crane_joints = system.crane.joints

    def set_(name: str, units: str | list[str], columns: list[str] | None = None) -> None:
        entry = attrs.setdefault(name, {})
        if isinstance(units, list) and len(set(units)) == 1:
            units = units[0]
        entry["units"] = units
        if columns is not None:
            entry["columns"] = columns

    for name in names:
        parts = name.split("/")
        if name == "time":
            set_(name, "s")
        elif name in ("q", "v", "a"):
            labels: list[str] = []
            units: list[str] = []
            for joint, (q_parts, q_units, v_parts, v_units) in joints.items():
                if name == "q":
                    labels += _labels(joint, q_parts)
                    units += q_units
                else:
                    labels += _labels(joint, v_parts)
                    units += [_rate(u, 1 if name == "v" else 2) for u in v_units]
            set_(name, units, labels)
        elif name in _FLAT_UNITS:
            set_(name, _FLAT_UNITS[name])
        elif name == "lugre/z":
            set_(name, "m", [str(j) for j in attrs.get(name, {}).get("joint_names", [])] or None)
        elif parts[0] == "energy":
            set_(name, "J")
        elif len(parts) == 3 and parts[0] in ("joints", "drives"):
            joint, leaf = parts[1], parts[2]
            base = "m" if joint in crane_joints and crane_joints[joint].kind == "prismatic" else "rad"
            effort = "N" if base == "m" else "N m"
            by_leaf = {"position": base, "velocity": _rate(base, 1), "acceleration": _rate(base, 2),
                       "friction": effort, "load": effort}
            if leaf in by_leaf:
                set_(name, by_leaf[leaf])
            elif (parts[0], leaf) in _LEAF_UNITS:
                set_(name, *_LEAF_UNITS[(parts[0], leaf)])
        elif len(parts) == 3 and (parts[0], parts[2]) in _LEAF_UNITS:
            set_(name, *_LEAF_UNITS[(parts[0], parts[2])])
    return attrs


class _Recorder:
    """The states at the output times, turned into output datasets in batches (System.sample_batch).

    Each batch is passed on at once: to the results file (a :class:`ResultsWriter`), to arrays in memory (when they
    fit in the memory limit), and to the ISO 2631-1 evaluation of the comfort point. Only one batch of states is
    held, so memory does not grow with the run's length unless the arrays are kept.
    """

    BATCH = 256  # samples per batch: large enough to amortize numpy's per-call cost, small for memory

    def __init__(
        self, system: System, times: np.ndarray, writer: ResultsWriter | None, comfort: str | None, rate: float
    ) -> None:
        self.system = system
        self.times = times
        self.writer = writer
        self.pending: list[np.ndarray] = []  # states recorded, not yet turned into outputs
        self.count = 0  # states recorded
        self.done = 0  # samples turned into outputs
        self.arrays: dict[str, np.ndarray] | None = None  # the whole run in memory, if kept
        self.shapes: dict[str, tuple[int, ...]] = {}
        self.first: dict[str, np.ndarray] = {}
        self.comfort_name = f"points/{comfort}/acceleration_local" if comfort is not None else None
        self.comfort = SeatComfort(rate) if comfort is not None and rate > 0 else None

    def row_bytes(self) -> int:
        """Bytes of one sample over all datasets (known after the first batch)."""
        return 8 * sum(int(np.prod(shape, dtype=np.int64)) for shape in self.shapes.values())

    def keep_in_memory(self) -> None:
        """Keep every sample in arrays (allocated for the whole run)."""
        self.arrays = {name: np.zeros((len(self.times), *shape)) for name, shape in self.shapes.items()}
        for name, value in self.first.items():
            self.arrays[name][: len(value)] = value

    def add(self, states: np.ndarray) -> None:
        """Record the states of the next len(states) output times; every whole batch of them is passed on.

        The rest (fewer than BATCH states) waits for the next call or :meth:`flush`: the batches of a run keep one
        size (the evaluation's arrays are allocated once per batch size).
        """
        self.pending.append(np.array(states, dtype=float, copy=True))
        self.count += len(states)
        if self.count - self.done >= self.BATCH:
            self.flush(whole=True)

    def flush(self, batch: int | None = None, *, whole: bool = False) -> None:
        """Compute the outputs of all recorded states (whole: of the whole batches only) and pass them on."""
        size = batch or self.BATCH
        while self.count - self.done >= (size if whole else 1):
            states = np.concatenate(self.pending) if len(self.pending) > 1 else self.pending[0]
            take = min(len(states), size)
            stop = self.done + take
            times = self.times[self.done : stop]
            sample = dict(self.system.sample_batch(times, states[:take]))
            sample = {"time": times, **{name: np.asarray(value, dtype=float) for name, value in sample.items()}}
            if not self.shapes:
                self.shapes = {name: tuple(np.shape(value)[1:]) for name, value in sample.items()}
                self.first = sample  # the first batch: copied into the arrays if they are kept after all
            with deferred_signals():  # a batch reaches the file, the arrays and the ISO sums together, or not at all
                if self.writer is not None:
                    self.writer.append(sample)
                if self.arrays is not None:
                    rows, arrays = slice(self.done, stop), self.arrays
                    for name, value in sample.items():
                        arrays[name][rows] = value
                if self.comfort is not None and self.comfort_name in sample:
                    try:
                        self.comfort.add(sample[self.comfort_name])
                    except ValueError:  # a non-finite acceleration: no ISO values for this run
                        self.comfort = None
                self.pending = [states[take:]] if take < len(states) else []
                self.done = stop

    def finish(self) -> None:
        """Process every recorded state; a state whose outputs fail (a diverged state) ends the series."""
        try:
            self.flush()
        except (CranePinError, ArithmeticError, ValueError, RuntimeError, np.linalg.LinAlgError):
            try:
                self.flush(batch=1)
            except (CranePinError, ArithmeticError, ValueError, RuntimeError, np.linalg.LinAlgError):
                self.pending, self.count = [], self.done

    def in_memory(self) -> dict[str, np.ndarray]:
        """The kept arrays up to the last processed sample."""
        assert self.arrays is not None
        return {name: array[: self.done] for name, array in self.arrays.items()}


DEFAULT_MEMORY_LIMIT = 256 * 2**20
"""Samples a run keeps in memory for the returned Results [bytes]; beyond it they are only in the output file."""

DISK_MARGIN = 1.05
"""A streamed run needs its estimated size times this much free disk space (HDF5 metadata, chunk padding)."""


def _check_room(
    writer: ResultsWriter | None, rows: int, row_bytes: int, memory_limit: float, label: str
) -> bool:
    """Whether the samples fit in memory; raises if they fit neither there (without a file) nor on the disk."""
    size = float(rows) * row_bytes
    estimate = f"{rows} samples x {row_bytes} B = {size_text(size)}"
    if writer is not None:
        free = shutil.disk_usage(writer.target.parent).free
        if size * DISK_MARGIN > free:
            raise ResultsError(
                f"{writer.given}: the run does not fit on the disk: {estimate}, {size_text(free)} free in "
                f"{writer.target.parent} (lower output_rate or duration, or write elsewhere)"
            )
        return size <= memory_limit
    if size > memory_limit:
        raise ResultsError(
            f"{label}: the samples do not fit in memory: {estimate} > memory_limit={size_text(memory_limit)}; "
            "give output= to stream them to a file (crane-pin simulate does), or lower output_rate"
        )
    return True


def simulate(
    scenario: Scenario | str | Path = "forest-crane",
    *,
    overrides: Sequence[str] = (),
    method: str | None = None,
    crane: CraneModel | None = None,
    progress: bool | Callable[[float, int], None] = False,
    x0: np.ndarray | None = None,
    t_start: float = 0.0,
    output: str | Path | None = None,
    memory_limit: float = DEFAULT_MEMORY_LIMIT,
    controller: Any = None,
) -> Results:
    """Run a scenario and return its time series.

    With ``output``, the samples are streamed into that HDF5 file while the run goes (:class:`ResultsWriter`):
    the path is checked before anything is computed, the run's size is compared with the free disk space before
    the first step, and the file replaces an existing one only when the run is complete. A run that stops early
    writes ``<output stem>.partial.h5`` instead (attribute ``complete = False``) and leaves the old file alone.

    The returned Results holds its arrays in memory when they fit in ``memory_limit`` bytes; a longer run with
    ``output`` returns the file-backed :meth:`Results.open` of the output (arrays read on access), and one without
    ``output`` is refused before it starts. Memory thus stays flat in the run's length whenever ``output`` is given.

    With a controller (the argument, or the scenario's ``[control] controller``), the drives take its commands at
    its rate, held between the instants (docs/control.md, :mod:`crane_pin.control`).

    Args:
        scenario: A Scenario, a scenario file, or the name of a shipped scenario.
        overrides: ``key=value`` overrides (only when the scenario is given by name or path).
        method: Integrator, overriding the scenario's [solver] method.
        crane: An already loaded model (else the scenario's URDF is loaded).
        progress: True for a progress bar on stderr (a bar on a terminal; elsewhere a plain line every 10 s of
            wall time), or a callback (t, steps) called after each step.
        x0: Initial state (else from the scenario: equilibrium or explicit).
        t_start: Start time [s] of x0 (a window of a cycle, started from a state of another run); the drive
            profiles are functions of absolute time.
        output: HDF5 file to stream the samples into, or None.
        memory_limit: Largest size of the samples kept in memory [bytes] (0: none, with ``output``).
        controller: An object with ``rate`` [Hz] and ``__call__(t, sensors) -> commands`` (optionally
            ``reset()``), or ``"FILE.py:NAME"``; None: the scenario's ``[control] controller``, if any.

    Returns:
        The results (time series by dataset name, see docs/results.md).

    Raises:
        SimulationInterrupted: On Ctrl-C, SIGTERM/SIGHUP (see :func:`termination_as_interrupt`), a solver failure
            mid-run or a controller's bad command; its ``results`` holds the samples so far, its ``path`` the
            partial file.
        CranePinError: On bad input before the run starts (the output path, the disk space included).
    """
    from .control.loop import resolve_controller, run_controller  # here: crane_pin.control builds on this module
    from .control.session import Session

    if output is not None:
        check_output(output)  # before the scenario's work: a bad path fails at once
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario, overrides)
    loop = resolve_controller(controller, scenario)
    session = Session(scenario, method=method, output=output, crane=crane, progress=progress, x0=x0,
                      t_start=t_start, memory_limit=memory_limit, commands=loop is not None)
    if loop is not None:
        return run_controller(session, loop)
    session.advance(session.duration)
    return session.finish()


def _write_results(
    system: System,
    scenario: Scenario,
    method: str,
    recorder: _Recorder,
    writer: ResultsWriter | None,
    *,
    attrs: Mapping[str, Any],
    stats: Mapping[str, Any],
    failure: str | None,
    events: Sequence[tuple[float, int, int]],
    point: str | None,
    extra: Mapping[str, np.ndarray],
    extra_attrs: Mapping[str, Mapping[str, Any]],
    tipped: TipOver | None = None,
) -> tuple[Results, Path | None]:
    """Write a run that ended: its attributes, the datasets' attributes, and ``extra`` datasets (a controller's).

    A run that tipped over (``tipped``) is written to the output itself, marked: ``ended = "tipped"``, the event's
    attributes, ``complete`` false (docs/results.md, "Tip-over").

    The recorder is finished (every sample processed). With a writer the file is finished (complete) or abandoned
    (partial, with ``stopped``: the failure); signals are held until it is in place.

    Returns:
        The results (in memory when the recorder kept them, else read from the file) and the file written.
    """
    with deferred_signals():  # a finished run is written, whatever signal comes now (it is delivered afterwards)
        attrs = dict(attrs)
        attrs.update(
            {
                "crane_pin_version": __version__,
                "model": system.crane.urdf_text,
                "model_source": system.crane.source,
                "scenario": scenario.text,
                "scenario_name": scenario.name,
                "method": method,
                "solver_stats": dict(stats),
                "complete": failure is None,
            }
        )
        if failure is not None:
            attrs["stopped"] = failure
        elif tipped is not None:
            attrs.update(tipped.attrs(scenario.on_tipping), complete=False)
        if system.pad_names:
            attrs["support_events"] = system.describe_events(list(events))
        body = payload_body(scenario, system.crane)
        if body is not None:
            attrs["payload_body"] = body
        comfort = recorder.comfort
        if point is not None and comfort is not None and comfort.count > 1:
            # ISO 2631-1 weighted accelerations in the comfort point's own axes (x fore-aft, y lateral, z vertical)
            attrs["comfort_point"] = point
            attrs["seat_comfort"] = comfort.values()
        dataset_attrs = output_dataset_attrs(system, list(recorder.shapes))
        dataset_attrs.update({name: dict(value) for name, value in extra_attrs.items()})
        path: Path | None = None
        if writer is not None:
            if extra:
                writer.add_whole(extra)
            path = writer.finish(attrs, dataset_attrs) if failure is None else writer.abandon(attrs, dataset_attrs)
        if recorder.arrays is not None:
            results = Results({**recorder.in_memory(), **extra}, attrs, dataset_attrs, source=path)
        else:
            assert path is not None
            results = Results.open(path)
    return results, path


def _run(
    system: System,
    stepper: Any,
    t_end: float,
    times: np.ndarray,
    next_sample: int,
    recorder: _Recorder,
    bar: _Progress | None,
    callback: Callable[[float, int], None] | None,
    steps_before: int = 0,
    monitor: TippingMonitor | None = None,
    stop_on_tipping: bool = True,
) -> tuple[str | None, int | None, int]:
    """The step loop to t_end: steps, samples, progress.

    With a ``monitor`` (:class:`~crane_pin.stability.TippingMonitor`), each accepted step is checked for a tip-over;
    with ``stop_on_tipping`` the loop ends at its time, the samples recorded up to it (the monitor's ``event``).

    Returns:
        (failure message or None, stopping signal, the index of the next sample time not yet recorded).
    """
    failure: str | None = None
    signum: int | None = None
    lagged = system.layout.lagged
    try:
        while stepper.t < t_end and next_sample < len(times):
            stepper.step()
            if lagged:
                x = stepper.x.copy()
                x[system.layout.normal] = system.lagged_normal_forces(stepper.t, x)
                stepper.reset(x)
            tipped = monitor.check(stepper) if monitor is not None else None
            stop = tipped is not None and stop_on_tipping
            end = tipped if tipped is not None and stop else stepper.t
            due = int(np.searchsorted(times, end + 1e-12, side="right"))
            if due > next_sample:
                recorder.add(stepper.interpolate(times[next_sample:due]))
                next_sample = due
            if stop:
                break
            if bar is not None:
                bar.update(stepper.t, steps_before + stepper.steps)
            if callback is not None:
                callback(stepper.t, steps_before + stepper.steps)
    except KeyboardInterrupt as exc:
        signum = int(getattr(exc, "signum", signal.SIGINT))
        by = "" if signum == signal.SIGINT else f" by {signal.Signals(signum).name}"
        failure = f"interrupted{by} at t={stepper.t:.6g} s"
    except SolverError as exc:
        failure = str(exc)
    except (ArithmeticError, ValueError, RuntimeError, np.linalg.LinAlgError) as exc:  # a diverged or singular state
        failure = f"t={stepper.t:.6g} s: the solver failed: {type(exc).__name__}: {' '.join(str(exc).split())}"
    return failure, signum, next_sample


class _Progress:
    """Progress on stderr: a tqdm bar on a terminal; in a log (stderr not a TTY) a plain line every ``EVERY`` s."""

    EVERY = 10.0  # [s] wall time between the lines of a log

    def __init__(self, scenario: Scenario, method: str) -> None:
        self.duration = float(scenario.duration)
        self.label = f"{scenario.name} [{method}]"
        self.bar: Any = None
        self.last = time.perf_counter()
        if sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(
                total=self.duration, unit="s", desc=self.label, mininterval=0.5,
                bar_format="{desc}: {n:.3f}/{total:.3f} s simulated |{bar}| {elapsed} wall{postfix}",
            )

    def update(self, t: float, steps: int) -> None:
        """After a step at time t [s]."""
        t = min(t, self.duration)
        if self.bar is not None:
            self.bar.set_postfix_str(f"{steps} steps", refresh=False)
            self.bar.update(t - self.bar.n)
            return
        now = time.perf_counter()
        if now - self.last >= self.EVERY:
            self.last = now
            print(f"{self.label}: {t:.3f}/{self.duration:.3f} s simulated, {steps} steps", file=sys.stderr, flush=True)

    def close(self) -> None:
        """End the bar (a log gets no closing line)."""
        if self.bar is not None:
            self.bar.close()


class _CallableModule(types.ModuleType):
    """This module, callable as its function :func:`simulate`.

    The package exports the function ``crane_pin.simulate``, and this module has the same name. The first import of
    the module binds the package attribute to the module (Python's import system does that for every submodule),
    so ``crane_pin.simulate(...)`` would stop working after the first run. Calling the module runs the function, so
    both meanings of the name do the same thing.
    """

    def __call__(self, *args: Any, **kwargs: Any) -> Results:
        return simulate(*args, **kwargs)


__signature__ = inspect.signature(simulate)  # what inspect and help() show for crane_pin.simulate
sys.modules[__name__].__class__ = _CallableModule
