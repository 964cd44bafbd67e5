"""Load charts on the flexible supports (issue 18 item 3), cross-checked against the simulator's own equilibrium.

The flexible tipping load is the largest payload with a static equilibrium of the crane on its pads' and tires'
springs; simulate's static equilibrium (crane_pin/equilibrium.py, the whole multibody model) must find one just
below it and none just above.
"""

from __future__ import annotations

import numpy as np
import pytest

from crane_pin import cli
from crane_pin.charts import TIPPING_RESOLUTION, load_chart
from crane_pin.equilibrium import static_equilibrium
from crane_pin.errors import ScenarioError, SolverError
from crane_pin.model import load_model
from crane_pin.scenario import load_scenario
from crane_pin.simulate import build_system, simulate

G = 9.81  # [m/s^2] the scenario's gravity
CRANE = load_model(load_scenario("mobile-crane").model)


def _stands(mass: float, *overrides: str) -> bool:
    """Whether simulate's static equilibrium of the start pose exists with that payload on the rope."""
    system = build_system(load_scenario("mobile-crane", [f"load.mass={mass!r}", *overrides]), CRANE)
    try:
        static_equilibrium(system)
    except SolverError:
        return False
    return True


def _start_chart(*overrides: str) -> float:
    chart = load_chart("mobile-crane", {"psi1": [0.0]}, payloads=[0.0], overrides=list(overrides))
    return float(chart.tipping_load.reshape(-1)[0])


def test_the_start_pose_tips_where_simulate_finds_no_equilibrium() -> None:
    """The issue's start pose (lift 0.827, fold 0.209, z4 0, psi1 0): simulate stands at 10,500 kg and not at
    10,750; the flexible chart's tipping load lies in that bracket (rigid statics over-states it: 11,657 kg)."""
    tipping = _start_chart("initial.q.z4=0.0")
    assert _stands(10500.0, "initial.q.z4=0.0") and not _stands(10750.0, "initial.q.z4=0.0")
    assert 10500.0 <= tipping <= 10750.0
    rigid = load_chart("mobile-crane", {"psi1": [0.0]}, payloads=[0.0], overrides=["initial.q.z4=0.0"],
                       supports="rigid")
    assert float(rigid.tipping_load.reshape(-1)[0]) == pytest.approx(11657.157, abs=0.01)


def test_the_shipped_start_pose_agrees_with_simulate_to_a_quarter_percent() -> None:
    """The shipped start (z4 = 1.0 m): simulate's equilibrium exists 20 kg below the chart's tipping load and not
    20 kg above it (two solvers of the same statics: the whole multibody Newton and the chart's batched one)."""
    tipping = _start_chart()
    assert _stands(tipping - 20.0) and not _stands(tipping + 20.0 + TIPPING_RESOLUTION)


def test_held_drives_sit_at_their_start_values_and_the_springs_carry_the_weight() -> None:
    """Drives off the grid are held where the assembled start puts them (the fold cylinder at 0.208963 m, so the
    knuckle closes at psi3 = -0.6 rad); the flexible support forces carry the crane and the payload (sum f_z = W);
    the first pad lifts off before the crane tips, close to where the linear split on the same springs says."""
    crane_mass = sum(float(inertia.mass) for inertia in CRANE.pin_model.inertias)
    masses = [0.0, 3000.0]
    chart = load_chart("mobile-crane", {"psi1": [0.0, 0.5]}, payloads=masses)
    psi3 = chart.dependent_names.index("psi3")
    np.testing.assert_allclose(chart.dependent[:, psi3], -0.6, atol=1e-9)
    for mass in masses:
        forces = chart.support_forces(mass)
        np.testing.assert_allclose(forces[..., 2].sum(axis=-1), (crane_mass + mass) * G, rtol=1e-8)
        np.testing.assert_allclose(forces[..., :2].sum(axis=-2), 0.0, atol=1e-7 * crane_mass * G)
    assert np.all(chart.liftoff_load < chart.tipping_load)
    rigid = load_chart("mobile-crane", {"psi1": [0.0, 0.5]}, payloads=masses, supports="rigid")
    np.testing.assert_allclose(chart.liftoff_load, rigid.liftoff_load, rtol=0.02)
    assert np.all(chart.tipping_load < rigid.tipping_load)  # the springs let it lean out over its tipping line


def test_fold_cylinder_start_value_is_the_assembled_one() -> None:
    """The fold cylinder's start value is the stroke that closes its loop at psi3 = -0.6 rad, 0.208963 m."""
    from crane_pin.charts import _drive_starts

    scenario = load_scenario("mobile-crane")
    starts = _drive_starts(CRANE, scenario)
    assert starts["fold_stroke"] == pytest.approx(0.208963, abs=5e-7)
    assert starts["fold_stroke"] == pytest.approx(build_system(scenario, CRANE).q_ref[CRANE.joints["fold_stroke"]
                                                                                          .idx_q], abs=1e-12)


def test_a_start_past_the_tipping_load_is_one_line_naming_both(capsys: pytest.CaptureFixture[str]) -> None:
    """load.mass = 9000 kg at the shipped start: one line, exit 2, with the payload and the pose's tipping load."""
    tipping = _start_chart()
    with pytest.raises(ScenarioError) as caught:
        simulate("mobile-crane", overrides=["load.mass=9000"])
    assert "mass=9000 kg" in str(caught.value) and f"{tipping:.0f} kg" in str(caught.value)
    assert cli.main(["simulate", "mobile-crane", "--set", "load.mass=9000", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "exceeds the tipping load of the start pose" in err[0] and "9000" in err[0]
