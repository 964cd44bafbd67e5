"""Any URDF loads: the reference robots of example-robot-data, read offline from the installed package."""

from __future__ import annotations

from pathlib import Path

import example_robot_data as erd
import numpy as np
import pinocchio as pin
import pytest
from example_robot_data.robots_loader import DoublePendulumLoader, UR5Loader

from crane_pin.model import load_model

ROBOTS = [UR5Loader, DoublePendulumLoader]


def _urdf(loader: type) -> Path:
    root = Path(erd.getModelPath(f"{loader.path}/{loader.urdf_subpath}/{loader.urdf_filename}"))
    return root / loader.path / loader.urdf_subpath / loader.urdf_filename


@pytest.mark.parametrize("loader", ROBOTS, ids=lambda loader: loader.path)
def test_reference_robots_load_like_pinocchio_loads_them(loader: type) -> None:
    """Same DOFs, total mass and mass matrix at a random configuration as example-robot-data's own loader."""
    crane = load_model(_urdf(loader))
    reference = loader().robot.model
    assert (crane.pin_model.nq, crane.pin_model.nv) == (reference.nq, reference.nv)
    assert crane.total_mass == pytest.approx(sum(i.mass for i in reference.inertias), rel=1e-12)
    q = pin.randomConfiguration(reference, -np.ones(reference.nq), np.ones(reference.nq))
    ours = pin.crba(crane.pin_model, crane.pin_model.createData(), q)
    theirs = pin.crba(reference, reference.createData(), q)
    assert np.allclose(ours, theirs, rtol=1e-12, atol=1e-12)
    assert not crane.floating and not crane.tags.supports  # a plain URDF: no crane elements
    assert len(crane.visual_model.geometryObjects) > 0  # its meshes were found offline


def test_double_pendulum_simulates_with_energy_conserved(tmp_path: Path) -> None:
    """A plain URDF through the whole pipeline: the double pendulum released at rest conserves its energy, the part
    its URDF joint damping dissipates included."""
    from crane_pin.simulate import simulate

    scenario = tmp_path / "pendulum.toml"
    scenario.write_text(
        f'model = "{_urdf(DoublePendulumLoader)}"\nduration = 1.0\noutput_rate = 100.0\n'
        '[initial]\nmode = "explicit"\n[initial.q]\n'
        + "".join(f"{name} = 0.7\n" for name in load_model(_urdf(DoublePendulumLoader)).joints)
        + '[solver]\nmethod = "dop853"\nrtol = 1e-11\natol = 1e-13\n',
        encoding="utf-8",
    )
    results = simulate(scenario)
    # the URDF's <dynamics damping="0.05"> is joint damping: what it takes out is the dissipated energy
    total = results["energy/kinetic"] + results["energy/potential"] + results["energy/dissipated"]
    assert np.max(results["energy/kinetic"]) > 0.1  # [J]: it swings
    assert results["energy/dissipated"][-1] > 1e-3 * np.max(results["energy/kinetic"])  # the damping acts
    assert np.max(np.abs(total - total[0])) < 1e-8 * np.max(results["energy/kinetic"])
