"""Benchmark of the loader crane of seed 000, per load model: the whole 20 s cycle, RTF and errors side by side.

For each load model (point mass: mobile-crane, rigid body on one rope: mobile-crane-rigid, box on four slings from a
hook: mobile-crane-slings) the scenario's default solver (what `crane-pin simulate NAME` runs: radau at rtol 3e-5),
the same as a whole `crane-pin simulate` process, and the other candidate settings (bdf at 1e-6 was the default
before radau batched its stages) run the whole cycle against a tight reference, radau at rtol 1e-10 (atol 1e-12).
The reference is checked against radau at rtol 1e-11 (atol 1e-13; at rtol 1e-9 if that fails, or with
--check-rtol 1e-9, which is cheaper): the "ref check" row is the difference, the reference's own error (with the
looser check: the check's error, which bounds the reference's). The references are slow (minutes each), so
`--cache DIR` keeps them (reused as they are: delete them after changing the model or the code).

Columns: wall time [s], steps, f evaluations, real-time factor, speed-up over the reference, the maximum loop
residual max |r_B - r_A| [m] over every loops/<name>/residual and sample, the lift-off and touch-down events
(count, and the largest shift of their times against the reference's when both have the same sequence), then the
error max |y - y_ref| / max |y_ref| over the cycle of the hoist rope tension, the sway angles, the lift cylinder
force, the load's kinetic energy (the companion paper's indicator), the telescope cylinder's force (its stick-slip
friction: the most sensitive load), the support forces (every support, all three components) and the static
stability margin (while it is finite: the samples where the reference's margin is
infinite, no overturning moment, are left out).

`--window` instead runs a window of the cycle against RK4 at dt = 1e-5 s (about 1 s of wall time per 1e-3 s
simulated on a laptop core: ~16 min per simulated second) with relative L2 errors, the check of the stiff
reference on a window (PHYSICS.md section 8):

    nice -n 10 python bench/mobile_crane.py --cache /tmp/refs                     # the three cycles, ~1 h
    python bench/mobile_crane.py --scenario mobile-crane --duration 5 --cache /tmp/refs   # the lift only
    python bench/mobile_crane.py --window 0.2                                     # RK4 check, 0..0.2 s
    python bench/mobile_crane.py --start 1 --window 1 --cache /tmp/refs           # RK4 check, the lift
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from common import Candidate, Column, Signal, bench_table, cycle_table, peak_relative

from crane_pin.plots import support_events
from crane_pin.results import Results
from crane_pin.scenario import load_scenario
from crane_pin.simulate import build_system

SCENARIOS = ("mobile-crane", "mobile-crane-rigid", "mobile-crane-slings")

SIGNALS = (
    Signal("T_hoist", "ropes/hoist/tension", 1e4),  # [N] (load weight 1.47e4 N)
    Signal("sway", "ropes/hoist/sway", 1.0),  # [rad], both angles together
    Signal("F_lift", "drives/lift_stroke/load", 1e5),  # [N]
    Signal("E_kin load", "energy/load_kinetic", 1e3),  # [J]
    Signal("F_tele", "drives/z4/load", 1e4),  # [N]: the telescope's stick-slip friction, the most sensitive load
)
MARGIN = "stability/margin"

CANDIDATES = (
    Candidate("radau rtol=1e-6", "radau", ("solver.rtol=1e-6", "solver.atol=1e-8")),
    Candidate("bdf rtol=1e-6", "bdf", ("solver.rtol=1e-6", "solver.atol=1e-8")),
    Candidate("radau rtol=1e-8", "radau", ("solver.rtol=1e-8", "solver.atol=1e-10")),
    Candidate("bdf rtol=1e-8", "bdf", ("solver.rtol=1e-8", "solver.atol=1e-10")),
)
CYCLE_CANDIDATES = (
    Candidate("default (scenario solver)", None, ()),
    Candidate("bdf rtol=1e-6", "bdf", ("solver.rtol=1e-6", "solver.atol=1e-8")),
    Candidate("radau rtol=1e-4", "radau", ("solver.rtol=1e-4", "solver.atol=1e-8")),
    Candidate("radau rtol=3e-5", "radau", ("solver.rtol=3e-5", "solver.atol=1e-8")),
    Candidate("radau rtol=1e-6", "radau", ("solver.rtol=1e-6", "solver.atol=1e-8")),
    Candidate("bdf rtol=1e-8", "bdf", ("solver.rtol=1e-8", "solver.atol=1e-10")),
)
REFERENCE = Candidate("radau rtol=1e-10", "radau", ("solver.rtol=1e-10", "solver.atol=1e-12"))


def radau(rtol: float) -> Candidate:
    """Radau at ``rtol`` [-] and atol = rtol / 100 (the reference's ratio)."""
    return Candidate(f"radau rtol={rtol:g}", "radau", (f"solver.rtol={rtol:g}", f"solver.atol={rtol * 1e-2:g}"))


def max_loop_residual(results: Results) -> float:
    """The largest closure error of any loop at any sample [m] (0 for a model without loops)."""
    names = [f"loops/{loop}/residual" for loop in results.group("loops")]
    return max((float(np.max(np.abs(results[name]))) for name in names if name in results), default=0.0)


def event_cell(results: Results, reference: Results) -> str:
    """The number of events, and the largest time shift [s] against the reference's when the sequences match."""
    mine, theirs = support_events(results), support_events(reference)
    if [e[1:] for e in mine] != [e[1:] for e in theirs]:
        return f"{len(mine)} (ref {len(theirs)})"
    if not mine:
        return "0"
    return f"{len(mine)}, dt {max(abs(a[0] - b[0]) for a, b in zip(mine, theirs, strict=True)):.1e}"


LOOP_RESIDUAL = Column("max loop res [m]", lambda results, _reference: f"{max_loop_residual(results):.2e}")
EVENTS = Column("events, max |dt| [s]", event_cell)


def cycle_error(value: np.ndarray, reference: np.ndarray, scale: float) -> float | None:
    """:func:`peak_relative` over the samples where the reference is finite (the margin is inf without overturning).

    Args:
        value: The signal, shape (n, k).
        reference: The reference signal, same shape.
        scale: Typical magnitude of the signal [its unit].
    """
    finite = np.all(np.isfinite(reference), axis=1)
    return peak_relative(value[finite], reference[finite], scale)


def cycle_signals(scenario: str) -> tuple[Signal, ...]:
    """The compared signals of a scenario: :data:`SIGNALS`, every support's force together, the margin."""
    supports = build_system(load_scenario(scenario)).supports.names
    forces = Signal("F_supports", tuple(f"supports/{name}/force" for name in supports), 1e4)  # [N]
    return (*SIGNALS, forces, Signal("margin", MARGIN, 1.0))


def main() -> None:
    """Parse the arguments and run one table per load model."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", action="append", help=f"scenario(s) (default: {', '.join(SCENARIOS)})")
    parser.add_argument("--duration", type=float, default=20.0, help="simulated time [s] (default: the cycle)")
    parser.add_argument("--window", type=float,
                        help="instead of the cycle: a window [s] against RK4 at --reference-dt (e.g. 0.2)")
    parser.add_argument("--start", type=float, default=0.0, help="start of the --window [s] (e.g. 1: the lift)")
    parser.add_argument("--methods", nargs="*", help="only these methods (default, radau, bdf)")
    parser.add_argument("--reference-dt", type=float, default=1e-5, help="RK4 step of the --window reference [s]")
    parser.add_argument("--no-process", action="store_true", help="skip the `crane-pin simulate` process row")
    parser.add_argument("--check-rtol", type=float, default=1e-11,
                        help="rtol of the reference's check (default 1e-11, 10x tighter; if it fails: 1e-9)")
    parser.add_argument("--cache", type=Path, help="directory to keep the references in (reused when present)")
    args = parser.parse_args()
    checks = tuple(dict.fromkeys((radau(args.check_rtol), radau(1e-9))))
    for scenario in args.scenario or SCENARIOS:
        if args.window is not None:
            bench_table(
                scenario, args.window, CANDIDATES, SIGNALS, methods=args.methods, columns=(LOOP_RESIDUAL,),
                reference_dt=args.reference_dt, cache=args.cache, start=args.start,
            )
            continue
        cycle_table(
            scenario, args.duration, CYCLE_CANDIDATES, cycle_signals(scenario), REFERENCE, checks=checks,
            cache=args.cache, error=cycle_error, error_name="max |y - y_ref| / max |y_ref| over the cycle",
            columns=(LOOP_RESIDUAL, EVENTS), process=not args.no_process, methods=args.methods,
        )


if __name__ == "__main__":
    main()
