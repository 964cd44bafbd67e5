"""The defects a new user met on the walkthrough (issue 18, item 4), each as the user met it: the command, its one
line on stderr naming the file, the key and the value, and its exit code."""

from __future__ import annotations

import os
import stat
import subprocess
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest

from crane_pin.cli import main
from crane_pin.results import Results, ResultsWriter, partial_path
from crane_pin.scenario import scenario_path


def _run(argv: Sequence[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """Run the CLI in this process. Returns (exit code, stdout, stderr)."""
    try:
        code = main(list(argv))
    except SystemExit as stop:
        code = int(stop.code) if isinstance(stop.code, int) else 1
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _one_line(code: int, err: str, *parts: str) -> str:
    """Exit code 2 and one line on stderr holding every part; returns the line."""
    assert code == 2, err
    lines = err.splitlines()
    assert len(lines) == 1, err
    for part in parts:
        assert part in lines[0], (part, lines[0])
    assert "Traceback" not in err
    return lines[0]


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
