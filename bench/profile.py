"""Where a whole cycle's time goes, and what the forward stage kernel's parts cost per state.

Two tables per scenario (default: the five shipped cycles of bench/evaluation.py), this checkout only:

1. The cycle, `simulate(NAME, output=FILE)` as `crane-pin simulate NAME -o FILE` runs it (20 s at 1 kHz outputs,
   streamed to a file), its CPU time split into exclusive parts: each wrapped function's own time, without the
   wrapped functions it calls, so that the parts add up to the run. The integrator's own arithmetic (BDF's or
   Radau's Newton iterations, LU factors and solves, step control) is what its step takes beyond the evaluations
   and Jacobians inside it; "events" is the event stepper's location of switching-function roots beyond those
   calls; "everything else" is the step loop's own code. The set-up and the end are outside the solver's wall
   that the run's internal RTF divides by.
2. One forward evaluation (System.forward) of the cycle's states from t = 1 s on, per state at b = 1, 3 (a Radau
   stage batch) and 256 (a batch of output samples), with x' or without (the outputs) as the run calls them: its
   time split into pinocchio's calls, the kernels called from Python, and the Python between them (every pinocchio
   function and every kernel of crane_pin.dynamics wrapped in a timer). Then the forward stage kernel
   (dynamics/stages.py) as the run calls it, and its parts called alone on the stage's own arrays in the stage's
   order (each sees the inputs it sees in the stage; each call's dispatch is included, which weighs at b = 1); and,
   for scale, the pinocchio calls a state needs (crba, rnea, forwardKinematics) on the same model.

Times are CPU times (time.process_time); the kernel parts are the minimum of 30 repetitions. The machine's speed
varies by up to 1.7x from minute to minute: compare parts within one run, not across runs.

    python bench/profile.py
    python bench/profile.py --scenario mobile-crane-rigid --no-kernels
"""

from __future__ import annotations

import argparse
import inspect
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from crane_pin import integrators, results, stability
from crane_pin.control import session
from crane_pin.dynamics import stages
from crane_pin.dynamics.derivative import accelerations_and_residual, reduced_rhs
from crane_pin.dynamics.friction_loop import buffer_fields, forward_trials, friction_solve, loop_trials
from crane_pin.dynamics.reaction_increments import reaction_increments, wrench_increments
from crane_pin.dynamics.solve import reduced_cholesky
from crane_pin.dynamics.system import System
from crane_pin.results import Results
from crane_pin.scenario import load_scenario
from crane_pin.simulate import build_system, simulate

sys.path.insert(0, str(Path(__file__).resolve().parent))
from evaluation import CYCLES  # noqa: E402

# (owner, method, part): the functions whose exclusive time is a part of the cycle
PARTS: tuple[tuple[Any, str, str], ...] = (
    (integrators.ScipyStepper, "step", "integrator's own arithmetic"),
    (integrators.EventStepper, "step", "events (root location)"),
    (integrators.EventStepper, "interpolate", "dense output"),
    (System, "evaluate", "evaluations, one state"),
    (System, "evaluate_batch", "evaluations, stage batches"),
    (System, "jacobian", "Jacobians"),
    (System, "sample_batch", "output samples"),
    (System, "switching_functions", "switching functions"),
    (System, "lagged_normal_forces", "lagged normal forces"),
    (stability.TippingMonitor, "check", "tip-over monitor"),
    (results.ResultsWriter, "append", "results file: appends"),
    (results.ResultsWriter, "finish", "results file: finish (not in the run's RTF)"),
    (session.Session, "__init__", "set-up (model, start state, file; not in the run's RTF)"),
    (session.Session, "finish", "end (attributes, the file in place; not in the run's RTF)"),
)


def cycle_parts(name: str, out: Path) -> tuple[float, dict[str, list[float]]]:
    """The CPU time of a cycle and its exclusive parts: part -> [seconds, calls]."""
    parts: dict[str, list[float]] = {}
    stack: list[float] = []  # the children's time of each open call
    originals = []

    def wrap(owner: Any, attribute: str, label: str) -> None:
        function = getattr(owner, attribute)
        originals.append((owner, attribute, function))

        def timed(*args: Any, **kwargs: Any) -> Any:
            start = time.process_time()
            stack.append(0.0)
            try:
                return function(*args, **kwargs)
            finally:
                inclusive = time.process_time() - start
                children = stack.pop()
                if stack:
                    stack[-1] += inclusive
                entry = parts.setdefault(label, [0.0, 0])
                entry[0] += inclusive - children
                entry[1] += 1

        setattr(owner, attribute, timed)

    simulate(name, overrides=["duration=0.01"])  # (the kernels loaded)
    for owner, attribute, label in PARTS:
        wrap(owner, attribute, label)
    try:
        start = time.process_time()
        stack.append(0.0)
        simulate(name, output=out, memory_limit=0)
        total = time.process_time() - start
        parts["everything else (the step loop)"] = [total - stack.pop(), 1]
    finally:
        for owner, attribute, function in originals:
            setattr(owner, attribute, function)
    return total, parts


def _best(function: Callable[[], Any], repetitions: int = 30, inner: int = 10) -> float:
    """The smallest CPU time of one call [s]."""
    function()
    best = np.inf
    for _ in range(repetitions):
        start = time.process_time()
        for _ in range(inner):
            function()
        best = min(best, (time.process_time() - start) / inner)
    return float(best)


def stage_parts(system: System, times: np.ndarray, states: np.ndarray, derivative: bool) -> dict[str, float]:
    """Per state [us]: the forward stage kernel and its parts at the batch's evaluation (stages.forward_stage)."""
    b = len(times)
    system.forward(times, states, derivative=derivative)
    plan = system.stages.plan(b)
    bound = next(value for key, value in plan.bound.items() if key[2] == derivative)
    names = list(inspect.signature(getattr(stages.forward_stage, "py_func", stages.forward_stage)).parameters)
    a = dict(zip(names, bound.forward, strict=False))  # the bound arguments (all but the states, shared, motion, x')
    shared = np.zeros(0, dtype=np.int64)
    motion = np.zeros((3, b, a["drive_load"].shape[1]))
    xdot = np.empty((b, system.layout.size)) if derivative else np.zeros((0, system.layout.size))
    fields = buffer_fields(a["flat"], a["layout"])
    trial_a = fields[2]
    trials = a["trials"] and a["friction_joints"].shape[0] > 0
    packed = bound.packed_forward
    assert packed is not None, "bench/profile.py measures the compiled kernels (not NUMBA_DISABLE_JIT)"
    parts: dict[str, Callable[[], Any]] = {
        "forward stage (whole: one call, as the run makes it)": lambda: stages.forward_bound(
            packed.addresses, packed.shapes, packed.integers, packed.numbers, states, shared, motion, xdot),
        "wrench increments": lambda: wrench_increments(
            a["tree"], a["subspace"], a["base_placement"], a["wrench"], a["wrench_joints"], a["unforced_tau"],
            a["unforced_forces"], a["keep"], a["bias"], a["base_forces"]) if a["single"] else None,
        "reduced Cholesky": lambda: reduced_cholesky(a["mass"], a["transfer"], a["free"], a["loops"], shared,
                                                     a["factor"]),
        "reduced right-hand side": lambda: reduced_rhs(a["joint_tau"], a["bias"], a["transfer"],
                                                       a["derivative_index"], a["loops"], a["rhs_free"]),
        "friction trials (solves)": lambda: forward_trials(
            a["params"], a["friction_index"], a["layout"], states, a["rows"], a["v"], a["transfer"], a["rhs_free"],
            a["factor"], a["a_known"], a["wrench"], a["joint_tau"], a["trials"], a["loops"], a["flat"]),
        "loop trials (multipliers)": lambda: loop_trials(
            a["layout"], a["bias"], a["a_known"], a["mass"], a["dependent"], a["loop_solve"],
            a["loop_wrench_matrix"], a["wrench"], a["cut_reaction_matrix"], a["flat"]) if trials and a["loops"]
        else None,
        "trials' reactions (increments)": lambda: reaction_increments(
            a["tree"], a["subspace"], a["inertia"], a["base_placement"], a["base_forces"], trial_a, fields[3],
            a["wrench_joints"], a["loops"], a["friction_joints"], trial_a.shape[0] // b, a["trial_out"],
            a["a_known"], a["wrench"], 0, a["composed"], a["world"]) if trials else None,
        "normal forces and friction (fixed point)": lambda: friction_solve(
            a["params"], a["friction_index"], a["layout"], a["n_active"], a["mode"], True, a["tol"], a["max_iter"],
            a["q"], a["trial_out"] if trials else a["no_reactions"], states, a["rows"], a["flat"]),
        "a, residual, drive loads": lambda: accelerations_and_residual(
            a["a_known"], a["transfer"], a["derivative_index"], fields[8], a["loops"], a["bias"], a["mass"],
            a["joint_tau"], fields[7], a["a"], a["residual"], a["drive_load"]),
    }
    return {label: _best(function) / b * 1e6 for label, function in parts.items()}


def forward_split(system: System, times: np.ndarray, states: np.ndarray, derivative: bool) -> dict[str, float]:
    """One forward evaluation of the batch per state [us] (untimed, the smallest of 20), and with every call from
    Python timed (the mean of 20): pinocchio's calls, the kernels' (each with its dispatch), and the rest of the
    timed evaluation (the Python between the calls, and the timers' own cost); the calls' counts per state."""
    import crane_pin.dynamics as dynamics

    spent = {"pinocchio": 0.0, "kernels": 0.0}
    counts = {"pinocchio": 0, "kernels": 0}
    patched: list[tuple[Any, str, Any]] = []

    def timer(function: Any, key: str) -> Any:
        def timed(*args: Any, **kwargs: Any) -> Any:
            start = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                spent[key] += time.perf_counter() - start
                counts[key] += 1

        return timed

    for name in dir(pin):
        function = getattr(pin, name)
        if not name.startswith("_") and type(function).__module__ == "Boost.Python" and callable(function):
            patched.append((pin, name, function))
    modules = [module for name, module in sys.modules.items() if name.startswith(dynamics.__name__ + ".")]
    for module in modules:
        for name, value in vars(module).items():
            if type(value).__name__ == "CPUDispatcher":
                patched.append((module, name, value))
    calls = 20
    plain = _best(lambda: system.forward(times, states, derivative=derivative), repetitions=calls, inner=1)
    for owner, name, function in patched:
        setattr(owner, name, timer(function, "pinocchio" if owner is pin else "kernels"))
    try:
        start = time.perf_counter()
        for _ in range(calls):
            system.forward(times, states, derivative=derivative)
        timed = time.perf_counter() - start
    finally:
        for owner, name, function in patched:
            setattr(owner, name, function)
    per_state = calls * len(times)
    scale = 1e6 / per_state
    return {"forward evaluation (untimed)": plain / len(times) * 1e6,
            "timed: pinocchio's calls": spent["pinocchio"] * scale,
            "timed: kernels called from Python": spent["kernels"] * scale,
            "timed: the rest (Python between the calls, the timers)": (timed - spent["pinocchio"]
                                                                      - spent["kernels"]) * scale,
            "pinocchio calls (count)": counts["pinocchio"] / per_state,
            "kernel calls from Python (count)": counts["kernels"] / per_state}


def pinocchio_floor(system: System, q: np.ndarray, v: np.ndarray) -> dict[str, float]:
    """The pinocchio calls of one state on the system's model [us]."""
    model, data = system.model, system.model.createData()
    world = pin.Convention.WORLD
    return {
        "crba(q, WORLD)": _best(lambda: pin.crba(model, data, q, world), inner=200) * 1e6,
        "rnea(q, v, a)": _best(lambda: pin.rnea(model, data, q, v, v), inner=200) * 1e6,
        "forwardKinematics(q)": _best(lambda: pin.forwardKinematics(model, data, q), inner=200) * 1e6,
        "forwardKinematics(q, v)": _best(lambda: pin.forwardKinematics(model, data, q, v), inner=200) * 1e6,
    }


def kernel_table(name: str, path: Path) -> None:
    """Print the stage kernel's parts of the scenario at b = 1, 3 and 256, from the states in its results file."""
    system = build_system(load_scenario(name))
    run = Results.open(path)
    first = int(np.searchsorted(run.time, 1.0))
    rows = slice(first, first + 256)
    z = run["lugre/z"][rows] if "lugre/z" in run else None
    q, v = run["q"][rows], run["v"][rows]
    states = np.array([system.state_from(q[i], v[i], None if z is None else z[i]) for i in range(len(q))])
    times = np.asarray(run.time[rows])
    columns = {"b = 1, x'": (1, True), "b = 3, x'": (3, True), "b = 256, outputs": (256, False)}
    table = {label: stage_parts(system, times[:b], states[:b], derivative) for label, (b, derivative) in
             columns.items()}
    split = {label: forward_split(system, times[:b], states[:b], derivative) for label, (b, derivative) in
             columns.items()}
    print(f"\n{name}: one forward evaluation and its stage kernel, per state [us] (states from t = {times[0]:.3f} s "
          "on)\n")
    print("| part | " + " | ".join(columns) + " |")
    print("|---|" + "---|" * len(columns))
    for values in (split, table):
        for part in values[next(iter(columns))]:
            print(f"| {part} | " + " | ".join(f"{values[label][part]:.2f}" for label in columns) + " |")
    floor = pinocchio_floor(system, np.asarray(q[0]), np.asarray(v[0]))
    print("\npinocchio per state [us]: " + ", ".join(f"{key} {value:.2f}" for key, value in floor.items()))


def main() -> None:
    """Measure and print the tables."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", action="append", help="a scenario (repeatable; default: the five cycles)")
    parser.add_argument("--no-kernels", action="store_true", help="only the cycles' parts")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.scenario or CYCLES:
            path = Path(tmp) / f"{name}.h5"
            total, parts = cycle_parts(name, path)
            stats = Results.open(path).attrs["solver_stats"]
            print(f"\n{name}: {total:.3f} s of CPU for {stats['simulated_time']:g} s simulated, {stats['steps']} "
                  f"steps, {stats['method']} (the run's own RTF {stats['real_time_factor']:.2f})\n")
            print("| part | CPU [s] | share | calls | per call [us] |")
            print("|---|---|---|---|---|")
            for label, (seconds, calls) in sorted(parts.items(), key=lambda item: -item[1][0]):
                print(f"| {label} | {seconds:.3f} | {100 * seconds / total:.1f} % | {int(calls)} | "
                      f"{seconds / calls * 1e6:.0f} |")
            if not args.no_kernels:
                kernel_table(name, path)


if __name__ == "__main__":
    main()
