"""The FMI 2.0 co-simulation export, run by a real importer (FMPy 0.3.32).

A doStep whose inputs change restarts the integrator at the communication point (a new input is a discontinuity:
Session.advance); one whose inputs leave every drive function as it was lets the scenario's multistep method (bdf)
go on with its history, so without inputs the FMU's run is the native run with the scenario's own solver. With
changing inputs, a fixed-step method whose step divides the communication step makes the restarts change nothing:
the FMU's run is the native run's, step for step, which is why the comparisons with inputs run rk4 (an adaptive
method would agree to its tolerance only). Agreement is asserted to 1e-6 of each signal's peak.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from test_cli import _assert_one_line_error, _run

fmpy = pytest.importorskip("fmpy")
pytest.importorskip("pythonfmu")

from fmpy.validation import validate_fmu  # noqa: E402

from crane_pin.results import Results  # noqa: E402

SCENARIO = "forest-crane-nofriction"
FIXED_STEP = ["--set", "solver.method=rk4", "--set", "solver.dt=1e-3"]  # [s]: 10 steps per communication step
STEP = 0.01  # [s], the communication step
DURATION = 1.0  # [s]


@pytest.fixture(scope="module")
def native(tmp_path_factory: pytest.TempPathFactory) -> Results:
    """``crane-pin simulate forest-crane-nofriction --set duration=1`` (rk4, dt = 1 ms)."""
    from crane_pin.cli import main

    path = tmp_path_factory.mktemp("native") / "native.h5"
    assert main(["simulate", SCENARIO, "--set", f"duration={DURATION}", *FIXED_STEP, "-o", str(path),
                 "--no-progress"]) == 0
    return Results.read(path)


@pytest.fixture(scope="module")
def fmu(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``crane-pin fmu forest-crane-nofriction -o crane.fmu`` with the telescope j4 as an input."""
    from crane_pin.cli import main

    path = tmp_path_factory.mktemp("fmu") / "crane.fmu"
    assert main(["fmu", SCENARIO, "-o", str(path), *FIXED_STEP, "--input", "j4", "--output", "drives/j4/load",
                 "joints/j4/position", "joints/j5/position", "--parameter", "payload.mass"]) == 0
    return path


def _native_at(results: Results, name: str, times: np.ndarray) -> np.ndarray:
    """The native samples at the FMU's communication points (both on the 1 ms output grid)."""
    index = np.rint(times * 1000.0).astype(int)
    assert np.allclose(results.time[index], times, atol=1e-12)
    return results[name][index]


def test_the_model_description_validates(fmu: Path) -> None:
    assert validate_fmu(str(fmu)) == []
    from fmpy import read_model_description

    description = read_model_description(str(fmu))
    names = {v.name: v for v in description.modelVariables}
    assert names["commands.j4"].causality == "input"
    assert names["drives.j4.load"].causality == "output" and names["drives.j4.load"].initial == "exact"
    assert names["payload.mass"].causality == "parameter" and float(names["payload.mass"].start) == 970.0


def test_without_inputs_the_scenario_s_own_solver_gives_the_native_run(tmp_path: Path) -> None:
    """``crane-pin fmu forest-crane-nofriction`` (its bdf) run by FMPy for 1 s against ``crane-pin simulate
    forest-crane-nofriction --set duration=1``: the same drive load (measured: 2e-14 of its peak)."""
    from crane_pin.cli import main

    native_path, fmu_path = tmp_path / "native.h5", tmp_path / "default.fmu"
    assert main(["simulate", SCENARIO, "--set", f"duration={DURATION}", "-o", str(native_path), "--no-progress"]) == 0
    assert main(["fmu", SCENARIO, "-o", str(fmu_path)]) == 0
    run = fmpy.simulate_fmu(str(fmu_path), stop_time=DURATION, output_interval=STEP)
    native = Results.read(native_path)
    assert native.attrs["method"] == "bdf"
    for name in ("drives/j4/load", "drives/j2/load", "joints/j5/position"):
        expected = _native_at(native, name, run["time"])
        assert np.abs(run[name.replace("/", ".")] - expected).max() <= 1e-6 * np.abs(native[name]).max(), name


def test_without_inputs_the_fmu_run_is_the_native_run(tmp_path: Path, native: Results) -> None:
    from crane_pin.cli import main

    path = tmp_path / "profiles.fmu"
    assert main(["fmu", SCENARIO, "-o", str(path), *FIXED_STEP]) == 0
    run = fmpy.simulate_fmu(str(path), stop_time=DURATION, output_interval=STEP)
    assert "drives.j4.load" in run.dtype.names and "joints.j2.position" in run.dtype.names  # the default outputs
    expected = _native_at(native, "drives/j4/load", run["time"])
    peak = np.abs(native["drives/j4/load"]).max()
    assert np.abs(run["drives.j4.load"] - expected).max() <= 1e-6 * peak


def test_an_input_table_of_commands_equals_the_same_commands_in_the_loop(fmu: Path, tmp_path: Path) -> None:
    """FMPy's input table (telescope rate steps on the communication grid) against a native run whose controller
    returns the same rates at the same instants: the FMU's doStep is the controller's hold.

    The drive's acceleration is discontinuous at an instant where the command steps (the new ramp starts) and one
    hold later (the ramp has reached the new rate and ends): the drive load has two values there, and which one a
    sample shows is the side on which the time falls after rounding (0.61 - 0.6 is 0.01 + 9e-18). At those four
    instants the runs are compared on the positions only (continuous); everywhere else on the load too."""
    import crane_pin
    from crane_pin.scenario import load_scenario

    table = np.array([(0.0, 0.0), (0.2, 0.0), (0.2, -0.1), (0.6, -0.1), (0.6, 0.05), (1.0, 0.05)],
                     dtype=[("time", float), ("commands.j4", float)])
    run = fmpy.simulate_fmu(str(fmu), stop_time=DURATION, output_interval=STEP, input=table)

    class TableRates:
        rate = 1.0 / STEP

        def __call__(self, t: float, sensors: object) -> dict[str, float]:
            return {"j4": -0.1 if 0.2 - 1e-9 <= t < 0.6 - 1e-9 else (0.05 if t >= 0.6 - 1e-9 else 0.0)}

    scenario = load_scenario(SCENARIO, [f"duration={DURATION}", "solver.method=rk4", "solver.dt=1e-3"])
    native = crane_pin.simulate(scenario, controller=TableRates(), output=tmp_path / "loop.h5", progress=False)
    steps = np.isin(np.rint(run["time"] * 1000.0), [200, 210, 600, 610])  # the load's jumps: t_k and t_k + h
    for name in ("drives/j4/load", "joints/j4/position", "joints/j5/position"):
        expected = _native_at(native, name, run["time"])
        peak = np.abs(native[name]).max()
        compared = ~steps if name == "drives/j4/load" else np.ones_like(steps)
        assert np.abs(run[name.replace("/", ".")] - expected)[compared].max() <= 1e-6 * peak, name
    # the telescope moved as commanded, each new rate reached linearly over its hold: sum of h (u_{n-1} + u_n) / 2
    rates = [TableRates()(k * STEP, {})["j4"] for k in range(round(DURATION / STEP))]
    moved = sum(STEP * (before + after) / 2.0 for before, after in zip([0.0, *rates[:-1]], rates, strict=True))
    assert run["joints.j4.position"][-1] - run["joints.j4.position"][0] == pytest.approx(moved, abs=1e-9)
    assert moved == pytest.approx(-0.1 * 0.4 + 0.05 * 0.4 + STEP * 0.1 / 2 - STEP * 0.15 / 2, abs=1e-12)


def test_an_fmpy_input_function_closing_the_loop_follows_the_discrete_law(fmu: Path) -> None:
    """A proportional telescope controller in FMPy: u_n = -K (q_n - q_ref), held over h. The drive reaches the
    commanded rate linearly over each hold (no acceleration limit), so exactly
    q_{n+1} = q_n + h (v_n + u_n) / 2, v_{n+1} = u_n."""
    from fmpy import extract, instantiate_fmu, read_model_description

    description = read_model_description(str(fmu))
    refs = {v.name: v.valueReference for v in description.modelVariables}
    unzipped = extract(str(fmu))
    slave = instantiate_fmu(unzipped, description)
    gain, target, steps = 4.0, 1.2, 60  # [1/s], [m]
    slave.setupExperiment(startTime=0.0, stopTime=steps * STEP)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    q = slave.getReal([refs["joints.j4.position"]])[0]
    q_expected, v_expected = q, 0.0
    t = 0.0
    for _ in range(steps):
        command = -gain * (q - target)
        slave.setReal([refs["commands.j4"]], [command])
        slave.doStep(currentCommunicationPoint=t, communicationStepSize=STEP)
        t += STEP
        q = slave.getReal([refs["joints.j4.position"]])[0]
        q_expected, v_expected = q_expected + STEP * (v_expected + command) / 2.0, command
        assert q == pytest.approx(q_expected, abs=1e-9)
    slave.terminate()
    slave.freeInstance()
    assert abs(q - target) < 0.1 * abs(1.5 - target)  # the loop converges (start at 1.5 m)


def test_a_parameter_changes_the_run(fmu: Path) -> None:
    """payload.mass = 0: the telescope carries only the jib's end: its drive load at rest falls (static balance)."""
    loaded = fmpy.simulate_fmu(str(fmu), stop_time=0.02, output_interval=STEP)
    light = fmpy.simulate_fmu(str(fmu), stop_time=0.02, output_interval=STEP, start_values={"payload.mass": 1.0})
    assert abs(light["drives.j4.load"][0]) < abs(loaded["drives.j4.load"][0])


def test_without_crane_pin_instantiate_fails_at_once_with_the_reason(fmu: Path) -> None:
    script = textwrap.dedent(f"""
        import importlib.abc, sys
        class NoCranePin(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path, target=None):
                if name == "crane_pin" or name.startswith("crane_pin."):
                    raise ModuleNotFoundError(f"No module named {{name!r}}")
        sys.meta_path.insert(0, NoCranePin())
        import fmpy
        messages = []
        try:
            fmpy.simulate_fmu({str(fmu)!r}, stop_time=0.1, debug_logging=True,
                              logger=lambda *args: messages.append(args[-1].decode()))
        except Exception as exc:
            print("failed:", exc)
        print("log:", *messages)
    """)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert "failed: Failed to instantiate model" in done.stdout
    assert "cannot import crane-pin in this Python" in done.stdout  # the tool's log
    lines = [line for line in done.stderr.splitlines() if "crane-pin" in line]
    assert len(lines) == 1 and "No module named 'crane_pin'" in lines[0], done.stderr


@pytest.mark.parametrize(("args", "parts"), [
    (["--input", "j9"], ["--input 'j9'", "no such drive"]),
    (["--output", "ropes/hoist/sway"], ["--output 'ropes/hoist/sway'", "no such sensor"]),
    (["--output", "drives/j4/load:3"], ["column 3 out of range"]),
    (["--parameter", "payload.mas"], ["'mas'"]),
    (["--parameter", "friction_set"], ["--parameter 'friction_set'", "not a number"]),
])
def test_bad_input_is_one_line_with_exit_2(args: list[str], parts: list[str], tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = _run(["fmu", SCENARIO, "-o", str(tmp_path / "x.fmu"), *args], capsys)
    _assert_one_line_error(code, err, *parts)
    assert not (tmp_path / "x.fmu").exists()


def test_an_output_path_that_cannot_be_written_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = _run(["fmu", SCENARIO, "-o", str(tmp_path / "missing" / "x.fmu")], capsys)
    _assert_one_line_error(code, err, "missing/x.fmu", "cannot write")
