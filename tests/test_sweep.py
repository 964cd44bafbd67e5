"""Parameter studies (crane_pin.study, crane_pin.sweep, crane_pin.metrics): cases, runners, checkpoint, summary.

The cases are short (0.3 s of the forest crane, at rest or in a quick lift; 2 s into the cycle for the kill), so that
the file, including a real Dask cluster of one scheduler and two worker processes that it starts and stops itself,
stays under a minute.
"""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import STANDARD_GRAVITY

from crane_pin.cli import main
from crane_pin.metrics import case_metrics
from crane_pin.results import Results
from crane_pin.scenario import load_scenario
from crane_pin.study import Study, case_key, expand_cases, load_study
from crane_pin.sweep import CASES_DIR, read_summary, sweep

# Four cases: friction off or set 1, x the boom held (the crane at rest: the cycle's drives start at t = 1 s) or a
# quick lift, +0.05 rad in 0.2 s from t = 0 (seat accelerations of ~15 m/s^2: the runners must agree in motion too).
HOLD = '[{type="hold"}]'
LIFT = '[{type="cycloidal",t0=0.0,T=0.2,delta=0.05}]'
GRID = ("friction_set=none,set1", f"drives.j2.profile={HOLD},{LIFT}")
SHORT = ("duration=0.3",)


def _study() -> Study:
    return load_study("forest-crane-nofriction", grids=GRID, overrides=SHORT)


def _datasets(directory: Path) -> dict[str, dict[str, bytes]]:
    """Every case file's datasets as raw bytes, by file name."""
    out = {}
    for path in sorted((directory / CASES_DIR).glob("*.h5")):
        results = Results.read(path)
        out[path.name] = {name: results[name].tobytes() for name in results.names()}
    return out


@pytest.fixture(scope="module")
def serial(tmp_path_factory: pytest.TempPathFactory) -> Path:
    directory = tmp_path_factory.mktemp("serial")
    sweep(_study(), directory, progress=False)
    return directory


@pytest.fixture(scope="module")
def dask_scheduler(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """A Dask scheduler and two single-threaded `dask worker` processes on 127.0.0.1, stopped afterwards."""
    distributed = pytest.importorskip("distributed")
    dask = shutil.which("dask")
    if dask is None:
        pytest.skip("the dask command is not installed")
    directory = tmp_path_factory.mktemp("dask")
    info = directory / "scheduler.json"
    environment = {**os.environ, "DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED": "False"}  # as local:N: no profiler
    common = {"cwd": directory, "env": environment, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL,
              "start_new_session": True}
    processes = [
        subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                          "--scheduler-file", str(info)], **common)  # type: ignore[call-overload]
    ]
    try:
        deadline = time.monotonic() + 30.0
        while not info.is_file() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(info.read_text())["address"]
        for _ in range(2):
            processes.append(subprocess.Popen(
                [dask, "worker", address, "--host", "127.0.0.1", "--nthreads", "1", "--no-dashboard"], **common
            ))  # type: ignore[call-overload]
        with distributed.Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=60)
        yield address
    finally:
        for process in reversed(processes):
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGTERM)  # the session of the process started here: it and its nanny
        for process in reversed(processes):
            try:
                process.wait(timeout=15)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()


def test_dask_cluster_and_process_pool_give_the_serial_bits(serial: Path, dask_scheduler: str, tmp_path: Path) -> None:
    expected = _datasets(serial)
    assert len(expected) == 4
    runs = {
        "dask": {"scheduler": dask_scheduler},
        "dask-gather": {"scheduler": dask_scheduler, "gather": True},
        "dask-local": {"scheduler": "local:1"},
        "pool": {"workers": 2},
    }
    environment = dict(os.environ)
    here = f"{socket.gethostname()}:{os.getpid()}"
    for name, options in runs.items():
        summary = sweep(_study(), tmp_path / name, progress=False, **options)  # type: ignore[arg-type]
        assert len(summary.rows) == 4
        assert [row["status"] for row in summary.rows] == ["ok"] * 4
        assert len(read_summary(tmp_path / name)) == 4
        workers = {row["worker"] for row in summary.rows}
        assert 1 <= len(workers) <= 2 and here not in workers, name  # the cases ran in the worker processes
        got = _datasets(tmp_path / name)
        assert sorted(got) == sorted(expected), name  # the same case keys
        differ = [(file, d) for file, sets in expected.items() for d in sets if got[file].get(d) != sets[d]]
        assert not differ, f"{name}: datasets that differ from the serial run: {differ[:5]}"  # the same bits
    # the LocalCluster's nannies set PYTHONHASHSEED, the BLAS threads, ... here for their workers: taken back
    assert dict(os.environ) == environment


def test_summary_metric_is_the_metric_of_the_case_file(serial: Path) -> None:
    study = _study()
    rows = read_summary(serial)
    assert len(rows) == 4
    for row in rows:
        recomputed = case_metrics(Results.read(serial / row["file"]), study.metrics)
        assert recomputed  # the default metrics of this run: seat, ISO 2631, drive loads, energy
        for column, value in recomputed.items():
            assert float(row[column]) == value, column  # CSV holds repr(float): exact


def test_case_cpu_time_is_bounded_by_its_wall_time_and_stored_in_its_file(serial: Path) -> None:
    here = f"{socket.gethostname()}:{os.getpid()}"
    rows = read_summary(serial)
    assert len(rows) == 4
    for row in rows:
        cpu, wall = float(row["cpu_time"]), float(row["wall_time"])
        assert 0.0 < cpu <= wall + 1e-3  # one thread's CPU time cannot exceed the wall time it ran for
        attrs = Results.read(serial / row["file"]).attrs
        assert attrs["sweep_cpu_time"] == cpu and attrs["sweep_wall_time"] == wall  # CSV holds repr(float): exact
        assert row["worker"] == here  # a serial sweep runs its cases in this process


def test_static_telescope_drive_load_is_the_weight_along_its_axis(serial: Path) -> None:
    # At rest (boom held, the other drives start at 1 s) without friction the prescribed telescope drive j4 holds
    # exactly the axial component of the weight hanging on it: telescope 160 + link 15 + rotator and grapple 210 +
    # trunk 970 kg (MODELS.md). The telescope slides along the jib's x axis, at j2 + j3 = 0.35 - 0.90 = -0.55 rad to
    # the platform (luffing about -y), tilted further by the platform's pitch on its supports, read from its
    # quaternion: F = m g (-e_z), e = R_platform (cos(-0.55), 0, sin(-0.55)). Its peak over the run is that value.
    mass = 160.0 + 15.0 + 210.0 + 970.0  # [kg]
    rows = [row for row in read_summary(serial) if row["friction_set"] == "none" and row["drives.j2.profile"] == HOLD]
    assert len(rows) == 1
    for row in rows:
        results = Results.read(serial / row["file"])
        x, y, z, w = results["q"][0, 3:7]
        axis = pin.Quaternion(w, x, y, z).toRotationMatrix() @ np.array([math.cos(-0.55), 0.0, math.sin(-0.55)])
        expected = mass * STANDARD_GRAVITY * -axis[2]  # [N], about 7.01e3
        assert float(row["drive_load_peak.j4"]) == pytest.approx(expected, rel=1e-9)
        # nothing moves and nothing damps: no energy is dissipated (the equilibrium's residual is ~1e-12)
        assert abs(float(row["dissipated_energy"])) < 1e-9 * mass * STANDARD_GRAVITY


def test_bad_override_fails_alone_with_its_error(tmp_path: Path) -> None:
    study = load_study("forest-crane-nofriction", grids=["friction_set=none,set9"], overrides=SHORT)
    summary = sweep(study, tmp_path / "set9", progress=False)
    assert [row["status"] for row in summary.rows] == ["ok", "failed"]
    error = summary.rows[1]["error"]
    assert "set9" in error and "\n" not in error
    assert summary.rows[0]["error"] == ""
    assert len(list((tmp_path / "set9" / CASES_DIR).glob("*.h5"))) == 1
    # a value that the scenario rejects when it loads (a negative duration) fails alone too; exit code 1
    code = main(["sweep", "forest-crane-nofriction", "--grid", "duration=0.2,-1", "-o", str(tmp_path / "neg"),
                 "--no-progress"])
    assert code == 1
    rows = read_summary(tmp_path / "neg")
    assert [row["status"] for row in rows] == ["ok", "failed"]
    assert "duration" in rows[1]["error"] and "-1" in rows[1]["error"]


def _crane_pin() -> list[str]:
    script = shutil.which("crane-pin")
    return [script] if script else [sys.executable, "-m", "crane_pin.cli"]


def test_killed_sweep_runs_only_the_missing_cases(tmp_path: Path) -> None:
    directory = tmp_path / "killed"
    grid = "payload.com=[0,0,-0.35],[0.05,0,-0.35],[0.1,0,-0.35],[0.15,0,-0.35]"
    options = ["--grid", grid, "--set", "duration=2"]  # into the lift: friction set 1, about 1 s of wall per case
    process = subprocess.Popen(
        [*_crane_pin(), "sweep", "forest-crane", *options, "-o", str(directory), "--no-progress"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )
    cases = directory / CASES_DIR
    deadline = time.monotonic() + 40.0
    while time.monotonic() < deadline and len(list(cases.glob("*.h5"))) < 2 and process.poll() is None:
        time.sleep(0.02)
    process.send_signal(signal.SIGKILL)
    process.wait()
    finished = {path.name: path.stat().st_mtime_ns for path in cases.glob("*.h5")}
    assert 2 <= len(finished) < 4, "the sweep was not killed midway"
    study = load_study("forest-crane", grids=[grid], overrides=["duration=2"])
    summary = sweep(study, directory, progress=False)
    assert [row["status"] for row in summary.rows] == ["ok"] * 4
    reused = {Path(row["file"]).name for row in summary.rows if row["reused"]}
    assert reused == set(finished)  # only the missing cases ran again
    assert {path.name: path.stat().st_mtime_ns for path in cases.glob("*.h5") if path.name in finished} == finished
    assert not list(cases.glob("*.tmp"))  # the killed writer's temporary file is gone
    with open(directory / "summary.csv", newline="", encoding="utf-8") as stream:
        assert len(list(csv.DictReader(stream))) == 4


def test_draws_depend_on_the_seed_alone() -> None:
    study = load_study("forest-crane-nofriction", grids=["friction_set=none,set1"],
                       samples_specs=["payload.mass=uniform:900:1100"], samples=3, seed=7, overrides=SHORT)
    cases = expand_cases(study)
    expected = np.random.Generator(np.random.PCG64(7)).uniform(900.0, 1100.0, size=3)
    assert len(cases) == 2 * 3  # grid points x samples; every grid point gets the same draws
    for case in cases:
        mass = float(dict(case.varying)["payload.mass"])
        assert mass == expected[case.index % 3]
        payload = load_scenario(case.scenario, case.overrides).payload
        assert payload is not None and payload.mass == mass  # repr(float) reads back exactly
    other = expand_cases(load_study("forest-crane-nofriction", samples_specs=["payload.mass=uniform:900:1100"],
                                    samples=3, seed=8, overrides=SHORT))
    assert [dict(c.varying)["payload.mass"] for c in other] != [dict(c.varying)["payload.mass"] for c in cases[:3]]


def test_shipped_studies_are_the_seed_cases() -> None:
    # seed001's six grid points are exactly the shipped scenarios forest-crane-set{1,2}-d{000,010,020} (the same
    # effective scenario, hence the same case key), seed000's three are the three load models of the loader crane
    seed001 = [case.key for case in expand_cases(load_study("seed001"))]
    names = [f"forest-crane-{s}-d{d}" for s in ("set1", "set2") for d in ("000", "010", "020")]
    assert seed001 == [case_key(load_scenario(name)) for name in names]
    seed000 = [case.key for case in expand_cases(load_study("seed000"))]
    assert seed000 == [case_key(load_scenario(n)) for n in ("mobile-crane", "mobile-crane-rigid",
                                                             "mobile-crane-slings")]
    # a changed scenario is a new case: the key covers the effective scenario text
    assert case_key(load_scenario("forest-crane", ["duration=5"])) != case_key(load_scenario("forest-crane"))


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["forest-crane", "--grid", "frictoin_set=set1,set2"], "did you mean 'friction_set'"),
        (["forest-crane", "--grid", "payload.com=[0,0,-0.35],[0.2,0"], "unbalanced brackets"),
        (["forest-crane", "--grid", "friction_set"], "expected KEY=VALUES"),
        (["forest-crane", "--grid", "friction_set=set1,,set2"], "empty value"),
        (["seed999"], "unknown study or scenario 'seed999'"),
        (["forest-crane", "--sample", "payload.mass=uniform:1100:900", "--samples", "2"], "a < b"),
        (["forest-crane", "--sample", "payload.mass=gauss:1:2", "--samples", "2"], "unknown distribution"),
        (["forest-crane", "--sample", "payload.mass=normal:1000:10"], "number of samples"),
        (["forest-crane", "--metrics", "seat_peak"], "metric 'seat_peak'"),
        (["forest-crane", "--workers", "0"], "--workers 0"),
        (["forest-crane", "--scheduler", "localhost"], "tcp://HOST:PORT"),
    ],
)
def test_cli_bad_input_is_one_line_and_exit_2(
    arguments: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["sweep", *arguments, "-o", str(tmp_path / "out"), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err
    assert len(err.strip().splitlines()) == 1
