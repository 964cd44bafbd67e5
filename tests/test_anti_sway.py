"""examples/anti_sway.py on the loader crane's slew alone (the telescope held): the swing-angle feedback on the slew
rate ends at the shipped profile's angle, leaves at least 5x less sway than the open-loop profile, and keeps the
drive loads within their <crane:drive> limits."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

import crane_pin
from crane_pin.model import load_model
from crane_pin.results import Results
from crane_pin.scenario import load_scenario

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "anti_sway.py"
SLEW_ALONE = ['drives.z4.profile=[{type="hold"}]']
AFTER = 14.0  # [s]: both slews have ended (open loop at 9 s, the controller's reference at 12 s)


def _example() -> object:
    spec = importlib.util.spec_from_file_location("anti_sway", EXAMPLE)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _sway_amplitude(results: Results) -> float:
    """The largest angle of the rope to the vertical after both slews have ended [rad]."""
    sway = results["ropes/hoist/sway"][results.time >= AFTER]
    return float(np.hypot(sway[:, 0], sway[:, 1]).max())


@pytest.mark.slow
def test_the_loader_slew_controller_ends_on_the_angle_with_5x_less_sway(tmp_path: Path) -> None:
    scenario = load_scenario("mobile-crane", SLEW_ALONE)
    open_loop = crane_pin.simulate(scenario, output=tmp_path / "open.h5", progress=False)
    closed = crane_pin.simulate(scenario, controller=_example().LoaderSlewAntiSway(),  # type: ignore[attr-defined]
                                output=tmp_path / "closed.h5", progress=False)
    target = open_loop["joints/psi1/position"][-1]
    assert target == pytest.approx(math.pi / 3, abs=1e-9)  # the shipped profile's slew angle
    assert abs(closed["joints/psi1/position"][-1] - target) < math.radians(1.0)
    assert _sway_amplitude(open_loop) >= 5.0 * _sway_amplitude(closed)
    limits = {spec.joint: spec for spec in load_model(scenario.model).tags.drives}
    for drive, spec in limits.items():
        load = closed[f"drives/{drive}/load"]
        assert load.max() <= spec.max_load and load.min() >= spec.min_load, drive
