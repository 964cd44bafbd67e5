"""Benchmark of parameter studies: the wall time of 8 cases serially, on 2 local processes and on 2 Dask workers.

The 8 cases are the forest crane (seed 001) with friction set 1 and 2 x trunk offset d = 0, 0.05, 0.10, 0.15 m,
over the first ``--duration`` seconds of the cycle (default 8 s; ``--duration 20`` is the whole cycle). Each run
is a whole sweep (:func:`crane_pin.sweep.sweep`: cases, case files, summary) into a fresh directory, so every case
runs, and the three runners run one after the other in the same process:

- ``serial``: in this process (which imported the simulator before the clock started);
- ``N processes``: ``--workers N``, the process pool's start-up (a forkserver that imports the simulator once) in
  the wall, as a user pays it;
- ``N Dask, running``: an N-worker Dask LocalCluster that runs already when the clock starts: what a user of
  ``--scheduler tcp://HOST:PORT`` pays, whose cluster runs before and after the sweep;
- ``N Dask, local:N``: the same sweep plus the cluster's start-up and shutdown, measured around it: what
  ``--scheduler local:N`` costs (it starts a LocalCluster for the sweep and closes it afterwards).

Printed per run: wall time, speed-up over the serial run (target >= 1.8 with 2 workers on a 2-core machine), the
sum of the cases' CPU times (each case measures the CPU time of its own thread: robust against other processes on
the machine, which stretch the walls but not the CPU times) and that sum relative to the serial run's (above 1: the
runner makes a case cost more, whatever the load), the cores the cases used (CPU sum / wall) and the 1-minute load
average before and after the run; per worker process of the parallel runs, its cases and the sum of their walls
(whether the 8 cases were spread evenly). Then whether every case's datasets are bit-identical to the serial
run's, and a control before and after: a pure-Python busy loop on N processes at once against one alone (2.0 on
two idle cores), the parallelism the shared machine offered: other processes on the same cores take their share
from the parallel runs. ``--rounds R`` repeats the three runners R times, in reversed order every other round, so that a
load that changes during the benchmark weighs on every runner alike; the median speed-ups close the output.

    python bench/sweep.py                       # 8 cases of 8 s
    python bench/sweep.py --duration 20         # the whole cycle (about 6.5 s of CPU per case)
    python bench/sweep.py --duration 20 --rounds 2
"""

from __future__ import annotations

import argparse
import multiprocessing
import multiprocessing.forkserver
import os
import statistics
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import crane_pin.simulate  # noqa: F401  imported before the clocks start, or the serial run's first case pays it
from crane_pin.results import Results
from crane_pin.study import Study, load_study
from crane_pin.sweep import CASES_DIR, local_cluster, sweep

GRID = ("friction_set=set1,set2", "payload.com=[0,0,-0.35],[0.05,0,-0.35],[0.1,0,-0.35],[0.15,0,-0.35]")


def busy_loop(n: int) -> float:
    """A CPU-bound loop of pure Python; its wall time [s]."""
    start = time.perf_counter()
    total = 0
    for i in range(n):
        total += i
    return time.perf_counter() - start


def free_cores(workers: int, n: int = 20_000_000) -> float:
    """The parallelism the machine offers now: workers x (one loop alone) / (the same loop on each of workers at once).

    2.0 on two idle cores; about 1 when other processes keep one of the two busy.
    """
    alone = busy_loop(n)
    with multiprocessing.get_context("spawn").Pool(workers) as pool:
        pool.map(busy_loop, [1000] * workers)  # start the processes before the clock
        start = time.perf_counter()
        pool.map(busy_loop, [n] * workers)
        together = time.perf_counter() - start
    return workers * alone / together


def datasets(directory: Path) -> dict[str, dict[str, bytes]]:
    """Every case file's datasets as raw bytes, by file name."""
    out = {}
    for path in sorted((directory / CASES_DIR).glob("*.h5")):
        results = Results.read(path)
        out[path.name] = {name: results[name].tobytes() for name in results.names()}
    return out


@dataclass
class Run:
    """One whole sweep of the 8 cases.

    Attributes:
        runner: serial, N processes, N Dask (running cluster) or N Dask (local:N).
        wall: Wall time [s].
        cpu: The sum of the cases' CPU times [s].
        load: The 1-minute load average before and after.
        directory: Where its case files are.
        busy: Per process that ran cases (the summary's ``worker``): its number of cases and the sum of their wall
            times [s], which say whether the cases were spread evenly.
    """

    runner: str
    wall: float
    cpu: float
    load: tuple[float, float]
    directory: Path
    busy: dict[str, tuple[int, float]]


def timed(runner: str, study: Study, directory: Path, **options: object) -> Run:
    """Run the whole sweep and time it."""
    load = os.getloadavg()[0]
    start = time.perf_counter()
    summary = sweep(study, directory, progress=False, **options)  # type: ignore[arg-type]
    wall = time.perf_counter() - start
    if summary.count("ok") != len(summary.rows):
        raise SystemExit(f"{runner}: {len(summary.rows) - summary.count('ok')} cases failed: {directory}")
    cpu = sum(float(row["cpu_time"]) for row in summary.rows)
    busy: dict[str, tuple[int, float]] = {}
    for row in summary.rows:
        count, total = busy.get(row["worker"], (0, 0.0))
        busy[row["worker"]] = (count + 1, total + float(row["wall_time"]))
    return Run(runner, wall, cpu, (load, os.getloadavg()[0]), directory, busy)


def pool_run(study: Study, directory: Path, workers: int) -> Run:
    """The sweep on a process pool, its start-up included: a fresh forkserver, as every ``--workers N`` command has.

    The forkserver (which imports the simulator once, and forks the workers) outlives a pool in its process, so a
    second pool in the same process would start without that import: it is stopped first (a private method of
    multiprocessing's, there since Python 3.4, skipped where it is missing).
    """
    stop = getattr(multiprocessing.forkserver._forkserver, "_stop", None)
    if stop is not None:
        stop()
    return timed(f"{workers} processes", study, directory, workers=workers)


def dask_runs(study: Study, directory: Path, workers: int) -> list[Run]:
    """The sweep on a running LocalCluster, and the same with the cluster's start-up and shutdown (local:N)."""
    load = os.getloadavg()[0]
    start = time.perf_counter()
    cluster = local_cluster(workers)  # what --scheduler local:N starts
    startup = time.perf_counter() - start
    try:
        running = timed(f"{workers} Dask, running", study, directory, scheduler=cluster.scheduler_address)
    finally:
        start = time.perf_counter()
        cluster.close()
        shutdown = time.perf_counter() - start
    local = Run(
        f"{workers} Dask, local:{workers}", startup + running.wall + shutdown, running.cpu,
        (load, os.getloadavg()[0]), directory, running.busy,
    )
    print(f"  Dask LocalCluster of {workers} workers: start-up {startup:.2f} s, shutdown {shutdown:.2f} s")
    return [running, local]


def one_round(study: Study, folder: Path, workers: int, forward: bool) -> list[Run]:
    """Serial, process pool and Dask, in this order (forward) or the reverse; the runs in this order."""
    runners: dict[str, Callable[[], list[Run]]] = {
        "serial": lambda: [timed("serial", study, folder / "serial")],
        "pool": lambda: [pool_run(study, folder / "pool", workers)],
        "dask": lambda: dask_runs(study, folder / "dask", workers),
    }
    done = {name: runners[name]() for name in (list(runners) if forward else list(runners)[::-1])}
    return [run for name in runners for run in done[name]]


def report(runs: list[Run], serial: Run, reference: dict[str, dict[str, bytes]]) -> None:
    """A table row per run; whether the case files are bit-identical to the serial run's."""
    print(f"  {'runner':<20} {'wall [s]':>9} {'speed-up':>9} {'case CPU [s]':>13} {'CPU/serial':>11} "
          f"{'cores used':>11} {'load before/after':>18}")
    for run in runs:
        print(f"  {run.runner:<20} {run.wall:9.2f} {serial.wall / run.wall:9.2f} {run.cpu:13.2f} "
              f"{run.cpu / serial.cpu:11.3f} {run.cpu / run.wall:11.2f} {run.load[0]:9.2f}/{run.load[1]:.2f}")
    distinct: dict[Path, Run] = {}  # the local:N row is the running cluster's sweep: the same cases
    for run in runs[1:]:
        distinct.setdefault(run.directory, run)
    for run in distinct.values():
        spread = ", ".join(f"{count} cases in {total:.2f} s" for count, total in run.busy.values())
        print(f"  {run.runner}: per worker process {spread}")
    same = {run.runner: datasets(run.directory) == reference for run in distinct.values()}
    print("  datasets bit-identical to the serial run: " + ", ".join(f"{name} {ok}" for name, ok in same.items()))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=8.0, help="simulated time per case [s] (default 8)")
    parser.add_argument("--workers", type=int, default=2, help="processes and Dask workers (default 2)")
    parser.add_argument("--rounds", type=int, default=1, help="repetitions of the three runners (default 1)")
    args = parser.parse_args()
    study = load_study("forest-crane", grids=GRID, overrides=[f"duration={args.duration!r}"])
    n = args.workers
    print(f"8 cases of forest-crane, {args.duration:g} s each; {os.cpu_count()} cores; "
          f"load average {os.getloadavg()[0]:.2f} before")
    before = free_cores(n)
    speedups: dict[str, list[float]] = {}
    with tempfile.TemporaryDirectory(prefix="crane-pin-bench-sweep-") as root:
        for round_ in range(args.rounds):
            forward = round_ % 2 == 0
            print(f"round {round_ + 1} of {args.rounds}: "
                  + ("serial, processes, Dask" if forward else "Dask, processes, serial"))
            runs = one_round(study, Path(root) / f"round{round_}", n, forward)
            serial = runs[0]
            report(runs, serial, datasets(serial.directory))
            for run in runs[1:]:
                speedups.setdefault(run.runner, []).append(serial.wall / run.wall)
    print("case CPU: the sum of the cases' CPU times (each case's own thread); CPU/serial: that sum over the serial "
          "run's; cores used: case CPU / wall")
    print("'Dask, running' starts the clock with the cluster up (a --scheduler tcp:// user's cluster runs already); "
          "'Dask, local:N' adds the LocalCluster's start-up and shutdown, as --scheduler local:N pays them")
    if args.rounds > 1:
        print("median speed-ups over the rounds: " + ", ".join(
            f"{name} {statistics.median(values):.2f}" for name, values in speedups.items()))
    after = free_cores(n)
    print(f"load average after: {os.getloadavg()[0]:.2f}; parallelism the machine offered (a busy loop on {n} "
          f"processes at once against one alone): {before:.2f} before, {after:.2f} after: the speed-up's ceiling")


if __name__ == "__main__":
    main()
