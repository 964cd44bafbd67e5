"""Controllers in the loop (crane_pin/control, docs/control.md): the hold, the limits, the restarts, bad input."""

from __future__ import annotations

import signal
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pytest
from conftest import STANDARD_GRAVITY, CaseWriter, pendulum_urdf

import crane_pin
from crane_pin.cli import main
from crane_pin.control import ProfileRates, Session
from crane_pin.errors import ControlError, ScenarioError
from crane_pin.plots import figures
from crane_pin.results import Results
from crane_pin.scenario import Scenario, loads_scenario
from crane_pin.simulate import SimulationInterrupted
from crane_pin.viewer.page import default_plots

WINDOW = ("duration=2",)  # the boom's lift (cycloidal, t = 1..4 s) under way, the rest held
TIGHT = (*WINDOW, "solver.rtol=1e-9", "solver.atol=1e-11")  # the integrator's error below the hold's
RATE = 100.0  # [Hz]


def _profile_rates(rate: float = RATE) -> ProfileRates:
    return ProfileRates("forest-crane", rate, WINDOW)


@pytest.fixture(scope="module")
def open_loop() -> crane_pin.Results:
    return crane_pin.simulate("forest-crane", overrides=WINDOW)


@pytest.fixture(scope="module")
def closed_loop() -> tuple[crane_pin.Results, ProfileRates]:
    controller = _profile_rates()
    return crane_pin.simulate("forest-crane", overrides=WINDOW, controller=controller), controller


def test_profile_rates_reproduce_the_open_loop_run() -> None:
    """The profile's own rates as commands: the boom follows its profile to the hold's bound max|a| h^2 / 8, and
    the grapple's swing (j5) converges to the open-loop run at second order in h.

    Measured at rtol 1e-9: the swing within 7.3e-7 rad of the open-loop run at 100 Hz, 1.8e-7 at 200 Hz; the
    integrator's own error (radau against bdf) 2.7e-10 rad. At the scenario's rtol 1e-6 the integrator's error over
    the restarts is of the order of the hold's.
    """
    open_loop = crane_pin.simulate("forest-crane", overrides=TIGHT)
    errors = {}
    for rate in (RATE, 2.0 * RATE):
        controller = _profile_rates(rate)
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


def test_rates_linear_between_the_instants_reproduce_the_open_loop_run_to_the_integrators_error(
    tmp_path: Path,
) -> None:
    """The boom lifted at a constant acceleration (a table of q = a t^2 / 2, cubic: its rate is linear in t), the
    other drives held: the drive's ramp over each hold is then exactly the profile, and the controlled run (radau)
    is the open-loop run of the same method to the integrator's error, far inside the error between two methods.

    Measured at the scenario's rtol 1e-6: the boom to 1e-16 rad; the grapple's swing j5 within 7.0e-9 rad of radau's
    open-loop run, which is 1.8e-7 rad from bdf's; the boom's drive load within 0.017 N m (bdf-radau: 0.88 N m).
    """
    times = np.linspace(0.0, 2.5, 26)
    np.savetxt(tmp_path / "lift.csv", np.column_stack([times, 0.05 * times**2]), delimiter=",",
               header="time,value", comments="")
    overrides = ("duration=2", f'drives.j2.profile=[{{type="table", file="{tmp_path / "lift.csv"}", '
                 'interpolation="cubic"}]')
    bdf = crane_pin.simulate("forest-crane", overrides=overrides)
    radau = crane_pin.simulate("forest-crane", overrides=overrides, method="radau")
    closed = crane_pin.simulate("forest-crane", overrides=overrides,
                                controller=ProfileRates("forest-crane", RATE, overrides))
    assert closed.attrs["method"] == "radau"
    np.testing.assert_allclose(closed["joints/j2/position"], 0.35 + 0.05 * closed["time"] ** 2, rtol=0, atol=1e-12)
    for name in ("joints/j5/position", "joints/j6/position", "drives/j2/load", "points/seat/acceleration"):
        between_methods = np.abs(bdf[name] - radau[name]).max()
        control = np.abs(closed[name] - radau[name]).max()
        assert control <= 0.1 * between_methods + 1e-12, (name, control, between_methods)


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
    shown = [name for name in default_plots(results) if name.startswith("control/")]  # the replay page's panel
    assert shown == [f"control/commands/{name}" for name in ("j1", "j2", "j3", "j4", "j7")]
    drawn = figures(results)["control.png"]  # crane-pin plot: one axes per command, the drive's speed beside it
    assert len(drawn.axes) == 5
    lines = {line.get_label(): line for line in drawn.axes[1].get_lines()}
    np.testing.assert_array_equal(lines["command"].get_ydata(), results["control/commands/j2"])
    np.testing.assert_array_equal(lines["drive speed"].get_ydata(), results["joints/j2/velocity"])


def test_session_api_shares_the_run(open_loop) -> None:
    """A Session advanced in one piece without commands is the plain run, sample for sample (the scenario's bdf
    named: a commanded session would run it as radau)."""
    session = Session("forest-crane", overrides=WINDOW, method="bdf")
    assert session.drives == {"j1": "rate", "j2": "rate", "j3": "rate", "j4": "rate", "j7": "rate"}
    load = session.sensors["drives/j2/load"]
    assert load == pytest.approx(open_loop["drives/j2/load"][0], rel=1e-12)
    assert session.sensor_units["drives/j2/load"] == "N m"
    session.advance(session.duration)
    results = session.finish()
    np.testing.assert_allclose(results["q"], open_loop["q"], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(results["control/sensors/drives/j2/load"], np.full(len(results), load))


# --------------------------------------------------------------------------------------------------- the pendulum
MASS, COM, INERTIA = 2.0, 1.0, 0.01  # [kg], [m], [kg m^2]
PIVOT_INERTIA = INERTIA + MASS * COM**2  # [kg m^2] about the pivot
GRAVITY_MOMENT = MASS * STANDARD_GRAVITY * COM  # [N m] at 90 degrees
CONTROLLERS = '''
import math


class Step:
    """A rate step: 1 rad/s from t = 0 on."""

    rate = 100.0

    def __call__(self, t, sensors):
        return {"swing": 1.0}


class Fast:
    """A rate step beyond the speed limit."""

    rate = 100.0

    def __call__(self, t, sensors):
        return {"swing": 5.0}


class Torque:
    """Half the pendulum's gravity moment at 90 degrees, held."""

    rate = 100.0

    def __call__(self, t, sensors):
        return {"swing": 0.5 * 2.0 * 9.81 * 1.0}


class Servo:
    """A servo set-point 0.3 rad with a feed-forward rate 0.1 rad/s, held."""

    rate = 100.0

    def __call__(self, t, sensors):
        return {"swing": (0.3, 0.1)}


class Reads:
    """Reads the swing angle and commands a rate that depends on it."""

    rate = 50.0

    def __call__(self, t, sensors):
        return {"swing": 0.5 - sensors["joints/swing/position"]}


class Late:
    """A good rate until t = 0.05 s, then the bad command of its kind (the attribute ``bad``)."""

    rate = 100.0
    bad = None

    def __call__(self, t, sensors):
        if t >= 0.05 - 1e-9:
            return self.bad(sensors)
        return {"swing": 0.5}


class Raises(Late):
    def bad(self, sensors):
        raise RuntimeError("valve model diverged")


class ReturnsNan(Late):
    def bad(self, sensors):
        return {"swing": math.nan}


class UnknownDrive(Late):
    def bad(self, sensors):
        return {"slew": 0.1}


class WrongKind(Late):
    def bad(self, sensors):
        return {"swing": (0.1, 0.2)}


class ReadsTypo(Late):
    def bad(self, sensors):
        return {"swing": sensors["joints/swing/positon"]}


class NotAMapping(Late):
    def bad(self, sensors):
        return [0.1]
'''


def _pendulum(write_case: CaseWriter, drive: str, kind: str = "prescribed", control: str = "",
              name: str = "controlled", limits: str | None = None, solver: bool = True) -> Scenario:
    """The pendulum of conftest with the <crane:drive> tag ``drive`` and a drive of ``kind``, 0.3 s at 1 kHz.

    limits: the joint's URDF limit attributes instead of lower="-10" upper="10"; solver: radau at rtol 1e-10 (else
    the scenario's default solver).
    """
    urdf = pendulum_urdf(mass=MASS, com=COM, inertia=INERTIA).replace("</robot>", f"  {drive}\n</robot>")
    if limits is not None:
        urdf = urdf.replace('lower="-10" upper="10"', limits)
    gains = 'stiffness = 400.0\ndamping = 20.0\n' if kind == "flexible" else ""
    settings = '[solver]\nmethod = "radau"\nrtol = 1e-10\natol = 1e-12\n' if solver else ""
    return write_case(urdf, f"""
model = "model.urdf"
duration = 0.3
output_rate = 1000.0
[initial]
mode = "explicit"
[drives.swing]
kind = "{kind}"
{gains}profile = [{{ type = "hold" }}]
{settings}{control}""", name=name, files={"controllers.py": CONTROLLERS})


def _controller(scenario: Scenario, name: str) -> str:
    assert scenario.path is not None
    return f"{scenario.path.parent / 'controllers.py'}:{name}"


LIMITED = '<crane:drive joint="swing" max_load="1e4" max_rate="2.0" max_acceleration="5.0"/>'
A_MAX = 5.0  # [rad/s^2]


def test_a_rate_step_under_an_acceleration_limit_is_the_ramp_a_max_t(write_case: CaseWriter) -> None:
    """1 rad/s commanded from rest: the speed ramps at a_max to 1 rad/s (t = 0.2 s), then holds; the drive load
    is that of the pendulum's equation of motion, tau = I_O a + m g c sin(q)."""
    scenario = _pendulum(write_case, LIMITED)
    results = crane_pin.simulate(scenario, controller=_controller(scenario, "Step"))
    t = results["time"]
    reach = 1.0 / A_MAX
    np.testing.assert_allclose(results["joints/swing/velocity"], np.minimum(A_MAX * t, 1.0), atol=1e-12)
    position = np.where(t <= reach, 0.5 * A_MAX * t**2, 0.5 * A_MAX * reach**2 + (t - reach))
    np.testing.assert_allclose(results["joints/swing/position"], position, atol=1e-12)
    ramp = (t > 0.0) & (t < reach - 1e-9)
    expected = PIVOT_INERTIA * A_MAX + GRAVITY_MOMENT * np.sin(position)
    np.testing.assert_allclose(results["drives/swing/load"][ramp], expected[ramp], rtol=1e-8)
    np.testing.assert_array_equal(results["control/commands/swing"][1:], 1.0)


def test_a_rate_command_beyond_the_speed_limit_is_clipped(write_case: CaseWriter) -> None:
    """5 rad/s commanded, max_rate 2 rad/s: the speed ramps at a_max to 2 rad/s (t = 0.4 s > the run) ..."""
    scenario = _pendulum(write_case, LIMITED.replace('max_acceleration="5.0"', 'max_acceleration="50.0"'))
    results = crane_pin.simulate(scenario, controller=_controller(scenario, "Fast"))
    t = results["time"]
    np.testing.assert_allclose(results["joints/swing/velocity"], np.minimum(50.0 * t, 2.0), atol=1e-12)
    np.testing.assert_array_equal(results["control/commands/swing"][1:], 5.0)  # the command as returned


def test_without_an_acceleration_limit_the_speed_ramps_over_the_hold(write_case: CaseWriter) -> None:
    """No max_acceleration: the speed reaches the command at the next instant (10 ms at 100 Hz), linearly."""
    scenario = _pendulum(write_case, '<crane:drive joint="swing" max_load="1e4"/>')
    results = crane_pin.simulate(scenario, controller=_controller(scenario, "Step"))
    t = results["time"]
    np.testing.assert_allclose(results["joints/swing/velocity"], np.minimum(100.0 * t, 1.0), atol=1e-12)


def test_sensors_read_are_recorded_with_their_units(write_case: CaseWriter) -> None:
    """A 50 Hz controller reading the angle: control/sensors/joints/swing/position holds, at each output sample,
    the angle at the last instant, and the command is 0.5 rad/s minus it (no max_acceleration: ramps)."""
    scenario = _pendulum(write_case, '<crane:drive joint="swing" max_load="1e4"/>')
    results = crane_pin.simulate(scenario, controller=_controller(scenario, "Reads"))
    t, angle = results["time"], results["joints/swing/position"]
    last = np.minimum(np.floor(t * 50.0 + 1e-9), 14) / 50.0  # the latest instant (none at the run's end, 0.3 s)
    instants = np.searchsorted(t, last - 1e-9)  # the sample at it
    np.testing.assert_allclose(results["control/sensors/joints/swing/position"], angle[instants], atol=1e-12)
    np.testing.assert_allclose(results["control/commands/swing"], 0.5 - angle[instants], atol=1e-12)
    assert results.dataset_attrs("control/sensors/joints/swing/position")["units"] == "rad"


# --------------------------------------------------------------------------------------------------- bad input
def _run_cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    code = main(argv)
    return code, capsys.readouterr().err


BAD = {  # controller class: what the line names besides the controller and t
    "Raises": "raised RuntimeError: valve model diverged",
    "ReturnsNan": "'swing'=nan",
    "UnknownDrive": "'slew'=0.1: no such drive",
    "WrongKind": "'swing'=(0.1, 0.2): a rate drive takes",
    "NotAMapping": "commands=[0.1]: must be a mapping",
    "ReadsTypo": "raised KeyError: 'joints/swing/positon': no such sensor (close names: joints/swing/position",
}


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_controller_output_stops_the_run_with_one_line_and_keeps_the_samples(
    name: str, write_case: CaseWriter, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """At t = 0.05 s the controller goes bad: exit 2, one line naming the controller, t and the value, and the
    samples to t = 0.05 s in out.partial.h5 (complete = False), the drive having moved at 0.5 rad/s until then."""
    scenario = _pendulum(write_case, '<crane:drive joint="swing" max_load="1e4"/>', name=f"bad_{name}")
    out = tmp_path / "out.h5"
    spec = _controller(scenario, name)
    code, err = _run_cli(["simulate", str(scenario.path), "--no-progress", "-o", str(out), "--controller", spec],
                         capsys)
    assert code == 2, err
    lines = err.splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    for part in (f"controller {spec}", "t=0.05 s", BAD[name], "out.partial.h5"):
        assert part in lines[0], (part, lines[0])
    assert not out.exists()
    partial = Results.read(tmp_path / "out.partial.h5")
    assert not partial.attrs["complete"]
    np.testing.assert_allclose(partial["time"], np.arange(51) / 1000.0, atol=1e-12)
    t = partial["time"]
    position = np.where(t <= 0.01, 0.5 * 50.0 * t**2, 0.5 * 50.0 * 0.01**2 + 0.5 * (t - 0.01))  # ramp, then 0.5
    np.testing.assert_allclose(partial["joints/swing/position"], position, atol=1e-12)


def test_the_scenario_names_its_controller_and_rate(write_case: CaseWriter, tmp_path: Path,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    """[control] controller (relative to the scenario file) and rate = 20 Hz (over the class's 100 Hz): the speed
    ramps to 1 rad/s over the first hold, 50 ms."""
    scenario = _pendulum(write_case, '<crane:drive joint="swing" max_load="1e4"/>',
                         control='[control]\ncontroller = "controllers.py:Step"\nrate = 20.0\n', name="in_file")
    out = tmp_path / "out.h5"
    code, err = _run_cli(["simulate", str(scenario.path), "--no-progress", "-o", str(out)], capsys)
    assert code == 0, err
    results = Results.read(out)
    t = results["time"]
    np.testing.assert_allclose(results["joints/swing/velocity"], np.minimum(20.0 * t, 1.0), atol=1e-12)
    again = loads_scenario(str(results.attrs["scenario"]), base_dir=tmp_path)  # the run's scenario, elsewhere
    assert again.control == scenario.control and again.control is not None
    assert again.control.controller == f"{scenario.path.parent / 'controllers.py'}:Step"


@pytest.mark.parametrize(("control", "parts"), [
    ('controller = "missing.py:Step"', ("[control] controller=", "missing.py:Step'", "file not found")),
    ('controller = "controllers.py"', ("[control] controller='controllers.py'", "must be FILE.py:NAME")),
    ('controller = "controllers.py:Nothing"', ("controllers.py:Nothing", "has no 'Nothing'", "Step")),
    ('controller = "controllers.py:Step"\nrate = -5.0', ("[control] rate=-5.0", "must be > 0")),
    ('controller = "controllers.py:Step"\nrate = 300.0', ("rate=300 Hz", "must divide output_rate=1000 Hz")),
    ('rate = 50.0', ("[control] rate=50 Hz", "no controller")),
    ('controler = "controllers.py:Step"', ("[control] controler=", "did you mean 'controller'")),
])
def test_a_bad_control_table_is_one_line_with_exit_2(control: str, parts: tuple[str, ...], write_case: CaseWriter,
                                                      tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Each bad [control] key: exit 2, one line naming the file, the key and the value, nothing integrated."""
    try:
        scenario = _pendulum(write_case, '<crane:drive joint="swing" max_load="1e4"/>',
                             control=f"[control]\n{control}\n", name="bad_table")
    except ScenarioError as exc:  # found when the scenario is read (the CLI reads it too: same line)
        message = str(exc)
    else:
        code, err = _run_cli(["simulate", str(scenario.path), "--no-progress", "-o", str(tmp_path / "x.h5")],
                             capsys)
        assert code == 2 and len(err.splitlines()) == 1, err
        message = err
    for part in parts:
        assert part in message, (part, message)
    assert not (tmp_path / "x.partial.h5").exists()


@pytest.mark.parametrize("kind", ["force", "flexible"])
def test_force_and_servo_commands_enter_the_equation_of_motion(kind: str, write_case: CaseWriter) -> None:
    """A held torque F: I_O a = F - m g c sin(q). A held servo command (p, r): the drive load is
    k_d (p - q) + c_d (r - dq/dt), and I_O a = that load - m g c sin(q)."""
    scenario = _pendulum(write_case, "", kind=kind, name=f"held_{kind}")
    results = crane_pin.simulate(scenario, controller=_controller(scenario, "Torque" if kind == "force" else "Servo"))
    q, v, a = (results[f"joints/swing/{leaf}"][1:] for leaf in ("position", "velocity", "acceleration"))
    if kind == "force":
        load = np.full_like(q, 0.5 * GRAVITY_MOMENT)
        np.testing.assert_array_equal(results["control/commands/swing"][1:], load)
    else:
        load = 400.0 * (0.3 - q) + 20.0 * (0.1 - v)
        np.testing.assert_allclose(results["drives/swing/load"][1:], load, rtol=1e-9, atol=1e-9)
        np.testing.assert_array_equal(results["control/commands/swing"][1:], np.tile([0.3, 0.1], (len(q), 1)))
        assert results.dataset_attrs("control/commands/swing")["units"] == ["rad", "rad/s"]
    np.testing.assert_allclose(a * PIVOT_INERTIA, load - GRAVITY_MOMENT * np.sin(q), rtol=1e-8, atol=1e-8)
    assert np.ptp(q) > 0.05  # it moved


def test_ctrl_c_in_a_controlled_run_keeps_the_samples(write_case: CaseWriter) -> None:
    """Ctrl-C inside the controller at t = 0.05 s: SimulationInterrupted (SIGINT) with the samples to 0.05 s."""

    class CtrlC:
        rate = 100.0

        def __call__(self, t: float, sensors: Mapping[str, object]) -> dict[str, float]:
            if t >= 0.05 - 1e-9:
                raise KeyboardInterrupt
            return {"swing": 0.5}

    scenario = _pendulum(write_case, '<crane:drive joint="swing" max_load="1e4"/>', name="ctrl_c")
    with pytest.raises(SimulationInterrupted, match=r"^interrupted at t=0\.05 s") as stop:
        crane_pin.simulate(scenario, controller=CtrlC())
    assert stop.value.signum == signal.SIGINT
    np.testing.assert_allclose(stop.value.results["time"], np.arange(51) / 1000.0, atol=1e-12)
    np.testing.assert_array_equal(stop.value.results["control/commands/swing"][1:], 0.5)


def test_a_rate_command_past_the_joint_limit_stops_the_run(write_case: CaseWriter, tmp_path: Path,
                                                           capsys: pytest.CaptureFixture[str]) -> None:
    """Upper limit 0.1 rad, 1 rad/s commanded (the speed reaches it at 10 ms: q = 0.005 + (t - 0.01)): the hold
    from t = 0.1 s would end at 0.105 rad, so the run stops there, one line, exit 2, the samples to 0.1 s kept."""
    scenario = _pendulum(write_case, "", name="stroke", limits='lower="-1" upper="0.1"', solver=False)
    out = tmp_path / "out.h5"
    spec = _controller(scenario, "Step")
    code, err = _run_cli(["simulate", str(scenario.path), "--no-progress", "-o", str(out), "--controller", spec],
                         capsys)
    assert code == 2 and len(err.splitlines()) == 1, err
    for part in (f"controller {spec}: t=0.1 s", "command 'swing'=1.0", "to 0.105 by t=0.11 s",
                 "outside its limits [-1, 0.1]"):
        assert part in err, (part, err)
    partial = Results.read(tmp_path / "out.partial.h5")
    assert partial["time"][-1] == pytest.approx(0.1, abs=1e-12)
    assert partial["joints/swing/position"][-1] == pytest.approx(0.095, abs=1e-12)


def test_a_session_refuses_a_bad_command_and_goes_on(write_case: CaseWriter, tmp_path: Path) -> None:
    """Session.advance with a bad command: ControlError, nothing integrated; then a good piece integrates (the
    ramp to 1 rad/s over 0.1 s: q = 0.05 rad), and finish() before the duration writes the partial file."""
    scenario = _pendulum(write_case, '<crane:drive joint="swing" max_load="1e4"/>', name="session")
    session = Session(scenario, output=tmp_path / "out.h5")
    assert session.drives == {"swing": "rate"} and session.sensor_units["joints/swing/position"] == "rad"
    with pytest.raises(ControlError, match=r"^t=0 s: command 'swing'=nan: a rate drive takes"):
        session.advance(0.1, {"swing": float("nan")})
    assert session.t == 0.0
    assert session.sensors["joints/swing/position"] == 0.0
    session.advance(0.1, {"swing": 1.0})
    assert session.t == pytest.approx(0.1) and session.held == {"swing": 1.0}
    assert session.sensors["joints/swing/position"] == pytest.approx(0.05, abs=1e-12)
    assert session.sensors["joints/swing/velocity"] == pytest.approx(1.0, abs=1e-12)
    with pytest.raises(SimulationInterrupted, match=r"^finished at t=0\.1 s, before duration=0\.3 s") as stop:
        session.finish()
    partial = Results.read(stop.value.path)
    assert not partial.attrs["complete"] and len(partial) == 101
    np.testing.assert_allclose(partial["control/sensors/joints/swing/position"][-1], 0.05, atol=1e-12)
