"""Memory of a long run: peak resident memory of ``crane-pin simulate`` for a short and a 100 times longer run.

The samples are streamed into the results file (crane_pin.results.ResultsWriter), so the peak resident set size
(ru_maxrss of the child process) should not grow with the run's length: issue 9 asks for the long run within 20 %
of the short one. Each run is a fresh subprocess, so the figures do not share a heap.

    python bench/memory.py                                   # forest-crane-nofriction, 20 s and 2000 s at 100 Hz
    python bench/memory.py --short 20 --long 2000 --rate 100 --scenario forest-crane-nofriction
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import h5py


def peak_rss(scenario: str, duration: float, rate: float, output: Path) -> tuple[float, float, int, int]:
    """Run ``crane-pin simulate`` in a child process.

    Returns:
        (peak resident set size [MB], wall time [s], samples written, bytes of one sample over all datasets).
    """
    command = [
        sys.executable, "-m", "crane_pin.cli", "simulate", scenario, "--no-progress", "-o", str(output),
        "--set", f"duration={duration!r}", "--set", f"output_rate={rate!r}",
    ]
    start = time.perf_counter()
    child = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(child.pid, 0)
    wall = time.perf_counter() - start
    code = os.waitstatus_to_exitcode(status)
    if code != 0:
        message = child.stderr.read().decode() if child.stderr is not None else ""
        raise SystemExit(f"{' '.join(command)}: exit {code}: {message}")
    with h5py.File(output, "r") as h5:
        samples = int(h5["time"].shape[0])
        row = 0

        def add(name: str, item: object) -> None:
            nonlocal row
            if isinstance(item, h5py.Dataset):
                row += int(item.dtype.itemsize) * int(item.size // max(item.shape[0], 1))

        h5.visititems(add)
    return usage.ru_maxrss / 1024.0, wall, samples, row  # ru_maxrss is in kB on Linux


def main() -> None:
    """Run both lengths and print one table and the ratio of the peaks."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", default="forest-crane-nofriction")
    parser.add_argument("--short", type=float, default=20.0, help="simulated time of the short run [s]")
    parser.add_argument("--long", type=float, default=2000.0, help="simulated time of the long run [s]")
    parser.add_argument("--rate", type=float, default=100.0, help="output_rate [Hz]")
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as directory:
        for duration in (args.short, args.long):
            rss, wall, samples, row = peak_rss(args.scenario, duration, args.rate, Path(directory) / "run.h5")
            rows.append((duration, rss, wall, samples, row))
    print(f"{args.scenario}, output_rate {args.rate:g} Hz, one subprocess per run")
    print(f"{'simulated [s]':>14} {'samples':>9} {'samples in memory [MB]':>23} {'peak RSS [MB]':>14} {'wall [s]':>9}")
    for duration, rss, wall, samples, row in rows:
        print(f"{duration:14g} {samples:9d} {samples * row / 1e6:23.1f} {rss:14.1f} {wall:9.1f}")
    ratio = rows[1][1] / rows[0][1]
    verdict = "within" if ratio <= 1.2 else "NOT within"
    print(f"peak RSS long / short = {ratio:.3f} ({verdict} 20 %)")


if __name__ == "__main__":
    main()
