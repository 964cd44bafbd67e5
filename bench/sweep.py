"""Benchmark of parameter studies: the wall time of 8 cases serially, on 2 local processes and on 2 Dask workers.

The 8 cases are the forest crane (seed 001) with friction set 1 and 2 x trunk offset d = 0, 0.05, 0.10, 0.15 m,
over the first ``--duration`` seconds of the cycle (default 8 s: the lift and most of the slew, ~2.5 s of wall per
case on a free core, so that the pool's fixed start-up of ~1.5 s weighs little). Each runner writes into a fresh
directory, so every case runs. The Dask cluster is the LocalCluster of ``--scheduler local:2``, started before the
clock starts (its start-up is printed on its own line: an existing cluster has none). Printed: wall time, speed-up
over the serial run (target >= 1.8 with 2 workers on a 2-core machine), the sum of the cases' own wall times and
the concurrency (that sum over the wall), and whether every case's datasets are bit-identical to the serial run's.
The load average and a control measurement before and after (a pure-Python busy loop on 2 processes at once
against one alone: 2.0 on two idle cores) say how much parallelism the shared machine offered: other processes on
the same cores take their share from the parallel runs.

    python bench/sweep.py                       # 8 cases of 8 s
    python bench/sweep.py --duration 20         # the whole cycle (about 10 s of wall per case)
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import tempfile
import time
from pathlib import Path

from crane_pin.results import Results
from crane_pin.study import load_study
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
    out = {}
    for path in sorted((directory / CASES_DIR).glob("*.h5")):
        results = Results.read(path)
        out[path.name] = {name: results[name].tobytes() for name in results.names()}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=8.0, help="simulated time per case [s] (default 8)")
    parser.add_argument("--workers", type=int, default=2, help="processes and Dask workers (default 2)")
    args = parser.parse_args()
    study = load_study("forest-crane", grids=GRID, overrides=[f"duration={args.duration!r}"])
    print(f"8 cases of forest-crane, {args.duration:g} s each; {os.cpu_count()} cores; "
          f"load average {os.getloadavg()[0]:.2f} before")
    before = free_cores(args.workers)
    with tempfile.TemporaryDirectory(prefix="crane-pin-bench-sweep-") as root:
        walls: dict[str, float] = {}
        busy: dict[str, float] = {}  # the sum of the cases' own wall times [s]

        def timed(name: str, folder: str, **options: object) -> None:
            start = time.perf_counter()
            summary = sweep(study, Path(root) / folder, progress=False, **options)  # type: ignore[arg-type]
            walls[name] = time.perf_counter() - start
            busy[name] = sum(float(row["wall_time"]) for row in summary.rows)

        timed("serial", "serial")
        timed(f"{args.workers} local processes", "pool", workers=args.workers)
        start = time.perf_counter()
        with local_cluster(args.workers) as cluster:  # what --scheduler local:N starts
            startup = time.perf_counter() - start
            timed(f"{args.workers} Dask workers", "dask", scheduler=cluster.scheduler_address)
        reference = datasets(Path(root) / "serial")
        same = {
            "pool": datasets(Path(root) / "pool") == reference,
            "dask": datasets(Path(root) / "dask") == reference,
        }
    serial = walls["serial"]
    print(f"{'runner':<22} {'wall [s]':>9} {'speed-up':>9} {'cases [s]':>10} {'concurrency':>12}")
    for name, wall in walls.items():
        print(f"{name:<22} {wall:9.2f} {serial / wall:9.2f} {busy[name]:10.2f} {busy[name] / wall:12.2f}")
    print("cases [s]: the sum of the cases' own wall times (longer than serial's when the cores are shared); "
          "concurrency: cases / wall")
    print(f"Dask LocalCluster start-up (not in the wall above): {startup:.2f} s")
    print(f"datasets bit-identical to the serial run: pool {same['pool']}, dask {same['dask']}")
    after = free_cores(args.workers)
    print(f"load average after: {os.getloadavg()[0]:.2f}; parallelism the machine offered (a busy loop on "
          f"{args.workers} processes at once against one alone): {before:.2f} before, {after:.2f} after: the "
          "speed-up's ceiling")


if __name__ == "__main__":
    main()
