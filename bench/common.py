"""Shared pieces of the benchmarks: timed runs (in process, and as a `crane-pin simulate` process), references
cached on disk, the relative errors with a floor, and the printed tables.

Two tables:

- :func:`bench_table` compares candidate methods against one reference run (RK4 at a small fixed step) over the
  same window. Errors are relative L2 norms over the samples of the window, ||y - y_ref|| / ||y_ref||.
- :func:`cycle_table` runs the candidates over a whole cycle against a tight stiff reference (radau at a small
  tolerance), optionally checked against a second reference at another tolerance: the difference of the two, in
  the same error measure, is the reference's own error (its "self-error"). The error measure is a parameter:
  :func:`relative_l2` or :func:`peak_relative` (max |y - y_ref| / max |y_ref|).

A signal whose reference is ~0 (r.m.s. ||y_ref|| / sqrt(n), or max |y_ref|, below FLOOR times its scale) has no
meaningful relative error and shows "n/a". A reference is cached as an HDF5 results file named after the scenario,
the method and its settings, and reused as it is: delete the file after changing the model or the code.
"""

from __future__ import annotations

import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from crane_pin.errors import CranePinError
from crane_pin.results import Results
from crane_pin.scenario import load_scenario
from crane_pin.simulate import build_system, simulate

__all__ = [
    "FLOOR",
    "Signal",
    "Candidate",
    "Column",
    "ErrorMeasure",
    "relative_l2",
    "peak_relative",
    "signal_values",
    "start_state",
    "run",
    "with_attrs",
    "cached_run",
    "simulate_process",
    "bench_table",
    "cycle_table",
]

FLOOR = 1e-9  # [-] a reference whose r.m.s. is below FLOOR * scale counts as zero
CPU_ATTR = "bench_cpu_time"  # [s] the CPU time of a benchmark run, in its results' attributes


@dataclass(frozen=True)
class Signal:
    """One compared output.

    Attributes:
        label: Column heading.
        dataset: Results dataset name, or several (e.g. every support's force) compared together as one signal:
            their samples side by side (:func:`signal_values`).
        scale: Typical magnitude of the signal when it is not ~0, in the dataset's unit (e.g. [N], [rad], [J]);
            only the floor of the error measures uses it.
    """

    label: str
    dataset: str | tuple[str, ...]
    scale: float


@dataclass(frozen=True)
class Candidate:
    """One row of a table: a method with its settings (``key=value`` scenario overrides).

    ``method`` None with no settings is the scenario's own [solver] (what `crane-pin simulate NAME` runs).
    """

    label: str
    method: str | None
    settings: tuple[str, ...]


@dataclass(frozen=True)
class Column:
    """An extra column: heading and the text of a cell from the results of a row and those of the reference."""

    heading: str
    cell: Callable[[Results, Results], str]


ErrorMeasure = Callable[[np.ndarray, np.ndarray, float], "float | None"]


def signal_values(results: Results, signal: Signal) -> np.ndarray:
    """The samples of a signal, shape (n, k): its dataset, or its datasets side by side (each flattened per sample)."""
    names = (signal.dataset,) if isinstance(signal.dataset, str) else signal.dataset
    return np.concatenate([np.asarray(results[name], dtype=float).reshape(len(results.time), -1) for name in names],
                          axis=1)


def relative_l2(value: np.ndarray, reference: np.ndarray, scale: float) -> float | None:
    """||value - reference|| / ||reference|| over all samples and components.

    Args:
        value: The signal, shape (n, ...).
        reference: The reference signal, same shape.
        scale: Typical magnitude of the signal [its unit].

    Returns:
        The relative error, or ``None`` when the reference is ~0: ||reference|| / sqrt(n) < FLOOR * scale.
    """
    norm = float(np.linalg.norm(reference))
    if norm < FLOOR * scale * np.sqrt(max(len(reference), 1)):
        return None
    return float(np.linalg.norm(value - reference)) / norm


def peak_relative(value: np.ndarray, reference: np.ndarray, scale: float) -> float | None:
    """max |value - reference| / max |reference| over all samples and components: :func:`relative_l2`'s error in
    the max norm (the error relative to the peak), ``None`` when the reference is ~0: max |reference| < FLOOR * scale.
    """
    peak = float(np.max(np.abs(reference))) if reference.size else 0.0
    if peak < FLOOR * scale:
        return None
    return float(np.max(np.abs(value - reference))) / peak


def start_state(scenario: str, start: float) -> np.ndarray | None:
    """The state at ``start`` [s] of the cycle, from a radau run at rtol 1e-10 (None for start = 0)."""
    if start <= 0.0:
        return None
    overrides = [f"duration={start}", "solver.rtol=1e-10", "solver.atol=1e-12"]
    prefix = simulate(scenario, overrides=overrides, method="radau")
    system = build_system(load_scenario(scenario, overrides))
    z = prefix["lugre/z"][-1] if "lugre/z" in prefix else None
    return system.state_from(prefix["q"][-1], prefix["v"][-1], z)


def run(
    scenario: str, method: str | None, settings: Sequence[str], window: float, start: float = 0.0,
    state: np.ndarray | None = None,
) -> tuple[Results, float]:
    """Simulate the window start..start+window [s] (from ``state`` at start) and return it with its wall time [s].

    The process's CPU time of the run [s] goes into the attribute ``bench_cpu_time`` (on a shared machine the wall
    time also holds the other processes' load).
    """
    begin, cpu = time.perf_counter(), time.process_time()
    results = simulate(scenario, overrides=[f"duration={start + window}", *settings], method=method, x0=state,
                       t_start=start)
    wall = time.perf_counter() - begin
    return with_attrs(results, {CPU_ATTR: time.process_time() - cpu}), wall


def with_attrs(results: Results, attrs: Mapping[str, object]) -> Results:
    """The same datasets (not copied) with more run attributes (a Results' own attributes are read-only)."""
    arrays = {name: results[name] for name in results.names()}
    return Results(arrays, {**results.attrs, **attrs}, source=results.source)


def _error_cell(error: float | None) -> str:
    return f"{'n/a':>13}" if error is None else f"{error:>13.2e}"


def cached_run(
    scenario: str, candidate: Candidate, window: float, cache: Path | None, start: float = 0.0,
    state: np.ndarray | None = None,
) -> tuple[Results, float]:
    """A (slow) reference run and its wall time [s]; read from / written to ``cache`` (a directory) if given.

    The file is named after the scenario, the method, the settings and the window; a cached run is reused as it is
    (its wall time is the attribute ``bench_wall_time``): delete the file after changing the model or the code.
    """
    key = re.sub(r"[^A-Za-z0-9.=+-]+", "_", "-".join([candidate.method or "default", *candidate.settings]))
    file = cache / f"{scenario}-{key}-start{start:g}-window{window:g}.h5" if cache is not None else None
    if file is not None and file.exists():
        reference = Results.read(file)
        return reference, float(reference.attrs["bench_wall_time"])
    reference, wall = run(scenario, candidate.method, candidate.settings, window, start, state)
    if file is not None:
        file.parent.mkdir(parents=True, exist_ok=True)
        with_attrs(reference, {"bench_wall_time": wall}).write(file)
    return reference, wall


class ProcessRun(NamedTuple):
    """A timed `crane-pin simulate` process: wall time [s], CPU time [s] (user + system), how it ended, and the
    real-time factor of its solver as it printed it (simulated time over the solver's wall time; nan if none)."""

    wall: float
    cpu: float
    message: str
    internal_rtf: float = float("nan")


def simulate_process(
    scenario: str, out: Path, args: Sequence[str] = (), env: Mapping[str, str] | None = None,
    cwd: Path | None = None,
) -> ProcessRun:
    """Wall time [s] of `crane-pin simulate SCENARIO -o OUT --no-progress ARGS` as a process, and how it ended.

    The wall time includes the interpreter's start, the imports, the model loading and the file writing: what a
    user waits for. ``env`` replaces the environment (e.g. a PYTHONPATH to time another checkout).

    Returns:
        The wall and CPU times and "complete" or the last line of the process's error output.
    """
    entry = ("import sys; from crane_pin import cli; "  # the console script's entry (cli.console), or main before it
             "cli.console() if hasattr(cli, 'console') else sys.exit(cli.main(sys.argv[1:]))")
    command = [sys.executable, "-c", entry, "simulate", scenario, "-o", str(out), "--no-progress", *args]
    begin, before = time.perf_counter(), resource.getrusage(resource.RUSAGE_CHILDREN)
    done = subprocess.run(command, env=dict(env) if env is not None else None, capture_output=True, text=True,
                          cwd=cwd or out.parent)
    wall, after = time.perf_counter() - begin, resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
    message = "complete" if done.returncode == 0 else " ".join(done.stderr.strip().splitlines()[-1:])[:90]
    factor = re.search(r"real-time factor ([0-9.eE+-]+)", done.stdout)
    return ProcessRun(wall, cpu, message, float(factor.group(1)) if factor else float("nan"))


def bench_table(
    scenario: str,
    window: float,
    candidates: Sequence[Candidate],
    signals: Sequence[Signal],
    *,
    methods: Sequence[str] | None = None,
    columns: Sequence[Column] = (),
    reference_dt: float = 1e-5,
    cache: Path | None = None,
    start: float = 0.0,
) -> None:
    """Run every candidate (of ``methods``, if given) and the reference over 0..window [s] and print one table.

    Columns: wall time [s], steps, f evaluations, real-time factor (window / wall), speed-up over the reference,
    the extra ``columns``, then the relative L2 error of each signal against the reference. The candidates run
    first (they are fast), so that all runs see the same code; a candidate that fails prints its error in its row.
    """
    print(f"\n== {scenario}, window {start:g}..{start + window:g} s ==", flush=True)
    state = start_state(scenario, start)
    outcomes: list[tuple[str, Results | str, float]] = []
    for candidate in candidates:
        if methods and candidate.method not in methods:
            continue
        try:
            results, wall = run(scenario, candidate.method, candidate.settings, window, start, state)
        except CranePinError as exc:
            outcomes.append((candidate.label, f"failed: {exc}", 0.0))
            continue
        outcomes.append((candidate.label, results, wall))
    rk4 = Candidate(f"rk4 dt={reference_dt:g}", "rk4", (f"solver.dt={reference_dt:g}",))
    reference, ref_wall = cached_run(scenario, rk4, window, cache, start, state)
    ref_stats = reference.attrs["solver_stats"]
    header = f"{'method':<18}{'wall [s]':>10}{'steps':>9}{'f evals':>9}{'RTF':>8}{'speed-up':>10}"
    header += "".join(f"{column.heading:>18}" for column in columns)
    header += "".join(f"{signal.label:>13}" for signal in signals)
    print(header)

    def row(label: str, results: Results, wall: float) -> None:
        stats = results.attrs["solver_stats"]
        text = f"{label:<18}{wall:>10.2f}{stats['steps']:>9}{stats['evaluations']:>9}"
        text += f"{window / wall:>8.2f}{ref_wall / wall:>10.1f}"
        text += "".join(f"{column.cell(results, reference):>18}" for column in columns)
        for signal in signals:
            text += _error_cell(relative_l2(signal_values(results, signal), signal_values(reference, signal),
                                            signal.scale))
        print(text, flush=True)

    row(f"{rk4.label} (ref)", reference, ref_wall)
    for label, outcome, wall in outcomes:
        if isinstance(outcome, str):
            print(f"{label:<18}{outcome}")
        else:
            row(label, outcome, wall)
    print(
        f"reference: {ref_stats['steps']} steps, {ref_stats['evaluations']} evaluations, "
        f"integration-only real-time factor {window / ref_stats['wall_time']:.3g}; wall times include the "
        f"equilibrium and the output samples; n/a: reference r.m.s. below {FLOOR:g} x the signal's scale"
    )


def _cycle_row(
    label: str, results: Results, wall: float, duration: float, baseline: float, reference: Results,
    signals: Sequence[Signal], error: ErrorMeasure, columns: Sequence[Column],
) -> str:
    """One row of :func:`cycle_table`: wall, steps, evaluations, RTF, speed-up, the extra columns, the errors."""
    stats = results.attrs["solver_stats"]
    cpu = results.attrs.get(CPU_ATTR)  # absent in a reference cached by an older version of this script
    text = f"{label:<30}{wall:>9.1f}" + (f"{cpu:>8.1f}" if cpu else f"{'n/a':>8}")
    text += f"{stats['steps']:>8}{stats['evaluations']:>9}{duration / wall:>7.2f}"
    text += (f"{duration / cpu:>8.2f}" if cpu else f"{'n/a':>8}") + f"{baseline / wall:>9.1f}"
    text += "".join(f"{column.cell(results, reference):>{max(len(column.heading) + 2, 12)}}" for column in columns)
    for signal in signals:
        text += _error_cell(error(signal_values(results, signal), signal_values(reference, signal), signal.scale))
    return text


def cycle_table(
    scenario: str,
    duration: float,
    candidates: Sequence[Candidate],
    signals: Sequence[Signal],
    reference: Candidate,
    *,
    checks: Sequence[Candidate] = (),
    cache: Path | None = None,
    error: ErrorMeasure = relative_l2,
    error_name: str = "relative L2 error over the cycle",
    columns: Sequence[Column] = (),
    baseline: tuple[str, float] | None = None,
    process: bool = False,
    methods: Sequence[str] | None = None,
) -> None:
    """Run the candidates and the reference over 0..duration [s] (the whole cycle) and print one table.

    Columns: wall and CPU time [s], steps, f evaluations, real-time factors (duration / wall, duration / CPU: on a
    shared machine the CPU figure is the one that the others' load does not inflate), speed-up over ``baseline``
    (heading, wall time [s]; default: over the reference's wall time), the extra ``columns``, then the ``error`` of
    each signal against the reference. The candidates (of ``methods``, if given) run first, so that all runs see
    the same code; a run that fails prints its error in its row. With ``process``, a row
    "crane-pin simulate (process)" times the scenario's default run as a whole `crane-pin simulate` process
    (:func:`simulate_process`), its errors from the file it wrote. The reference and the first of ``checks`` that
    completes are read from / written to ``cache``; the check's row ("ref check") holds the reference's self-error.
    """
    print(f"\n== {scenario}, 0..{duration:g} s, reference {reference.label} ==", flush=True)
    outcomes: list[tuple[str, Results | str, float]] = []
    for candidate in candidates:
        if methods and (candidate.method or "default") not in methods:
            continue
        try:
            results, wall = run(scenario, candidate.method, candidate.settings, duration)
        except CranePinError as exc:
            outcomes.append((candidate.label, f"failed: {exc}", 0.0))
            continue
        outcomes.append((candidate.label, results, wall))
    with tempfile.TemporaryDirectory() as tmp:
        if process:
            out = Path(tmp) / f"{scenario}.h5"
            done = simulate_process(scenario, out, [f"--set=duration={duration:g}"], env=os.environ)
            label = "crane-pin simulate (proc)"
            if done.message == "complete":
                outcomes.append((label, with_attrs(Results.read(out), {CPU_ATTR: done.cpu}), done.wall))
            else:
                outcomes.append((label, f"failed: {done.message}", done.wall))
        ref, ref_wall = cached_run(scenario, reference, duration, cache)
        checked: tuple[str, Results | str, float] | None = None
        for check in checks:
            try:
                results, wall = cached_run(scenario, check, duration, cache)
            except CranePinError as exc:
                checked = (f"{check.label} (ref check)", f"failed: {exc}", 0.0)
                continue
            checked = (f"{check.label} (ref check)", results, wall)
            break
        base_label, base_wall = baseline if baseline is not None else ("vs ref", ref_wall)
        header = f"{'method':<30}{'wall [s]':>9}{'CPU [s]':>8}{'steps':>8}{'f evals':>9}{'RTF':>7}{'RTF cpu':>8}"
        header += f"{base_label:>9}"
        header += "".join(f"{column.heading:>{max(len(column.heading) + 2, 12)}}" for column in columns)
        header += "".join(f"{signal.label:>13}" for signal in signals)
        print(header)
        rows = [(f"{reference.label} (ref)", ref, ref_wall), *([checked] if checked else []), *outcomes]
        for label, outcome, wall in rows:
            if isinstance(outcome, str):
                print(f"{label:<30}{outcome}", flush=True)
            else:
                print(_cycle_row(label, outcome, wall, duration, base_wall, ref, signals, error, columns), flush=True)
    notes = [f"errors: {error_name}, against the {reference.label} reference"]
    if checked is not None:
        notes.append(f"the reference's self-error: the row {checked[0]!r}")
    notes.append("wall times include the static equilibrium and the output samples"
                 + (" (the process row also the start, the imports and the file)" if process else ""))
    notes.append(f"n/a: reference below {FLOOR:g} x the signal's scale")
    print("; ".join(notes))
