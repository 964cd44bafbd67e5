"""What a crane-pin FMU exposes: its inputs, outputs and parameters, chosen and checked at export.

Variable names are the results' dataset names (docs/results.md) with "/" written as "." and a vector's column as
``[i]``: ``drives.j4.load``, ``ropes.hoist.sway[0]``. The inputs are the drive commands ``commands.<drive>`` (a
rate [m/s or rad/s] for a prescribed drive, a force [N or N m] for a force drive) and, for a flexible (servo) drive,
the pair ``commands.<drive>.position`` and ``commands.<drive>.rate``. The parameters are scenario keys by their
dotted path (``load.mass``), applied as ``--set`` overrides before the FMU's run is built.

The interface is a plain record (JSON in the FMU's resources), so that the slave reads it without building
anything when the importing tool only asks for the model description.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from crane_pin.errors import ScenarioError

if TYPE_CHECKING:
    from crane_pin.control import Session
    from crane_pin.scenario import Scenario

__all__ = [
    "INTERFACE_FILE",
    "FmuInterface",
    "InputVariable",
    "OutputVariable",
    "ParameterVariable",
    "interface_of",
    "variable_name",
    "default_outputs",
    "parse_output",
    "scenario_value",
]

INTERFACE_FILE = "crane_pin_fmu.json"
"""The interface's file in the FMU's resources folder."""

_COLUMN = re.compile(r"^(?P<dataset>.+?)(?::(?P<column>-?\d+))?$")


def variable_name(dataset: str, column: int | None = None) -> str:
    """The FMI variable name of a dataset, or of one column of a vector dataset.

    Args:
        dataset: Results dataset name, e.g. ``ropes/hoist/sway``.
        column: The column of a vector dataset, or None for a scalar one.

    Returns:
        E.g. ``ropes.hoist.sway[0]``, ``drives.j4.load``.
    """
    name = dataset.replace("/", ".")
    return name if column is None else f"{name}[{column}]"


@dataclass(frozen=True)
class InputVariable:
    """One FMU input: a drive command component.

    Attributes:
        name: Variable name (``commands.j4``, ``commands.j2.position``).
        drive: The drive (joint) it commands.
        kind: The drive's command kind: ``rate``, ``servo`` or ``force``.
        part: For a servo drive, ``position`` or ``rate``; else the kind.
        start: Start value: the drive's command that reproduces its state at the start [m, rad, m/s, rad/s, N, N m].
        unit: Unit of the value.
    """

    name: str
    drive: str
    kind: str
    part: str
    start: float
    unit: str


@dataclass(frozen=True)
class OutputVariable:
    """One FMU output: a sensor (dataset), or one column of a vector sensor.

    Attributes:
        name: Variable name (``drives.j4.load``, ``ropes.hoist.sway[0]``).
        dataset: The sensor's dataset name (``drives/j4/load``).
        column: The column of a vector sensor, or None.
        start: Its value at the start of the exported scenario (FMI ``initial="exact"``).
        unit: Unit of the value.
    """

    name: str
    dataset: str
    column: int | None
    start: float
    unit: str


@dataclass(frozen=True)
class ParameterVariable:
    """One FMU parameter: a numeric scenario key.

    Attributes:
        name: Variable name: the key's dotted path (``load.mass``).
        integer: Whether the key takes an integer (an FMI Integer), else a Real.
        start: The exported scenario's value of the key.
    """

    name: str
    integer: bool
    start: float


@dataclass(frozen=True)
class FmuInterface:
    """Everything the slave needs to run: the scenario, and the variables with their start values.

    Attributes:
        scenario_name: The scenario's name (messages, results file name).
        scenario_text: The effective scenario TOML, with the paths it names relative to the FMU's scenario folder.
        start_time: The scenario's start time [s].
        duration: The scenario's duration [s] (the FMU's default stop time).
        step: The default communication step [s].
        inputs: The drive commands, in order.
        outputs: The sensors, in order.
        parameters: The scenario keys, in order.
        crane_pin_version: The crane-pin that exported the FMU.
    """

    scenario_name: str
    scenario_text: str
    start_time: float
    duration: float
    step: float
    inputs: tuple[InputVariable, ...] = ()
    outputs: tuple[OutputVariable, ...] = ()
    parameters: tuple[ParameterVariable, ...] = ()
    crane_pin_version: str = field(default="")

    def to_json(self) -> str:
        """The interface as JSON text (the FMU's ``resources/crane_pin_fmu.json``)."""
        return json.dumps(asdict(self), indent=1)

    @classmethod
    def from_json(cls, text: str) -> FmuInterface:
        """Read an interface written by :meth:`to_json`.

        Args:
            text: JSON text.

        Returns:
            The interface.
        """
        data = json.loads(text)
        return cls(
            **{key: value for key, value in data.items() if key not in ("inputs", "outputs", "parameters")},
            inputs=tuple(InputVariable(**item) for item in data["inputs"]),
            outputs=tuple(OutputVariable(**item) for item in data["outputs"]),
            parameters=tuple(ParameterVariable(**item) for item in data["parameters"]),
        )


# ------------------------------------------------------------------------------------------------------- selection
def default_outputs(sensors: Mapping[str, Any], drives: Sequence[str]) -> list[str]:
    """The outputs without ``--output``: every drive load, then every joint position.

    Args:
        sensors: The session's sensors by dataset name.
        drives: The drives, in scenario order.

    Returns:
        Dataset names.
    """
    loads = [f"drives/{drive}/load" for drive in drives if f"drives/{drive}/load" in sensors]
    positions = [name for name in sensors if re.fullmatch(r"joints/[^/]+/position", name)]
    return loads + positions


def parse_output(text: str, sensors: Mapping[str, Any], label: str) -> list[tuple[str, int | None]]:
    """``DATASET`` (all its columns) or ``DATASET:COLUMN`` (one column), checked against the sensors.

    Args:
        text: The ``--output`` value, e.g. ``ropes/hoist/sway:0``.
        sensors: The session's sensors by dataset name at the start.
        label: Prefix of error messages (the scenario).

    Returns:
        (dataset, column) pairs; column None for a scalar sensor.

    Raises:
        ScenarioError: Unknown dataset, a column out of range, or a sensor that is not a scalar or a vector.
    """
    match = _COLUMN.match(text)
    dataset = match["dataset"] if match else text
    if dataset not in sensors:
        near = sorted(name for name in sensors if name.split("/")[0] == dataset.split("/")[0])[:6]
        hint = f"; {dataset.split('/')[0]}/... has {', '.join(near)}" if near else ""
        raise ScenarioError(f"{label}: --output {text!r}: no such sensor{hint} (docs/control.md lists them)")
    value = np.asarray(sensors[dataset], dtype=float)
    if value.ndim > 1:
        raise ScenarioError(f"{label}: --output {text!r}: a {value.shape} array; an FMU output is a scalar or a "
                            "vector's column")
    width = value.size if value.ndim == 1 else None
    if match and match["column"] is not None:
        column = int(match["column"])
        if width is None or not 0 <= column < width:
            raise ScenarioError(f"{label}: --output {text!r}: column {column} out of range "
                                f"({'a scalar' if width is None else f'{width} columns'})")
        return [(dataset, column)]
    return [(dataset, None)] if width is None else [(dataset, i) for i in range(width)]


def scenario_value(scenario: Scenario, key: str) -> Any:
    """The value a dotted scenario key has in the effective scenario (``Scenario.text``), or None if not set.

    Args:
        scenario: The scenario.
        key: Dotted path, e.g. ``load.mass``.
    """
    import tomllib

    node: Any = tomllib.loads(scenario.text)
    for part in key.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return None
        node = node[part]
    return node


def _parameter(scenario: Scenario, key: str) -> ParameterVariable:
    """A numeric scenario key as a parameter, checked by loading the scenario with it set to its own value."""
    from crane_pin.scenario import _apply_override, loads_scenario

    label = str(scenario.path or scenario.name)
    value = scenario_value(scenario, key)
    if value is None:
        _apply_override({}, f"{key}=0", label)  # the key against the schema: an unknown one fails here, by name
        raise ScenarioError(f"{label}: --parameter {key!r}: not set in the scenario (its default applies); give it a "
                            f"value with --set {key}=VALUE")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{label}: --parameter {key!r}: {key}={value!r} is not a number; an FMU parameter is a "
                            "numeric scenario key")
    loads_scenario(scenario.text, name=label, overrides=[f"{key}={value!r}"])
    return ParameterVariable(name=key, integer=isinstance(value, int), start=float(value))


_COMMAND_UNITS = {"rate": ("m/s", "rad/s"), "force": ("N", "N m")}


def _inputs(session: Session, drive: str, label: str) -> list[InputVariable]:
    """The input variables of one drive, started at the drive's state (its rate, position or load) at the start."""
    kind = session.drives.get(drive)
    if kind is None:
        raise ScenarioError(f"{label}: --input {drive!r}: no such drive; the drives are "
                            f"{', '.join(session.drives) or 'none'}")
    sensors = session.sensors
    prismatic = session.sensor_units.get(f"joints/{drive}/position") == "m"
    position = float(np.asarray(sensors[f"joints/{drive}/position"]))
    rate = float(np.asarray(sensors[f"joints/{drive}/velocity"]))
    if kind == "servo":
        return [
            InputVariable(f"commands.{drive}.position", drive, kind, "position", position, "m" if prismatic else "rad"),
            InputVariable(f"commands.{drive}.rate", drive, kind, "rate", rate, "m/s" if prismatic else "rad/s"),
        ]
    start = rate if kind == "rate" else float(np.asarray(sensors[f"drives/{drive}/load"]))
    unit = _COMMAND_UNITS[kind][0 if prismatic else 1]
    return [InputVariable(f"commands.{drive}", drive, kind, kind, start, unit)]


def interface_of(
    session: Session,
    scenario: Scenario,
    scenario_text: str,
    *,
    inputs: Sequence[str] = (),
    outputs: Sequence[str] = (),
    parameters: Sequence[str] = (),
    step: float = 0.01,
) -> FmuInterface:
    """Choose and check an FMU's variables on a session at its start.

    Args:
        session: A session of the scenario, at its start (its sensors give the start values).
        scenario: The scenario.
        scenario_text: The scenario text the FMU embeds (:func:`crane_pin.fmu.embedding.embed_scenario`).
        inputs: Drives commanded by the FMU's inputs (default none: every drive follows its profile).
        outputs: ``DATASET`` or ``DATASET:COLUMN`` (default: every drive load and every joint position).
        parameters: Numeric scenario keys (dotted paths).
        step: The default communication step [s].

    Returns:
        The interface.

    Raises:
        ScenarioError: An unknown drive, dataset or key, or two variables of one name; one line.
    """
    from crane_pin import __version__

    label = str(scenario.path or scenario.name)
    if not (math.isfinite(step) and step > 0):
        raise ScenarioError(f"{label}: communication step {step!r} s: must be a positive number")
    sensors = session.sensors
    units = session.sensor_units
    chosen = list(outputs) or default_outputs(sensors, list(session.drives))
    output_vars = []
    for text in chosen:
        for dataset, column in parse_output(text, sensors, label):
            value = np.asarray(sensors[dataset], dtype=float)
            start = float(value if column is None else value[column])
            unit = units.get(dataset, "")
            unit = unit[column or 0] if isinstance(unit, (list, tuple)) else unit  # one unit per column, or one
            output_vars.append(OutputVariable(variable_name(dataset, column), dataset, column, start, str(unit)))
    input_vars = [variable for drive in inputs for variable in _inputs(session, drive, label)]
    parameter_vars = [_parameter(scenario, key) for key in parameters]
    names = [v.name for v in input_vars] + [v.name for v in output_vars] + [v.name for v in parameter_vars]
    twice = sorted({name for name in names if names.count(name) > 1})
    if twice:
        raise ScenarioError(f"{label}: FMU variable {twice[0]!r} given twice")
    return FmuInterface(
        scenario_name=scenario.name, scenario_text=scenario_text, start_time=float(session.t),
        duration=float(session.duration), step=float(step), inputs=tuple(input_vars), outputs=tuple(output_vars),
        parameters=tuple(parameter_vars), crane_pin_version=__version__,
    )
