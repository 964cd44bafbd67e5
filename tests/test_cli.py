"""The ``crane-pin`` command: one-line errors with exit code 2, the results file, CSV export, Ctrl-C."""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest
from conftest import STANDARD_GRAVITY, CaseWriter, pendulum_urdf

import crane_pin.simulate as simulate_module
from crane_pin.cli import main
from crane_pin.results import Results
from crane_pin.scenario import Scenario
from crane_pin.simulate import SimulationInterrupted, simulate

SHORT = 'duration = 0.01\nfriction_set = "none"\n'  # [s]


def _run(argv: Sequence[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """Run the CLI; an argparse exit counts as its exit code. Returns (code, stdout, stderr)."""
    try:
        code = main(list(argv))
    except SystemExit as stop:
        code = int(stop.code) if isinstance(stop.code, int) else 1
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _assert_one_line_error(code: int, err: str, *parts: str) -> str:
    """Exit code 2 and exactly one line on stderr that contains every part (file, element, value); returns it."""
    assert code == 2, err
    lines = err.splitlines()
    assert len(lines) == 1, err
    for part in parts:
        assert part in lines[0], (part, lines[0])
    assert "Traceback" not in err
    return lines[0]


def _urdf_variant(forest_urdf_text: str, old: str, new: str) -> str:
    assert forest_urdf_text.count(old) == 1, old
    return forest_urdf_text.replace(old, new)


def _scenario_file(directory: Path, text: str, name: str = "case") -> Path:
    path = directory / f"{name}.toml"
    path.write_text(text, encoding="utf-8")
    return path


# --------------------------------------------------------------------------------------------------- model errors
S3 = '<crane:support name="s3" link="platform"'
S2_STIFFNESS = 'name="s2" link="platform" xyz="-2.2 1.1 -0.4" stiffness="2e5 2e5 1.5e6"'
MODEL_ERRORS = {
    # case: (old, new, parts of the message besides the file)
    "unknown_support_link": (S3, '<crane:support name="s3" link="chassis"',
                             ('<crane:support name="s3">', "link='chassis'", "no such link")),
    "unknown_friction_joint": ('<crane:friction joint="j3"', '<crane:friction joint="j9"',
                               ('<crane:friction joint="j9">', "no such joint")),
    "negative_stiffness": (S2_STIFFNESS, S2_STIFFNESS.replace("2e5 2e5 1.5e6", "2e5 -1 1.5e6"),
                           ('<crane:support name="s2">', "stiffness='2e5 -1 1.5e6'", "must be >= 0")),
    "nan_stiffness": (S2_STIFFNESS, S2_STIFFNESS.replace("2e5 2e5 1.5e6", "2e5 nan 1.5e6"),
                      ('<crane:support name="s2">', "stiffness='2e5 nan 1.5e6'", "must be finite")),
}


@pytest.mark.parametrize("case", sorted(MODEL_ERRORS))
def test_bad_model_tag_is_one_line_with_exit_2(
    case: str, tmp_path: Path, forest_urdf_text: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """A scenario whose model has a bad <crane:*> tag: the message names the URDF file, the tag and the value."""
    old, new, parts = MODEL_ERRORS[case]
    urdf = tmp_path / "bad.urdf"
    urdf.write_text(_urdf_variant(forest_urdf_text, old, new), encoding="utf-8")
    scenario = _scenario_file(tmp_path, f'model = "bad.urdf"\n{SHORT}')
    code, _, err = _run(["simulate", str(scenario), "--no-progress", "-o", str(tmp_path / "out.h5")], capsys)
    _assert_one_line_error(code, err, str(urdf), *parts)
    assert not (tmp_path / "out.h5").exists()


def test_malformed_urdf_is_one_line_with_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A URDF that is not well-formed XML: the file and the place of the error (line, column)."""
    urdf = tmp_path / "broken.urdf"
    urdf.write_text('<robot name="broken"><link name="a"></robot>\n', encoding="utf-8")
    scenario = _scenario_file(tmp_path, f'model = "broken.urdf"\n{SHORT}')
    code, _, err = _run(["simulate", str(scenario), "--no-progress"], capsys)
    _assert_one_line_error(code, err, str(urdf), "malformed XML", "line 1, column 38")


# --------------------------------------------------------------------------------------------------- scenario errors
DRIVE_T = '[drives.j2]\nkind = "prescribed"\nprofile = [{{ type = "cycloidal", t0 = 1.0, T = {T}, delta = 0.25 }}]\n'
SCENARIO_ERRORS: dict[str, tuple[str, tuple[str, ...], tuple[str, ...]]] = {
    # case: (extra TOML, extra arguments, parts of the message besides the file)
    "unknown_key_in_file": ("durration = 3.0\n", (), ("durration=3.0", "unknown key", "'duration'")),
    "unknown_key_by_set": ("", ("--set", "solver.mehtod=rk4"), ("--set solver.mehtod=rk4", "[solver]", "unknown key")),
    "profile_T_negative": (DRIVE_T.format(T=-1.0), (), ("[drives.j2]", "profile[0].T=-1.0", "must be > 0")),
    "profile_T_zero": (DRIVE_T.format(T=0.0), (), ("[drives.j2]", "profile[0].T=0.0", "must be > 0")),
    "unknown_drive_joint": ('[drives.j12]\nkind = "prescribed"\nprofile = [{ type = "hold" }]\n', (),
                           ("[drives.j12]", "unknown joint 'j12'")),
    "unknown_method_in_file": ('[solver]\nmethod = "euler"\n', (), ("[solver]", "method='euler'")),
}


@pytest.mark.parametrize("case", sorted(SCENARIO_ERRORS))
def test_bad_scenario_is_one_line_with_exit_2(
    case: str, tmp_path: Path, forest_urdf_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A bad key, value or name in a scenario (or a --set override): the scenario file, the key and the value."""
    extra, arguments, parts = SCENARIO_ERRORS[case]
    scenario = _scenario_file(tmp_path, f'model = "{forest_urdf_path}"\n{SHORT}{extra}', name=case)
    code, _, err = _run(["simulate", str(scenario), "--no-progress", *arguments], capsys)
    _assert_one_line_error(code, err, f"{case}.toml", *parts)


def test_unknown_method_on_the_command_line_is_one_line(tmp_path: Path, forest_urdf_path: Path,
                                                        capsys: pytest.CaptureFixture[str]) -> None:
    """``crane-pin simulate --method euler``: one line naming the option and the value, exit code 2."""
    scenario = _scenario_file(tmp_path, f'model = "{forest_urdf_path}"\n{SHORT}')
    code, _, err = _run(["simulate", str(scenario), "--no-progress", "--method", "euler"], capsys)
    _assert_one_line_error(code, err, "--method", "euler")


# --------------------------------------------------------------------------------------------------- results
RATE = 500.0  # [Hz]


@pytest.fixture(scope="module")
def forest_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``crane-pin simulate forest-crane-nofriction`` for 0.02 s at 500 Hz (dopri), written to an HDF5 file."""
    out = tmp_path_factory.mktemp("cli") / "forest.h5"
    code = main(["simulate", "forest-crane-nofriction", "--no-progress", "--method", "dopri", "-o", str(out),
                 "--set", "duration=0.02", "--set", f"output_rate={RATE}"])
    assert code == 0
    return out


def test_simulate_writes_the_architecture_datasets(forest_file: Path) -> None:
    """The datasets of ARCHITECTURE.md with their shapes; the time grid k / output_rate; the legs carry m g."""
    with h5py.File(forest_file, "r") as h5:
        time = h5["time"][()]
        assert time.shape == (11,)
        np.testing.assert_array_equal(time, np.arange(11) / RATE)
        assert time[1] == 1.0 / RATE
        assert h5["q"].shape == (11, 14)  # free flyer 7 + 7 revolute/prismatic joints
        assert h5["v"].shape == (11, 13) and h5["a"].shape == (11, 13)
        for joint in ("j1", "j2", "j3", "j4", "j5", "j6", "j7"):
            assert h5[f"joints/{joint}/position"].shape == (11,)
            assert h5[f"joints/{joint}/reaction"].shape == (11, 6)
        for joint in ("j1", "j2", "j3", "j4", "j7"):
            assert h5[f"drives/{joint}/load"].shape == (11,)
        for kind in ("position", "velocity", "acceleration"):
            assert h5[f"points/seat/{kind}"].shape == (11, 3)
        assert h5["bodies/trunk/com_position"].shape == (11, 3)
        for kind in ("kinetic", "potential", "elastic", "dissipated"):
            assert h5[f"energy/{kind}"].shape == (11,)
        legs = sum(h5[f"supports/s{k}/force"][0] for k in range(1, 9))
        assert legs[2] == pytest.approx(11905.0 * STANDARD_GRAVITY, rel=1e-9)  # starts in static equilibrium
        np.testing.assert_array_equal(h5["joints/j2/position"][()], np.full(11, 0.35))  # held until t = 1 s
        assert "forest_crane" in h5.attrs["model"] or "forest_crane" in str(h5.attrs["model_source"])


def test_export_csv_round_trips_every_dataset(forest_file: Path, tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    """``crane-pin export --csv``: one column per scalar component, values equal to the datasets to the last bit."""
    out = tmp_path / "forest.csv"
    code, _, _ = _run(["export", str(forest_file), "--csv", str(out)], capsys)
    assert code == 0
    results = Results.read(forest_file)
    datasets, columns = results.csv_columns()
    with open(out, newline="", encoding="utf-8") as stream:
        header = next(csv.reader(stream))
    table = np.loadtxt(out, delimiter=",", skiprows=1, ndmin=2)
    assert header == columns
    assert datasets[0] == "time" and sorted(datasets) == sorted(results.names())
    assert table.shape == (len(results.time), len(columns))
    column = 0
    for name in datasets:
        block = results[name].reshape(len(results.time), -1)
        np.testing.assert_array_equal(table[:, column:column + block.shape[1]], block, err_msg=name)
        column += block.shape[1]
    assert column == len(columns)


# --------------------------------------------------------------------------------------------------- Ctrl-C
INTERRUPT_AT = 0.2  # [s] simulated time
PENDULUM_RATE = 100.0  # [Hz]


@pytest.fixture(scope="module")
def pendulum_scenario(write_case: CaseWriter) -> Scenario:
    """A pendulum released at 90 degrees, 0.5 s with RK4 at dt = 1 ms (deterministic steps)."""
    return write_case(pendulum_urdf(mass=2.0, com=1.0, inertia=0.01), f"""
model = "model.urdf"
duration = 0.5
output_rate = {PENDULUM_RATE!r}
[initial]
mode = "explicit"
q = {{ swing = {math.pi / 2!r} }}
[solver]
method = "rk4"
dt = 1e-3
""", name="interrupt")


class _CtrlC:
    """A progress callback that presses Ctrl-C once the simulated time reaches INTERRUPT_AT."""

    def __init__(self) -> None:
        self.at: float | None = None

    def __call__(self, t: float, steps: int) -> None:
        if t >= INTERRUPT_AT:
            self.at = t
            raise KeyboardInterrupt


def _expected_samples(t_stop: float) -> np.ndarray:
    """The sample times k / rate <= t_stop that the run had passed when it stopped [s]."""
    n = int(math.floor(t_stop * PENDULUM_RATE + 1e-9)) + 1
    return np.arange(n) / PENDULUM_RATE


def test_ctrl_c_keeps_what_was_computed(pendulum_scenario: Scenario) -> None:
    """The interrupted run raises SimulationInterrupted with the samples up to the stop, identical to the same
    samples of an uninterrupted run (fixed-step RK4 is deterministic)."""
    ctrl_c = _CtrlC()
    with pytest.raises(SimulationInterrupted, match=r"^interrupted at t=0\.2") as stop:
        simulate(pendulum_scenario, progress=ctrl_c)
    assert ctrl_c.at is not None and INTERRUPT_AT <= ctrl_c.at < INTERRUPT_AT + 1.5e-3
    partial = stop.value.results
    np.testing.assert_array_equal(partial.time, _expected_samples(ctrl_c.at))
    assert partial.time[-1] == pytest.approx(INTERRUPT_AT, abs=1e-12)
    assert not partial.attrs["complete"] and str(partial.attrs["stopped"]).startswith("interrupted")
    full = simulate(pendulum_scenario)
    n = len(partial.time)
    assert len(full.time) == 51 and n == 21
    for name in ("q", "v", "a", "energy/kinetic", "energy/potential"):
        np.testing.assert_array_equal(partial[name], full[name][:n], err_msg=name)


def test_ctrl_c_on_the_command_line_keeps_the_good_file_and_writes_the_partial_one(
    pendulum_scenario: Scenario, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """Through ``crane-pin simulate``: exit code 130, one line on stderr naming ``out.partial.h5``, the samples so far
    in that file (complete = False), and the complete ``out.h5`` of an earlier run untouched, byte for byte."""
    out = tmp_path / "out.h5"
    assert pendulum_scenario.path is not None
    code, _, _ = _run(["simulate", str(pendulum_scenario.path), "--no-progress", "-o", str(out)], capsys)
    assert code == 0
    good = out.read_bytes()
    real = simulate_module.simulate
    ctrl_c = _CtrlC()

    def interrupted(scenario: Any, **options: Any) -> Results:
        options["progress"] = ctrl_c
        return real(scenario, **options)

    monkeypatch.setattr(simulate_module, "simulate", interrupted)
    code, _, err = _run(["simulate", str(pendulum_scenario.path), "--no-progress", "-o", str(out)], capsys)
    assert code == 130
    partial_file = tmp_path / "out.partial.h5"
    assert len(err.splitlines()) == 1 and "interrupted" in err and str(partial_file) in err
    assert out.read_bytes() == good
    assert ctrl_c.at is not None
    partial = Results.read(partial_file)
    assert partial.attrs["complete"] is False
    np.testing.assert_array_equal(partial.time, _expected_samples(ctrl_c.at))
    assert partial["q"].shape == (len(partial.time), 1)
    assert partial["q"][0, 0] == math.pi / 2
    full = Results.read(out)
    assert full.attrs["complete"] is True and len(full.time) == 51
    np.testing.assert_array_equal(partial["q"], full["q"][: len(partial.time)])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.h5", "out.partial.h5"]  # no temporary file left


# --------------------------------------------------------------------------------------------------- issue 9 gaps
def test_csv_columns_are_named_by_joint_with_units(forest_file: Path, tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    """The CSV header names q by joint (``q/j2 [rad]``, not ``q[8]``) and carries every unit; the file's datasets
    carry them as the attribute ``units``."""
    out = tmp_path / "named.csv"
    code, _, _ = _run(["export", str(forest_file), "--csv", str(out)], capsys)
    assert code == 0
    with open(out, newline="", encoding="utf-8") as stream:
        header = next(csv.reader(stream))
    for column in ("time [s]", "q/root_joint/x [m]", "q/root_joint/qw [-]", "q/j2 [rad]", "q/j4 [m]",
                   "v/root_joint/rz [rad/s]", "v/j4 [m/s]", "a/j2 [rad/s^2]", "joints/j2/reaction/fx [N]",
                   "joints/j2/reaction/mz [N m]", "drives/j4/load [N]", "drives/j2/load [N m]",
                   "points/seat/acceleration/x [m/s^2]", "supports/s1/force/z [N]", "energy/kinetic [J]"):
        assert column in header, column
    assert not any("q[" in column for column in header)
    assert all(column.endswith("]") for column in header)  # every column has its unit
    with h5py.File(forest_file, "r") as h5:
        assert h5["energy/kinetic"].attrs["units"] == "J"
        assert list(h5["q"].attrs["units"])[:8] == ["m", "m", "m", "-", "-", "-", "-", "rad"]
        assert list(h5["q"].attrs["columns"])[7:9] == ["j1", "j2"]
        names: list[str] = []
        h5.visititems(lambda name, item: names.append(name) if isinstance(item, h5py.Dataset) else None)
        assert all("units" in h5[name].attrs for name in names)
    from crane_pin.simulate import simulate as run

    slings = run("mobile-crane-slings", overrides=["duration=0.002"])  # loops, ropes, loads, tires, stability
    assert [name for name in slings.names() if "units" not in slings.dataset_attrs(name)] == []
    assert slings.dataset_attrs("ropes/hoist/tension")["units"] == "N"
    assert slings.dataset_attrs("loops/lift_cylinder/force")["units"] == ["N", "N", "N", "N m", "N m", "N m"]


def test_info_counts_the_load_hook_and_slings(capsys: pytest.CaptureFixture[str]) -> None:
    """``info`` on a scenario names its load, hook and slings; its DOF count is that of the built System."""
    from crane_pin.scenario import load_scenario
    from crane_pin.simulate import build_system

    for name, added in (("mobile-crane", 3), ("mobile-crane-rigid", 6), ("mobile-crane-slings", 9)):
        code, out, _ = _run(["info", name], capsys)
        assert code == 0
        nv = build_system(load_scenario(name)).model.nv
        assert f"nv = {nv - added} (model) + {added} (load) = {nv}" in out, out
    assert "hook: point mass (3 DOF), 20 kg" in out and "4 slings" in out and "length 1.8 m, EA 5e+06 N" in out


@pytest.fixture(scope="module")
def driven_pendulum(write_case: CaseWriter) -> Scenario:
    """A pendulum swung by a prescribed drive: 90 degrees over 0.2..0.6 s, 1 s at 200 Hz."""
    return write_case(pendulum_urdf(mass=2.0, com=1.0, inertia=0.01), """
model = "model.urdf"
duration = 1.0
output_rate = 200.0
[initial]
mode = "explicit"
[drives.swing]
kind = "prescribed"
profile = [{ type = "cycloidal", t0 = 0.2, T = 0.4, delta = 1.5707963267948966 }]
[solver]
method = "radau"
rtol = 1e-9
atol = 1e-11
""", name="driven")


def test_loads_prints_its_cross_check(driven_pendulum: Scenario, tmp_path: Path,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    """``loads`` prints max |forward - inverse| (the attribute max_load_difference), far below the load itself."""
    out = tmp_path / "loads.h5"
    assert driven_pendulum.path is not None
    code, text, _ = _run(["loads", str(driven_pendulum.path), "-o", str(out)], capsys)
    assert code == 0
    results = Results.read(out)
    difference = results.attrs["max_load_difference"]
    largest = float(np.max(np.abs(results["drives/swing/load"])))
    assert f"max |forward - inverse| drive load difference {difference:.6g}" in text
    assert largest > 2.0 * STANDARD_GRAVITY * 1.0 * 0.5  # the swing lifts the 2 kg bob on its 1 m arm
    assert difference < 1e-6 * largest


def test_a_bad_set_value_is_blamed_on_the_option(driven_pendulum: Scenario, tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    assert driven_pendulum.path is not None
    code, _, err = _run(["simulate", str(driven_pendulum.path), "--set", "output_rate=-5", "-o",
                         str(tmp_path / "x.h5")], capsys)
    _assert_one_line_error(code, err, "--set output_rate=-5 (scenario ", "output_rate=-5: must be > 0")
    assert not err.startswith(f"crane-pin: error: {driven_pendulum.path}")


@pytest.mark.parametrize(("override", "problem"), [
    ("initial.q.j4=3", "[initial] q.j4=3.0: outside the limits [0, 2] of joint 'j4'"),
    ("drives.j9.kind=prescribed", "[drives.j9]: unknown joint 'j9'"),
    ("outputs.comfort_point=nosuch", "[outputs] comfort_point='nosuch': no such <crane:point>"),
    ('drives.j4.profile=[{type="linear",t0=0,rate=5}]',
     "[drives.j4] profile: reaches q=2.01 at t=0.102 s, outside the limits [0, 2]"),  # 1.5 m + 5 m/s t
    ("outputs.payload_body=load", "[outputs] payload_body='load': no such link"),
    ("solver.friction_loop=lagged", "[solver] friction_loop='lagged' with method='bdf'"),
])
def test_a_set_value_the_model_refuses_is_blamed_on_the_option(override: str, problem: str, tmp_path: Path,
                                                               capsys: pytest.CaptureFixture[str]) -> None:
    """Checks against the URDF (joint limits [0, 2] m of the telescope j4, its joints, its points) name the --set
    that gave the value, not the shipped scenario file."""
    code, _, err = _run(["simulate", "forest-crane", "--set", override, "-o", str(tmp_path / "x.h5")], capsys)
    _assert_one_line_error(code, err, f"--set {override} (scenario forest-crane.toml): {problem}")
    assert not (tmp_path / "x.h5").exists()


def test_no_carriage_returns_in_a_log(pendulum_scenario: Scenario, monkeypatch: pytest.MonkeyPatch,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    """stderr is not a terminal: no tqdm bar and no ``\\r``; a plain line every EVERY seconds of wall time (0 here:
    one per step, so there are exactly as many lines as steps)."""
    monkeypatch.setattr(simulate_module._Progress, "EVERY", 0.0)
    results = simulate(pendulum_scenario, progress=True)
    err = capsys.readouterr().err
    assert "\r" not in err
    assert len(err.splitlines()) == results.attrs["solver_stats"]["steps"] == 500
    assert err.splitlines()[-1] == "interrupt [rk4]: 0.500/0.500 s simulated, 500 steps"


@pytest.mark.parametrize("verb", ["simulate", "export"])
def test_a_closed_stdout_ends_quietly_with_sigpipe_status(verb: str, forest_file: Path, tmp_path: Path) -> None:
    """`crane-pin simulate ... | head` or `crane-pin export RUN.h5 --csv - | head` whose reader has gone: exit 128 +
    SIGPIPE = 141, nothing on stderr (the CSV export used to swallow the broken pipe and exit 0)."""
    import signal
    import subprocess
    import sys

    arguments = {
        "simulate": ["forest-crane", "--set", "duration=0.01", "-o", str(tmp_path / "r.h5"), "--no-progress"],
        "export": [str(forest_file), "--csv", "-"],
    }[verb]
    command = [sys.executable, "-m", "crane_pin.cli", verb, *arguments]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert process.stdout is not None and process.stderr is not None
    process.stdout.close()  # the reader goes away before the summary is printed
    stderr = process.stderr.read().decode()
    assert process.wait(timeout=120) == 128 + signal.SIGPIPE == 141
    assert stderr == ""


def test_crane_pin_simulate_can_be_called_twice_in_a_fresh_interpreter() -> None:
    """The README's `crane_pin.simulate(...)` twice in one script: the first call imports the module
    crane_pin.simulate, which rebinds the package attribute to the module (it used to raise "'module' object is not
    callable" on the second call). Both calls, and `from crane_pin import simulate`, give the same run bit for bit
    (a run is a function of its scenario)."""
    import subprocess
    import sys

    script = (
        "import crane_pin, numpy as np\n"
        "a = crane_pin.simulate('forest-crane-nofriction', overrides=['duration=0.01'])\n"
        "b = crane_pin.simulate('forest-crane-nofriction', overrides=['duration=0.01'])\n"
        "from crane_pin import simulate\n"
        "c = simulate('forest-crane-nofriction', overrides=['duration=0.01'])\n"
        "print(len(a.time), int(np.array_equal(a['q'], b['q']) and np.array_equal(a['q'], c['q'])))\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["11", "1"]  # 0.01 s at 1 kHz, and the three runs identical


def test_plot_compare_takes_several_files_after_one_flag(forest_file: Path, tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    """`crane-pin plot A.h5 --compare B.h5 C.h5` (as the README writes it) and the repeated flag draw the same three
    runs: each drive-load axes holds one line per run with the run's samples, labelled by the file stems."""
    import shutil

    import matplotlib.image

    others = [tmp_path / "b.h5", tmp_path / "c.h5"]
    for other in others:
        shutil.copy(forest_file, other)
    one_flag, repeated = tmp_path / "one", tmp_path / "repeated"
    assert main(["plot", str(forest_file), "--compare", *map(str, others), "-o", str(one_flag)]) == 0
    assert main(["plot", str(forest_file), "--compare", str(others[0]), "--compare", str(others[1]),
                 "-o", str(repeated)]) == 0
    capsys.readouterr()
    for name in ("drive_loads.png", "supports.png"):
        assert np.array_equal(matplotlib.image.imread(one_flag / name), matplotlib.image.imread(repeated / name))
    from crane_pin.plots import figures

    runs = [Results.read(path) for path in (forest_file, *others)]
    drawn = figures(runs[0], compare=runs[1:], labels=["forest", "b", "c"])
    axes = drawn["drive_loads.png"].axes[1]  # j2, the lift cylinder's joint: it holds the boom (tens of kN m)
    assert axes.get_ylabel() == "j2 load [N m]"
    lines = axes.get_lines()
    assert [line.get_label() for line in lines] == ["forest", "b", "c"]
    assert all(np.array_equal(line.get_ydata(), runs[0]["drives/j2/load"]) for line in lines)
    assert np.min(np.abs(runs[0]["drives/j2/load"])) > 1e3
