"""The co-simulation slave: a :class:`crane_pin.control.Session` behind pythonfmu's ``Fmi2Slave``.

The FMI calls map onto the session as follows (FMI 2.0 co-simulation, section 4.2):

- ``fmi2Instantiate``: reads the interface (``resources/crane_pin_fmu.json``) and declares the variables; nothing
  is built yet, so that a tool that only reads the model description pays nothing.
- ``fmi2SetupExperiment``: the start time must be the scenario's; a stop time replaces the scenario's duration.
- ``fmi2ExitInitializationMode``: the scenario is loaded with the parameters as ``--set`` overrides and the session
  built (the system and the initial state, as ``crane-pin simulate`` does).
- ``fmi2DoStep(t, h)``: ``session.advance(t + h, commands)`` with the inputs held over the step (zero-order hold);
  the outputs are the session's sensors at t + h.
- ``fmi2Terminate``: ``session.finish()`` (the results file, if the ``results_file`` parameter names one).

An error of the run (a diverging solver, a command out of range) is one line in the tool's log and on stderr, and
the doStep returns an error status.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
from pythonfmu import (
    DefaultExperiment,
    Fmi2Causality,
    Fmi2Initial,
    Fmi2Slave,
    Fmi2Variability,
    Integer,
    Real,
    String,
)
from pythonfmu.enums import Fmi2Status

from crane_pin.errors import CranePinError, ScenarioError
from crane_pin.fmu.embedding import SCENARIO_FOLDER
from crane_pin.fmu.interface import INTERFACE_FILE, FmuInterface

__all__ = ["CraneSlave", "RESULTS_PARAMETER"]
RESULTS_PARAMETER = "results_file"
"""The String parameter naming the HDF5 results file the FMU's run writes ("" writes none)."""


class CraneSlave(Fmi2Slave):
    """A crane-pin scenario as an FMI 2.0 co-simulation slave (see the module docstring for the call sequence)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        resources = Path(str(self.resources))
        self.interface = FmuInterface.from_json((resources / INTERFACE_FILE).read_text(encoding="utf-8"))
        self.scenario_dir = resources / SCENARIO_FOLDER
        self.description = (f"crane-pin {self.interface.crane_pin_version}: scenario {self.interface.scenario_name} "
                            "(co-simulation; needs a Python with crane-pin where it runs)")
        start, stop = self.interface.start_time, self.interface.start_time + self.interface.duration
        self.default_experiment = DefaultExperiment(start_time=start, stop_time=stop, step_size=self.interface.step)
        self.session: Any = None
        self.stop_time: float | None = None
        self.results_file = ""
        self.commands: dict[str, float] = {}
        self.parameters: dict[str, float] = {}
        for item in self.interface.inputs:
            self.commands[item.name] = item.start
            self.register_variable(Real(
                item.name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous, start=item.start,
                description=f"{item.kind} command of drive {item.drive} [{item.unit}]",
                getter=self._getter(self.commands, item.name), setter=self._setter(self.commands, item.name)))
        for out in self.interface.outputs:
            self.register_variable(Real(
                out.name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous,
                initial=Fmi2Initial.exact, start=out.start, description=f"{out.dataset} [{out.unit}]",
                getter=self._sensor(out.dataset, out.column, out.start)))
        for par in self.interface.parameters:
            self.parameters[par.name] = par.start
            kind = Integer if par.integer else Real
            self.register_variable(kind(
                par.name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                start=int(par.start) if par.integer else par.start, description=f"scenario key {par.name}",
                getter=self._getter(self.parameters, par.name), setter=self._setter(self.parameters, par.name)))
        self.register_variable(String(
            RESULTS_PARAMETER, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed, start="",
            description="HDF5 results file of the run (crane-pin's format; empty: none)",
            getter=lambda: self.results_file, setter=self._set_results_file))

    # ------------------------------------------------------------------------------------------- variable access
    @staticmethod
    def _getter(values: dict[str, float], name: str) -> Any:
        return lambda: values[name]

    @staticmethod
    def _setter(values: dict[str, float], name: str) -> Any:
        def set_(value: float) -> None:
            values[name] = float(value)

        return set_

    def _set_results_file(self, value: str) -> None:
        self.results_file = str(value)

    def _sensor(self, dataset: str, column: int | None, start: float) -> Any:
        """The getter of one output: the session's sensor at its time (the start value before the session exists)."""

        def get() -> float:
            if self.session is None:
                return start
            value = self.session.sensors[dataset]
            return float(value if column is None else np.asarray(value)[column])

        return get

    # ---------------------------------------------------------------------------------------------- FMI calls
    def setup_experiment(self, start_time: float, stop_time: float | None, tolerance: float | None) -> None:
        """Check the start time and keep the stop time (it replaces the scenario's duration)."""
        if not math.isclose(start_time, self.interface.start_time, abs_tol=1e-12):
            self._fail(ScenarioError(f"{self._label}: start time {start_time!r} s: the scenario starts at "
                                     f"{self.interface.start_time!r} s"))
        self.stop_time = stop_time

    def exit_initialization_mode(self) -> None:
        """Load the scenario with the parameters and build the session at its start."""
        from crane_pin.control import Session
        from crane_pin.scenario import loads_scenario

        overrides = [f"{par.name}={int(self.parameters[par.name]) if par.integer else self.parameters[par.name]!r}"
                     for par in self.interface.parameters]
        if self.stop_time is not None:
            overrides.append(f"duration={self.stop_time - self.interface.start_time!r}")
        try:
            scenario = loads_scenario(self.interface.scenario_text, base_dir=self.scenario_dir,
                                      name=self.interface.scenario_name, overrides=overrides)
            self.session = Session(scenario, output=self.results_file or None)
        except CranePinError as exc:
            self._fail(exc)

    def do_step(self, current_time: float, step_size: float) -> bool:
        """Advance the session from ``current_time`` to ``current_time + step_size`` with the inputs held.

        Returns:
            True on success; False (an error status) after logging the one-line reason.
        """
        try:
            if self.session is None:
                raise ScenarioError(f"{self._label}: doStep before the initialization was left")
            if not math.isclose(current_time, self.session.t, rel_tol=1e-12, abs_tol=1e-12):
                raise ScenarioError(f"{self._label}: doStep at t={current_time!r} s, but the run is at "
                                    f"t={self.session.t!r} s (no rollback: canGetAndSetFMUstate is false)")
            self.session.advance(current_time + step_size, self._command_values() or None)
        except CranePinError as exc:
            self._report(exc)
            return False
        return True

    def terminate(self) -> None:
        """Finish the run: the results are written if ``results_file`` names a file."""
        if self.session is not None:
            try:
                self.session.finish()
            except CranePinError as exc:
                self._report(exc)

    # --------------------------------------------------------------------------------------------------- helpers
    @property
    def _label(self) -> str:
        return f"FMU {self.instance_name} (scenario {self.interface.scenario_name})"

    def _command_values(self) -> dict[str, float | tuple[float, float]]:
        """The inputs as the session's commands: a float per rate or force drive, (position, rate) per servo."""
        commands: dict[str, float | tuple[float, float]] = {}
        for item in self.interface.inputs:
            if item.kind == "servo":
                base = f"commands.{item.drive}"
                commands[item.drive] = (self.commands[f"{base}.position"], self.commands[f"{base}.rate"])
            else:
                commands[item.drive] = self.commands[item.name]
        return commands

    def _report(self, exc: BaseException) -> None:
        """One line in the importing tool's log and on stderr (a tool may show neither, so both)."""
        message = str(exc)
        print(f"crane-pin: error: {message}", file=sys.stderr, flush=True)
        self.log(message, Fmi2Status.error)

    def _fail(self, exc: BaseException) -> None:
        """Report an error of an FMI call that has no status to return, then raise it (the call fails)."""
        self._report(exc)
        raise exc
