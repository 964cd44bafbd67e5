"""Whole cycles of two revisions side by side: the largest difference of every dataset, relative to its peak.

A change of the dynamics core's implementation (not of its physics) must give the same results to the integrator's
tolerance. This runs `crane-pin simulate NAME` (the scenario's defaults, 1 kHz outputs) with this checkout and with
a git revision (default 81c79b2, the numpy core before the numba kernels) in a temporary worktree, and prints, per
scenario, the datasets ordered by max |after - before| / max |before|, and the largest over all.

    python bench/cycles_diff.py                                   # the five shipped cycles of bench/evaluation.py
    python bench/cycles_diff.py --scenario forest-crane --before HEAD~1 --top 5
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from crane_pin.results import Results

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))
from common import simulate_process  # noqa: E402
from evaluation import CYCLES, _worktree  # noqa: E402

NOISE = 1e-6  # a dataset whose peak is below this is round-off around zero (a joint at rest)


def _differences(after: Results, before: Results) -> list[tuple[float, float, str]]:
    """(relative, absolute, name) of every dataset both runs have, on their common samples (relative: nan for a
    dataset whose peak is below NOISE)."""
    rows = []
    n = min(len(after.time), len(before.time))
    for name in sorted(set(after.names()) & set(before.names())):
        a, b = np.asarray(after[name][:n], dtype=float), np.asarray(before[name][:n], dtype=float)
        if a.shape != b.shape or not a.size:
            continue
        absolute = float(np.nanmax(np.abs(a - b)))
        peak = float(np.nanmax(np.abs(b)))
        rows.append((absolute / peak if peak > NOISE else float("nan"), absolute, name))
    return sorted(rows, key=lambda row: -1.0 if np.isnan(row[0]) else row[0], reverse=True)


def main() -> None:
    """Run and print the tables."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--before", default="81c79b2", help="git revision to compare with (default: 81c79b2)")
    parser.add_argument("--scenario", action="append", help="scenario (repeatable; default: the five cycles)")
    parser.add_argument("--top", type=int, default=8, help="datasets listed per scenario (default 8)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        where = Path(tmp)
        tree = _worktree(args.before, where)
        try:
            for name in args.scenario or CYCLES:
                runs = {}
                for label, env_tree in (("before", tree), ("after", None)):
                    env = dict(os.environ)
                    if env_tree is not None:
                        env["PYTHONPATH"] = str(env_tree)
                    out = where / f"{name}-{label}.h5"
                    done = simulate_process(name, out, env=env)
                    runs[label] = (done, out)
                (before_run, before_file), (after_run, after_file) = runs["before"], runs["after"]
                print(f"\n{name}: before {before_run.message}, {before_run.wall:.1f} s; after {after_run.message}, "
                      f"{after_run.wall:.1f} s")
                if before_run.message != "complete" or after_run.message != "complete":
                    continue
                rows = _differences(Results.read(after_file), Results.read(before_file))
                print("  | dataset | max abs difference | of its peak |\n  |---|---|---|")
                for relative, absolute, dataset in rows[: args.top]:
                    print(f"  | {dataset} | {absolute:.3g} | {relative:.2e} |")
                for relative, absolute, dataset in (r for r in rows if r[2] in ("q", "v")):
                    print(f"  | {dataset} | {absolute:.3g} | {relative:.2e} |")
                noise = [r for r in rows if np.isnan(r[0])]
                if noise:
                    print(f"  ({len(noise)} datasets round-off around zero, peak < {NOISE:g}: largest difference "
                          f"{max(r[1] for r in noise):.2g})")
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)], check=False)


if __name__ == "__main__":
    main()
