"""Fuzzing (issue 9): mutated URDFs and scenario TOML either load and build a System, or fail with crane-pin's own
one-line error. Any other exception (a KeyError, a numpy warning turned error, a pinocchio RuntimeError leaking out)
is a bug.

Mutations: drop, duplicate or rename attributes and elements; retype an attribute (a word, a list of the wrong
length, an empty string); random numbers including NaN, inf, huge, tiny and negative values. The default run uses
a fixed seed (derandomized) and a few hundred examples; ``-m slow`` runs thousands with fresh randomness.
"""

from __future__ import annotations

import copy
import math
import xml.etree.ElementTree as ET
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import tomli_w
from conftest import pendulum_urdf
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from crane_pin.errors import CranePinError
from crane_pin.model import CraneModel, load_model_text, shipped_model_path
from crane_pin.scenario import load_scenario, loads_scenario, scenario_path
from crane_pin.simulate import build_system
from crane_pin.urdf_ext import CRANE_NS

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

ET.register_namespace("crane", CRANE_NS)

DEFAULT = settings(max_examples=120, deadline=None, derandomize=True, database=None,
                   suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
SLOW = settings(max_examples=2000, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])

NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, -1.0, 1e308, -1e308, 1e-308, 5e-324, math.nan, math.inf, -math.inf, 1e30, -1e30]),
    st.integers(min_value=-(10**20), max_value=10**20),
)
WORDS = st.sampled_from(["", " ", "abc", "true", "none", "1_000", "0x10", "1e", "--", "nan nan", "1 2", "1 2 3 4",
                         "world", "load", "hook", "j1", "seat", "-", "\u00b5"])


def _number_text(value: float | int) -> str:
    return repr(value) if isinstance(value, float) else str(value)


ATTRIBUTE_VALUES = st.one_of(
    NUMBERS.map(_number_text),
    st.lists(NUMBERS.map(_number_text), min_size=1, max_size=4).map(" ".join),
    WORDS,
)


def _mutate_xml(root: ET.Element, data: st.DataObject) -> None:
    """One random mutation of an element tree, in place."""
    elements = [element for element in root.iter()]
    element = data.draw(st.sampled_from(elements), label="element")
    parents = {child: parent for parent in root.iter() for child in parent}
    kind = data.draw(st.sampled_from(["drop_attr", "retype_attr", "number_attr", "rename_attr", "duplicate",
                                      "drop_element", "add_attr"]), label="mutation")
    names = sorted(element.attrib)
    if kind in ("drop_attr", "retype_attr", "number_attr", "rename_attr") and names:
        name = data.draw(st.sampled_from(names), label="attribute")
        if kind == "drop_attr":
            del element.attrib[name]
        elif kind == "rename_attr":
            element.attrib[name + "x"] = element.attrib.pop(name)
        elif kind == "retype_attr":
            element.attrib[name] = data.draw(WORDS, label="word")
        else:
            element.attrib[name] = data.draw(ATTRIBUTE_VALUES, label="value")
    elif kind == "duplicate" and element in parents:
        parents[element].append(copy.deepcopy(element))
    elif kind == "drop_element" and element in parents:
        parents[element].remove(element)
    else:
        element.attrib[data.draw(st.sampled_from(["xyz", "value", "name", "link", "stiffness"]))] = data.draw(
            ATTRIBUTE_VALUES, label="added"
        )


def _mutated_urdf(text: str, data: st.DataObject) -> str:
    root = ET.fromstring(text)
    for _ in range(data.draw(st.integers(min_value=1, max_value=3), label="mutations")):
        _mutate_xml(root, data)
    return ET.tostring(root, encoding="unicode")


def _check_urdf(text: str, build: Callable[[CraneModel], object] | None) -> None:
    """Load (and build) a mutated URDF: crane-pin's errors are fine, anything else fails the test."""
    try:
        crane = load_model_text(text, source="fuzz.urdf")
        if build is not None:
            build(crane)
    except CranePinError as exc:
        assert "\n" not in str(exc), str(exc)


# ---------------------------------------------------------------------------------------------------------- URDF
PENDULUM = pendulum_urdf(mass=2.0, com=1.0, inertia=0.01)


def _urdf_cases() -> list[tuple[str, str, str | None]]:
    """(label, URDF text, shipped scenario to build with or None)."""
    return [
        ("pendulum", PENDULUM, None),
        ("forest", shipped_model_path("forest_crane").read_text(encoding="utf-8"), "forest-crane"),
        ("mobile", shipped_model_path("mobile_crane").read_text(encoding="utf-8"), "mobile-crane-slings"),
    ]


def _urdf_body(text: str, scenario_name: str | None, data: st.DataObject) -> None:
    mutated = _mutated_urdf(text, data)
    build = None
    if scenario_name is not None:
        scenario = load_scenario(scenario_name)

        def build(crane: CraneModel) -> object:
            return build_system(scenario, crane)

    _check_urdf(mutated, build)


@pytest.mark.parametrize(("label", "text", "scenario_name"), _urdf_cases(), ids=[c[0] for c in _urdf_cases()])
@DEFAULT
@given(data=st.data())
def test_mutated_urdf(label: str, text: str, scenario_name: str | None, data: st.DataObject) -> None:
    _urdf_body(text, scenario_name, data)


@pytest.mark.slow
@pytest.mark.parametrize(("label", "text", "scenario_name"), _urdf_cases(), ids=[c[0] for c in _urdf_cases()])
@SLOW
@given(data=st.data())
def test_mutated_urdf_long(label: str, text: str, scenario_name: str | None, data: st.DataObject) -> None:
    _urdf_body(text, scenario_name, data)


# ------------------------------------------------------------------------------------------------------ scenario
TOML_VALUES = st.recursive(
    st.one_of(NUMBERS, WORDS, st.booleans()),
    lambda children: st.one_of(st.lists(children, max_size=4),
                               st.dictionaries(st.sampled_from(["type", "t0", "T", "delta", "box", "x", "j2"]),
                                               children, max_size=3)),
    max_leaves=6,
)


def _paths(table: Any, prefix: tuple[str | int, ...] = ()) -> list[tuple[str | int, ...]]:
    """Every key path of a TOML table (lists indexed)."""
    out: list[tuple[str | int, ...]] = []
    items = table.items() if isinstance(table, dict) else enumerate(table) if isinstance(table, list) else []
    for key, value in items:
        out.append((*prefix, key))
        out.extend(_paths(value, (*prefix, key)))
    return out


def _mutate_table(data_table: dict[str, Any], data: st.DataObject) -> None:
    paths = _paths(data_table)
    path = data.draw(st.sampled_from(paths), label="key")
    node: Any = data_table
    for key in path[:-1]:
        node = node[key]
    last = path[-1]
    kind = data.draw(st.sampled_from(["drop", "value", "number", "unknown", "duplicate"]), label="mutation")
    if kind == "drop":
        del node[last]
    elif kind == "number":
        node[last] = data.draw(NUMBERS, label="number")
    elif kind == "value":
        node[last] = data.draw(TOML_VALUES, label="value")
    elif kind == "unknown" and isinstance(node, dict):
        node[f"{last}_x"] = data.draw(TOML_VALUES, label="unknown")
    elif kind == "duplicate" and isinstance(node, list):
        node.append(copy.deepcopy(node[last]))  # type: ignore[index]


def _scenario_cases() -> list[str]:
    return ["forest-crane", "mobile-crane-slings", "mobile-crane-rigid"]


def _scenario_body(name: str, data: st.DataObject) -> None:
    path = scenario_path(name)
    merged = tomllib.loads(load_scenario(name).text)  # the effective scenario, absolute paths, no extends
    crane_path = Path(merged["model"])
    crane = load_model_text(crane_path.read_text(encoding="utf-8"), source=str(crane_path))
    for _ in range(data.draw(st.integers(min_value=1, max_value=3), label="mutations")):
        if _paths(merged):
            _mutate_table(merged, data)
    try:
        text = tomli_w.dumps(merged)
    except (TypeError, ValueError):  # not representable as TOML (e.g. an integer beyond 64 bits): not an input
        return
    try:
        scenario = loads_scenario(text, base_dir=path.parent, name="fuzz.toml")
        build_system(scenario, crane if Path(scenario.model) == crane_path else None)
    except CranePinError as exc:
        assert "\n" not in str(exc), str(exc)


@pytest.mark.parametrize("name", _scenario_cases())
@DEFAULT
@given(data=st.data())
def test_mutated_scenario(name: str, data: st.DataObject) -> None:
    _scenario_body(name, data)


@pytest.mark.slow
@pytest.mark.parametrize("name", _scenario_cases())
@SLOW
@given(data=st.data())
def test_mutated_scenario_long(name: str, data: st.DataObject) -> None:
    _scenario_body(name, data)
