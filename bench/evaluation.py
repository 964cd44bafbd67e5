"""Cost of one evaluation of the equations of motion, before and after a change, measured side by side in one run.

For the forest crane with friction off and with friction set 1, and for the loader crane (2 loops, 10 friction
joints): the CPU time of one `System.evaluate` (the scalar call scipy makes) at states of a real run, the cost of the
stiff solvers' Jacobian (batched forward differences, against pinocchio's analytical rigid-body derivatives for
scale), a breakdown of where the time goes (with pinocchio's share: its calls per evaluation and their time, the
rest being Python and numpy), the start-up floor of a process (the interpreter and the imports of a run), and the
whole-cycle wall time and real-time factor of `crane-pin simulate` for the shipped cranes (the process's, and the
solver's as simulate prints it; --cycle-rounds alternated processes per tree, medians), the wall time of a process
that runs 1 ms of the forest cycle (warm kernel cache), and the first compilation of the kernels from a cold cache
(a fresh NUMBA_CACHE_DIR).

"Before" is a git revision (default: 81c79b2, the numpy core, the last commit before its layers became numba
kernels), checked out in a temporary worktree; "after" is this checkout. One evaluation and the Jacobian are
measured with both trees' crane_pin loaded in one child process, interleaved repetition by repetition, at the same
states, so that the machine's minute falls on both alike; a process is still a draw of its own (two trees with the
same evaluation code, in one process, measured 21 and 31 us once, friction off, and 30-31 us both in the next two
processes), so the figures are the minimum over --rounds such processes. The whole cycles are alternated processes
of each tree. Times are CPU times of the measuring process (time.process_time), minimum over repetitions.

    python bench/evaluation.py                       # evaluations, breakdown, and the whole cycles
    python bench/evaluation.py --no-cycles           # evaluations and breakdown only
    python bench/evaluation.py --before HEAD~3
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
CASES = ("forest-crane-nofriction", "forest-crane", "mobile-crane")
STATE_TIMES = (2.0, 5.0, 9.0)  # [s]: the lift, the slew, before the telescope (all three cycles still move)
CYCLES = ("forest-crane", "forest-crane-nofriction", "mobile-crane", "mobile-crane-rigid", "mobile-crane-slings")


# ------------------------------------------------------------------------------------------------ child side
def _states(path: Path) -> None:
    """Write the states of a short run of each case (this checkout) to path (npz)."""
    from crane_pin.simulate import simulate

    arrays: dict[str, np.ndarray] = {}
    for name in CASES:
        results = simulate(name, overrides=[f"duration={max(STATE_TIMES) + 0.01}"])
        rows = [int(np.argmin(np.abs(results.time - t))) for t in STATE_TIMES]
        arrays[f"{name}/t"] = results.time[rows]
        arrays[f"{name}/q"] = results["q"][rows]
        arrays[f"{name}/v"] = results["v"][rows]
        if "lugre/z" in results:
            arrays[f"{name}/z"] = results["lugre/z"][rows]
    np.savez(path, **arrays)  # type: ignore[arg-type]


def _systems(path: Path) -> dict[str, tuple[Any, list[tuple[float, np.ndarray]]]]:
    """Per case, a system of this interpreter's crane_pin and its states at the times in path."""
    from crane_pin.scenario import load_scenario
    from crane_pin.simulate import build_system

    data = np.load(path)
    out = {}
    for name in CASES:
        system = build_system(load_scenario(name))
        z = data[f"{name}/z"] if f"{name}/z" in data else [None] * len(STATE_TIMES)
        out[name] = (system, [(float(t), system.state_from(q, v, zz if system.friction.n else None))
                              for t, q, v, zz in zip(data[f"{name}/t"], data[f"{name}/q"], data[f"{name}/v"], z,
                                                     strict=True)])
    return out


def _timings(system: Any, states: list[tuple[float, np.ndarray]]) -> tuple[float, float]:
    """One repetition: CPU time [us] of one evaluation (50 rounds of the states) and of one Jacobian (5, state 1)."""
    start = time.process_time()
    for _ in range(50):
        for t, x in states:
            system.evaluate(t, x)
    evaluation = (time.process_time() - start) / (50 * len(states))
    t, x = states[1]
    start = time.process_time()
    for _ in range(5):
        system.jacobian(t, x)
    return evaluation * 1e6, (time.process_time() - start) / 5 * 1e6


def _probe(path: Path, reps: int, breakdown: bool) -> None:
    """Print (JSON) the evaluation cost of each case at the states in path, with this interpreter's crane_pin."""
    out: dict[str, dict[str, float]] = {}
    for name, (system, states) in _systems(path).items():
        _timings(system, states)
        best = [min(values) for values in zip(*(_timings(system, states) for _ in range(reps)), strict=True)]
        out[name] = {"evaluation_us": best[0], "jacobian_us": best[1], "columns": float(states[1][1].size)}
        if breakdown:
            out[name].update(_breakdown(system, states))
    print(json.dumps(out))


def _interleaved(path: Path, before: Path, reps: int) -> None:
    """Print (JSON) {"before": ..., "after": ...}: both trees' crane_pin loaded in this one process, their
    evaluations and Jacobians interleaved repetition by repetition (minimum of reps each).

    The two trees meet the machine's same minute; a process can still favour one of them (two trees with the same
    evaluation code once differed by 1.5x in one process), which the caller's minimum over processes takes out.
    """
    loaded: dict[str, dict[str, tuple[Any, list[tuple[float, np.ndarray]]]]] = {}
    path_before = list(sys.path)
    for label, tree in (("before", before), ("after", ROOT)):
        for name in [name for name in sys.modules if name == "crane_pin" or name.startswith("crane_pin.")]:
            del sys.modules[name]
        sys.path[:] = [str(tree), *path_before]
        importlib.invalidate_caches()
        import crane_pin

        if not Path(crane_pin.__file__).resolve().is_relative_to(tree.resolve()):
            raise RuntimeError(f"crane_pin came from {crane_pin.__file__}, not from {tree}")
        loaded[label] = _systems(path)
    best = {label: {name: [np.inf, np.inf] for name in CASES} for label in loaded}
    for repetition in range(reps + 1):  # (the first: warm-up)
        for label, systems in loaded.items():
            for name, (system, states) in systems.items():
                timings = _timings(system, states)
                if repetition:
                    best[label][name] = [min(a, b) for a, b in zip(best[label][name], timings, strict=True)]
    print(json.dumps({label: {name: {"evaluation_us": values[0], "jacobian_us": values[1],
                                     "columns": float(loaded[label][name][1][1][1].size)}
                              for name, values in cases.items()} for label, cases in best.items()}))


def _breakdown(system: object, states: list[tuple[float, np.ndarray]]) -> dict[str, float]:
    """Where one evaluation's time goes, by wrapping the core's passes with timers (after only)."""
    import pinocchio as pin

    from crane_pin.dynamics import cuts, forces, friction_loop, rigid_body

    spent: dict[str, float] = {}
    originals = []

    def wrap(owner: object, attribute: str, label: str) -> None:
        function = getattr(owner, attribute, None)
        if function is None:  # a pass that a later revision renamed or fused: not broken down
            return
        originals.append((owner, attribute, function))

        def timed(*args: object, **kwargs: object) -> object:
            start = time.process_time()
            try:
                return function(*args, **kwargs)
            finally:
                spent[label] = spent.get(label, 0.0) + time.process_time() - start

        setattr(owner, attribute, timed)

    wrap(rigid_body.RigidBody, "rnea_pass", "pinocchio rnea (bias, friction trials)")
    wrap(cuts.loops, "solve_closure_batch", "loops: Newton closure (placement passes, residuals, steps)")
    wrap(cuts.reactions.LoopReactions, "configuration", "loops: C, C_D^-1, unit wrenches, T_D, placements")
    wrap(cuts.loops.Loops, "gamma_batch", "loops: gamma")
    wrap(rigid_body.RigidBody, "_velocity_pass", "forwardKinematics(q, v), crba, v_D, a_D (gamma included)")
    wrap(forces.ElementForces, "apply", "elements (supports, ropes, drives)")
    wrap(friction_loop.FrictionLoop, "_normal_forces", "friction loop: normal-force fixed point")
    if hasattr(rigid_body, "solve_closure_batch"):  # the module imported it by name
        rigid_body.solve_closure_batch = cuts.loops.solve_closure_batch
    n = 100
    total_start = time.process_time()
    for _ in range(n):
        for t, x in states:
            system.evaluate(t, x)  # type: ignore[attr-defined]
    total = time.process_time() - total_start
    for owner, attribute, function in originals:
        setattr(owner, attribute, function)
    if hasattr(rigid_body, "solve_closure_batch"):
        rigid_body.solve_closure_batch = cuts.loops.solve_closure_batch
    count = n * len(states)
    out = {f"part: {label}": value / count * 1e6 for label, value in spent.items()}
    out["part: everything else (kinematics, crba, numpy glue)"] = (total - sum(spent.values())) / count * 1e6
    out.update(_pinocchio_share(system, states))
    model = system.model  # type: ignore[attr-defined]
    data = model.createData()
    q, v = pin.neutral(model), np.zeros(model.nv)
    start = time.process_time()
    for _ in range(1000):
        pin.computeABADerivatives(model, data, q, v, v)
    out["pinocchio computeABADerivatives_us"] = (time.process_time() - start) / 1000 * 1e6
    start = time.process_time()
    for _ in range(1000):
        pin.crba(model, data, q)
        pin.rnea(model, data, q, v, v)
    out["pinocchio crba + rnea_us"] = (time.process_time() - start) / 1000 * 1e6
    return out


def _pinocchio_share(system: object, states: list[tuple[float, np.ndarray]]) -> dict[str, float]:
    """The pinocchio calls of one evaluation: how many, and their time (each pinocchio function timed where the
    core calls it); the rest of an evaluation is Python and numpy between those calls."""
    import pinocchio as pin

    calls = [0]
    spent = [0]
    originals = {}
    for name in dir(pin):
        function = getattr(pin, name)
        if name.startswith("_") or name[0].isupper() or type(function).__name__ != "function":
            continue
        if type(function).__module__ != "Boost.Python":
            continue
        originals[name] = function

        def timed(*args: object, _function: object = function, **kwargs: object) -> object:
            calls[0] += 1
            start = time.perf_counter_ns()
            try:
                return _function(*args, **kwargs)  # type: ignore[operator]
            finally:
                spent[0] += time.perf_counter_ns() - start

        setattr(pin, name, timed)
    n = 100
    try:
        for _ in range(n):
            for t, x in states:
                system.evaluate(t, x)  # type: ignore[attr-defined]
    finally:
        for name, function in originals.items():
            setattr(pin, name, function)
    count = n * len(states)
    return {"pinocchio calls per evaluation": calls[0] / count,
            "pinocchio time per evaluation_us": spent[0] / count / 1e3}


# ------------------------------------------------------------------------------------------------ parent side
def _fastest(probes: list[dict[str, dict[str, float]]]) -> dict[str, dict[str, float]]:
    """Per case, the smallest evaluation and Jacobian cost over several probes."""
    return {name: {key: min(p[name][key] for p in probes) for key in ("evaluation_us", "jacobian_us")}
            for name in probes[0]}



def _worktree(revision: str, where: Path) -> Path:
    """Check out revision in a worktree under where; its package data are linked where the package looks."""
    tree = where / "before"
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "-q", "--detach", str(tree), revision], check=True)
    for name in ("models", "viz"):  # models/ and viz/ ship as crane_pin.models and crane_pin.viz
        link = tree / "crane_pin" / name
        if not link.exists():
            link.symlink_to(tree / name)
    return tree


def _child(args: list[str], tree: Path | None) -> str:
    env = dict(os.environ)
    if tree is not None:
        env["PYTHONPATH"] = str(tree)
    return subprocess.run([sys.executable, __file__, *args], check=True, capture_output=True, text=True,
                          env=env, cwd=tree or ROOT).stdout


def _cycle(name: str, tree: Path | None, out: Path, args: tuple[str, ...] = (),
           env: dict[str, str] | None = None) -> Any:
    """`crane-pin simulate NAME` as a process: its common.ProcessRun (wall, CPU, how it ended, the solver's RTF)."""
    from common import simulate_process  # here, not at the top: the probe children import crane_pin themselves

    env = dict(os.environ if env is None else env)
    if tree is not None:
        env["PYTHONPATH"] = str(tree)
    return simulate_process(name, out, args, env=env)


def _short_runs(before: Path, out: Path) -> tuple[float, float]:
    """Wall times [s] of a process that simulates 1 ms of forest-crane, warm, before and after (min of 4 each,
    alternated, after one run of each).

    Warm: the kernel cache and the sources' bytecode both cached, as after a first run (this machine sets
    PYTHONDONTWRITEBYTECODE=1, so nothing writes the bytecode of an editable install: it is compiled here first,
    for both trees alike; without it every process compiles crane_pin's sources, about 0.2 s).
    """
    for tree in (before, ROOT):
        subprocess.run([sys.executable, "-m", "compileall", "-q", str(tree / "crane_pin")], check=True)
    runs: dict[Path | None, list[float]] = {before: [], None: []}
    for _ in range(5):
        for which in runs:
            runs[which].append(_cycle("forest-crane", which, out, ("--set", "duration=0.001")).wall)
    return min(runs[before][1:]), min(runs[None][1:])


def _cold_compile(where: Path) -> Any:
    """The 1 ms process with an empty kernel cache (a fresh NUMBA_CACHE_DIR): the first run after an install."""
    cache = where / "numba-cache"
    cache.mkdir(exist_ok=True)
    return _cycle("forest-crane", None, where / "cold.h5", ("--set", "duration=0.001"),
                  env=dict(os.environ, NUMBA_CACHE_DIR=str(cache)))


# The libraries a run imports, and numba's CPU target made ready (its registries: numba.np.arraymath imports
# scipy.linalg, whose array-API layer imports numpy.f2py, numpy.testing and numpy.ma): what any numba kernel costs
# a process before crane-pin's first line.
_LIBRARIES = ("import numpy, scipy.linalg, pinocchio, numba, h5py, tqdm; "
              "from numba.core.registry import cpu_target; cpu_target.target_context.refresh()")


def _startup() -> tuple[float, float]:
    """Wall times [s] of a process that imports what `crane-pin simulate` imports, and of one that only imports the
    third-party libraries and readies numba's target (_LIBRARIES; min of 3 alternated each)."""
    best = [np.inf, np.inf]
    for _ in range(3):
        for i, code in enumerate(("import crane_pin.cli, crane_pin.simulate, h5py", _LIBRARIES)):
            start = time.perf_counter()
            subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)
            best[i] = min(best[i], time.perf_counter() - start)
    return best[0], best[1]


def main() -> None:
    """Measure and print the tables."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--before", default="81c79b2", help="git revision to compare with (default: 81c79b2)")
    parser.add_argument("--reps", type=int, default=7, help="repetitions (minimum taken)")
    parser.add_argument("--rounds", type=int, default=5,
                        help="processes of the interleaved evaluations (minimum taken; default 5)")
    parser.add_argument("--no-cycles", action="store_true", help="skip the whole-cycle runs")
    parser.add_argument("--cycle-rounds", type=int, default=3,
                        help="alternated before/after processes per whole cycle (medians; default 3)")
    parser.add_argument("--probe", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--interleave", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--before-tree", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--states", type=Path, help=argparse.SUPPRESS)
    parser.add_argument("--breakdown", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.states:
        _states(args.states)
        return
    if args.probe:
        _probe(args.probe, args.reps, args.breakdown)
        return
    if args.interleave:
        _interleaved(args.interleave, args.before_tree, args.reps)
        return
    with tempfile.TemporaryDirectory() as tmp:
        where = Path(tmp)
        tree = _worktree(args.before, where)
        try:
            states = where / "states.npz"
            _child(["--states", str(states)], None)
            both = [json.loads(_child(["--interleave", str(states), "--before-tree", str(tree), "--reps",
                                       str(args.reps)], None)) for _ in range(args.rounds)]
            before, fastest_after = _fastest([b["before"] for b in both]), _fastest([b["after"] for b in both])
            after = json.loads(_child(["--probe", str(states), "--reps", "1", "--breakdown"], None))
            for name in CASES:
                after[name].update({key: fastest_after[name][key] for key in ("evaluation_us", "jacobian_us")})
            print(f"One evaluation (CPU time; both trees in one process, interleaved: min of {args.reps} repetitions "
                  f"and {args.rounds} processes; before = {args.before})\n")
            print("| case | before [us] | after [us] | speed-up | Jacobian before [ms] | after [ms] | columns |")
            print("|---|---|---|---|---|---|---|")
            for name in CASES:
                b = before[name]["evaluation_us"]
                a = after[name]["evaluation_us"]
                jb = before[name]["jacobian_us"] / 1e3
                ja = after[name]["jacobian_us"] / 1e3
                print(f"| {name} | {b:.0f} | {a:.0f} | {b / a:.1f} | {jb:.2f} | {ja:.2f} | "
                      f"{int(after[name]['columns'])} |")
            print("\nWhere one evaluation's time goes (after) [us]\n")
            for name in CASES:
                print(f"{name}:")
                for key, value in after[name].items():
                    if key.startswith("part: ") or key.startswith("pinocchio"):
                        print(f"    {key.removeprefix('part: '):60s} {value:8.1f}")
                share = after[name]["pinocchio time per evaluation_us"] / after[name]["evaluation_us"]
                print(f"    -> pinocchio's calls are {100 * share:.0f} % of one evaluation; the rest is Python and "
                      "numpy")
            if not args.no_cycles:
                imports, libraries = _startup()
                print(f"\nStart-up floor of a process (interpreter and imports, this checkout): {imports:.2f} s; the "
                      f"third-party libraries alone with numba's target readied: {libraries:.2f} s")
                short_before, short_after = _short_runs(tree, where / "short.h5")
                print(f"A process that simulates 1 ms of forest-crane, warm caches (wall, min of 4 alternated): before "
                      f"{short_before:.2f} s, after {short_after:.2f} s")
                cold = _cold_compile(where)
                print(f"The same with a cold kernel cache (the first run after an install): wall {cold.wall:.1f} s, "
                      f"CPU {cold.cpu:.1f} s ({cold.message})")
                rounds = max(1, args.cycle_rounds)
                print(f"\nWhole cycles: `crane-pin simulate NAME` as a process, defaults, {rounds} alternated "
                      "before/after processes each (medians; wall time incl. start-up; internal RTF: simulated time "
                      "over the solver's wall, as simulate prints it, median and range; speed-up: the median of the "
                      "pairs' ratios)\n")
                print("| scenario | before wall [s] | before RTF | before internal RTF | after wall [s] | after RTF | "
                      "after internal RTF | speed-up (internal) | before | after |")
                print("|---|---|---|---|---|---|---|---|---|---|")
                duration = 20.0
                for name in CYCLES:
                    pairs = [(_cycle(name, tree, where / f"{name}-before.h5"),
                              _cycle(name, None, where / f"{name}-after.h5")) for _ in range(rounds)]
                    cells = []
                    for runs in ([b for b, _ in pairs], [a for _, a in pairs]):
                        wall, rtf = float(np.median([r.wall for r in runs])), [r.internal_rtf for r in runs]
                        cells.append(f"{wall:.1f} | {duration / wall:.2f} | {np.median(rtf):.2f} "
                                     f"({min(rtf):.2f}-{max(rtf):.2f})")
                    ratio = float(np.median([a.internal_rtf / b.internal_rtf for b, a in pairs]))
                    ended = [next((r.message for r in runs if r.message != "complete"), "complete")
                             for runs in ([b for b, _ in pairs], [a for _, a in pairs])]
                    print(f"| {name} | {cells[0]} | {cells[1]} | {ratio:.2f} | {ended[0]} | {ended[1]} |")
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)], check=False)


if __name__ == "__main__":
    main()
