"""The defects a new user met on the walkthrough (issue 18, item 4), each as the user met it: the command, its one
line on stderr naming the file, the key and the value, and its exit code."""

from __future__ import annotations

import subprocess
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path

import pytest

from crane_pin.cli import main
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
