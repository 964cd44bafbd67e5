"""The whole forest-crane cycle (20 s): wall time and real-time factor of the stiff methods, and their accuracy.

RK4 at dt = 1e-5 s over the 20 s cycle would take hours, so the accuracy reference for the whole cycle is radau at
rtol 1e-10 (PHYSICS.md section 8: "a stiff method at tight tolerance, cross-checked against RK4 at 1e-5 s on
windows"; bench/forest_crane.py does that cross-check, with --start for the telescoping window). The RK4 time for
the cycle is extrapolated from its measured cost per simulated second on a window (`--rk4-window`, default 0.2 s
from t = 10 s, the telescope sliding), and labelled so.

    python bench/forest_cycle.py                         # forest-crane (set1, d = 0.10)
    python bench/forest_cycle.py --scenario forest-crane-set2-d020
    python bench/forest_cycle.py --cache /tmp/refs       # keep the reference (reused as it is)
"""

from __future__ import annotations

import argparse
from pathlib import Path

from common import Candidate, Signal, cycle_table, run, start_state

SIGNALS = (
    Signal("seat acc", "points/seat/acceleration", 0.1),
    Signal("f_dr4", "drives/j4/load", 1e4),
    Signal("trunk v_cog", "bodies/trunk/com_velocity", 1.0),
)

CANDIDATES = (
    Candidate("radau rtol=1e-6", "radau", ("solver.rtol=1e-6", "solver.atol=1e-8")),
    Candidate("bdf rtol=1e-6", "bdf", ("solver.rtol=1e-6", "solver.atol=1e-8")),
    Candidate("radau rtol=1e-8", "radau", ("solver.rtol=1e-8", "solver.atol=1e-10")),
)
REFERENCE = Candidate("radau rtol=1e-10", "radau", ("solver.rtol=1e-10", "solver.atol=1e-12"))


def main() -> None:
    """Run the candidates and the tight reference over the cycle, and RK4 on a window; print one table."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", default="forest-crane")
    parser.add_argument("--duration", type=float, default=20.0, help="simulated time [s] (default: the cycle)")
    parser.add_argument("--rk4-start", type=float, default=10.0, help="start of the RK4 timing window [s]")
    parser.add_argument("--rk4-window", type=float, default=0.2, help="RK4 timing window [s]")
    parser.add_argument("--cache", type=Path, help="directory to keep the reference in (reused when present)")
    args = parser.parse_args()
    scenario, duration = args.scenario, args.duration

    state = start_state(scenario, args.rk4_start)
    rk4, rk4_wall = run(scenario, "rk4", ("solver.dt=1e-5",), args.rk4_window, args.rk4_start, state)
    rk4_per_second = rk4_wall / args.rk4_window
    rk4_cycle = rk4_per_second * duration
    print(
        f"RK4 dt=1e-5 s: {rk4_wall:.1f} s wall for {args.rk4_window:g} s from t = {args.rk4_start:g} s "
        f"({rk4.attrs['solver_stats']['steps']} steps): {rk4_per_second:.0f} s per simulated second, "
        f"{rk4_cycle:.0f} s for the cycle (extrapolated)"
    )
    cycle_table(scenario, duration, CANDIDATES, SIGNALS, REFERENCE, cache=args.cache, baseline=("vs RK4", rk4_cycle))


if __name__ == "__main__":
    main()
