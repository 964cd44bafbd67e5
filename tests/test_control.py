"""Controllers in the loop (crane_pin/control, docs/control.md): the hold, the limits, the restarts, bad input."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pytest

import crane_pin
from crane_pin.control import Session
from crane_pin.scenario import load_scenario

WINDOW = ("duration=2",)  # the boom's lift (cycloidal, t = 1..4 s) under way, the rest held
TIGHT = (*WINDOW, "solver.rtol=1e-9", "solver.atol=1e-11")  # the integrator's error below the hold's
RATE = 100.0  # [Hz]


class ProfileRates:
    """Commands every prescribed drive with the rate its scenario profile has at the next instant (feed-forward).

    Without max_acceleration the drive ramps its speed over the hold to the command: the drive's speed is then the
    profile's speed interpolated linearly between the instants, its position off the profile by at most
    max|d2q/dt2| h^2 / 8 (h = 1 / rate).
    """

    rate = RATE

    def __init__(self, scenario_name: str, overrides: tuple[str, ...] = WINDOW) -> None:
        scenario = load_scenario(scenario_name, overrides)
        self.profiles = {name: spec.profile(0.0) for name, spec in scenario.drives.items()
                         if spec.kind == "prescribed"}
        self.returned: list[tuple[float, dict[str, float]]] = []

    def __call__(self, t: float, sensors: Mapping[str, object]) -> dict[str, float]:
        commands = {name: profile(t + 1.0 / self.rate)[1] for name, profile in self.profiles.items()}
        self.returned.append((t, commands))
        return commands


@pytest.fixture(scope="module")
def open_loop() -> crane_pin.Results:
    return crane_pin.simulate("forest-crane", overrides=WINDOW)


@pytest.fixture(scope="module")
def closed_loop() -> tuple[crane_pin.Results, ProfileRates]:
    controller = ProfileRates("forest-crane")
    return crane_pin.simulate("forest-crane", overrides=WINDOW, controller=controller), controller


def test_profile_rates_reproduce_the_open_loop_run() -> None:
    """The profile's own rates as commands: the boom follows its profile to the hold's bound max|a| h^2 / 8, and
    the grapple's swing (j5) converges to the open-loop run at second order in h.

    Measured (bdf at rtol 1e-9): the swing within 7.3e-7 rad of the open-loop run at 100 Hz, 1.8e-7 at 200 Hz.
    At the scenario's rtol 1e-6 the integrator's error over the 200 restarts (~1e-5 rad) is larger than that.
    """
    open_loop = crane_pin.simulate("forest-crane", overrides=TIGHT)
    errors = {}
    for rate in (RATE, 2.0 * RATE):
        controller = ProfileRates("forest-crane")
        controller.rate = rate
        results = crane_pin.simulate("forest-crane", overrides=TIGHT, controller=controller)
        errors[rate] = {name: np.abs(results[name] - open_loop[name]).max()
                        for name in ("joints/j2/position", "joints/j5/position")}
    a_max = 2.0 * np.pi * 0.25 / 3.0**2  # [rad/s^2] peak of the cycloidal lift: 2 pi delta / T^2
    bound = a_max / RATE**2 / 8.0
    assert bound * 0.2 <= errors[RATE]["joints/j2/position"] <= bound * 1.05  # the hold is there, within its bound
    assert errors[RATE]["joints/j5/position"] < 1e-6
    for name in ("joints/j2/position", "joints/j5/position"):
        order = np.log2(errors[RATE][name] / errors[2.0 * RATE][name])
        assert 1.8 < order < 2.2, (name, order)


def test_recorded_commands_are_the_returned_ones(closed_loop) -> None:
    """Zero-order hold: at every output sample, control/commands/<drive> is the command of the last instant."""
    results, controller = closed_loop
    time = results["time"]
    instants = np.array([t for t, _ in controller.returned])
    assert len(instants) == 200
    which = np.searchsorted(instants, time + 1e-9, side="right") - 1
    for name in controller.profiles:
        returned = np.array([commands[name] for _, commands in controller.returned])
        np.testing.assert_array_equal(results[f"control/commands/{name}"], returned[which])
    assert results.dataset_attrs("control/commands/j4")["units"] == "m/s"
    assert results.dataset_attrs("control/commands/j2")["units"] == "rad/s"


def test_session_api_shares_the_run(open_loop) -> None:
    """A Session advanced in one piece without commands is the plain run, sample for sample."""
    session = Session("forest-crane", overrides=WINDOW)
    assert session.drives == {"j1": "rate", "j2": "rate", "j3": "rate", "j4": "rate", "j7": "rate"}
    load = session.sensors["drives/j2/load"]
    assert load == pytest.approx(open_loop["drives/j2/load"][0], rel=1e-12)
    assert session.sensor_units["drives/j2/load"] == "N m"
    session.advance(session.duration)
    results = session.finish()
    np.testing.assert_allclose(results["q"], open_loop["q"], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(results["control/sensors/drives/j2/load"], np.full(len(results), load))
