"""The defects a new user met on the walkthrough (issue 18, item 4), each as the user met it: the command, its one
line on stderr naming the file, the key and the value, and its exit code."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import CaseWriter, pendulum_urdf
from test_cli import _assert_one_line_error as _one_line
from test_cli import _run

from crane_pin.errors import SolverError
from crane_pin.results import Results, ResultsWriter, partial_path
from crane_pin.scenario import scenario_path
from crane_pin.simulate import build_system, initial_state, simulate


# ------------------------------------------------------------------------------------------------ the run's size
@pytest.mark.parametrize(
    ("override", "parts"),
    [
        ("duration=1e7", ("--set duration=1e7", "duration=1e+07 s", "1e+10 output samples", "more than 1e8")),
        ("duration=1e300", ("--set duration=1e300", "duration=1e+300 s", "1e+303 output samples")),
    ],
)
def test_a_run_too_long_to_sample_is_one_line(override: str, parts: tuple[str, ...], tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    """duration=1e7 s at 1 kHz would allocate 74.5 GiB of sample times: refused before anything runs."""
    code, _, err = _run(["simulate", "mobile-crane", "--set", override, "-o", str(tmp_path / "out.h5"),
                         "--no-progress"], capsys)
    _one_line(code, err, "mobile-crane.toml", *parts)
    assert not list(tmp_path.iterdir())


def test_an_output_rate_too_high_in_a_toml_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``output_rate = 1e12`` in the file: 2e13 samples; the line names the file (not a --set) and the key."""
    case = tmp_path / "fast.toml"
    case.write_text(f'extends = "{scenario_path("mobile-crane")}"\noutput_rate = 1e12\n', encoding="utf-8")
    code, _, err = _run(["simulate", str(case), "-o", str(tmp_path / "out.h5"), "--no-progress"], capsys)
    line = _one_line(code, err, f"{case}: ", "output_rate=1e+12 Hz", "2e+13 output samples")
    assert "--set" not in line


def test_a_step_limit_that_cannot_finish_is_refused_at_once(tmp_path: Path) -> None:
    """``solver.max_step=1e-300`` hung (2e301 steps for the 20 s): one line and exit 2, within seconds."""
    command = [sys.executable, "-m", "crane_pin.cli", "simulate", "forest-crane", "--set", "solver.max_step=1e-300",
               "-o", str(tmp_path / "out.h5"), "--no-progress"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120)
    _one_line(done.returncode, done.stderr, "--set solver.max_step=1e-300", "[solver] max_step=1e-300 s",
              "2e+301 steps", "cannot finish")


def test_an_rk4_step_that_cannot_finish_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """rk4's dt is its step limit: 1e-300 s over 20 s is refused, naming dt and the method."""
    code, _, err = _run(["simulate", "forest-crane", "--method", "rk4", "--set", "solver.dt=1e-300",
                         "-o", str(tmp_path / "out.h5"), "--no-progress"], capsys)
    _one_line(code, err, "--set solver.dt=1e-300", "[solver] dt=1e-300 s with method='rk4'", "2e+301 steps")


def test_an_output_period_longer_than_the_run_is_an_error(tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]) -> None:
    """``output_rate=0.04`` (25 s) over the 20 s run simulated nothing and exited 0: now one line, exit 2."""
    out = tmp_path / "out.h5"
    code, _, err = _run(["simulate", "mobile-crane", "--set", "output_rate=0.04", "-o", str(out), "--no-progress"],
                        capsys)
    _one_line(code, err, "--set output_rate=0.04", "1/output_rate = 25 s is longer than the run",
              "at least 0.05 Hz")
    assert not out.exists()


def test_a_window_shorter_than_the_output_period_is_an_error(write_case: CaseWriter) -> None:
    """simulate(..., t_start=...) of a window with no sample after its start: the same error as the whole run's."""
    scenario = write_case(pendulum_urdf(mass=2.0, com=1.0, inertia=0.01),
                          'model = "model.urdf"\nduration = 1.0\noutput_rate = 100.0\nfriction_set = "none"\n',
                          name="window")
    system = build_system(scenario)
    x0, _ = initial_state(system)
    with pytest.raises(SolverError) as error:
        simulate(scenario, x0=x0, t_start=0.995)
    assert str(error.value) == (
        "t_start=0.995: the window to duration=1 s: the output period 1/output_rate = 0.01 s is longer than the run: "
        "no sample after its start (raise output_rate to at least 200 Hz)"
    )


# ------------------------------------------------------------------------------------------ misleading messages
def test_an_absurd_payload_mass_is_named_not_a_body_without_mass(tmp_path: Path,
                                                                 capsys: pytest.CaptureFixture[str]) -> None:
    """``payload.mass=1e30`` said "a body without mass": it names the payload's mass against the crane's."""
    code, _, err = _run(["simulate", "forest-crane", "--set", "payload.mass=1e30", "-o", str(tmp_path / "out.h5"),
                         "--no-progress"], capsys)
    line = _one_line(code, err, "--set payload.mass=1e30", "[payload] mass=1e+30 kg", "times the crane's own mass")
    assert "without mass" not in line


def test_an_rtol_below_float64_is_one_line_not_a_scipy_warning(tmp_path: Path,
                                                               capsys: pytest.CaptureFixture[str]) -> None:
    """``solver.rtol=1e-300`` leaked scipy's UserWarning and ran at 2.2e-14: refused, with the floor."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a warning would fail the test
        code, _, err = _run(["simulate", "forest-crane", "--set", "solver.rtol=1e-300", "--set", "duration=0.05",
                             "-o", str(tmp_path / "out.h5"), "--no-progress"], capsys)
    _one_line(code, err, "--set solver.rtol=1e-300", "[solver] rtol=1e-300", "below 2.22e-14")
    assert "UserWarning" not in err


def test_a_diverged_rk4_run_says_so_not_that_a_joint_reached_its_limit(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """rk4 at dt = 0.1 s said "joint 'j6' reached its upper limit": the platform's 6 Hz mode grows at that step
    (RK4 is stable up to |lambda| dt = 2.8), so the message says the solver diverged and which dt is stable."""
    out = tmp_path / "out.h5"
    code, _, err = _run(["simulate", "forest-crane-set1-d000", "--method", "rk4", "--set", "solver.dt=0.1",
                         "-o", str(out), "--no-progress"], capsys)
    line = _one_line(code, err)
    assert line.startswith("crane-pin: rk4 diverged: dt=0.1 s is above its stability limit 0.0")
    assert "give solver.dt below" in line
    assert (tmp_path / "out.partial.h5").is_file() and not out.exists()


# -------------------------------------------------------------------------------------------------------- files
def _results() -> Results:
    time = np.linspace(0.0, 1.0, 11)
    return Results({"time": time, "q": np.sin(time)[:, None]}, {"note": "walkthrough"})


def _other_group() -> int:
    """A group id other than the process's that this process may give a file (root: any; else a member group)."""
    if os.geteuid() == 0:
        return os.getegid() + 4242
    groups = [g for g in os.getgroups() if g != os.getegid()]
    if not groups:
        pytest.skip("the user is a member of no second group")
    return groups[0]


def test_overwriting_keeps_the_mode_and_the_group(tmp_path: Path) -> None:
    """A 640 file of group G comes back 640 and of group G (the group used to become the writer's)."""
    group = _other_group()
    for name, write in (("run.h5", _results().write), ("run.csv", _results().to_csv)):
        path = tmp_path / name
        path.write_bytes(b"old")
        os.chown(path, -1, group)
        path.chmod(0o640)
        write(path)
        assert path.read_bytes() != b"old"
        assert (stat.S_IMODE(path.stat().st_mode), path.stat().st_gid) == (0o640, group)


def test_a_partial_file_takes_the_mode_and_group_of_the_file_beside_it(tmp_path: Path) -> None:
    """A run that stops beside a 600 result writes a 600 partial file (it was 644), of the result's group."""
    group = _other_group()
    path = tmp_path / "run.h5"
    _results().write(path)
    os.chown(path, -1, group)
    path.chmod(0o600)
    writer = ResultsWriter(path)
    writer.append({"time": np.array([0.0, 0.1]), "q": np.zeros((2, 1))})
    partial = writer.abandon({"stopped": "test"})
    assert partial == partial_path(path)
    assert (stat.S_IMODE(partial.stat().st_mode), partial.stat().st_gid) == (0o600, group)
    assert (stat.S_IMODE(path.stat().st_mode), path.stat().st_gid) == (0o600, group)  # untouched


_WRITER = """
import sys, time
import numpy as np
from crane_pin.results import ResultsWriter
writer = ResultsWriter(sys.argv[1])
writer.append({"time": np.arange(5000.0), "q": np.zeros((5000, 1))})
print(writer._tmp, flush=True)
time.sleep(600)
"""


def _start_writer(target: Path) -> tuple[subprocess.Popen[str], Path]:
    """A process that streams into ``target`` and stays; returns it and its temporary file."""
    process = subprocess.Popen([sys.executable, "-c", _WRITER, str(target)], stdout=subprocess.PIPE, text=True)
    assert process.stdout is not None
    tmp = Path(process.stdout.readline().strip())
    assert tmp.is_file() and tmp.parent == target.parent
    return process, tmp


def test_the_temporaries_of_killed_writers_go_with_the_next_run_and_only_theirs(tmp_path: Path) -> None:
    """SIGKILL leaves OUT.h5.<host>-<pid>.XXXX.tmp behind; the next writer of OUT.h5 removes it because its process
    is gone. The temporary of a writer that still runs, and files it cannot attribute, stay."""
    target = tmp_path / "out.h5"
    killed, stale = _start_writer(target)
    killed.kill()
    killed.wait()
    assert stale.is_file()  # nothing removed it at the kill
    alive, running = _start_writer(target)  # the next run of the same output
    try:
        assert not stale.exists() and running.is_file()
        foreign = tmp_path / f"out.h5.otherhost-{killed.pid}.abcd1234.tmp"  # another host's, on a shared disk
        unnamed = tmp_path / "out.h5.q1w2e3r4.tmp"  # no writer in its name
        other = tmp_path / f"other.h5.{stale.name.split('.')[2]}.abcd1234.tmp"  # another target's
        for path in (foreign, unnamed, other):
            path.write_bytes(b"x")
        _results().write(target)  # while the other writer still runs
        assert target.is_file()
        assert running.is_file() and foreign.is_file() and unnamed.is_file() and other.is_file()
    finally:
        alive.kill()
        alive.wait()


# ---------------------------------------------------------------------------------------------------- the CLI
def test_simulate_help_lists_the_shipped_scenarios(capsys: pytest.CaptureFixture[str]) -> None:
    """Every shipped scenario by name, with the first line of its file's comment."""
    from crane_pin.scenario import shipped_scenarios

    code, out, _ = _run(["simulate", "--help"], capsys)
    assert code == 0
    listed = out.split("shipped scenarios", 1)[1].splitlines()[1:]
    names = [line.split()[0] for line in listed if line.startswith("  ") and not line.startswith("   ")]
    assert names == shipped_scenarios()
    text = " ".join(" ".join(listed).split())
    assert "mobile-crane Truck-mounted loader crane of seed 000" in text
    assert "the load as a lumped mass (3 DOF) on the hoist rope." in text
    assert "--set KEY=VALUE" in out  # the options are still there


def test_a_negative_payload_list_is_a_value_not_an_option(tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]) -> None:
    """``--payload -100,5`` was "expected one argument": it is the payload list, refused for its negative mass."""
    code, _, err = _run(["chart", "mobile-crane", "--grid", "lift_stroke=0.8:0.9:2", "--payload", "-100,5",
                         "-o", str(tmp_path / "chart")], capsys)
    _one_line(code, err, "--payload [-100.0, 5.0]", "must be finite and >= 0")


BOOM_URDF = """<robot name="boom" xmlns:crane="https://crane-pin.org/urdf">
  <link name="column"/>
  <link name="boom"><inertial><origin xyz="1.7 0 0"/><mass value="80"/>
    <inertia ixx="2" iyy="2" izz="2" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="luff" type="revolute"><parent link="column"/><child link="boom"/><axis xyz="0 1 0"/>
    <limit lower="-10" upper="10" effort="1e9" velocity="1e3"/></joint>
  <crane:base link="column" type="fixed"/>
</robot>
"""
BOOM_SCENARIO = """model = "boom.urdf"
duration = 4.0
output_rate = 100.0
[initial]
mode = "explicit"
[drives.luff]
kind = "prescribed"
profile = [{ type = "cycloidal", t0 = 0.5, T = 3.0, delta = 0.25 }]
"""


def _boom(tmp_path: Path, noise: float) -> tuple[Path, Path]:
    """The luffing boom and a 1 kHz motion file of its cycloidal lift, with encoder noise of r.m.s. ``noise``."""
    (tmp_path / "boom.urdf").write_text(BOOM_URDF, encoding="utf-8")
    scenario = tmp_path / "boom.toml"
    scenario.write_text(BOOM_SCENARIO, encoding="utf-8")
    times = np.arange(0.0, 4.0005, 1e-3)
    phase = np.clip((times - 0.5) / 3.0, 0.0, 1.0)
    lift = 0.25 * (phase - np.sin(2 * np.pi * phase) / (2 * np.pi))
    lift += noise * np.random.default_rng(1).standard_normal(len(times))
    motion = tmp_path / f"lift-{noise:g}.csv"
    rows = "".join(f"{t!r},{q!r}\n" for t, q in zip(times.tolist(), lift.tolist(), strict=True))
    motion.write_text("time,luff\n" + rows, encoding="utf-8")
    return scenario, motion


def test_loads_prints_its_summary_with_units(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The boom held by its luffing drive: min and max in N m (a revolute drive), the cross-check too."""
    scenario, _ = _boom(tmp_path, 0.0)
    code, out, _ = _run(["loads", str(scenario), "-o", str(tmp_path / "loads.h5")], capsys)
    assert code == 0
    line = next(line for line in out.splitlines() if line.startswith("luff: "))
    words = line.split()
    assert words[1:4] == ["drive", "load", "min"] and words[5] == "N" and words[6] == "m,"
    assert words[7] == "max" and words[9:11] == ["N", "m"]
    assert -float(words[4]) == pytest.approx(80.0 * 9.81 * 1.7, rel=0.05)  # m g l at the start, boom horizontal
    check = next(line for line in out.splitlines() if line.startswith("cross-check"))
    assert " N m (" in check


@pytest.mark.parametrize(("noise", "smooth", "warned"), [(1e-4, None, True), (1e-4, "1e-4", False),
                                                          (0.0, None, False)])
def test_loads_motion_warns_of_a_noise_dominated_acceleration(noise: float, smooth: str | None, warned: bool,
                                                              tmp_path: Path,
                                                              capsys: pytest.CaptureFixture[str]) -> None:
    """A cycloidal lift sampled at 1 kHz with 1e-4 rad of noise: the interpolated acceleration is the noise's
    (sqrt(6) 1e-4 / 1e-6 = 245 rad/s^2 against the lift's 0.17 peak), so without --smooth a warning names the column,
    the scatter it estimates (within 5 % of 1e-4 rad) and the --smooth to give. With --smooth, or clean samples,
    none."""
    scenario, motion = _boom(tmp_path, noise)
    argv = ["loads", str(scenario), "--motion", str(motion), "-o", str(tmp_path / "loads.h5")]
    code, _, err = _run([*argv, *(["--smooth", smooth] if smooth else [])], capsys)
    assert code == 0
    warnings_ = [line for line in err.splitlines() if "warning" in line]
    assert bool(warnings_) == warned, err
    if warned:
        (line,) = warnings_
        assert line.startswith(f"crane-pin: warning: {motion}: column 'luff': the acceleration is noise-dominated")
        scatter = float(line.split("scatter by about ")[1].split()[0])
        assert scatter == pytest.approx(noise, rel=0.05)
        assert "give --smooth 0.0001" in line or "give --smooth 1e-04" in line


# ---------------------------------------------------------------------------------------------------- plots
def _run_with_seat(a_v_scale: float, idle: float) -> Results:
    """A seat acceleration of amplitude ``a_v_scale`` and two drives: one loaded, one idle with noise ``idle``."""
    time = np.arange(0.0, 10.0, 1e-2)
    seat = a_v_scale * np.column_stack([np.sin(2 * np.pi * 2 * time), 0 * time, np.sin(2 * np.pi * 5 * time)])
    noise = idle * np.random.default_rng(0).standard_normal(len(time))
    return Results({"time": time, "points/seat/acceleration": seat, "drives/j2/load": 1.3e5 + 0 * time,
                    "drives/j1/load": noise})


def test_plot_compare_titles_every_runs_iso_value() -> None:
    """``plot --compare`` titled the seat figure with the first file's ISO values only: now every run's a_v."""
    from crane_pin.comfort import seat_comfort_values
    from crane_pin.plots import figures

    runs = [_run_with_seat(0.3, 0.0), _run_with_seat(0.6, 0.0)]
    title = figures(runs[0], compare=runs[1:], labels=["calm", "rough"])["seat_acceleration.png"].get_suptitle()
    a_v = [seat_comfort_values(run)["a_v"] for run in runs]  # type: ignore[index]
    assert a_v[1] == pytest.approx(2 * a_v[0])
    assert title == ("Seat acceleration, ISO 2631-1 weighted r.m.s. a_v [m/s$^2$]: "
                     f"calm {a_v[0]:.3g}, rough {a_v[1]:.3g}")


def test_idle_drives_are_drawn_as_zero_in_a_sweeps_plots() -> None:
    """The idle slew drive's 1e-10 N m of round-off beside a 1.3e5 N m boom load is drawn as zero, in every case
    of the comparison; the boom's load is drawn as it is."""
    from crane_pin.plots import figures

    cases = [_run_with_seat(0.3, 1e-10), _run_with_seat(0.3, 3e-10)]
    figure = figures(cases[0], compare=cases[1:], labels=["a", "b"])["drive_loads.png"]
    idle, loaded = (next(ax for ax in figure.axes if ax.get_ylabel().startswith(joint)) for joint in ("j1", "j2"))
    assert all(np.all(np.asarray(line.get_ydata()) == 0.0) for line in idle.get_lines())
    assert len(idle.get_lines()) == 2
    assert all(np.all(np.asarray(line.get_ydata()) == 1.3e5) for line in loaded.get_lines())


# ---------------------------------------------------------------------------------------------------- README
def test_the_readme_python_example_is_quick(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The README's example wrote a 4.1 GB file in about 8 minutes (duration=2000): it now streams a short run.
    Run as written, it stays under a minute of CPU and 50 MB of files, and the README says what a long run costs."""
    import re
    import time

    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text(encoding="utf-8")
    section = readme.split("## Python\n", 1)[1].split("\n## ", 1)[0]
    code = section.split("```python\n", 1)[1].split("```", 1)[0]
    assert "output=" in code  # it still shows the streaming
    durations = [float(value) for value in re.findall(r"duration=([0-9.e+]+)", code)]
    assert durations and sum(durations) <= 10.0  # [s] simulated
    assert "duration=2000" in section and "4.1 GB" in section  # what a long one costs, measured
    monkeypatch.chdir(tmp_path)
    start = time.process_time()
    exec(compile(code, "README.md", "exec"), {})  # the README's own example, as written
    cpu = time.process_time() - start
    written = sum(path.stat().st_size for path in tmp_path.rglob("*") if path.is_file())
    assert cpu < 60.0 and written < 50e6, (cpu, written)
    assert (tmp_path / "run.h5").is_file() and (tmp_path / "streamed.h5").is_file()
