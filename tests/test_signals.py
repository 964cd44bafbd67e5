"""SIGTERM and SIGHUP on a real ``crane-pin simulate`` process: saved like Ctrl-C, exit 128 + signal (issue 9)."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import STANDARD_GRAVITY, pendulum_urdf

from crane_pin.results import Results
from crane_pin.simulate import simulate

MASS, COM = 2.0, 1.0  # [kg], [m]
RATE = 100.0  # [Hz]
SCENARIO = f"""
model = "model.urdf"
duration = 1000.0
output_rate = {RATE!r}
[initial]
mode = "explicit"
q = {{ swing = {math.pi / 2!r} }}
[solver]
method = "rk4"
dt = 1e-4
"""


def _start(directory: Path, out: Path, *extra: str) -> subprocess.Popen[bytes]:
    command = [sys.executable, "-m", "crane_pin.cli", "simulate", str(directory / "case.toml"), "--no-progress",
               "-o", str(out), *extra]
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _wait_for_steps(directory: Path, out: Path, child: subprocess.Popen[bytes]) -> None:
    """Wait until the run streams into its temporary file, then a little longer (a few hundred samples)."""
    deadline = time.monotonic() + 60.0
    while not list(directory.glob(f"{out.name}.*.tmp")):
        assert child.poll() is None, child.communicate()
        assert time.monotonic() < deadline, "the run did not start"
        time.sleep(0.05)
    time.sleep(1.5)


@pytest.mark.parametrize(("signum", "code"), [(signal.SIGTERM, 143), (signal.SIGHUP, 129)])
def test_a_signal_saves_the_samples_beside_the_good_file(tmp_path: Path, signum: int, code: int) -> None:
    """The good ``out.h5`` of an earlier run stays byte for byte; ``out.partial.h5`` holds the samples up to the
    signal on the run's time grid, with the pendulum's energy conserved (RK4 at dt = 0.1 ms: 1e-9 of m g c)."""
    (tmp_path / "model.urdf").write_text(pendulum_urdf(mass=MASS, com=COM, inertia=0.01), encoding="utf-8")
    (tmp_path / "case.toml").write_text(SCENARIO, encoding="utf-8")
    out = tmp_path / "out.h5"
    simulate(tmp_path / "case.toml", overrides=["duration=0.05"], output=out)
    good = out.read_bytes()
    child = _start(tmp_path, out)
    _wait_for_steps(tmp_path, out, child)
    child.send_signal(signum)
    _, err = child.communicate(timeout=60)
    assert child.returncode == code
    lines = err.decode().splitlines()
    partial_file = tmp_path / "out.partial.h5"
    assert len(lines) == 1 and f"interrupted by {signal.Signals(signum).name} at t=" in lines[0], lines
    assert str(partial_file) in lines[0]
    assert out.read_bytes() == good
    partial = Results.read(partial_file)
    n = len(partial)
    assert partial.attrs["complete"] is False and n >= 2
    np.testing.assert_array_equal(partial.time, np.arange(n) / RATE)
    energy = partial["energy/kinetic"] + partial["energy/potential"]
    scale = MASS * STANDARD_GRAVITY * COM  # [J]
    assert np.max(np.abs(energy - energy[0])) < 1e-9 * scale
    assert partial["q"][0, 0] == math.pi / 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["case.toml", "model.urdf", "out.h5", "out.partial.h5"]
    assert os.path.getsize(partial_file) > 0


def test_ctrl_c_during_the_final_write_keeps_the_finished_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Ctrl-C while a finished run writes its last samples and attributes is held until the complete file is in
    place (it used to throw the finished run away); then it is delivered."""
    import crane_pin.simulate as simulate_module

    (tmp_path / "model.urdf").write_text(pendulum_urdf(mass=MASS, com=COM, inertia=0.01), encoding="utf-8")
    (tmp_path / "case.toml").write_text(SCENARIO, encoding="utf-8")
    real = simulate_module.output_dataset_attrs

    def ctrl_c_now(*args: object) -> object:
        signal.raise_signal(signal.SIGINT)  # arrives in the middle of the final write
        return real(*args)  # type: ignore[arg-type]

    monkeypatch.setattr(simulate_module, "output_dataset_attrs", ctrl_c_now)
    out = tmp_path / "out.h5"
    with pytest.raises(KeyboardInterrupt):
        simulate(tmp_path / "case.toml", overrides=["duration=0.2"], output=out, memory_limit=0)
    done = Results.read(out)
    assert done.attrs["complete"] is True and len(done) == 21  # 0, 0.01, ..., 0.2 s
    np.testing.assert_array_equal(done.time, np.arange(21) / RATE)
    assert not (tmp_path / "out.partial.h5").exists()
