"""Throughput of ``crane-pin loads`` over a whole cycle: --from a results file, --rigid (the scenario's profiles and
a motion file of the same joints), and --follow, against the forward run's wall time.

    python bench/loads.py [--scenario forest-crane] [--duration 20] [--repeat 3] [--profile]

The forward run (``simulate``, the scenario's own method) is timed once and written to a temporary file, which
--from then reads. The fast modes run ``--repeat`` times and the best wall time is shown (a shared machine's noise is
all on the slow side). "computation" is the inverse dynamics and, for --rigid, the held motion (with the initial
static equilibrium) and the bristle states: the call without reading files, loading the model and building the
system; "total" is the whole call. --profile prints
where the inverse dynamics of --from spends its time (cProfile, by own time).
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from crane_pin.inverse import batched_inverse_outputs, drive_loads, loads_from
from crane_pin.motion import read_motion
from crane_pin.results import Results
from crane_pin.scenario import loads_scenario
from crane_pin.simulate import build_system, simulate


def _best(call: Callable[[], Results], repeat: int) -> tuple[Results, float, float]:
    """The results of the fastest of ``repeat`` calls, its total wall time and its process CPU time [s]."""
    best: tuple[Results, float, float] | None = None
    for _ in range(repeat):
        begin, cpu = time.perf_counter(), time.process_time()
        results = call()
        wall, cpu = time.perf_counter() - begin, time.process_time() - cpu
        if best is None or wall < best[1]:
            best = (results, wall, cpu)
    assert best is not None
    return best


def _computation(results: Results) -> float:
    """The inverse dynamics' wall time [s], plus the held motion's for --rigid (attributes of the loads)."""
    return float(results.attrs["inverse_wall_time"]) + float(results.attrs.get("motion_wall_time", 0.0))


def _motion_file(recorded: Results, joints: list[str], path: Path) -> Path:
    """The driven joints' recorded positions as a motion CSV (time and one column per joint, full precision)."""
    columns = np.column_stack([recorded.time, *(recorded[f"joints/{joint}/position"] for joint in joints)])
    np.savetxt(path, columns, fmt="%.17g", delimiter=",", header="time," + ",".join(joints), comments="")
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", default="forest-crane", help="shipped scenario (default forest-crane)")
    parser.add_argument("--duration", type=float, help="simulated time [s] (default: the scenario's, 20 s)")
    parser.add_argument("--repeat", type=int, default=3, help="runs of each fast mode, the best shown (default 3)")
    parser.add_argument("--profile", action="store_true", help="profile the inverse dynamics of --from")
    args = parser.parse_args()
    overrides = [] if args.duration is None else [f"duration={args.duration}"]
    with tempfile.TemporaryDirectory() as folder:
        run = Path(folder) / "run.h5"
        begin, cpu = time.perf_counter(), time.process_time()
        recorded = simulate(args.scenario, overrides=overrides, output=run)
        forward, forward_cpu = time.perf_counter() - begin, time.process_time() - cpu
        n = len(recorded)
        joints = list(recorded.group("drives"))
        motion_path = _motion_file(recorded, joints, Path(folder) / "motion.csv")
        print(f"== {args.scenario}: {n} samples over {float(recorded.time[-1]):g} s; forward run (simulate, "
              f"{recorded.attrs['method']}) {forward:.2f} s wall, {forward_cpu:.2f} s CPU ==")
        print(f"{'mode':<24}{'computation [s]':>17}{'total [s]':>11}{'total CPU [s]':>15}{'samples/s':>12}"
              f"{'vs forward':>12}{'max |d load|/peak':>19}")
        peak = max(float(np.max(np.abs(recorded[f"drives/{joint}/load"]))) for joint in joints)

        def row(label: str, results: Results, total: float, cpu: float, compare: bool = True) -> None:
            compute = _computation(results)
            gap = max(float(np.max(np.abs(results[f"drives/{joint}/load"] - recorded[f"drives/{joint}/load"])))
                      for joint in joints) / peak if compare and len(results) == n else float("nan")
            print(f"{label:<24}{compute:>17.3f}{total:>11.3f}{cpu:>15.3f}{len(results) / compute:>12.0f}"
                  f"{total / forward:>12.3f}{gap:>19.2e}", flush=True)

        row("--from", *_best(lambda: loads_from(run), args.repeat))
        row("--rigid (profiles)", *_best(lambda: drive_loads(args.scenario, overrides, mode="rigid"), args.repeat))
        motion = read_motion(motion_path, joints)
        row("--motion --rigid", *_best(lambda: drive_loads(args.scenario, overrides, mode="rigid", motion=motion),
                                       args.repeat))
        row("--follow (profiles)", *_best(lambda: drive_loads(args.scenario, overrides, mode="follow"), 1))
        print("max |d load|/peak: the largest drive-load difference to the forward run, over the largest drive load "
              "(--rigid differs by what the held passive coordinates do not move)")
        if args.profile:
            scenario = loads_scenario(str(recorded.attrs["scenario"]), name=str(recorded.attrs["scenario_name"]))
            system = build_system(scenario)
            z = recorded["lugre/z"] if "lugre/z" in recorded else np.zeros((n, 0))
            arrays = (recorded.time, recorded["q"], recorded["v"], recorded["a"], z)
            profiler = cProfile.Profile()
            profiler.runcall(batched_inverse_outputs, system, *arrays)
            pstats.Stats(profiler).sort_stats("tottime").print_stats(12)


if __name__ == "__main__":
    main()
