"""A 100 Hz controller in the loop against the open-loop run: the forest cycle, side by side in one process.

The controller returns the scenario profiles' own rates (the rate each profile has at the next instant; the drives
ramp to it over the hold), so both runs move the crane the same way and the difference in cost is what the
control instants cost: one solver restart per instant (crane_pin/control/session.py keeps the step size and the
Jacobian across it). Columns: wall and CPU time [s] (the machine may be shared: CPU is the steadier figure), steps,
restarts, real-time factor (simulated / wall), the ratio of the wall time to the open-loop run of the same method
and to the scenario's own open-loop run, and the largest deviation of a few signals from the open-loop run of the
same method, relative to the signal's peak.

    python bench/control.py                               # forest-crane, 20 s, bdf (the scenario's) and radau
    python bench/control.py --methods bdf --rate 50
    python bench/control.py --duration 5 --scenario forest-crane-nofriction
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Mapping

import numpy as np

from crane_pin.results import Results
from crane_pin.scenario import load_scenario
from crane_pin.simulate import simulate

SIGNALS = ("joints/j5/position", "drives/j2/load", "points/seat/acceleration")


class ProfileRates:
    """Commands every prescribed drive with its profile's rate at the next instant [m/s or rad/s]."""

    def __init__(self, scenario: str, overrides: list[str], rate: float) -> None:
        spec = load_scenario(scenario, overrides)
        self.rate = rate
        self.profiles = {name: drive.profile(0.0) for name, drive in spec.drives.items() if drive.kind == "prescribed"}

    def __call__(self, t: float, sensors: Mapping[str, object]) -> dict[str, float]:
        ahead = t + 1.0 / self.rate
        return {name: profile(ahead)[1] for name, profile in self.profiles.items()}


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
    args = parser.parse_args()
    overrides = [f"duration={args.duration:g}"]
    own = load_scenario(args.scenario, overrides).solver.method
    methods = args.methods or list(dict.fromkeys([own, "radau"]))
    simulate(args.scenario, overrides=["duration=0.01"])  # the kernels loaded before the clocks start
    print(f"{args.scenario}, {args.duration:g} s, controller at {args.rate:g} Hz returning the profiles' rates")
    print(f"{'run':<22} {'wall':>7} {'cpu':>7} {'steps':>7} {'restarts':>8} {'RTF':>6} {'x same':>6} "
          f"{'x ' + own:>7}  deviation: {' '.join(f'{name.split(chr(47))[1]:>9}' for name in SIGNALS)}")
    baseline: float | None = None
    for method in methods:
        open_loop, wall_open, cpu_open = timed(args.scenario, overrides, method, None)
        if method == own:
            baseline = wall_open
        controller = ProfileRates(args.scenario, overrides, args.rate)
        closed, wall, cpu = timed(args.scenario, overrides, method, controller)
        for label, results, w, c in ((f"{method} open loop", open_loop, wall_open, cpu_open),
                                     (f"{method} {args.rate:g} Hz control", closed, wall, cpu)):
            stats = results.attrs["solver_stats"]
            against = f"{w / baseline:7.2f}" if baseline else f"{'':>7}"
            print(f"{label:<22} {w:7.2f} {c:7.2f} {stats['steps']:7d} {stats.get('control_restarts', 0):8d} "
                  f"{args.duration / w:6.2f} {w / wall_open:6.2f} {against}  "
                  f"{deviation(results, open_loop) if results is closed else ''}")


if __name__ == "__main__":
    main()
