"""Record the dynamics corpus: states of real runs and their x', made by one commit, for tests/test_corpus.py.

The corpus fixes the physics of the right-hand side while its implementation changes (issue 17: the numpy core
replaced by numba kernels). For each case it stores states and, evaluated by the commit that made the file:

- ``single``: states of a real run (q, v, z of its samples), each evaluated alone (the scalar call scipy makes),
  with the friction iterations and unconverged (fallback) counts of that call;
- ``columns``: the finite-difference Jacobian's batch of one state (System.jacobian's perturbed states), evaluated
  as one batch with the Jacobian's sharing, and its counts;
- ``stress``: states off the run: bristles x100, random velocities, and (loader crane) the states at the pads'
  lift-offs of a heavy load, evaluated alone.

    python tests/data/make_corpus.py            # writes tests/data/corpus_<case>.npz (a few minutes)

The commit's hash is stored in each file (attribute ``commit``); a dirty work tree is refused.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from crane_pin.results import Results
from crane_pin.scenario import load_scenario
from crane_pin.simulate import build_system, simulate

HERE = Path(__file__).resolve().parent
# name -> (scenario, overrides, number of run states)
CASES = {
    "forest-set1": ("forest-crane", [], 16),
    "forest-set2": ("forest-crane-set2-d010", [], 12),
    "forest-nofriction": ("forest-crane-nofriction", [], 10),
    "mobile-point": ("mobile-crane", [], 12),
    "mobile-rigid": ("mobile-crane-rigid", [], 10),
    "mobile-slings": ("mobile-crane-slings", [], 10),
}
LIFT_OFF = ("mobile-crane", ["load.mass=5000", "duration=8.6"])  # the pads lift off before the crane tips


def _commit() -> str:
    root = HERE.parent.parent
    dirty = subprocess.run(["git", "status", "--porcelain", "crane_pin"], cwd=root, capture_output=True, text=True)
    if dirty.stdout.strip():
        sys.exit("make_corpus: crane_pin/ has uncommitted changes; the corpus must be made by a commit")
    return subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True,
                          check=True).stdout.strip()


def _counts(system, before: tuple[int, int]) -> tuple[int, int]:
    stats = system.stats
    return stats.friction_iterations - before[0], stats.friction_unconverged - before[1]


def _snapshot(system) -> tuple[int, int]:
    return system.stats.friction_iterations, system.stats.friction_unconverged


def _run_states(results: Results, system, count: int) -> tuple[np.ndarray, np.ndarray]:
    rows = np.unique(np.linspace(1, len(results.time) - 1, count).round().astype(int))
    z = results["lugre/z"] if "lugre/z" in results else None
    states = [system.state_from(results["q"][r], results["v"][r], None if z is None else z[r]) for r in rows]
    return results.time[rows], np.array(states)


def _evaluate_singles(system, times: np.ndarray, states: np.ndarray) -> dict[str, np.ndarray]:
    xdot, iterations, unconverged = [], [], []
    for t, x in zip(times, states, strict=True):
        before = _snapshot(system)
        xdot.append(system.evaluate(float(t), x))
        it, un = _counts(system, before)
        iterations.append(it)
        unconverged.append(un)
    return {"xdot": np.array(xdot), "iterations": np.array(iterations), "unconverged": np.array(unconverged)}


def _columns(system, t: float, x: np.ndarray) -> dict[str, np.ndarray]:
    """The Jacobian's batch of (t, x) as System.jacobian makes it."""
    columns = system.layout.differentiated
    steps = 1e-7 * np.maximum(np.abs(x[:columns]), system.assembly.fd_scale[:columns])
    states = np.repeat(x[None, :], columns + 1, axis=0)
    states[np.arange(1, columns + 1), np.arange(columns)] += steps
    before = _snapshot(system)
    xdot = system.forward(np.full(columns + 1, t), states, shared=system._jacobian_shared).xdot.copy()
    it, un = _counts(system, before)
    return {"columns_t": np.array(t), "columns_states": states, "columns_xdot": xdot,
            "columns_iterations": np.array(it), "columns_unconverged": np.array(un)}


def _stress(system, times: np.ndarray, states: np.ndarray, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    layout = system.layout
    out_t, out_x = [], []
    for t, x in zip(times[::3], states[::3], strict=True):
        if system.friction.n:
            y = x.copy()
            y[layout.z] *= 100.0
            out_t.append(t)
            out_x.append(y)
        y = x.copy()
        y[layout.v] += rng.standard_normal(layout.v.stop - layout.v.start) * 0.3
        out_t.append(t)
        out_x.append(y)
    return np.array(out_t), np.array(out_x)


def make(name: str, commit: str) -> Path:
    scenario, overrides, count = CASES[name]
    print(f"{name}: running {scenario} {' '.join(overrides)}", flush=True)
    results = simulate(scenario, overrides=[*overrides, "output_rate=50"])
    system = build_system(load_scenario(scenario, overrides=overrides))
    times, states = _run_states(results, system, count)
    arrays: dict[str, np.ndarray] = {"times": times, "states": states}
    arrays.update(_evaluate_singles(system, times, states))
    middle = len(times) // 2
    arrays.update(_columns(system, float(times[middle]), states[middle]))
    s_times, s_states = _stress(system, times, states, seed=len(name))
    if name == "mobile-point":
        lift = simulate(LIFT_OFF[0], overrides=[*LIFT_OFF[1], "output_rate=1000"])
        events = [e["time"] for e in lift.attrs.get("support_events", []) if e["event"] == "lift-off"][:4]
        heavy = build_system(load_scenario(LIFT_OFF[0], overrides=LIFT_OFF[1][:1]))
        if events:
            rows = [int(np.argmin(np.abs(lift.time - t))) for t in events]
            pads = np.array([heavy.state_from(lift["q"][r], lift["v"][r], lift["lugre/z"][r]) for r in rows])
            arrays["liftoff_times"] = lift.time[rows]
            arrays["liftoff_states"] = pads
            arrays["liftoff_switching"] = np.array([heavy.switching_functions(float(t), x)
                                                     for t, x in zip(lift.time[rows], pads, strict=True)])
            lifted = _evaluate_singles(heavy, lift.time[rows], pads)
            arrays.update({f"liftoff_{k}": v for k, v in lifted.items()})
    arrays["stress_times"], arrays["stress_states"] = s_times, s_states
    arrays.update({f"stress_{k}": v for k, v in _evaluate_singles(system, s_times, s_states).items()})
    arrays["blocks"] = np.array(_blocks(system))
    path = HERE / f"corpus_{name}.npz"
    np.savez_compressed(path, commit=np.array(commit), scenario=np.array(scenario),
                        overrides=np.array(overrides, dtype=str), **arrays)
    print(f"  {path.name}: {len(times)} run states, {len(s_times)} stress states", flush=True)
    return path


def _blocks(system) -> list[tuple[int, int]]:
    """(start, stop) of each block of the state: dq, v, z, slip, lagged N, energies, dependent dq."""
    layout = system.layout
    spans = [layout.dq, layout.v, layout.z, layout.slip, layout.normal,
             slice(layout.dissipated, layout.dissipated + 1), slice(layout.drive_work, layout.drive_work + 1),
             layout.dependent]
    return [(s.start, s.stop) for s in spans]


if __name__ == "__main__":
    commit = _commit()
    for case in sys.argv[1:] or CASES:
        make(case, commit)
