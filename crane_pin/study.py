"""Parameter studies: a scenario, grids and samples of overrides, and the metrics of each case.

A study is either given on the command line (``crane-pin sweep SCENARIO --grid key=v1,v2 --sample key=... --samples
N --seed S --set key=value``) or as a TOML study file (``crane-pin sweep seed001``; shipped in models/studies/):

.. code-block:: toml

    scenario = "forest-crane"                  # shipped scenario name or a path relative to this file; may be
                                               # left out when [grid] has a scenario axis
    set = ["duration=20"]                      # overrides of every case (as --set), optional
    metrics = ["seat_acceleration_peak", "iso2631"]   # optional, default: crane_pin.metrics.DEFAULT_METRICS
    plots = true                               # write the comparison plots (default false)
    samples = 10                               # draws of the [sample] keys (with [sample] only)
    seed = 1

    [grid]                                     # axes of the cartesian product, values as TOML values
    friction_set = ["set1", "set2"]
    "payload.com" = [[0.0, 0.0, -0.35], [0.10, 0.0, -0.35]]
    # scenario = ["mobile-crane", "mobile-crane-rigid"]   a scenario axis: whole scenarios as values

    [labels]                                   # legend labels of grid values, optional (default key=value)
    friction_set = ["set 1", "set 2"]

    [sample]                                   # random keys, the syntax of --sample
    "payload.mass" = "uniform:900:1100"        # or "normal:mu:sigma", "choice:v1,v2,..."

Cases:

- The cases are the cartesian product of the grid axes (the first axis varies slowest), times the samples: every
  grid point is combined with each of the ``samples`` draws (the same draws for every grid point).
- A value is a TOML value; on the command line the values are split at top-level commas, so
  ``payload.com=[0,0,-0.35],[0.2,0,-0.35]`` is two values. A case's overrides are applied with the mechanism of
  ``--set`` (:func:`crane_pin.scenario.load_scenario`): the study's ``set`` first, then the grid, then the samples.
- The draws depend on the seed alone: numpy ``Generator(PCG64(seed))``, one vectorized draw of ``samples`` values per
  ``[sample]`` key in declaration order. A drawn number is written as ``repr(float)``, which reads back exactly.
- A case is named by :func:`case_key`, a short hash of its effective scenario text (the scenario after extends and
  overrides, :attr:`Scenario.text`) and of the URDF it names: a changed scenario or model gets a new name and runs
  again; the same effective scenario reached twice is one case file.

Bad input is a :class:`StudyError` (a :class:`~crane_pin.errors.ScenarioError`), one line naming the file or option,
the key and the value: an unknown study, malformed values, an axis none of whose values gives a valid scenario (an
unknown key, most often). A case whose values are individually bad fails alone (:attr:`Case.error`).
"""

from __future__ import annotations

import difflib
import hashlib
import itertools
import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

from crane_pin.errors import CranePinError, ScenarioError
from crane_pin.metrics import DEFAULT_METRICS, METRICS, unknown_metrics
from crane_pin.resources import models_dir
from crane_pin.scenario import Scenario, load_scenario, shipped_scenarios

__all__ = [
    "StudyError",
    "Axis",
    "Distribution",
    "Study",
    "Case",
    "SCENARIO_AXIS",
    "DISTRIBUTIONS",
    "KEY_LENGTH",
    "load_study",
    "shipped_studies",
    "study_path",
    "parse_grid",
    "parse_sample",
    "split_values",
    "toml_value",
    "case_key",
    "expand_cases",
    "one_line",
]

SCENARIO_AXIS = "scenario"  # the grid key whose values are whole scenarios (names or paths)
DISTRIBUTIONS = ("uniform", "normal", "choice")
KEY_LENGTH = 12  # [hex digits] of a case key: 48 bits, collision-free for any study one would run
_STUDY_KEYS = ("scenario", "set", "metrics", "plots", "samples", "seed", "grid", "labels", "sample")
_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


class StudyError(ScenarioError):
    """A study file, a --grid or --sample option, or a study's scenario is malformed."""


# ----------------------------------------------------------------------------------------------------- values
def split_values(text: str, where: str) -> list[str]:
    """Split a list of TOML values at its top-level commas (commas inside [], {} and strings stay).

    Args:
        text: E.g. ``[0,0,-0.35],[0.2,0,-0.35]`` or ``set1,set2``.
        where: The option or file and key, for error messages.

    Returns:
        The values' texts, stripped, e.g. ``["[0,0,-0.35]", "[0.2,0,-0.35]"]``.

    Raises:
        StudyError: Unbalanced brackets or quotes, or an empty value.
    """
    parts: list[str] = []
    depth, quote, start, i = 0, "", 0, 0
    while i < len(text):
        char = text[i]
        if quote:
            if char == "\\" and quote == '"':
                i += 1
            elif char == quote:
                quote = ""
        elif char in "\"'":
            quote = char
        elif char in "[{":
            depth += 1
        elif char in "]}":
            depth -= 1
            if depth < 0:
                raise StudyError(f"{where}: {char!r} at position {i} closes nothing")
        elif char == "," and depth == 0:
            parts.append(text[start:i])
            start = i + 1
        i += 1
    if quote:
        raise StudyError(f"{where}: unterminated string (a {quote} is not closed)")
    if depth:
        raise StudyError(f"{where}: unbalanced brackets ({depth} not closed)")
    parts.append(text[start:])
    values = [part.strip() for part in parts]
    if not all(values):
        raise StudyError(f"{where}: empty value (values are separated by single commas)")
    return values


def toml_value(value: Any) -> str:
    """A TOML value on one line: ``[0.1, 0.0, -0.35]``, ``"set1"``, ``{ box = [1.2, 1.0, 0.8] }``.

    Args:
        value: A value as tomllib returns it.

    Returns:
        Its TOML text; ``--set key=<text>`` reads it back equal.
    """
    if isinstance(value, Mapping):
        items = ", ".join(f"{_toml_key(key)} = {toml_value(item)}" for key, item in value.items())
        return f"{{ {items} }}" if items else "{}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(item) for item in value) + "]"
    return tomli_w.dumps({"v": value})[len("v = ") :].rstrip("\n")


def _toml_key(key: str) -> str:
    return key if _BARE_KEY.fullmatch(key) else toml_value(key)


def _check_key(key: str, where: str) -> str:
    key = key.strip()
    if not key or not all(part.strip() for part in key.split(".")):
        raise StudyError(f"{where}: expected a dotted scenario key such as friction_set or payload.com")
    return key


# --------------------------------------------------------------------------------------------- axes and draws
@dataclass(frozen=True)
class Axis:
    """One grid axis.

    Attributes:
        key: A dotted scenario key (``payload.com``), or ``scenario`` for whole scenarios.
        values: The values as TOML texts (for the scenario axis: shipped names or absolute paths).
        origin: Where the axis was given (``--grid ...`` or ``file: [grid] key``), for messages.
        labels: Legend labels of the values (a study file's ``[labels]``), or () for ``key=value``.
    """

    key: str
    values: tuple[str, ...]
    origin: str = ""
    labels: tuple[str, ...] = ()

    def label(self, value: str) -> str:
        """The label of one of the values."""
        if self.labels:
            return self.labels[self.values.index(value)]
        return Path(value).stem if self.key == SCENARIO_AXIS else f"{self.key}={_unquoted(value)}"


@dataclass(frozen=True)
class Distribution:
    """One sampled key: ``uniform:a:b``, ``normal:mu:sigma`` or ``choice:v1,v2,...``.

    Attributes:
        key: A dotted scenario key, or ``scenario`` (choice only).
        kind: ``"uniform"``, ``"normal"`` or ``"choice"``.
        parameters: (a, b) of uniform [a, b) or (mu, sigma) of normal, in the key's unit; () for choice.
        choices: The values of choice as TOML texts (scenarios: shipped names or absolute paths); () otherwise.
        origin: Where the key was given, for messages.
    """

    key: str
    kind: str
    parameters: tuple[float, ...] = ()
    choices: tuple[str, ...] = ()
    origin: str = ""

    def draw(self, rng: np.random.Generator, n: int) -> list[str]:
        """``n`` values as TOML texts (numbers as ``repr(float)``, exact).

        Args:
            rng: The study's generator (advanced by this draw).
            n: Number of draws.

        Returns:
            The drawn values.
        """
        if self.kind == "choice":
            return [self.choices[int(i)] for i in rng.integers(0, len(self.choices), size=n)]
        a, b = self.parameters
        numbers = rng.uniform(a, b, size=n) if self.kind == "uniform" else rng.normal(a, b, size=n)
        return [repr(float(x)) for x in numbers]

    def representative(self) -> list[str]:
        """Values that any valid key accepts (for checking the key): the choices, or a and mu."""
        return list(self.choices) if self.kind == "choice" else [repr(self.parameters[0])]


def _parse_number(text: str, where: str, what: str) -> float:
    try:
        number = float(text)
    except ValueError:
        raise StudyError(f"{where}: {what}={text!r} is not a number") from None
    if not math.isfinite(number):
        raise StudyError(f"{where}: {what}={text!r} must be finite")
    return number


def _split_assignment(spec: str, option: str) -> tuple[str, str, str]:
    key, sep, rest = spec.partition("=")
    where = f"{option} {spec}"
    if not sep:
        raise StudyError(f"{where}: expected KEY=VALUES, e.g. {option} friction_set=set1,set2")
    return _check_key(key, where), rest.strip(), where


def parse_grid(spec: str, option: str = "--grid") -> Axis:
    """A grid axis from ``key=v1,v2,...`` (values split at top-level commas, see :func:`split_values`).

    Args:
        spec: The option's text.
        option: The option's name, for messages.

    Returns:
        The axis.

    Raises:
        StudyError: No ``=``, an empty key or value, unbalanced brackets or quotes, a repeated value.
    """
    key, rest, where = _split_assignment(spec, option)
    values = split_values(rest, where)
    if key == SCENARIO_AXIS:
        values = [_resolve_scenario(_unquoted(value), None) for value in values]
    return _axis(key, values, where)


def _axis(key: str, values: Sequence[str], where: str) -> Axis:
    repeated = sorted({v for v in values if list(values).count(v) > 1})
    if repeated:
        raise StudyError(f"{where}: value {repeated[0]} is given twice")
    return Axis(key, tuple(values), where)


def _unquoted(text: str) -> str:
    """A scenario given as a TOML string (``"mobile-crane"``) or bare (``mobile-crane``)."""
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text
    return value if isinstance(value, str) else text


def _resolve_scenario(value: str, base_dir: Path | None) -> str:
    """A scenario value: a shipped name stays a name; a path becomes absolute (relative to the study file)."""
    if value.endswith(".toml") or "/" in value or os.sep in value:
        return os.path.normpath(os.path.join(base_dir or Path.cwd(), value))
    return value


def parse_sample(spec: str, option: str = "--sample", base_dir: Path | None = None) -> Distribution:
    """A sampled key from ``key=uniform:a:b``, ``key=normal:mu:sigma`` or ``key=choice:v1,v2,...``.

    Args:
        spec: The option's text.
        option: The option's name, for messages.
        base_dir: The directory that scenario paths of a choice are relative to (default: the current one).

    Returns:
        The distribution.

    Raises:
        StudyError: An unknown distribution, a parameter that is not a finite number, a >= b, sigma <= 0, no
            choices, or a uniform or normal scenario.
    """
    key, rest, where = _split_assignment(spec, option)
    kind, _, parameters = rest.partition(":")
    if kind not in DISTRIBUTIONS:
        raise StudyError(
            f"{where}: unknown distribution {kind!r} (expected uniform:a:b, normal:mu:sigma or choice:v1,v2,...)"
        )
    if kind == "choice":
        choices = split_values(parameters, where)
        if key == SCENARIO_AXIS:
            choices = [_resolve_scenario(_unquoted(value), base_dir) for value in choices]
        return Distribution(key, kind, choices=tuple(choices), origin=where)
    if key == SCENARIO_AXIS:
        raise StudyError(f"{where}: scenarios can only be drawn by choice:name1,name2,...")
    numbers = parameters.split(":")
    names = ("a", "b") if kind == "uniform" else ("mu", "sigma")
    if len(numbers) != 2:
        raise StudyError(f"{where}: {kind} takes two parameters, {kind}:{':'.join(names)}")
    first, second = (_parse_number(t, where, n) for t, n in zip(numbers, names, strict=True))
    if kind == "uniform" and not first < second:
        raise StudyError(f"{where}: uniform:a:b needs a < b (a={first!r}, b={second!r})")
    if kind == "normal" and not second > 0.0:
        raise StudyError(f"{where}: normal:mu:sigma needs sigma > 0 (sigma={second!r})")
    return Distribution(key, kind, parameters=(first, second), origin=where)


# ---------------------------------------------------------------------------------------------------- the study
@dataclass(frozen=True)
class Study:
    """A parameter study.

    Attributes:
        name: The study's name (the study file's stem, or the scenario's name).
        scenario: The scenario: a shipped name or an absolute path (the scenario axis, if any, replaces it).
        source: Where the study came from (the study file, or ``command line``), for messages.
        fixed: Overrides of every case (``set`` of the file, then ``--set``), ``key=value``.
        grid: The grid axes, in order (the first varies slowest).
        sample: The sampled keys, in order.
        samples: Number of draws (0 without sampled keys).
        seed: Seed of the draws.
        metrics: Names of the metrics in the summary (:data:`crane_pin.metrics.METRICS`).
        plots: Whether the sweep writes the comparison plots of its cases.
    """

    name: str
    scenario: str
    source: str = "command line"
    fixed: tuple[str, ...] = ()
    grid: tuple[Axis, ...] = ()
    sample: tuple[Distribution, ...] = ()
    samples: int = 0
    seed: int = 0
    metrics: tuple[str, ...] = DEFAULT_METRICS
    plots: bool = False

    def draws(self) -> list[tuple[tuple[str, str], ...]]:
        """The sampled (key, value) pairs of each draw; ``[()]`` without sampled keys."""
        if not self.sample:
            return [()]
        rng = np.random.Generator(np.random.PCG64(self.seed))
        columns = [[(dist.key, value) for value in dist.draw(rng, self.samples)] for dist in self.sample]
        return [tuple(row) for row in zip(*columns, strict=True)]

    def grid_points(self) -> list[tuple[tuple[str, str], ...]]:
        """The (key, value) pairs of each grid point, first axis slowest; ``[()]`` without axes."""
        return list(itertools.product(*[[(axis.key, value) for value in axis.values] for axis in self.grid]))


@dataclass(frozen=True)
class Case:
    """One case of a study.

    Attributes:
        index: Position in the study (0-based): grid point major, draw minor.
        scenario: The case's scenario (a shipped name or an absolute path).
        overrides: ``key=value`` overrides in the order they are applied (fixed, grid, samples).
        varying: The (key, value) pairs of the grid and the draws that make this case (``scenario`` included).
        key: :func:`case_key` of the effective scenario; for a case whose scenario does not load, a hash of its
            scenario and overrides (prefixed ``x``) that names no file.
        error: Why the scenario does not load (one line), or None.
        label: A legend label: the ``[labels]`` of its grid values, else ``key=value`` of the varying keys (a
            scenario axis value as the scenario's name).
    """

    index: int
    scenario: str
    overrides: tuple[str, ...]
    varying: tuple[tuple[str, str], ...]
    key: str
    error: str | None = None
    label: str = field(default="")


def case_key(scenario: Scenario) -> str:
    """The short, stable name of a case: sha256 of the effective scenario text and of the URDF text it names.

    Args:
        scenario: The case's scenario (with its overrides applied).

    Returns:
        :data:`KEY_LENGTH` hex digits.

    Raises:
        ScenarioError: The URDF cannot be read.
    """
    try:
        model = scenario.model.read_bytes()
    except OSError as exc:
        raise ScenarioError(f"{scenario.path or scenario.name}: model={str(scenario.model)!r}: cannot read: "
                            f"{exc.strerror or exc}") from None
    digest = hashlib.sha256(scenario.text.encode("utf-8") + b"\0" + model)
    return digest.hexdigest()[:KEY_LENGTH]


def one_line(exc: BaseException) -> str:
    """An error as one line: a CranePinError's message, else ``TypeName: message`` (whitespace collapsed)."""
    text = " ".join(str(exc).split())
    if isinstance(exc, CranePinError):
        return text or type(exc).__name__
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _label(study: Study, varying: Sequence[tuple[str, str]]) -> str:
    axes = {axis.key: axis for axis in study.grid}
    parts = [(axes.get(key) or Axis(key, (value,))).label(value) for key, value in varying]
    return ", ".join(parts) if parts else study.name


def expand_cases(study: Study) -> list[Case]:
    """The cases of a study, with their keys (each scenario is loaded once here, which is cheap).

    Args:
        study: The study (checked by :func:`load_study`).

    Returns:
        The cases in study order; a case whose scenario does not load carries its error.
    """
    cases: list[Case] = []
    for point in study.grid_points():
        for draw in study.draws():
            varying = (*point, *draw)
            scenario = study.scenario
            overrides = list(study.fixed)
            for name, value in varying:
                if name == SCENARIO_AXIS:
                    scenario = value
                else:
                    overrides.append(f"{name}={value}")
            error = None
            try:
                key = case_key(load_scenario(scenario, overrides))
            except CranePinError as exc:
                error = one_line(exc)
                key = "x" + hashlib.sha256("\0".join([scenario, *overrides]).encode()).hexdigest()[: KEY_LENGTH - 1]
            cases.append(Case(len(cases), scenario, tuple(overrides), varying, key, error, _label(study, varying)))
    return cases


def _check_axis(study: Study, key: str, values: Sequence[str], where: str) -> None:
    """An axis is bad input when none of its values gives a scenario that loads (most often: an unknown key)."""
    base = study.scenario
    scenario_axes = [axis for axis in study.grid if axis.key == SCENARIO_AXIS]
    if scenario_axes and key != SCENARIO_AXIS:
        base = scenario_axes[0].values[0]
    first: str | None = None
    for value in values:
        try:
            if key == SCENARIO_AXIS:
                load_scenario(value, study.fixed)
            else:
                load_scenario(base, [*study.fixed, f"{key}={value}"])
            return
        except CranePinError as exc:
            first = first or one_line(exc)
    raise StudyError(f"{where}: no value gives a valid scenario: {first}")


def _check(study: Study) -> Study:
    """Check a study's structure and that each axis has a value that loads (see :func:`_check_axis`)."""
    keys = [axis.key for axis in study.grid] + [dist.key for dist in study.sample]
    for key in keys:
        if keys.count(key) > 1:
            raise StudyError(f"{study.source}: key {key!r} is swept twice (grid and sample keys must differ)")
    fixed_keys = {override.partition("=")[0].strip() for override in study.fixed}
    clash = sorted(fixed_keys.intersection(keys))
    if clash:
        raise StudyError(f"{study.source}: key {clash[0]!r} is both set for every case and swept")
    if study.sample and study.samples < 1:
        raise StudyError(f"{study.source}: sampled keys need a number of samples >= 1 (--samples N, samples = N)")
    if study.samples and not study.sample:
        raise StudyError(f"{study.source}: samples={study.samples} without a sampled key (--sample KEY=DIST)")
    if not any(axis.key == SCENARIO_AXIS for axis in study.grid):
        try:
            load_scenario(study.scenario, study.fixed)
        except CranePinError as exc:
            raise StudyError(f"{study.source}: scenario {study.scenario!r}: {one_line(exc)}") from None
    unknown = unknown_metrics(study.metrics)
    if unknown:
        raise StudyError(f"{study.source}: metric {unknown[0]!r}: unknown (metrics: {', '.join(METRICS)})")
    for axis in study.grid:
        _check_axis(study, axis.key, axis.values, axis.origin)
    for dist in study.sample:
        _check_axis(study, dist.key, dist.representative(), dist.origin)
    return study


# ------------------------------------------------------------------------------------------------- study files
def _studies_dir() -> Path:
    return models_dir() / "studies"


def shipped_studies() -> list[str]:
    """Names of the shipped study files (``seed000``, ``seed001``), sorted."""
    return sorted(p.stem for p in _studies_dir().glob("*.toml"))


def study_path(name: str) -> Path | None:
    """The file of a shipped study, or None if no study has that name."""
    path = _studies_dir() / f"{name}.toml"
    return path if path.is_file() else None


def _read_study_file(path: Path, label: str) -> dict[str, Any]:
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise StudyError(f"{label}: cannot read: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise StudyError(f"{label}: malformed TOML: {exc}") from None


def _string_list(data: Mapping[str, Any], key: str, label: str) -> tuple[str, ...]:
    value = data.get(key, [])
    if not isinstance(value, list) or not all(isinstance(item, str) for item in value):
        raise StudyError(f"{label}: {key}={value!r}: must be a list of strings")
    return tuple(value)


def _integer(data: Mapping[str, Any], key: str, label: str, minimum: int) -> int:
    value = data.get(key, 0)
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise StudyError(f"{label}: {key}={value!r}: must be an integer >= {minimum}")
    return value


def _study_from_file(path: Path, label: str, data: dict[str, Any]) -> Study:
    """A Study from the table of a study file (module docstring)."""
    for key in data:
        if key not in _STUDY_KEYS:
            close = difflib.get_close_matches(key, _STUDY_KEYS, n=1, cutoff=0.6)
            hint = f"did you mean {close[0]!r}?" if close else f"known: {', '.join(_STUDY_KEYS)}"
            raise StudyError(f"{label}: {key}: unknown study key; {hint}")
    grid_table = data.get("grid", {})
    sample_table = data.get("sample", {})
    if not isinstance(grid_table, Mapping) or not isinstance(sample_table, Mapping):
        raise StudyError(f"{label}: [grid] and [sample] must be tables")
    scenario = data.get("scenario")
    if scenario is None and isinstance(grid_table.get(SCENARIO_AXIS), list) and grid_table[SCENARIO_AXIS]:
        scenario = grid_table[SCENARIO_AXIS][0]  # a scenario axis alone names the scenarios
    if not isinstance(scenario, str) or not scenario:
        raise StudyError(f"{label}: scenario={scenario!r}: must be a scenario name or a path (or give [grid] scenario)")
    labels_table = data.get("labels", {})
    if not isinstance(labels_table, Mapping):
        raise StudyError(f"{label}: [labels] must be a table of label arrays, one per grid key")
    for key in labels_table:
        if key not in grid_table:
            raise StudyError(f"{label}: [labels] {key}: not a grid key (grid keys: {', '.join(grid_table)})")
    axes = []
    for key, values in grid_table.items():
        where = f"{label}: [grid] {key}"
        if not isinstance(values, list) or not values:
            raise StudyError(f"{where}={values!r}: must be a non-empty array of values")
        texts = [toml_value(v) for v in values]
        if key == SCENARIO_AXIS:
            if not all(isinstance(v, str) for v in values):
                raise StudyError(f"{where}={values!r}: must be scenario names or paths")
            texts = [_resolve_scenario(v, path.parent) for v in values]
        names = labels_table.get(key, [])
        if names and (not isinstance(names, list) or len(names) != len(values)
                      or not all(isinstance(name, str) and name for name in names)):
            raise StudyError(f"{label}: [labels] {key}={names!r}: must be {len(values)} strings, one per value")
        axes.append(replace(_axis(_check_key(key, where), texts, where), labels=tuple(names)))
    dists = []
    for key, spec in sample_table.items():
        if not isinstance(spec, str):
            raise StudyError(f"{label}: [sample] {key}={spec!r}: must be a string such as \"uniform:900:1100\"")
        dists.append(parse_sample(f"{key}={spec}", option=f"{label}: [sample]", base_dir=path.parent))
    plots = data.get("plots", False)
    if not isinstance(plots, bool):
        raise StudyError(f"{label}: plots={plots!r}: must be true or false")
    return Study(
        name=path.stem,
        scenario=_resolve_scenario(scenario, path.parent),
        source=label,
        fixed=_string_list(data, "set", label),
        grid=tuple(axes),
        sample=tuple(dists),
        samples=_integer(data, "samples", label, 0),
        seed=_integer(data, "seed", label, 0),
        metrics=_string_list(data, "metrics", label) if "metrics" in data else DEFAULT_METRICS,
        plots=plots,
    )


def _base_study(source: str | Path) -> Study:
    """The study named by the positional argument: a study file, a shipped study, or a scenario to sweep."""
    text = str(source)
    is_path = isinstance(source, Path) or Path(text).is_file() or text.endswith(".toml") or "/" in text
    if is_path:
        path = Path(text)
        if not path.is_file():
            raise StudyError(f"{text}: study or scenario file not found")
        data = _read_study_file(path, text)
        if any(key in data for key in ("scenario", "grid", "sample")):  # keys no scenario file has
            return _study_from_file(Path(os.path.abspath(path)), text, data)
        return Study(name=path.stem, scenario=os.path.abspath(path))
    shipped = study_path(text)
    if shipped is not None:
        return _study_from_file(shipped, shipped.name, _read_study_file(shipped, shipped.name))
    if text in shipped_scenarios():
        return Study(name=text, scenario=text)
    raise StudyError(
        f"unknown study or scenario {text!r}; shipped studies: {', '.join(shipped_studies())}; "
        f"shipped scenarios: {', '.join(shipped_scenarios())}"
    )


def load_study(
    source: str | Path,
    *,
    grids: Sequence[str] = (),
    samples_specs: Sequence[str] = (),
    samples: int | None = None,
    seed: int | None = None,
    overrides: Sequence[str] = (),
    metrics: Sequence[str] | None = None,
    plots: bool | None = None,
) -> Study:
    """Load a study, add the command line's options, and check it.

    Args:
        source: A study file (a TOML file with a top-level ``scenario``, ``[grid]`` or ``[sample]``), a shipped
            study (``seed001``), a scenario file or a shipped scenario (a study of the options alone).
        grids: ``--grid key=v1,v2`` specs; an axis of the same key as the file's replaces it.
        samples_specs: ``--sample key=dist`` specs; one of the same key as the file's replaces it.
        samples: ``--samples N`` (replaces the file's).
        seed: ``--seed S`` (replaces the file's).
        overrides: ``--set key=value`` overrides of every case, after the file's ``set``.
        metrics: Metric names (replace the file's).
        plots: Whether to write the comparison plots (replaces the file's).

    Returns:
        The checked study.

    Raises:
        StudyError: One line naming the file or option, the key and the value.
    """
    study = _base_study(source)
    grid = {axis.key: axis for axis in study.grid}
    for spec in grids:
        axis = parse_grid(spec)
        grid[axis.key] = axis
    sample = {dist.key: dist for dist in study.sample}
    for spec in samples_specs:
        dist = parse_sample(spec)
        sample[dist.key] = dist
    study = replace(
        study,
        fixed=(*study.fixed, *overrides),
        grid=tuple(grid.values()),
        sample=tuple(sample.values()),
        samples=study.samples if samples is None else samples,
        seed=study.seed if seed is None else seed,
        metrics=study.metrics if metrics is None else tuple(metrics),
        plots=study.plots if plots is None else plots,
    )
    if seed is not None and seed < 0:
        raise StudyError(f"--seed {seed}: must be >= 0")
    if samples is not None and samples < 0:
        raise StudyError(f"--samples {samples}: must be >= 0")
    return _check(study)
