"""A 100 Hz controller in the loop against the open-loop run: the forest cycle, side by side in one process.

The controller returns the scenario profiles' own rates (the rate each profile has at the next instant; the drives
ramp to it over the hold), so both runs move the crane the same way and the difference in cost is what the
control instants cost: one solver restart per instant (crane_pin/control/session.py keeps the step size and the
Jacobian across it). The rows run interleaved, --repeat rounds, so that a shared machine's load falls on all of
them alike. Columns: wall and CPU time [s] (the least of the rounds), steps, restarts, real-time factor (simulated /
wall), the ratio of the wall time to the open-loop run of the same method and to the scenario's own open-loop run
(the median of the rounds' ratios), and the largest deviation of a few signals from the open-loop run of the same
method, relative to the signal's peak.

    python bench/control.py                               # forest-crane, 20 s, bdf (the scenario's) and radau
    python bench/control.py --methods bdf --rate 50
    python bench/control.py --duration 5 --scenario forest-crane-nofriction
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from crane_pin.control import ProfileRates
from crane_pin.results import Results
from crane_pin.scenario import load_scenario
from crane_pin.simulate import simulate

SIGNALS = ("joints/j5/position", "drives/j2/load", "points/seat/acceleration")


def timed(scenario: str, overrides: list[str], method: str, controller: ProfileRates | None) -> tuple[Results, float,
                                                                                                        float]:
    """The run, its wall time and its CPU time [s]."""
    wall, cpu = time.perf_counter(), time.process_time()
    results = simulate(scenario, overrides=overrides, method=method, controller=controller)
    return results, time.perf_counter() - wall, time.process_time() - cpu


def deviation(results: Results, reference: Results) -> str:
    """max |y - y_ref| / max |y_ref| of each of SIGNALS."""
    cells = []
    for name in SIGNALS:
        value, ref = np.asarray(results[name]), np.asarray(reference[name])
        cells.append(f"{np.abs(value - ref).max() / max(np.abs(ref).max(), 1e-300):9.1e}")
    return " ".join(cells)


def main() -> None:
    """Run the open-loop and the controlled cycle per method; print one table."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", default="forest-crane")
    parser.add_argument("--duration", type=float, default=20.0, help="simulated time [s] (default: the cycle)")
    parser.add_argument("--rate", type=float, default=100.0, help="control rate [Hz] (default 100)")
    parser.add_argument("--methods", nargs="+", help="integrators (default: the scenario's, and radau)")
    parser.add_argument("--repeat", type=int, default=3,
                        help="rounds of every row (default 3): the least times, the median of each round's ratios")
    args = parser.parse_args()
    overrides = [f"duration={args.duration:g}"]
    own = load_scenario(args.scenario, overrides).solver.method
    methods = args.methods or list(dict.fromkeys([own, "radau"]))
    simulate(args.scenario, overrides=["duration=0.01"])  # the kernels loaded before the clocks start
    print(f"{args.scenario}, {args.duration:g} s, controller at {args.rate:g} Hz returning the profiles' rates")
    print(f"{'run':<22} {'wall':>7} {'cpu':>7} {'steps':>7} {'restarts':>8} {'RTF':>6} {'x same':>6} "
          f"{'x ' + own:>7}  deviation: {' '.join(f'{name.split(chr(47))[1]:>9}' for name in SIGNALS)}")
    rows = [(method, controlled) for method in methods for controlled in (False, True)]
    walls: dict[tuple[str, bool], list[float]] = {row: [] for row in rows}
    cpus: dict[tuple[str, bool], list[float]] = {row: [] for row in rows}
    results: dict[tuple[str, bool], Results] = {}
    for _ in range(args.repeat):  # interleaved: every row of a round sees the same load of a shared machine
        for method, controlled in rows:
            controller = ProfileRates(args.scenario, args.rate, tuple(overrides)) if controlled else None
            results[method, controlled], wall, cpu = timed(args.scenario, overrides, method, controller)
            walls[method, controlled].append(wall)
            cpus[method, controlled].append(cpu)
    for method, controlled in rows:
        row, same, base = (method, controlled), (method, False), (own, False)
        stats = results[row].attrs["solver_stats"]
        same_ratio = float(np.median(np.divide(walls[row], walls[same])))
        base_ratio = float(np.median(np.divide(walls[row], walls[base]))) if base in walls else math.nan
        label = f"{method} {args.rate:g} Hz control" if controlled else f"{method} open loop"
        print(f"{label:<22} {min(walls[row]):7.2f} {min(cpus[row]):7.2f} {stats['steps']:7d} "
              f"{stats.get('control_restarts', 0):8d} {args.duration / min(walls[row]):6.2f} {same_ratio:6.2f} "
              f"{base_ratio:7.2f}  {deviation(results[row], results[same]) if controlled else ''}")

if __name__ == "__main__":
    main()
