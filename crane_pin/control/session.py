"""Session: a run advanced piece by piece, with drive commands held between the pieces (zero-order hold).

``crane_pin.simulate`` is one Session advanced to the end; a controller in the loop (:mod:`crane_pin.control.loop`)
and an FMU's doStep advance it from one control instant to the next. Between two instants the commands are held;
at each instant the integration restarts from the state there, because a new command is a discontinuity of the
equations of motion (the prescribed motion's acceleration, a flexible drive's reference, a force). A restart keeps
what stays valid across it: the step size the method proposed, and the Jacobian df/dx (it only steers Newton's
iterations of the implicit methods, never the solution they converge to).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from ..checks import output_grid_problem
from ..divergence import rk4_diagnosis
from ..errors import ControlError, ScenarioError, SolverError
from ..integrators import Stepper, make_stepper
from ..model import CraneModel, load_model
from ..profiles import Profile
from ..results import Results, ResultsWriter, check_output, deferred_signals
from ..scenario import DriveSpec, Scenario, load_scenario
from ..simulate import (
    DEFAULT_MEMORY_LIMIT,
    SimulationInterrupted,
    _check_room,
    _check_step_limit,
    _Progress,
    _Recorder,
    _run,
    _write_results,
    build_system,
    comfort_point,
    initial_state,
    output_dataset_attrs,
    sample_times,
    tolerances,
)
from ..stability import TipOver, TippedOver, tipping_monitor
from ..validation import LIMIT_TOLERANCE, joint_limits
from .commanded import COMMAND_KINDS, CommandedProfile, Hold
from .log import COMMANDS, SENSORS, ControlLog
from .sensors import Sensors

__all__ = ["Session", "Command", "MULTISTEP"]

Command = float | tuple[float, float]
"""A drive command: a rate or a force (float), or a servo drive's (position, rate)."""

MULTISTEP = ("bdf", "lsoda")
"""Methods that step from their history, which a restart at each control instant throws away (order 1 again):
a commanded session runs the scenario's bdf or lsoda as radau, a one-step method that restarts at no cost (an
explicit ``method`` is kept). bench/control.py, the forest cycle at 100 Hz: bdf restarted takes 3.7x its open-loop
wall time, radau 1.2-1.7x its own and 1.75x bdf's."""

_RESTART_TOLERANCE = 1e-12  # [s] relative: an advance this close to the current time is no advance


@dataclass(frozen=True)
class _CommandableDrive(DriveSpec):
    """A scenario drive whose profile a controller can extend (:class:`CommandedProfile`), with its limits."""

    max_rate: float | None = None
    max_acceleration: float | None = None

    def profile(self, start: float = 0.0) -> Profile:
        """The scenario's profile, wrapped so that commands take over from their first instant."""
        return CommandedProfile(super().profile(start), self.kind, self.max_rate, self.max_acceleration)


def _commandable(scenario: Scenario, crane: CraneModel) -> Scenario:
    """The scenario with every drive commandable, the limits of its ``<crane:drive>`` attached."""
    limits = {spec.joint: spec for spec in crane.tags.drives}
    drives = {}
    for name, spec in scenario.drives.items():
        limit = limits.get(spec.joint)
        drives[name] = _CommandableDrive(
            spec.joint, spec.kind, spec.segments, spec.stiffness, spec.damping,
            None if limit is None else limit.max_rate, None if limit is None else limit.max_acceleration,
        )
    return scenario.replace(drives=MappingProxyType(drives))


class _ReusedJacobian:
    """df/dx, whose first call after a restart returns the last one computed (it steers Newton only)."""

    def __init__(self, jacobian: Callable[[float, np.ndarray], np.ndarray]) -> None:
        self.jacobian = jacobian
        self.last: np.ndarray | None = None
        self.reuse = False
        self.reused = 0

    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        if self.reuse and self.last is not None:
            self.reuse = False
            self.reused += 1
            return self.last
        self.reuse = False
        self.last = self.jacobian(t, x)
        return self.last


class Session:
    """A run of a scenario, advanced in pieces with drive commands held over each piece.

    Args:
        scenario: A Scenario, a scenario file, or the name of a shipped scenario.
        overrides: ``key=value`` overrides (only when the scenario is given by name or path).
        method: Integrator, overriding the scenario's [solver] method (with commands, a scenario's bdf or lsoda
            runs as radau: :data:`MULTISTEP`).
        output: HDF5 file the samples stream into (written atomically by :meth:`finish`; a run stopped early
            writes ``<stem>.partial.h5``), or None.
        crane: An already loaded model (else the scenario's URDF is loaded).
        progress: True for a progress bar on stderr, or a callback (t, steps) called after each step.
        x0: Initial state (else from the scenario: equilibrium or explicit).
        t_start: Start time [s] of x0.
        memory_limit: Largest size of the samples kept in memory [bytes] (see :func:`crane_pin.simulate`).
        commands: Whether drives can be commanded (False: the drives follow their profiles exactly as the
            scenario gives them, the plain run of :func:`crane_pin.simulate`).

    Raises:
        CranePinError: Bad input (scenario, model, output path), before anything is integrated.
    """

    def __init__(
        self,
        scenario: Scenario | str | Path,
        overrides: Sequence[str] = (),
        method: str | None = None,
        output: str | Path | None = None,
        *,
        crane: CraneModel | None = None,
        progress: bool | Callable[[float, int], None] = False,
        x0: np.ndarray | None = None,
        t_start: float = 0.0,
        memory_limit: float = DEFAULT_MEMORY_LIMIT,
        commands: bool = True,
    ) -> None:
        if output is not None:
            check_output(output)  # before the scenario's work: a bad path fails at once
        if not isinstance(scenario, Scenario):
            scenario = load_scenario(scenario, overrides)
        self.scenario = scenario
        self._commands = commands
        crane = crane if crane is not None else load_model(scenario.model)
        self.system = system = build_system(_commandable(scenario, crane) if commands else scenario, crane)
        solver = scenario.solver
        chosen = method or solver.method
        self._attrs: dict[str, Any] = {}
        if commands and method is None and chosen in MULTISTEP:
            self._attrs["method_scenario"] = chosen  # the results say which method the scenario asked for
            chosen = "radau"
        self.method = chosen
        _check_step_limit(scenario, chosen, float(t_start))
        if system.layout.lagged and chosen in ("bdf", "lsoda"):
            raise ScenarioError(
                f"{scenario.source_of('solver', 'friction_loop')}: [solver] friction_loop='lagged' with "
                f"method={chosen!r}: these methods predict from their history and would ignore the once-per-step "
                "updates (use rk4, dopri, dop853 or radau)"
            )
        if x0 is None:
            x0, start = initial_state(system)
            self._attrs.update(start)
        if system.layout.lagged:  # the lagged normal forces of the start state
            x0 = x0.copy()
            x0[system.layout.normal] = system.lagged_normal_forces(float(t_start), x0)
        if not 0.0 <= t_start < scenario.duration:
            raise SolverError(f"t_start={t_start!r}: must be in [0, duration={scenario.duration:g}) s")
        window = output_grid_problem(scenario.duration - t_start, scenario.output_rate)
        if window is not None:  # (a run from t = 0 was checked with the scenario)
            raise SolverError(f"t_start={t_start!r}: the window to duration={scenario.duration:g} s: {window}")
        self._t_start, self._x0 = float(t_start), np.array(x0, dtype=float)
        self._t, self._x = self._t_start, self._x0.copy()
        self._monitor = tipping_monitor(system, self._t_start, self._x0)  # the margin's crossing of 1, a tip-over
        self.times = sample_times(scenario.duration, scenario.output_rate, t_start)
        self._jacobian = _ReusedJacobian(system.jacobian) if chosen in ("radau", "bdf", "lsoda") else None
        self._tolerances = tolerances(system, solver.atol)
        self._stepper: Stepper | None = None
        self._proposed = math.nan  # the step size the last stepper proposed [s]
        self._done: list[dict[str, Any]] = []  # statistics of the finished steppers
        self._steps_done = 0  # their steps
        self._restarts = 0  # at control instants
        self._events: list[tuple[float, int, int]] = []
        self._wall = 0.0
        self._wall_start: float | None = None  # the first advance: the wall time includes what runs between pieces
        self._next_sample = 1
        self._point = comfort_point(scenario, system.crane)
        self._bar = _Progress(scenario, chosen) if progress is True else None
        self._callback = progress if callable(progress) else None
        self._profiles: dict[str, CommandedProfile] = {
            drive.joint: drive.profile for drive in system.drives.all if isinstance(drive.profile, CommandedProfile)
        }
        self.drives: Mapping[str, str] = MappingProxyType(
            {name: COMMAND_KINDS[spec.kind] for name, spec in scenario.drives.items()} if commands else {}
        )
        self.log = ControlLog()
        self._held: dict[str, Command] = {}
        self._sensors: Sensors | None = None
        self._results: Results | None = None
        self._path: Path | None = None  # the file written by finish() or stop()
        self.writer = ResultsWriter(output, len(self.times)) if output is not None else None
        try:
            self.recorder = _Recorder(system, self.times, self.writer, self._point, float(scenario.output_rate))
            self.recorder.add(self._x0[None, :])
            try:
                self.recorder.flush()
            except (ArithmeticError, ValueError, RuntimeError, np.linalg.LinAlgError) as exc:
                message = " ".join(str(exc).split())
                raise SolverError(
                    f"t={t_start:.6g} s: the outputs of the initial state cannot be computed: {type(exc).__name__}: "
                    f"{message}"
                ) from None
            keep = _check_room(self.writer, len(self.times), self.recorder.row_bytes(), memory_limit,
                               str(scenario.path or scenario.name))
            if keep:
                self.recorder.keep_in_memory()
        except BaseException:
            self._discard()
            raise
        names = tuple(name for name in self.recorder.shapes if name != "time")
        self.sensor_units: Mapping[str, str | list[str]] = MappingProxyType(
            {name: attrs.get("units", "") for name, attrs in output_dataset_attrs(system, names).items()
             if name in names}
        )
        self._sensor_names = names

    # ------------------------------------------------------------------------------------------------ state
    @property
    def t(self) -> float:
        """The current time [s]."""
        return self._t

    @property
    def duration(self) -> float:
        """The scenario's duration [s]."""
        return float(self.scenario.duration)

    @property
    def x(self) -> np.ndarray:
        """The current state (a copy), shape (layout.size,)."""
        return self._x.copy()

    @property
    def sensors(self) -> Sensors:
        """Every output of the sample at :attr:`t`, read-only, by results dataset name (units: sensor_units)."""
        if self._sensors is None or self._sensors.t != self._t:
            t, x = self._t, self._x.copy()
            self._sensors = Sensors(t, self._sensor_names, lambda: self.system.sample(t, x))
        return self._sensors

    @property
    def held(self) -> Mapping[str, Command]:
        """The commands in force, by drive (drives never commanded follow their profiles and are absent)."""
        return MappingProxyType(dict(self._held))

    @property
    def steps(self) -> int:
        """Steps taken so far."""
        return self._steps_done + (self._stepper.steps if self._stepper else 0)

    # ------------------------------------------------------------------------------------------------ commands
    def _checked(self, name: str, command: Any) -> Command:
        """The command as the drive's kind takes it, or a one-line ControlError."""
        kind = self.drives.get(name)
        if kind is None:
            raise ControlError(
                f"t={self._t:.6g} s: command {name!r}={command!r}: no such drive (drives: "
                f"{', '.join(f'{n} ({k})' for n, k in self.drives.items()) or 'none'})"
            )
        if kind == "servo":
            pair = _pair(command)
            if pair is None:
                raise ControlError(f"t={self._t:.6g} s: command {name!r}={command!r}: a servo drive takes a "
                                   "(position, rate) pair of finite numbers")
            return pair
        number = _number(command)
        if number is None:
            unit = "rate [m/s or rad/s]" if kind == "rate" else "force [N or N m]"
            raise ControlError(f"t={self._t:.6g} s: command {name!r}={command!r}: a {kind} drive takes a {unit}, "
                               "one finite number")
        return number

    def _apply(self, commands: Mapping[str, Any], until: float) -> bool:
        """Check every command, then hold them from :attr:`t` on (all or none); whether a drive function changed."""
        if not isinstance(commands, Mapping):
            raise ControlError(f"t={self._t:.6g} s: commands={commands!r}: must be a mapping drive -> command")
        checked = {str(name): self._checked(str(name), value) for name, value in commands.items()}
        holds = {name: self._profiles[name].hold(self._t, command, until) for name, command in checked.items()}
        for name, hold in holds.items():
            if isinstance(hold, Hold):
                self._check_stroke(name, checked[name], hold, until)
        changed = False
        for name, command in checked.items():
            profile = self._profiles[name]
            if not profile.continues(holds[name]):  # (the same function: no new hold, no discontinuity)
                profile.append(holds[name])
                changed = True
            self._held[name] = command
            self.log.add(f"{COMMANDS}{name}", self._t, command)
        if changed:
            self.system.profiles_changed()
        return changed

    def _check_stroke(self, name: str, command: Command, hold: Hold, until: float) -> None:
        """A rate command keeps its prescribed joint within the joint's limits over the hold.

        A drive cannot pass its end stop, and a prescribed motion cannot model the impact on it.

        Raises:
            ControlError: Naming the drive, the command, where and when the joint would leave its limits.
        """
        limits = joint_limits(self.system.crane, name)
        if limits is None:
            return
        low, high = limits
        smallest, largest = hold.extremes(until)
        if smallest < low - LIMIT_TOLERANCE or largest > high + LIMIT_TOLERANCE:
            reached = smallest if smallest < low - LIMIT_TOLERANCE else largest
            raise ControlError(
                f"t={self._t:.6g} s: command {name!r}={command!r}: drives joint {name!r} to {reached:.6g} by "
                f"t={until:.6g} s, outside its limits [{low:g}, {high:g}] ({self.system.crane.source})"
            )

    # ------------------------------------------------------------------------------------------------ running
    def advance(self, t_end: float, commands: Mapping[str, Any] | None = None) -> None:
        """Integrate from :attr:`t` to t_end with the commands held; drives not commanded keep what they had.

        Args:
            t_end: The end of the piece [s], in (t, duration].
            commands: Drive -> command: a rate [m/s or rad/s] (prescribed drives), a (position, rate) pair
                [m or rad, m/s or rad/s] (servo: flexible drives), a force [N or N m] (force drives).

        Raises:
            ControlError: A command names no drive, has the wrong kind, or is not finite (nothing is integrated).
            SolverError: t_end is not after t or beyond the duration.
            SimulationInterrupted: The integration failed or was interrupted: the run is over, its results
                (``results``, ``path``: the partial file) are those of :meth:`finish`.
        """
        self._check_open()
        t_end = float(t_end)
        scale = max(1.0, abs(self.duration))
        if not (t_end > self._t + _RESTART_TOLERANCE * scale and t_end <= self.duration + _RESTART_TOLERANCE * scale):
            raise SolverError(f"advance(t_end={t_end!r}): must be in (t={self._t:.9g}, duration={self.duration:g}] s")
        t_end = min(t_end, self.duration)
        changed = self._apply(commands, t_end) if commands is not None else False
        self._log_reads()
        if changed or self._stepper is None or self.method not in MULTISTEP:
            self._restart(t_end)
        else:  # unchanged equations of motion: a multistep method keeps its history (a one-step method restarts:
            self._stepper.extend(t_end)  # that costs it one evaluation, and it then steps further, bench/control.py)
        assert self._stepper is not None
        if self._wall_start is None:
            self._wall_start = time.perf_counter()
        failure, signum, self._next_sample = _run(
            self.system, self._stepper, t_end, self.times, self._next_sample, self.recorder, self._bar,
            self._callback, self.steps - self._stepper.steps, self._monitor, self.scenario.on_tipping == "stop",
        )
        self._wall = time.perf_counter() - self._wall_start
        self._t, self._x = (self._stepper.t, np.array(self._stepper.x)) if failure is None else (self._t, self._x)
        tipped = self.tipped
        if failure is None and tipped is not None and self.scenario.on_tipping == "stop":
            self._t = tipped.time  # the run ends at the event: its results are written, and it says so
            self._x = np.array(self._stepper.interpolate(np.array([tipped.time]))[0])
            self._tip_over()
        if failure is None:
            self._t = t_end  # the stepper lands on t_bound
            return
        if signum is None and self.method == "rk4":
            diagnosis = rk4_diagnosis(self.system, self._t_start, self._x0, self.scenario.solver.dt)
            failure = failure if diagnosis is None else f"{diagnosis} ({failure})"
        self.stop(failure, signum)

    @property
    def tipped(self) -> TipOver | None:
        """The tip-over of this run, once it happened (docs/contact.md, "Tip-over"), else None."""
        return self._monitor.event if self._monitor is not None else None

    def _tip_over(self) -> None:
        """Write the results of a run that tipped over (to the event, or to the end with on_tipping = "continue").

        Raises:
            TippedOver: Always; ``results`` holds the samples written to the output itself, marked.
        """
        tipped = self.tipped
        assert tipped is not None
        results = self._close(None)
        raise TippedOver(str(results.attrs["stopped"]), results, self._path, tipped)

    def _log_reads(self) -> None:
        """Record the sensors read at :attr:`t` (before the state moves on, or the run is written)."""
        if self._sensors is not None and self._sensors.read:
            for name, value in self._sensors.read.items():
                self.log.add(f"{SENSORS}{name}", self._sensors.t, value)
        self._sensors = None

    def _restart(self, t_end: float) -> None:
        """Restart the integration at (t, x) for the piece to t_end.

        In place where the method allows it (radau, rk4: :meth:`Stepper.restart`), else a new stepper with the step
        size and the Jacobian of the last one.
        """
        if self._stepper is not None:
            self._restarts += 1
            if self._stepper.restart(t_end):
                return
            self._done.append(self._stepper.stats())
            self._steps_done += self._stepper.steps
            self._events.extend(getattr(self._stepper, "events", []))
            if self._monitor is not None:
                self._monitor.restarted()
            self._proposed = self._stepper.proposed_step
        first = None
        if math.isfinite(self._proposed) and self._proposed > 0.0:
            first = min(self._proposed, t_end - self._t, self.scenario.solver.max_step or math.inf)
        if self._jacobian is not None:
            self._jacobian.reuse = self._stepper is not None
        system, solver = self.system, self.scenario.solver
        self._stepper = make_stepper(
            self.method, system.evaluate, self._t, self._x, t_end, dt=solver.dt, rtol=solver.rtol,
            atol=self._tolerances, max_step=solver.max_step, jac=self._jacobian,
            linear=system.bristle_linear_part if system.friction.n else None,
            events=system.switching_functions if system.has_events else None,  # contacts, limits, charts
            on_event=system.on_event, names=system.state_names(), fun_batch=system.evaluate_batch, first_step=first,
        )

    def stop(self, message: str, signum: int | None = None) -> None:
        """End the run early: keep what was computed (``<stem>.partial.h5``) and raise.

        Args:
            message: One line saying why (``controller x.py:C: t=1.2 s: returned nan for 'psi1'``).
            signum: The signal that stopped it, or None.

        Raises:
            SimulationInterrupted: Always; ``results`` holds the samples to :attr:`t`.
        """
        results = self._close(message)
        raise SimulationInterrupted(message, results, self._path, signum)

    def finish(self) -> Results:
        """The results of the run so far: complete when :attr:`t` reached the duration, else partial.

        Returns:
            The results (control/ datasets included), written atomically to ``output`` if given.

        Raises:
            SimulationInterrupted: When the run did not reach its duration: results written to the partial file.
        """
        if self._results is not None:
            return self._results
        if self._t < self.duration - _RESTART_TOLERANCE * max(1.0, self.duration):
            self.stop(f"finished at t={self._t:.6g} s, before duration={self.duration:g} s")
        if self.tipped is not None:  # (on_tipping = "continue": the run reached its end, marked unphysical after)
            self._tip_over()
        return self._close(None)

    def _check_open(self) -> None:
        if self._results is not None:
            raise SolverError("the session is finished")

    def _discard(self) -> None:
        if self.writer is not None:
            self.writer.discard()
        if self._bar is not None:
            self._bar.close()

    def _close(self, failure: str | None) -> Results:
        """Write the results (complete, or partial with the failure's message) and return them."""
        self._check_open()
        system, scenario, recorder, writer = self.system, self.scenario, self.recorder, self.writer
        if self._bar is not None:
            self._bar.close()
        self._log_reads()
        with deferred_signals():  # the statistics and the control datasets of the run that is written
            recorder.finish()
            control = self.log.arrays(self.times[: recorder.done])
            control_attrs = self.log.dataset_attrs(self._control_units(), self._control_columns())
            results, path = _write_results(
                system, scenario, self.method, recorder, writer, attrs=self._attrs, stats=self.stats(),
                failure=failure, events=self._all_events(), point=self._point, extra=control, extra_attrs=control_attrs,
                tipped=self.tipped,
            )
        self._results, self._path = results, path
        return results

    def _all_events(self) -> list[tuple[float, int, int]]:
        return [*self._events, *getattr(self._stepper, "events", [])]

    def stats(self) -> dict[str, Any]:
        """Solver statistics summed over the restarts, the system's counters, wall time and real-time factor."""
        parts = [*self._done, *([self._stepper.stats()] if self._stepper is not None else [])]
        stats: dict[str, Any] = dict(parts[-1]) if parts else {"method": self.method, "steps": 0}
        for part in parts[:-1]:
            for key, value in part.items():
                if isinstance(value, (int, np.integer)) and not isinstance(value, bool) and key in stats:
                    stats[key] = stats[key] + value
        if self._commands:  # (a plain run's statistics stay what they were)
            stats["control_restarts"] = self._restarts
            if self._jacobian is not None:
                stats["jacobians_reused"] = self._jacobian.reused
        stats.update({f"system_{k}" if k == "evaluations" else k: v for k, v in self.system.stats.as_dict().items()})
        stats["wall_time"] = self._wall
        stats["simulated_time"] = float(min(self._t, self.duration) - self._t_start)
        stats["real_time_factor"] = stats["simulated_time"] / self._wall if self._wall > 0 else float("inf")
        return stats

    def _control_units(self) -> dict[str, str | list[str]]:
        """Units of the control/ datasets: commands by drive kind and joint type, sensors as their datasets."""
        units: dict[str, str | list[str]] = {}
        joints = self.system.crane.joints
        for name, kind in self.drives.items():
            base = "m" if name in joints and joints[name].kind == "prismatic" else "rad"
            rate = f"{base}/s"
            by_kind: dict[str, str | list[str]] = {"rate": rate, "servo": [base, rate],
                                                   "force": "N" if base == "m" else "N m"}
            units[f"{COMMANDS}{name}"] = by_kind[kind]
        for name, unit in self.sensor_units.items():
            units[f"{SENSORS}{name}"] = unit
        return units

    def _control_columns(self) -> dict[str, list[str]]:
        columns = {f"{COMMANDS}{name}": ["position", "rate"] for name, kind in self.drives.items() if kind == "servo"}
        attrs = output_dataset_attrs(self.system, list(self._sensor_names))
        for name, entry in attrs.items():
            if "columns" in entry and name in self.sensor_units:
                columns[f"{SENSORS}{name}"] = list(entry["columns"])
        return columns


def _number(value: Any) -> float | None:
    """A finite real number (int, float, numpy scalar or 0-d array; not bool), else None."""
    if isinstance(value, np.ndarray) and value.shape == ():
        value = value.item()
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.integer | np.floating):
        return None
    number = float(value)
    return number if math.isfinite(number) else None


def _pair(value: Any) -> tuple[float, float] | None:
    """A (position, rate) pair of finite numbers, else None."""
    if isinstance(value, str | bytes | Mapping) or not hasattr(value, "__len__") or len(value) != 2:
        return None
    first, second = _number(value[0]), _number(value[1])
    return None if first is None or second is None else (first, second)

