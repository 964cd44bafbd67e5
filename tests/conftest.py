"""Shared fixtures: inline models and scenarios written into a temporary directory, and the shipped forest crane."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from crane_pin.model import shipped_model_path
from crane_pin.scenario import Scenario, load_scenario

STANDARD_GRAVITY = 9.81  # [m/s^2], the scenarios' gravity (0, 0, -9.81)
# Scenarios whose systems use every kind of kernel: friction and springs, none, loops with pads and a rope, a free
# body, slings.
KERNEL_SCENARIOS = ("forest-crane", "forest-crane-nofriction", "mobile-crane", "mobile-crane-rigid",
                    "mobile-crane-slings")


@pytest.fixture(scope="session", autouse=True)
def compiled_kernels() -> None:
    """Compile (or load) the dynamics kernels once, before any test: the CLI's processes then load them from the
    cache, and no test's output carries the first run's compile notice (CI starts from a cold cache)."""
    from crane_pin.simulate import build_system

    for name in KERNEL_SCENARIOS:
        build_system(load_scenario(name))

CaseWriter = Callable[..., Scenario]


def pendulum_urdf(*, mass: float, com: float, inertia: float, axis: str = "0 1 0", com_xyz: str | None = None) -> str:
    """A single revolute link on a fixed base: pivot at the world origin, CoG at ``com`` [m] below it at q = 0.

    Args:
        mass: Link mass [kg].
        com: Distance c of the CoG from the pivot [m].
        inertia: Principal moment of inertia about the CoG, the same about every axis [kg m^2].
        axis: Joint axis in the joint frame.
        com_xyz: CoG position in the link frame [m] (default: ``0 0 -com``, hanging down at q = 0).

    Returns:
        The URDF text (a root link ``ground`` fixed to the world, the joint ``swing``, the link ``bob``).
    """
    xyz = com_xyz if com_xyz is not None else f"0 0 {-com!r}"
    return f"""<?xml version="1.0"?>
<robot name="pendulum" xmlns:crane="https://crane-pin.org/urdf">
  <link name="ground"/>
  <link name="bob">
    <inertial>
      <origin xyz="{xyz}" rpy="0 0 0"/>
      <mass value="{mass!r}"/>
      <inertia ixx="{inertia!r}" iyy="{inertia!r}" izz="{inertia!r}" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <joint name="swing" type="revolute">
    <parent link="ground"/>
    <child link="bob"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="{axis}"/>
    <limit lower="-10" upper="10" effort="1e6" velocity="100"/>
  </joint>
  <crane:base link="ground" type="fixed"/>
</robot>
"""


@pytest.fixture(scope="session")
def forest_urdf_path() -> Path:
    """The shipped forest crane URDF."""
    return shipped_model_path("forest_crane")


@pytest.fixture(scope="session")
def forest_urdf_text(forest_urdf_path: Path) -> str:
    """The text of the shipped forest crane URDF."""
    return forest_urdf_path.read_text(encoding="utf-8")


@pytest.fixture(scope="session")
def write_case(tmp_path_factory: pytest.TempPathFactory) -> CaseWriter:
    """A function ``write(urdf, scenario, name="case", files=None) -> Scenario``.

    It writes the URDF text as ``model.urdf`` and the scenario TOML as ``<name>.toml`` (which should say
    ``model = "model.urdf"``) into a fresh directory, plus any ``files`` (name -> text), and loads the scenario.
    """

    def write(urdf: str, scenario: str, name: str = "case", files: dict[str, str] | None = None) -> Scenario:
        directory = tmp_path_factory.mktemp(name)
        (directory / "model.urdf").write_text(urdf, encoding="utf-8")
        for file_name, text in (files or {}).items():
            (directory / file_name).write_text(text, encoding="utf-8")
        path = directory / f"{name}.toml"
        path.write_text(scenario, encoding="utf-8")
        return load_scenario(path)

    return write
