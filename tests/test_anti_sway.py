"""examples/anti_sway.py against the open loop: the swing-angle feedback on the slew rate ends on the shipped
profile's angle, leaves less swing after the slew than the shipped profile and than its own reference ramp driven
open loop (the feedback's share, apart from the slower ramp's), and keeps the drive loads within their
<crane:drive> limits.

Windows (the same for every run): "after the slew" starts where the controller's reference ramp ends; the loader's
swing along the tip's path and the forest crane's j6 swing are measured from one pendulum period 2 pi sqrt(L / g)
later, when a swing of damping ratio ~0.7 has lost its residual (exp(-2 pi zeta / sqrt(1 - zeta^2)) ~ 0.002 of it
per period) and an undamped open loop still keeps all of its own.
"""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest

import crane_pin
from crane_pin.model import load_model
from crane_pin.results import Results
from crane_pin.scenario import Scenario, load_scenario

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "anti_sway.py"
SLEW_ALONE = ['drives.z4.profile=[{type="hold"}]']
GRAVITY = 9.81  # [m/s^2]


def _example() -> ModuleType:
    spec = importlib.util.spec_from_file_location("anti_sway", EXAMPLE)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _runs(name: str, overrides: list[str], controller: Any, tmp_path: Path, *, ramp: bool) -> list[Results]:
    """The shipped profile open loop, the closed loop, and (``ramp``) the controller's reference ramp open loop."""
    cases = [("open", overrides, None), ("closed", overrides, controller)]
    if ramp:
        reference = controller.reference
        cases.append(("ramp", overrides + [
            f'drives.{controller.drive}.profile=[{{type="cycloidal", t0={reference.t0!r}, T={reference.T!r}, '
            f'delta={reference.delta!r}}}]'], None))
    return [crane_pin.simulate(load_scenario(name, sets), controller=ctrl, output=tmp_path / f"{label}.h5",
                               progress=False) for label, sets, ctrl in cases]


def _assert_loads_within_limits(scenario: Scenario, results: Results) -> None:
    for spec in load_model(scenario.model).tags.drives:
        load = results[f"drives/{spec.joint}/load"]
        assert spec.min_load <= load.min() and load.max() <= spec.max_load, (spec.joint, load.min(), load.max())


def _tangential(results: Results) -> np.ndarray:
    """The rope's angle along the boom tip's path [rad] (the swing the slew excites and the feedback damps)."""
    sway, psi = results["ropes/hoist/sway"], results["joints/psi1/position"]
    return -np.sin(psi) * sway[:, 0] + np.cos(psi) * sway[:, 1]


@pytest.mark.slow
def test_the_loader_slew_controller_ends_on_the_angle_with_5x_less_sway(tmp_path: Path) -> None:
    controller = _example().LoaderSlewAntiSway()
    open_loop, closed, ramp = _runs("mobile-crane", SLEW_ALONE, controller, tmp_path, ramp=True)
    target = open_loop["joints/psi1/position"][-1]
    assert target == pytest.approx(math.pi / 3, abs=1e-9)  # the shipped profile's slew angle
    assert abs(closed["joints/psi1/position"][-1] - target) < math.radians(1.0)

    after = controller.reference.t0 + controller.reference.T  # [s] 12: both slews have ended
    def sway(results: Results, t0: float) -> float:
        angles = results["ropes/hoist/sway"][results.time >= t0]
        return float(np.hypot(angles[:, 0], angles[:, 1]).max())
    assert sway(open_loop, after) >= 5.0 * sway(closed, after)  # measured 0.714 / 0.092 rad

    settled = after + 2.0 * math.pi * math.sqrt(closed["ropes/hoist/length"][0] / GRAVITY)
    def along_path(results: Results) -> float:
        return float(np.abs(_tangential(results)[results.time >= settled]).max())
    assert along_path(ramp) >= 5.0 * along_path(closed)  # measured 0.0996 / 0.0092 rad
    _assert_loads_within_limits(load_scenario("mobile-crane", SLEW_ALONE), closed)


def test_the_forest_slew_damper_ends_on_the_angle_and_damps_the_grapples_sideways_swing(tmp_path: Path) -> None:
    """forest-crane-nofriction: j6, the grapple's swing along the slew's path, keeps its residual open loop."""
    controller = _example().ForestSlewSwingDamper()
    open_loop, closed = _runs("forest-crane-nofriction", [], controller, tmp_path, ramp=False)
    assert abs(closed["joints/j1/position"][-1] - math.pi / 2) < math.radians(1.0)  # measured 0.13 deg

    settled = (controller.reference.t0 + controller.reference.T
               + 2.0 * math.pi * math.sqrt(controller.pendulum_length / GRAVITY))
    def amplitude(results: Results) -> float:
        return float(np.ptp(results["joints/j6/position"][results.time >= settled])) / 2.0
    # The shipped 6 s slew (3 j6 periods) leaves j6 swinging undamped; the slower ramp alone leaves 0.0149 rad
    # (docs/control.md: the feedback's own share here is 2.4x, what is left is the slow return of a 5 deg overshoot).
    assert amplitude(open_loop) >= 5.0 * amplitude(closed)  # measured 0.0531 / 0.0061 rad
    _assert_loads_within_limits(load_scenario("forest-crane-nofriction"), closed)
