"""Wall time of load charts: 10,000 configurations of forest-crane (boom x telescope) and mobile-crane (lift stroke
x telescope, loops closed per configuration), each with the rated load, support forces and drive loads, on flexible
supports (the static equilibrium on the supports' springs, tipping and lift-off loads bisected to 1 kg) and rigid.

    python bench/charts.py [--n 100] [--supports flexible,rigid]          n x n grid per crane
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from crane_pin.charts import load_chart

GRIDS = {
    "forest-crane": {"j2": (-0.2, 1.2), "j4": (0.0, 2.0)},
    "mobile-crane": {"lift_stroke": (0.6, 1.2), "z4": (0.0, 2.5)},
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n", type=int, default=100, help="points per grid axis (default 100: 10,000 configurations)")
    parser.add_argument("--supports", default="flexible,rigid", help="flexible, rigid or both (default)")
    args = parser.parse_args()
    for supports in args.supports.split(","):
        for scenario, axes in GRIDS.items():
            grid = {joint: np.linspace(low, high, args.n) for joint, (low, high) in axes.items()}
            load_chart(scenario, {joint: values[:2] for joint, values in grid.items()})  # imports, model loading
            start = time.perf_counter()
            chart = load_chart(scenario, grid, payloads=np.linspace(0.0, 2000.0, 5), supports=supports)
            wall = time.perf_counter() - start
            n = chart.rated_load.size
            print(
                f"{scenario:14s} {supports:8s} {n:6d} configurations x {len(chart.payloads)} payloads: {wall:.3f} s "
                f"wall ({1e6 * wall / n:.1f} us per configuration), rated load {chart.rated_load.min():.0f} .. "
                f"{chart.rated_load.max():.0f} kg, tipping load {chart.tipping_load.min():.0f} .. "
                f"{chart.tipping_load.max():.0f} kg"
            )


if __name__ == "__main__":
    main()
