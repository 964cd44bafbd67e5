"""``crane-pin info``: the drive capacities with their units and the supports' friction coefficients, as printed,
equal the values of the URDF's ``<crane:drive>`` and ``<crane:support>`` tags (read here with ElementTree)."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from crane_pin.info import describe, describe_model
from crane_pin.model import load_model_text, shipped_model_path

CRANE = "{https://crane-pin.org/urdf}"
SUPPORT_MU_DOCUMENTED = 0.6  # [-] docs/contact.md and docs/urdf-tags.md: the default mu of <crane:support>
CAPACITY = re.compile(r"^    (\S+) \((\w+)\): max_load (\S+) (N m|N), min_load (\S+) (N m|N)$", re.MULTILINE)
SUPPORT = re.compile(r"^    (\S+): \S+ at .* N s/m(, unilateral, mu (\S+))?$", re.MULTILINE)

ARM = """<robot name="arm" xmlns:crane="https://crane-pin.org/urdf">
  <link name="base"/>
  <link name="boom"><inertial><origin xyz="1 0 0"/><mass value="50"/>
    <inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="ram"><inertial><origin xyz="0 0 0"/><mass value="5"/>
    <inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="lift" type="revolute"><parent link="base"/><child link="boom"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="1e5" velocity="1"/></joint>
  <joint name="stroke" type="prismatic"><parent link="boom"/><child link="ram"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="1" effort="1e5" velocity="1"/></joint>
  <crane:base link="base" type="floating"/>
  <crane:support name="pad" link="base" xyz="0 0 -0.1" stiffness="1e6 1e6 1e7" damping="1e3 1e3 1e4"
    unilateral="true" mu="0.35"/>
  <crane:support name="tire" link="base" xyz="1 0 -0.1" stiffness="1e5 1e5 1e6" damping="1e3 1e3 1e4"
    unilateral="true"/>
  <crane:support name="pin" link="base" xyz="-1 0 -0.1" stiffness="1e5 1e5 1e6" damping="1e3 1e3 1e4"/>
  <crane:drive joint="lift" max_load="1.25e4"/>
  <crane:drive joint="stroke" max_load="3.5e5" min_load="-1.75e5"/>
</robot>"""


def _expected(urdf: str) -> tuple[dict[str, tuple[str, float, float, str]], dict[str, float | None]]:
    """From the URDF text: joint -> (type, max_load, min_load, unit) and support -> mu (None if bilateral)."""
    root = ET.fromstring(urdf)
    kinds = {joint.get("name"): joint.get("type") for joint in root.iter("joint")}
    drives = {}
    for drive in root.iter(f"{CRANE}drive"):
        joint, high = str(drive.get("joint")), float(str(drive.get("max_load")))
        low = float(drive.get("min_load", -high))
        kind = str(kinds[joint])
        drives[joint] = (kind, high, low, "N" if kind == "prismatic" else "N m")
    supports: dict[str, float | None] = {}
    for support in root.iter(f"{CRANE}support"):
        unilateral = support.get("unilateral", "false") == "true"
        supports[str(support.get("name"))] = float(support.get("mu", SUPPORT_MU_DOCUMENTED)) if unilateral else None
    return drives, supports


def _printed(text: str) -> tuple[dict[str, tuple[str, float, float, str]], dict[str, float | None]]:
    """From the info text: the same two tables."""
    drives = {}
    for joint, kind, high, unit_high, low, unit_low in CAPACITY.findall(text):
        assert unit_high == unit_low
        drives[joint] = (kind, float(high), float(low), unit_high)
    supports = {name: float(mu) if mu else None for name, _, mu in SUPPORT.findall(text)}
    return drives, supports


def _assert_same(printed: tuple[dict, dict], expected: tuple[dict, dict]) -> None:
    (drives, supports), (want_drives, want_supports) = printed, expected
    assert drives.keys() == want_drives.keys()
    for joint, (kind, high, low, unit) in want_drives.items():
        assert drives[joint][0] == kind and drives[joint][3] == unit
        assert drives[joint][1] == pytest.approx(high, rel=1e-6)  # printed to 6 significant digits
        assert drives[joint][2] == pytest.approx(low, rel=1e-6)
    assert supports.keys() == want_supports.keys()
    for name, mu in want_supports.items():
        assert supports[name] == (None if mu is None else pytest.approx(mu, rel=1e-6))


def test_info_prints_the_drive_capacities_and_mu_of_an_inline_model() -> None:
    """Explicit and default mu, min_load given and defaulted to -max_load, a prismatic [N] and a revolute [N m]
    drive; a bilateral support has no mu."""
    text = describe_model(load_model_text(ARM))
    printed = _printed(text)
    _assert_same(printed, _expected(ARM))
    assert printed[0]["lift"] == ("revolute", 1.25e4, -1.25e4, "N m")
    assert printed[0]["stroke"] == ("prismatic", 3.5e5, -1.75e5, "N")
    assert printed[1] == {"pad": 0.35, "tire": SUPPORT_MU_DOCUMENTED, "pin": None}
    assert "drive capacities (2, <crane:drive>):" in text


@pytest.mark.parametrize("name", ["mobile_crane", "forest_crane"])
def test_info_of_a_shipped_model_matches_its_urdf(name: str) -> None:
    urdf = shipped_model_path(name).read_text(encoding="utf-8")
    expected = _expected(urdf)
    assert expected[0]  # the shipped cranes rate their drives
    _assert_same(_printed(describe(name)), expected)


def test_info_of_a_scenario_shows_its_model_capacities() -> None:
    """`crane-pin info mobile-crane` (a scenario) includes its model's capacities."""
    urdf = shipped_model_path("mobile_crane").read_text(encoding="utf-8")
    _assert_same(_printed(describe("mobile-crane")), _expected(urdf))


def test_info_of_a_results_file_describes_the_run_and_its_datasets(tmp_path: Path) -> None:
    """`crane-pin info RUN.h5`: the run's sample count and span (0.05 s at 1 kHz: 51 samples), its solver statistics as
    stored, every dataset with the shape and unit the file holds; an interrupted run says where it stopped. A results
    file used to be read as a TOML scenario ("'utf-8' codec can't decode byte 0x89")."""
    import numpy as np

    from crane_pin.results import Results
    from crane_pin.simulate import simulate

    path = tmp_path / "run.h5"
    results = simulate("forest-crane", overrides=["duration=0.05"], output=path)
    text = describe(str(path))
    lines = text.splitlines()
    stats = results.attrs["solver_stats"]
    assert lines[0].startswith(f"results {path}: scenario 'forest-crane', model ")
    assert lines[1] == "  complete: 51 samples, t = 0 .. 0.05 s"
    assert lines[2].startswith(f"  solver bdf: {stats['steps']} steps, {stats['evaluations']} evaluations, ")
    assert f"  datasets ({len(results.names())}):" in lines
    listed = {line.split()[0]: line for line in lines if line.startswith("    ")}
    assert sorted(listed) == results.names()
    assert listed["q"] == f"    q (51, {results['q'].shape[1]}) [-, m, rad]"  # base quaternion, position, joints
    assert listed["drives/j4/load"] == "    drives/j4/load (51,) [N]"
    assert listed["time"] == "    time (51,) [s]"
    stopped = Results({"time": np.linspace(0.0, 0.01, 11), "q": np.zeros((11, 2))},
                      {"complete": False, "stopped": "interrupted at t=0.01 s", "scenario_name": "x"})
    stopped.write(tmp_path / "stopped.h5")
    assert describe(str(tmp_path / "stopped.h5")).splitlines()[1] == (
        "  incomplete: 11 samples, t = 0 .. 0.01 s; stopped: interrupted at t=0.01 s")
