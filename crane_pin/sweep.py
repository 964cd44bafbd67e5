"""Parameter studies: run the cases of a :class:`~crane_pin.study.Study` serially, on local processes or on Dask.

Where the cases run:

- serially in this process (the default);
- ``workers=N``: a ``concurrent.futures.ProcessPoolExecutor`` of N processes (forkserver where the platform has it,
  else spawn; single-threaded BLAS in the workers, so N workers use N cores);
- ``scheduler="tcp://HOST:PORT"``: a running Dask (distributed) cluster, through ``distributed.Client``;
  ``scheduler="local:N"``: a ``distributed.LocalCluster`` of N single-threaded worker processes on 127.0.0.1.

Cases are independent tasks (:func:`run_case`). A worker writes its case file itself, into ``<out>/cases/`` (which
must then be a directory the workers share); with ``gather=True`` it returns the file's bytes instead and this
process writes them, for clusters without a shared disk. A worker needs crane-pin installed and must be able to read
the study's scenario (a shipped name always works; a scenario given by path must be at that path on the workers).

Outputs in ``<out>``:

- ``cases/<key>.h5``: one results file per case (written atomically; :func:`crane_pin.study.case_key` names it),
  with the attributes ``overrides`` (the ``key=value`` list applied), ``sweep_case`` (the key), ``sweep_label``,
  ``sweep_study``, ``sweep_wall_time`` [s] and ``sweep_cpu_time`` [s] besides those of every results file;
- ``summary.csv``, ``summary.h5`` (and ``summary.parquet`` when pyarrow imports): a row per case with its index,
  key, label, scenario, one column per swept key, the overrides, status (``ok``, ``failed``, or ``pending`` for a
  case an interruption left undone), the one-line error, whether the file was reused from disk, the wall time [s],
  the CPU time of the thread that ran the case [s] (``cpu_time``: wall / CPU above 1 says the case waited for a
  core), the process that ran it (``worker``, ``host:pid``), the solver statistics (``solver.<name>``) and the
  metrics (:mod:`crane_pin.metrics`);
- ``plots/``: the comparison figures of the cases that ran (:func:`crane_pin.plots.plot` with every case on the
  same axes), when the study asks for them.

Robustness: a failed case is a row with its error and the others go on; a local worker process that dies is
replaced (the unfinished cases go to a new pool), and Dask reschedules the tasks of a lost worker. The case files on
disk are the checkpoint: a sweep run again after Ctrl-C, SIGTERM, a kill or a lost worker runs only the cases whose
files are missing (failed cases have none, so they run again), and leaves the finished files untouched. A case's
datasets are the same, bit for bit, whether it ran serially, in a process pool or on Dask (tests/test_sweep.py
checks it).
"""

from __future__ import annotations

import contextlib
import csv
import math
import multiprocessing
import os
import socket
import sys
import tempfile
import time
import uuid
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from crane_pin.errors import CranePinError, ResultsError
from crane_pin.metrics import case_metrics
from crane_pin.results import Results, atomic_output
from crane_pin.study import Case, Study, expand_cases, load_study, one_line

__all__ = [
    "SweepError",
    "CaseTask",
    "CaseOutcome",
    "SweepSummary",
    "sweep",
    "run_case",
    "case_tasks",
    "read_summary",
    "write_summary",
    "SUMMARY_NAME",
    "CASES_DIR",
    "PLOTS_DIR",
    "BLAS_THREAD_VARIABLES",
    "local_cluster",
]

CASES_DIR = "cases"
PLOTS_DIR = "plots"
SUMMARY_NAME = "summary"
SUMMARY_FORMAT = "sweep-summary"
BLAS_THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
WORKER_PRELOAD = ("crane_pin.simulate", "crane_pin.sweep", "crane_pin.plots")  # imported once per worker process
CONNECT_TIMEOUT = "10s"  # to reach a Dask scheduler
POOL_ATTEMPTS = 3  # broken process pools a case may be unfinished in before it fails
_FIXED_COLUMNS = ("case", "key", "label", "scenario")
_ROW_COLUMNS = ("overrides", "status", "error", "tipping_time", "reused", "wall_time", "cpu_time", "worker", "file")


class SweepError(CranePinError):
    """A sweep cannot run: bad workers or scheduler option, no Dask, an unreachable scheduler."""


# ----------------------------------------------------------------------------------------------------- one case
@dataclass(frozen=True)
class CaseTask:
    """What a worker needs to run one case (picklable; it travels to processes and Dask workers).

    Attributes:
        key: The case key (names the file).
        scenario: Shipped scenario name or absolute path.
        overrides: ``key=value`` overrides, applied in order.
        path: The case file (absolute).
        gather: Return the file's bytes instead of writing the file.
        metrics: Metric names.
        label: The case's label (stored in the file).
        study: The study's name (stored in the file).
    """

    key: str
    scenario: str
    overrides: tuple[str, ...]
    path: str
    gather: bool
    metrics: tuple[str, ...]
    label: str
    study: str


@dataclass(frozen=True)
class CaseOutcome:
    """What a case gave.

    Attributes:
        key: The case key.
        status: ``"ok"``, ``"tipped"`` (the crane tipped over: the case file holds the samples up to the event;
            docs/contact.md) or ``"failed"``.
        error: The one-line error of a failed case, or the tip-over's line ("" if ok).
        tipping_time: When a tipped case tipped over [s] (NaN for the others).
        wall_time: Wall time of loading and simulating [s] (NaN if it did not run).
        cpu_time: CPU time of the thread that loaded and simulated it [s] (NaN if it did not run): without BLAS
            helper threads and, on Dask, without the worker's event loop.
        worker: ``host:pid`` of the process that ran it ("" if it did not run here).
        solver_stats: The run's solver statistics (results attribute ``solver_stats``).
        metrics: The metric columns.
        data: The case file's bytes (``gather``), else None.
        reused: The case file was on disk already.
    """

    key: str
    status: str
    error: str = ""
    tipping_time: float = math.nan
    wall_time: float = math.nan
    cpu_time: float = math.nan
    worker: str = ""
    solver_stats: Mapping[str, Any] = field(default_factory=dict)
    metrics: Mapping[str, float] = field(default_factory=dict)
    data: bytes | None = None
    reused: bool = False


def _case_results(results: Results, task: CaseTask, wall_time: float, cpu_time: float) -> Results:
    """The run's results with the case's attributes added."""
    names = results.names()
    attrs = {
        **results.attrs,
        "overrides": list(task.overrides),
        "sweep_case": task.key,
        "sweep_label": task.label,
        "sweep_study": task.study,
        "sweep_wall_time": wall_time,
        "sweep_cpu_time": cpu_time,
    }
    dataset_attrs = {name: results.dataset_attrs(name) for name in names if results.dataset_attrs(name)}
    return Results({name: results[name] for name in names}, attrs, dataset_attrs)


def run_case(task: CaseTask) -> CaseOutcome:
    """Run one case: load its scenario with its overrides, simulate, write the case file (or return its bytes).

    Every failure of the case (bad input, a diverged solver, any exception) is returned as a failed outcome with a
    one-line error, so that the other cases go on. Ctrl-C is not a failure: it propagates.

    Args:
        task: The case.

    Returns:
        The outcome, with the metrics computed from the results that were written.

    Raises:
        KeyboardInterrupt: The run was interrupted.
    """
    from crane_pin.scenario import load_scenario
    from crane_pin.simulate import SimulationInterrupted, simulate
    from crane_pin.stability import TippedOver

    start, cpu_start = time.perf_counter(), time.thread_time()
    worker = f"{socket.gethostname()}:{os.getpid()}"

    def failed(error: str) -> CaseOutcome:
        return CaseOutcome(
            task.key, "failed", error, wall_time=time.perf_counter() - start,
            cpu_time=time.thread_time() - cpu_start, worker=worker,
        )

    tipped: TippedOver | None = None
    try:
        try:
            results = simulate(load_scenario(task.scenario, task.overrides))
        except TippedOver as stop:  # a result up to the event: written, and its row says so
            tipped, results = stop, stop.results
        wall_time, cpu_time = time.perf_counter() - start, time.thread_time() - cpu_start
        case = _case_results(results, task, wall_time, cpu_time)
        metrics = case_metrics(case, task.metrics)
        data = None
        if task.gather:
            with tempfile.TemporaryDirectory(prefix="crane-pin-case-") as directory:
                data = case.write(Path(directory) / f"{task.key}.h5").read_bytes()
        else:
            case.write(task.path)
    except SimulationInterrupted as stop:
        if getattr(stop, "signum", None) is not None or str(stop).startswith("interrupted"):  # Ctrl-C, SIGTERM
            raise KeyboardInterrupt from None
        return failed(one_line(stop))
    except Exception as exc:  # a case's failure, whatever it is, must not stop the others
        return failed(one_line(exc))
    return CaseOutcome(
        task.key, "ok" if tipped is None else "tipped", "" if tipped is None else one_line(tipped),
        tipping_time=math.nan if tipped is None else tipped.event.time, wall_time=wall_time, cpu_time=cpu_time,
        worker=worker, solver_stats=dict(case.attrs["solver_stats"]), metrics=metrics, data=data,
    )


def _reused(task: CaseTask) -> CaseOutcome | None:
    """The outcome of a case whose complete file of the same key is on disk, else None (the case must run)."""
    path = Path(task.path)
    if not path.is_file():
        return None
    try:
        results = Results.read(path)
    except ResultsError:
        return None
    tipped = results.attrs.get("ended") == "tipped"
    if results.attrs.get("sweep_case") != task.key or (results.attrs.get("complete") is not True and not tipped):
        return None
    wall, cpu = results.attrs.get("sweep_wall_time"), results.attrs.get("sweep_cpu_time")
    return CaseOutcome(
        task.key,
        "tipped" if tipped else "ok",
        str(results.attrs.get("stopped", "")) if tipped else "",
        tipping_time=float(results.attrs["tipping_time"]) if tipped else math.nan,
        wall_time=float(wall) if isinstance(wall, (int, float)) else math.nan,
        cpu_time=float(cpu) if isinstance(cpu, (int, float)) else math.nan,
        solver_stats=dict(results.attrs.get("solver_stats", {})),
        metrics=case_metrics(results, task.metrics),
        reused=True,
    )


def case_tasks(study: Study, cases: Sequence[Case], directory: Path, gather: bool) -> dict[str, CaseTask]:
    """One task per distinct case key (two cases with the same effective scenario share a file).

    Args:
        study: The study.
        cases: Its cases (:func:`crane_pin.study.expand_cases`); cases whose scenario does not load get no task.
        directory: The sweep's output directory.
        gather: Whether the workers return the files' bytes.

    Returns:
        Case key -> task, in study order.
    """
    cases_dir = Path(os.path.abspath(directory)) / CASES_DIR
    tasks: dict[str, CaseTask] = {}
    for case in cases:
        if case.error is None and case.key not in tasks:
            tasks[case.key] = CaseTask(
                case.key, case.scenario, case.overrides, str(cases_dir / f"{case.key}.h5"), gather,
                tuple(study.metrics), case.label, study.name,
            )
    return tasks


# ------------------------------------------------------------------------------------------------------ runners
Done = Callable[[CaseTask, CaseOutcome], None]


def _run_serial(tasks: Sequence[CaseTask], done: Done) -> None:
    for task in tasks:
        done(task, run_case(task))


@contextlib.contextmanager
def _single_threaded_blas() -> Iterator[None]:
    """Worker processes started inside the block use one BLAS/OpenMP thread each (N workers, N cores)."""
    saved = {name: os.environ.get(name) for name in BLAS_THREAD_VARIABLES}
    os.environ.update(dict.fromkeys(BLAS_THREAD_VARIABLES, "1"))
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


def _pool_context() -> multiprocessing.context.BaseContext:
    """The start method of the pool: forkserver where available (a clean server process), else spawn; no fork."""
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    context = multiprocessing.get_context("forkserver")
    # the server imports the simulator once and every worker forks from it: no import per worker (~1.5 s each)
    context.set_forkserver_preload(list(WORKER_PRELOAD))
    return context


def _run_pool(tasks: Sequence[CaseTask], workers: int, done: Done, note: Callable[[str], None]) -> None:
    """Run the tasks on a process pool; a pool that breaks (a worker killed or crashed) is replaced.

    When a worker process dies, every unfinished task of its pool fails with BrokenProcessPool; they run again in a
    new pool, and a task that was unfinished in :data:`POOL_ATTEMPTS` broken pools fails (with that error).
    """
    attempts: dict[str, int] = {}
    remaining = list(tasks)
    with _single_threaded_blas():
        while remaining:
            broken = []
            executor = ProcessPoolExecutor(max_workers=workers, mp_context=_pool_context())
            try:
                futures = {executor.submit(run_case, task): task for task in remaining}
                for future in as_completed(futures):
                    task = futures[future]
                    try:
                        outcome = future.result()
                    except BrokenProcessPool:
                        broken.append(task)
                        continue
                    except KeyboardInterrupt:
                        raise
                    except Exception as exc:  # the task could not be sent or its outcome not returned
                        outcome = CaseOutcome(task.key, "failed", f"worker process: {one_line(exc)}")
                    done(task, outcome)
            except BaseException:
                executor.shutdown(wait=False, cancel_futures=True)
                raise
            executor.shutdown()
            if broken:
                note(f"a worker process died; {len(broken)} unfinished cases go to a new pool")
            remaining = []
            for task in broken:
                attempts[task.key] = attempts.get(task.key, 0) + 1
                if attempts[task.key] < POOL_ATTEMPTS:
                    remaining.append(task)
                else:
                    error = f"worker process died while the case was unfinished, {POOL_ATTEMPTS} times"
                    done(task, CaseOutcome(task.key, "failed", error))


def _local_workers(scheduler: str) -> int | None:
    """N of ``local:N``, None for an address; raises SweepError for a malformed value."""
    if not scheduler.startswith("local:"):
        if "://" not in scheduler:
            raise SweepError(f"--scheduler {scheduler!r}: expected an address such as tcp://HOST:PORT, or local:N")
        return None
    text = scheduler.partition(":")[2]
    if not text.isdigit() or int(text) < 1:
        raise SweepError(f"--scheduler {scheduler!r}: local:N needs a number of workers N >= 1")
    return int(text)


def _import_distributed(scheduler: str) -> Any:
    try:
        import distributed
    except ImportError:
        raise SweepError(
            f"--scheduler {scheduler}: needs Dask: pip install 'dask[distributed]' (the crane-pin extra 'dask')"
        ) from None
    return distributed


def local_cluster(workers: int) -> Any:
    """A Dask LocalCluster for sweeps: ``workers`` single-threaded worker processes on 127.0.0.1, no dashboard.

    The workers' statistical profiler is off: it samples the running task every 10 ms and slows a case by ~15 %.
    The workers use one BLAS thread each, as the process pool's do (N workers on N cores), and import the simulator
    when they start (WORKER_PRELOAD), not with their first case. They keep glibc's own malloc thresholds: Dask's
    nanny sets MALLOC_TRIM_THRESHOLD_=65536 for its workers, which also fixes the mmap threshold at 128 KiB, so that
    every larger array is a fresh mmap that faults its pages in again: ~1e5 page faults and ~0.3 s of system time
    per case of the 20 s cycle, against ~1e3 and 0.05 s in a pool process (a MALLOC_TRIM_THRESHOLD_ of this
    process's environment is still passed on). The variables that the nannies set in this process's environment to
    pass them to the workers (``distributed.nanny.pre-spawn-environ``: PYTHONHASHSEED, the BLAS threads, ...) are
    taken back once the workers run, so that processes started later by this one (a ``workers=N`` pool) do not
    inherit them.

    Args:
        workers: Number of worker processes.

    Returns:
        The ``distributed.LocalCluster`` (close it, or use it as a context manager).
    """
    import dask

    distributed = _import_distributed(f"local:{workers}")
    quiet = {  # the worker's event loop shares the GIL with the case: let it wake rarely; glibc's malloc thresholds
        "distributed.worker.profile.enabled": False,
        "distributed.admin.tick.interval": "1s",
        "distributed.admin.system-monitor.interval": "5s",
        "distributed.worker.memory.monitor-interval": "5s",
        "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,  # None: not set (see the docstring)
    }
    environment = dict(os.environ)
    try:
        with dask.config.set(quiet), _single_threaded_blas():
            return distributed.LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None,
                preload=list(WORKER_PRELOAD),
                # the scheduler's HTTP server (health, metrics) on a free port, not on 8787 that a cluster may hold
                scheduler_kwargs={"dashboard_address": ":0"},
            )
    finally:
        for name in [name for name in os.environ if name not in environment]:
            del os.environ[name]
        os.environ.update({name: value for name, value in environment.items() if os.environ.get(name) != value})


def _run_dask(tasks: Sequence[CaseTask], scheduler: str, done: Done) -> None:
    n_local = _local_workers(scheduler)
    distributed = _import_distributed(scheduler)
    cluster = None
    try:
        if n_local is not None:
            cluster = local_cluster(n_local)
        try:
            client = distributed.Client(cluster if cluster is not None else scheduler, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError, ValueError) as exc:
            raise SweepError(f"--scheduler {scheduler}: cannot connect: {one_line(exc)}") from None
        token = uuid.uuid4().hex[:8]  # a fresh Dask key per submission: never a result cached from another sweep
        futures = {}
        try:
            for task in tasks:
                futures[client.submit(run_case, task, key=f"crane-pin-{task.key}-{token}", pure=False)] = task
            for future in distributed.as_completed(futures):
                task = futures[future]
                try:
                    outcome = future.result()
                except KeyboardInterrupt:
                    raise
                except Exception as exc:  # e.g. KilledWorker: the task's workers died too often
                    outcome = CaseOutcome(task.key, "failed", f"on the Dask cluster: {one_line(exc)}")
                done(task, outcome)
        except BaseException:
            client.cancel(list(futures))
            raise
        finally:
            client.close()
    finally:
        if cluster is not None:
            cluster.close()


# ------------------------------------------------------------------------------------------------------ progress
class _Progress:
    """A tqdm bar over the cases on a terminal, with failures counted; one plain line per case otherwise."""

    def __init__(self, name: str, total: int, done: int, failed: int, enabled: bool, stream: TextIO) -> None:
        self.name, self.total, self.count, self.failed = name, total, done, failed
        self.enabled, self.stream = enabled, stream
        self.bar: Any = None
        if enabled and stream.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=done, unit="case", desc=name, file=stream, dynamic_ncols=True)
            self.bar.set_postfix_str(f"{failed} failed")

    def note(self, text: str) -> None:
        """A line of information (above the bar)."""
        if not self.enabled:
            return
        if self.bar is not None:
            self.bar.write(f"{self.name}: {text}", file=self.stream)
        else:
            print(f"{self.name}: {text}", file=self.stream, flush=True)

    def case_done(self, case: Case, outcome: CaseOutcome) -> None:
        """Count a finished case (and each further case that shares its file)."""
        self.count += 1
        self.failed += outcome.status == "failed"
        if self.bar is not None:
            if outcome.status != "ok":
                self.note(f"case {case.index} ({case.label}) {outcome.status}: {outcome.error}")
            self.bar.set_postfix_str(f"{self.failed} failed", refresh=False)
            self.bar.update(1)
        elif self.enabled:
            error = f": {outcome.error}" if outcome.error else ""
            print(
                f"{self.name}: [{self.count}/{self.total}] case {case.index} {case.key} {outcome.status} "
                f"({outcome.wall_time:.2f} s; {case.label}){error}",
                file=self.stream, flush=True,
            )

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


# ------------------------------------------------------------------------------------------------------- summary
@dataclass(frozen=True)
class SweepSummary:
    """The table of a sweep, and the files written.

    Attributes:
        study: The study's name.
        directory: The output directory.
        columns: Column names, in order.
        rows: One mapping per case, in study order (missing cells are absent).
        files: The summary files written (CSV, HDF5, Parquet if pyarrow imports).
        plots: The comparison figures written.
        wall_time: Wall time of the whole sweep [s].
    """

    study: str
    directory: Path
    columns: tuple[str, ...]
    rows: tuple[Mapping[str, Any], ...]
    files: tuple[Path, ...]
    plots: tuple[Path, ...] = ()
    wall_time: float = math.nan

    def count(self, status: str) -> int:
        """Number of rows with that status (``ok``, ``tipped``, ``failed``, ``pending``)."""
        return sum(row["status"] == status for row in self.rows)


def _row(case: Case, outcome: CaseOutcome | None, task: CaseTask | None, directory: Path) -> dict[str, Any]:
    row: dict[str, Any] = {
        "case": case.index, "key": case.key, "label": case.label, "scenario": Path(case.scenario).stem,
    }
    row.update({key: value for key, value in case.varying if key != "scenario"})
    row["overrides"] = "; ".join(case.overrides)
    if outcome is None:
        row.update({"status": "failed" if case.error else "pending", "error": case.error or "", "reused": False})
        return row
    row.update({"status": outcome.status, "error": outcome.error, "reused": outcome.reused})
    if outcome.status == "tipped":
        row["tipping_time"] = outcome.tipping_time
    row["wall_time"] = outcome.wall_time
    row["cpu_time"] = outcome.cpu_time
    row["worker"] = outcome.worker
    if outcome.status in ("ok", "tipped") and task is not None:
        row["file"] = os.path.relpath(task.path, directory)
    row.update({f"solver.{name}": value for name, value in outcome.solver_stats.items()})
    row.update(outcome.metrics)
    return row


def _columns(cases: Sequence[Case], outcomes: Sequence[CaseOutcome]) -> tuple[str, ...]:
    """Fixed columns, the swept keys, the row columns, then solver statistics and metrics in first-seen order."""
    swept = dict.fromkeys(key for case in cases for key, _ in case.varying if key != "scenario")
    solver = dict.fromkeys(f"solver.{name}" for outcome in outcomes for name in outcome.solver_stats)
    metrics = dict.fromkeys(name for outcome in outcomes for name in outcome.metrics)
    return (*_FIXED_COLUMNS, *swept, *_ROW_COLUMNS, *solver, *metrics)


def _column_array(values: Sequence[Any]) -> np.ndarray:
    """A column for HDF5: bool, int64 or float64 (NaN for a missing cell) when it is numeric, else UTF-8 text."""
    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present) and len(present) == len(values):
        return np.array(values, dtype=bool)
    if present and all(isinstance(v, int) and not isinstance(v, bool) for v in present) and len(present) == len(values):
        return np.array(values, dtype=np.int64)
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
        return np.array([math.nan if v is None else float(v) for v in values], dtype=np.float64)
    return np.array(["" if v is None else str(v) for v in values], dtype=object)


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


def write_summary(
    rows: Sequence[Mapping[str, Any]], columns: Sequence[str], directory: Path, study: str
) -> list[Path]:
    """Write the summary table as CSV, HDF5 and (when pyarrow imports) Parquet, each atomically.

    CSV: a header row and a row per case; numbers as ``repr(float)`` (lossless), a missing cell empty. HDF5: one
    dataset per column at the root (bool, int64, float64 with NaN for a missing cell, or UTF-8 text), the root
    attributes ``crane_pin_format = "sweep-summary"``, ``columns`` (their order) and ``study``.

    Args:
        rows: The rows.
        columns: The column order.
        directory: The sweep's directory.
        study: The study's name.

    Returns:
        The files written.
    """
    import h5py

    table = {name: [row.get(name) for row in rows] for name in columns}
    written = []
    target = directory / f"{SUMMARY_NAME}.csv"
    with atomic_output(target) as tmp, open(tmp, "w", newline="", encoding="utf-8") as stream:
        writer = csv.writer(stream, lineterminator="\n")
        writer.writerow(columns)
        writer.writerows([_cell(row.get(name)) for name in columns] for row in rows)
    written.append(target)
    target = directory / f"{SUMMARY_NAME}.h5"
    with atomic_output(target) as tmp, h5py.File(tmp, "w") as h5:
        h5.attrs["crane_pin_format"] = SUMMARY_FORMAT
        h5.attrs["study"] = study
        h5.attrs["columns"] = np.array(list(columns), dtype=h5py.string_dtype("utf-8"))
        for name in columns:
            array = _column_array(table[name])
            kind = h5py.string_dtype("utf-8") if array.dtype == object else array.dtype
            h5.create_dataset(name.replace("/", "|"), data=array, dtype=kind)
    written.append(target)
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return written
    arrays = {}
    for name in columns:
        array = _column_array(table[name])
        arrays[name] = pa.array(array.tolist(), type=pa.string() if array.dtype == object else None)
    target = directory / f"{SUMMARY_NAME}.parquet"
    with atomic_output(target) as tmp:
        pq.write_table(pa.table(arrays), str(tmp))
    written.append(target)
    return written


def read_summary(path: str | Path) -> list[dict[str, str]]:
    """The rows of a summary CSV, as written (every cell a string; a missing cell is "").

    Args:
        path: ``summary.csv``, or the sweep's directory.

    Returns:
        One dict per row, column -> text.

    Raises:
        ResultsError: The file cannot be read.
    """
    file = Path(path)
    if file.is_dir():
        file = file / f"{SUMMARY_NAME}.csv"
    try:
        with open(file, newline="", encoding="utf-8") as stream:
            return list(csv.DictReader(stream))
    except OSError as exc:
        raise ResultsError(f"{file}: cannot read the sweep summary: {exc.strerror or exc}") from None


def _plot_cases(rows: Sequence[Mapping[str, Any]], directory: Path) -> list[Path]:
    """The comparison figures of the cases that ran: every case on the axes of the first (crane_pin.plots)."""
    from crane_pin.plots import plot

    files = dict.fromkeys(row["file"] for row in rows if row.get("status") in ("ok", "tipped") and row.get("file"))
    labels: dict[Any, str] = {}
    for row in rows:  # a tipped case is drawn up to its tip-over, and its legend says so
        tipped = f" (tipped over at t = {float(row['tipping_time']):.2f} s)" if row.get("status") == "tipped" else ""
        labels.setdefault(row.get("file"), f"{row['label']}{tipped}")
    runs = [Results.read(directory / name) for name in files]
    if not runs:
        return []
    return plot(runs[0], directory / PLOTS_DIR, compare=runs[1:], labels=[labels[name] for name in files])


# --------------------------------------------------------------------------------------------------------- sweep
def _where(workers: int | None, scheduler: str | None) -> str:
    if scheduler is not None:
        return f"the Dask cluster {scheduler}"
    if workers is not None and workers > 1:
        return f"{workers} local processes"
    return "this process"


def _remove_stale_temporaries(cases_dir: Path) -> None:
    """Temporary files of case files whose writer was killed (atomic_output names them <key>.h5.<random>.tmp)."""
    for stale in cases_dir.glob("*.h5.*.tmp"):
        stale.unlink(missing_ok=True)


def sweep(
    study: Study | str | Path,
    out_dir: str | Path | None = None,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    gather: bool = False,
    progress: bool = True,
    plots: bool | None = None,
    stream: TextIO | None = None,
) -> SweepSummary:
    """Run a parameter study and write its case files, summary and plots (module docstring).

    Args:
        study: A Study, or a study file, shipped study or scenario (see :func:`crane_pin.study.load_study`).
        out_dir: Output directory (created; default ``<study name>-sweep``).
        workers: Local worker processes (None or 1: serially in this process).
        scheduler: A Dask scheduler address ``tcp://HOST:PORT``, or ``local:N`` for a LocalCluster.
        gather: Return the case files over the wire (Dask without a shared disk) instead of workers writing them.
        progress: A progress bar (a terminal) or one line per case (otherwise), on ``stream``.
        plots: Write the comparison plots (default: as the study says).
        stream: Where progress goes (default: sys.stderr).

    Returns:
        The summary.

    Raises:
        SweepError: Bad workers or scheduler, Dask missing, a scheduler that cannot be reached.
        CranePinError: A bad study.
        KeyboardInterrupt: Interrupted; the summary (with pending rows) is written first.
    """
    started = time.perf_counter()
    if not isinstance(study, Study):
        study = load_study(study)
    if workers is not None and scheduler is not None:
        raise SweepError("--workers and --scheduler exclude each other (a Dask cluster has its own workers)")
    if workers is not None and workers < 1:
        raise SweepError(f"--workers {workers}: must be >= 1")
    if scheduler is not None:
        _local_workers(scheduler)
    directory = Path(out_dir if out_dir is not None else f"{study.name}-sweep")
    cases_dir = directory / CASES_DIR
    try:
        cases_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SweepError(f"{directory}: cannot create the sweep directory: {exc.strerror or exc}") from None
    _remove_stale_temporaries(cases_dir)
    cases = expand_cases(study)
    tasks = case_tasks(study, cases, directory, gather)
    outcomes = {key: found for key, task in tasks.items() if (found := _reused(task)) is not None}
    by_key: dict[str, list[Case]] = {}
    for case in cases:
        by_key.setdefault(case.key, []).append(case)
    invalid = sum(case.error is not None for case in cases)
    ready = sum(len(by_key[key]) for key in outcomes)
    pending = [task for key, task in tasks.items() if key not in outcomes]
    bar = _Progress(study.name, len(cases), ready + invalid, invalid, progress, stream or sys.stderr)
    shared = len(cases) - invalid - len(tasks)
    bar.note(
        f"{len(cases)} cases{f' ({shared} share a file with another)' if shared else ''}: {ready} on disk, "
        f"{invalid} with a bad scenario, {len(pending)} to run on {_where(workers, scheduler)} -> {directory}"
    )
    for case in cases:
        if case.error is not None:
            bar.note(f"case {case.index} ({case.label}) failed: {case.error}")

    def done(task: CaseTask, outcome: CaseOutcome) -> None:
        if outcome.data is not None:
            try:
                with atomic_output(task.path) as tmp:
                    tmp.write_bytes(outcome.data)
                outcome = replace(outcome, data=None)
            except ResultsError as exc:
                outcome = CaseOutcome(
                    task.key, "failed", one_line(exc), wall_time=outcome.wall_time, cpu_time=outcome.cpu_time,
                    worker=outcome.worker,
                )
        outcomes[task.key] = outcome
        for case in by_key[task.key]:
            bar.case_done(case, outcome)

    interrupted = False
    try:
        if scheduler is not None:
            if pending:
                _run_dask(pending, scheduler, done)
        elif workers is not None and workers > 1 and len(pending) > 1:
            _run_pool(pending, workers, done, bar.note)
        else:
            _run_serial(pending, done)
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        bar.close()
        rows = [_row(case, outcomes.get(case.key), tasks.get(case.key), directory) for case in cases]
        columns = _columns(cases, [outcomes[case.key] for case in cases if case.key in outcomes])
        files = write_summary(rows, columns, directory, study.name)
        if interrupted:
            print(f"{study.name}: interrupted; summary with pending rows: {files[0]}", file=stream or sys.stderr)
    figures = _plot_cases(rows, directory) if (study.plots if plots is None else plots) else []
    return SweepSummary(
        study.name, directory, columns, tuple(rows), tuple(files), tuple(figures), time.perf_counter() - started
    )
