"""The ``crane-pin`` command (ARCHITECTURE.md, "Interfaces users see").

Every error that bad input causes is one line on stderr naming the file, the element and the value, and the
exit code is 2. An interrupted or diverged run still writes what it computed.
"""

from __future__ import annotations

import argparse
import gc
import os
import re
import signal
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

from .errors import CranePinError

if TYPE_CHECKING:  # the verbs import their modules on use: crane-pin --version stays quick
    from .motion import Motion
    from .scenario import Scenario

__all__ = ["main"]

DEFAULT_SCENARIO = "forest-crane"
EXIT_TIPPED = 3  # simulate: the crane tipped over (docs/running.md)


class UsageError(CranePinError):
    """A command-line argument is malformed (unknown option, bad choice, missing value)."""


_NUMBER_LIKE = re.compile(r"^-(\d|\.\d)")  # "-100,5", "-1e-3", "-.5:2:3": a value, not an option
_VALUE_OPTIONS: set[str] = set()  # option strings that take a value (filled as the parsers are built)


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and exit code 2 through main(), like every other bad input."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{self.prog}: {message}")

    def add_argument(self, *args: Any, **kwargs: Any) -> argparse.Action:
        """Add an argument; an option that takes a value is remembered (:func:`_negative_values_joined`)."""
        action = super().add_argument(*args, **kwargs)
        if action.option_strings and action.nargs != 0:
            _VALUE_OPTIONS.update(action.option_strings)
        return action


class _HelpFormatter(argparse.HelpFormatter):
    """Wraps paragraphs as argparse does, and keeps a text that holds line breaks as written (the scenario list)."""

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        if "\n" not in text:
            return super()._fill_text(text, width, indent)
        return "".join(indent + line for line in text.splitlines(keepends=True))


def _negative_values_joined(argv: Sequence[str]) -> list[str]:
    """``--payload -100,5`` read as ``--payload=-100,5``.

    argparse takes a value that starts with ``-`` for an option unless it is a plain negative number (``-100``), so a
    list, a range or an exponent of negative numbers after a long option that takes a value gets the ``=``.
    """
    out: list[str] = []
    for arg in argv:
        if out and out[-1].startswith("--") and out[-1] in _VALUE_OPTIONS and _NUMBER_LIKE.match(arg):
            out[-1] = f"{out[-1]}={arg}"
        else:
            out.append(arg)
    return out


def _shipped_scenarios_text() -> str:
    """The epilog of the verbs that take a SCENARIO: every shipped scenario, by name, with its title."""
    import shutil
    import textwrap

    from .resources import shipped_scenario_titles

    titles = shipped_scenario_titles()
    width = max((len(name) for name, _ in titles), default=0)
    columns = max(shutil.get_terminal_size().columns - 2, width + 40)
    lines = [textwrap.fill(title, columns, initial_indent=f"  {name:<{width}}  ",
                           subsequent_indent=" " * (width + 4)) for name, title in titles]
    return "shipped scenarios (SCENARIO may name one instead of a file):\n" + "\n".join(lines) + "\n"


def _add_scenario(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = _HelpFormatter
    parser.epilog = _shipped_scenarios_text()
    parser.add_argument(
        "scenario", nargs="?", default=DEFAULT_SCENARIO,
        help=f"scenario file or shipped scenario name (default: {DEFAULT_SCENARIO})",
    )
    parser.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
        help="override a scenario key by its dotted path, e.g. --set friction_set=set2 (repeatable)",
    )


def _parser() -> argparse.ArgumentParser:
    from .methods import METHODS

    parser = _Parser(prog="crane-pin", description="Dynamics of cranes on Pinocchio.")
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser(
        "simulate", help="run a scenario and write its results (HDF5)",
        description="Run a scenario and write its results (HDF5). Exit codes: 0 the run is complete; 2 bad input or "
        "a solver failure (what was computed is kept in OUT.partial.h5); 3 the crane tipped over (the results up "
        "to the tip-over are in OUT.h5, attribute ended = \"tipped\"; docs/contact.md); 130, 143, 129 stopped by "
        "Ctrl-C, SIGTERM, SIGHUP.",
    )
    _add_scenario(p)
    p.add_argument("-o", "--output", type=Path, help="results file (default: SCENARIO-NAME.h5)")
    p.add_argument("--method", choices=METHODS, help="integrator (default: the scenario's [solver] method)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--controller", metavar="FILE.py:NAME",
                   help="a controller in the loop: the class (instantiated without arguments) or object NAME of "
                   "FILE.py, run at its rate or the scenario's [control] rate (docs/control.md)")

    p = sub.add_parser(
        "loads", help="drive loads, joint reactions, normal forces and friction by inverse dynamics (docs/loads.md)",
        description="Drive loads by inverse dynamics, in three modes: --from a results file (its recorded q, v, a, "
        "z; no integration), --motion a motion file (time and one column per driven joint), or the scenario's own "
        "drive profiles. With --motion or the profiles, the passive coordinates are held rigid (--rigid: platform "
        "and passive joints at the initial static equilibrium at rest, a rope's load carried with the rope's upper "
        "end) or follow a forward simulation (--follow). Every mode writes the same results schema.",
    )
    _add_scenario(p)
    p.add_argument("-o", "--output", type=Path,
                   help="results file (default: SCENARIO-NAME-loads.h5, or RESULTS-loads.h5 with --from)")
    source = p.add_mutually_exclusive_group()
    source.add_argument("--from", dest="from_results", type=Path, metavar="RESULTS.h5",
                        help="recompute the loads of a simulate results file (scenario and model from its attributes)")
    source.add_argument("--motion", type=Path, metavar="MOTION.csv|.h5",
                        help="a measured or planned motion: time plus one column per driven joint [rad] or [m]")
    p.add_argument("--smooth", type=float, metavar="SIGMA",
                   help="--motion: r.m.s. deviation allowed between the samples and the smoothing spline [rad] or "
                   "[m] (default 0: the spline interpolates)")
    p.add_argument("--order", type=int, metavar="K",
                   help="--motion: degree of the smoothing spline, 3 or 5 (default 5, quintic)")
    held = p.add_mutually_exclusive_group()
    held.add_argument("--rigid", dest="mode", action="store_const", const="rigid",
                      help="hold the passive coordinates rigid (the default with --motion)")
    held.add_argument("--follow", dest="mode", action="store_const", const="follow",
                      help="the passive coordinates follow a forward simulation (the default without --motion)")
    p.add_argument("--method", choices=METHODS, help="--follow: integrator (default: the scenario's [solver] method)")

    p = sub.add_parser("fmu", help="write an FMI 2.0 co-simulation FMU of a scenario (docs/control.md, \"FMI\")")
    _add_scenario(p)
    p.add_argument("-o", dest="fmu_file", type=Path, required=True, metavar="FMU",
                   help="the FMU file to write, e.g. crane.fmu")
    p.add_argument("--input", dest="inputs", action="extend", nargs="+", default=[], metavar="DRIVE",
                   help="drives commanded by the FMU's inputs commands.<drive> (default none: the profiles)")
    p.add_argument("--output", dest="sensors", action="extend", nargs="+", default=[],
                   metavar="DATASET[:COLUMN]",
                   help="sensors as outputs, e.g. ropes/hoist/sway:0 (default: every drive load and joint position)")
    p.add_argument("--parameter", dest="parameters", action="extend", nargs="+", default=[], metavar="KEY",
                   help="numeric scenario keys as FMU parameters, e.g. load.mass")
    p.add_argument("--step", type=float, default=0.01, help="default communication step [s] (0.01)")

    p = sub.add_parser("view", help="replay a results file in the browser (Meshcat)")
    p.add_argument("results", type=Path)
    p.add_argument("--html", type=Path, help="write a self-contained replay page instead of serving")
    p.add_argument("--port", type=int, help="port of the live viewer (127.0.0.1)")
    p.add_argument(
        "--plot", nargs="+", metavar="DATASET[:COLUMN]",
        help="outputs plotted beside the scene, e.g. points/seat/acceleration:2 drives/j2/load "
        "(default: the seat acceleration and the largest drive load)",
    )
    p.add_argument("--fps", type=float, default=30.0, help="animation frames per second of simulated time (30)")

    p = sub.add_parser("chart", help="quasi-static load charts: drive loads, support forces, rated load over a grid")
    _add_scenario(p)
    p.add_argument(
        "--grid", action="append", required=True, metavar="JOINT=A:B:N",
        help="a driven joint's values: A:B:N (N evenly spaced) or V1,V2,... (repeatable: one grid axis each)",
    )
    p.add_argument("--payload", metavar="M1,M2,...|A:B:N", help="payload masses of the tables [kg] "
                   "(default: 0 and the scenario's payload)")
    p.add_argument("--tipping-factor", type=float, default=0.75,
                   help="rated load as a fraction of the tipping load (default 0.75: the 75 %% rule)")
    p.add_argument("--supports", choices=("flexible", "rigid"), default="flexible",
                   help="flexible: the tipping and lift-off loads from the static equilibrium of the whole crane on "
                   "its supports' springs (the default); rigid: rigid statics about the tipping lines")
    p.add_argument("-o", "--output", type=Path, default=Path("chart"), help="output folder (default: chart)")

    p = sub.add_parser("plot", help="write the seed's figures of a results file as PNG")
    p.add_argument("results", type=Path)
    p.add_argument("--compare", type=Path, action="extend", nargs="+", default=[], metavar="OTHER",
                   help="other results files on the same axes (one flag with several files, or the flag repeated)")
    p.add_argument("-o", "--output", type=Path, default=Path("plots"), help="output folder (default: plots)")

    p = sub.add_parser("info", help="what a model, a scenario or a results file contains")
    p.add_argument("target", help="URDF file, shipped model name, scenario file, shipped scenario name, or a results "
                                  "file (HDF5: the run, its statistics and events, every dataset with its unit)")

    p = sub.add_parser("export", help="export a results file to CSV")
    p.add_argument("results", type=Path)
    p.add_argument("--csv", type=Path, required=True, help="CSV file to write, or - for standard output")
    p.add_argument("--names", nargs="*", help="datasets to export (default: all time series)")

    p = sub.add_parser("sweep", help="parameter study: the cases of a grid and samples, on processes or Dask")
    p.add_argument("study", help="study file or shipped study (seed000, seed001), or a scenario file or name")
    p.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2,...",
                   help="a grid axis: TOML values split at top-level commas (repeatable; scenario=NAME,... too)")
    p.add_argument("--sample", action="append", default=[], metavar="KEY=DIST",
                   help="a sampled key: uniform:a:b, normal:mu:sigma or choice:v1,v2,... (repeatable)")
    p.add_argument("--samples", type=int, help="number of draws of the sampled keys")
    p.add_argument("--seed", type=int, help="seed of the draws (default 0)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario key in every case (repeatable)")
    p.add_argument("--metrics", metavar="NAME,...", help="summary metrics (default: the study's, or all defaults)")
    p.add_argument("-o", "--output", type=Path, help="output folder (default: NAME-sweep)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="run on N local processes")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on a Dask cluster: tcp://HOST:PORT, or local:N for a LocalCluster of N workers")
    p.add_argument("--gather", action="store_true", help="return the case files over the wire (no shared disk)")
    p.add_argument("--plots", action=argparse.BooleanOptionalAction, default=None,
                   help="write the comparison plots of the cases (default: as the study says)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def _simulate(args: argparse.Namespace) -> int:
    from .scenario import load_scenario
    from .simulate import SimulationInterrupted, simulate, termination_as_interrupt
    from .stability import TippedOver

    scenario = load_scenario(args.scenario, args.overrides)
    output = args.output or Path(f"{scenario.name}.h5")
    try:
        with termination_as_interrupt():  # SIGTERM and SIGHUP save like Ctrl-C
            results = simulate(scenario, method=args.method, progress=not args.no_progress, output=output,
                               memory_limit=0, controller=args.controller)
    except TippedOver as tipped:  # exit 3: the results up to the event (or marked after it) are in the output
        print(f"crane-pin: {tipped}; {len(tipped.results)} samples written to {tipped.path}", file=sys.stderr)
        return EXIT_TIPPED
    except SimulationInterrupted as stop:
        kept = f"; {len(stop.results)} samples written to {stop.path}" if stop.path is not None else ""
        print(f"crane-pin: {stop}{kept}", file=sys.stderr)
        return 128 + stop.signum if stop.signum is not None else 2
    path = output
    stats = results.attrs["solver_stats"]
    print(
        f"{scenario.name}: {stats['simulated_time']:.3f} s simulated in {stats['wall_time']:.2f} s wall "
        f"(real-time factor {stats['real_time_factor']:.2f}, {stats['steps']} steps, "
        f"{stats['evaluations']} evaluations, method {results.attrs['method']}{_control_note(results)}) -> {path}"
    )
    from .info import contact_summary, stability_summary

    for line in [*contact_summary(results.attrs.get("support_events", [])), *stability_summary(results)]:
        print(line)
    return 0


def _control_note(results: Any) -> str:
    """``, 1999 control restarts; the scenario's bdf ran as radau`` for a run with a controller, else empty."""
    restarts = results.attrs["solver_stats"].get("control_restarts")
    if restarts is None:
        return ""
    asked = results.attrs.get("method_scenario")
    return f", {restarts} control restarts" + (f"; the scenario's {asked} ran as {results.attrs['method']}" if asked
                                                 else "")


def _loads(args: argparse.Namespace) -> int:
    from .inverse import drive_loads, loads_from
    from .motion import DEFAULT_ORDER, DEFAULT_SMOOTH, read_motion
    from .results import check_output
    from .scenario import load_scenario

    if args.motion is None and (args.smooth is not None or args.order is not None):
        raise UsageError("crane-pin loads: --smooth and --order apply to --motion only")
    if args.from_results is not None:
        if args.mode is not None or args.overrides or args.scenario != DEFAULT_SCENARIO or args.method:
            raise UsageError("crane-pin loads: --from takes its scenario and motion from the results file (no "
                             "SCENARIO, --set, --rigid, --follow or --method)")
        output = args.output or Path(f"{args.from_results.stem}-loads.h5")
        check_output(output)
        results = loads_from(args.from_results)
        checked: str | None = "recorded"
    else:
        scenario = load_scenario(args.scenario, args.overrides)
        output = args.output or Path(f"{scenario.name}-loads.h5")
        check_output(output)  # before the run
        motion = None
        if args.motion is not None:
            driven = [name for name, spec in scenario.drives.items() if spec.kind == "prescribed"]
            motion = read_motion(args.motion, driven)
            if args.smooth is None:
                _warn_of_noise(motion, scenario)
        mode = args.mode or ("rigid" if motion is not None else "follow")
        smooth = DEFAULT_SMOOTH if args.smooth is None else args.smooth
        order = DEFAULT_ORDER if args.order is None else args.order
        results = drive_loads(scenario, mode=mode, motion=motion, smooth=smooth, order=order, method=args.method)
        checked = "forward" if mode == "follow" else None
    path = results.write(output)
    largest = 0.0
    units: set[str] = set()
    for name in results.group("drives"):
        load = results[f"drives/{name}/load"]
        unit = str(results.dataset_attrs(f"drives/{name}/load").get("units", "N or N m"))
        units.add(unit)
        largest = max(largest, float(abs(load).max()))
        print(f"{name}: drive load min {load.min():.6g} {unit}, max {load.max():.6g} {unit}")
    if checked is not None and "max_load_difference" in results.attrs:
        difference = float(results.attrs["max_load_difference"])
        unit = units.pop() if len(units) == 1 else "N or N m"
        relative = f" ({difference / largest:.3g} of the largest |load|)" if largest > 0 else ""
        print(f"cross-check: max |{checked} - inverse| drive load difference {difference:.6g} {unit}{relative}")
    wall = float(results.attrs["inverse_wall_time"]) + float(results.attrs.get("motion_wall_time", 0.0))
    print(f"{results.attrs['loads_mode']}: {len(results)} samples, inverse dynamics in {wall:.3f} s -> {path}")
    return 0


def _warn_of_noise(motion: Motion, scenario: Scenario) -> None:
    """A warning on stderr per joint whose acceleration from the motion's samples is mostly their noise."""
    from .model import load_model
    from .motion import noise_estimates

    noisy = [estimate for estimate in noise_estimates(motion) if estimate.dominated]
    if not noisy:
        return
    joints = load_model(scenario.model).joints
    for estimate in noisy:
        unit = "m" if estimate.joint in joints and joints[estimate.joint].kind == "prismatic" else "rad"
        print(
            f"crane-pin: warning: {motion.source}: column {estimate.joint!r}: the acceleration is noise-dominated: "
            f"the samples scatter by about {estimate.sigma:.2g} {unit} (r.m.s., from their 4th differences), which "
            f"at their spacing of {estimate.spacing:.3g} s makes {estimate.acceleration:.3g} {unit}/s^2 r.m.s. of "
            f"acceleration, {100 * estimate.share:.0f} % of its mean square; give --smooth {estimate.sigma:.2g} "
            "(docs/loads.md)",
            file=sys.stderr,
        )


def _fmu(args: argparse.Namespace) -> int:
    from .fmu import export_fmu

    path, interface = export_fmu(args.scenario, args.fmu_file, inputs=args.inputs, outputs=args.sensors,
                                 parameters=args.parameters, overrides=args.overrides, step=args.step)
    print(f"{interface.scenario_name}: FMI 2.0 co-simulation FMU, {len(interface.inputs)} inputs, "
          f"{len(interface.outputs)} outputs, {len(interface.parameters)} parameters, step {interface.step:g} s "
          f"-> {path}")
    return 0


def _view(args: argparse.Namespace) -> int:
    from .results import Results
    from .viewer import serve_forever, view

    results = Results.read(args.results)
    if args.html is not None:
        path = view(results, html=args.html, port=args.port, plot=args.plot, fps=args.fps)
        print(f"replay written to {path}")
        return 0
    view(results, port=args.port, plot=args.plot, fps=args.fps)
    try:
        serve_forever()
    except KeyboardInterrupt:
        pass
    return 0


def _chart(args: argparse.Namespace) -> int:
    from .charts import load_chart, parse_grid, parse_values

    axes = [parse_grid(text) for text in args.grid]
    payloads = None if args.payload is None else parse_values(args.payload, label=f"--payload {args.payload!r}")
    chart = load_chart(
        args.scenario, axes, payloads=payloads, tipping_factor=args.tipping_factor, overrides=args.overrides,
        supports=args.supports,
    )
    for path in chart.write(args.output):
        print(path)
    finite = chart.rated_load[chart.rated_load < float("inf")]
    if finite.size:
        print(f"{chart.scenario}: {chart.rated_load.size} configurations, rated load {finite.min():.6g} .. "
              f"{finite.max():.6g} kg (tipping factor {chart.tipping_factor:g}, {chart.supports} supports)")
    return 0


def _plot(args: argparse.Namespace) -> int:
    from .plots import plot
    from .results import Results

    results = Results.read(args.results)
    compare = [Results.read(p) for p in args.compare]
    labels = [args.results.stem, *(p.stem for p in args.compare)]
    for path in plot(results, args.output, compare=compare, labels=labels):
        print(path)
    return 0


def _export(args: argparse.Namespace) -> int:
    from .results import Results

    path = Results.open(args.results).to_csv(args.csv, names=args.names or None)  # block by block
    if path is not None:  # (not when the CSV went to standard output)
        print(f"-> {path}")
    return 0


def _info(args: argparse.Namespace) -> int:
    from .info import describe

    print(describe(args.target))
    return 0


def _sweep(args: argparse.Namespace) -> int:
    import contextlib

    from . import simulate as simulate_module
    from .study import load_study
    from .sweep import sweep

    study = load_study(
        args.study, grids=args.grid, samples_specs=args.sample, samples=args.samples, seed=args.seed,
        overrides=args.overrides, metrics=None if args.metrics is None else args.metrics.split(","),
    )
    # SIGTERM/SIGHUP (batch schedulers) stop a sweep like Ctrl-C: the summary is written, the cases on disk stay
    stop_on_signals = getattr(simulate_module, "termination_as_interrupt", contextlib.nullcontext)
    with stop_on_signals():
        summary = sweep(study, args.output, workers=args.workers, scheduler=args.scheduler, gather=args.gather,
                        progress=not args.no_progress, plots=args.plots)
    failed, tipped = summary.count("failed"), summary.count("tipped")
    print(f"{summary.study}: {len(summary.rows)} cases, {summary.count('ok')} ok, "
          + (f"{tipped} tipped over, " if tipped else "") + f"{failed} failed, "
          f"{sum(bool(row['reused']) for row in summary.rows)} from disk, {summary.wall_time:.1f} s wall "
          f"-> {', '.join(str(path) for path in summary.files)}"
          + (f", {len(summary.plots)} plots in {summary.plots[0].parent}" if summary.plots else ""))
    return 1 if failed else 0


COMMANDS = {
    "simulate": _simulate, "loads": _loads, "view": _view, "plot": _plot, "export": _export, "info": _info,
    "chart": _chart, "sweep": _sweep, "fmu": _fmu,
}


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line.

    Args:
        argv: Arguments (default: sys.argv[1:]).

    Returns:
        The exit code: 0 on success, 2 on bad input, 3 when simulate's crane tipped over, 130 when interrupted, 141
        when stdout's reader went away.
    """
    parser = _parser()
    try:
        args = parser.parse_args(_negative_values_joined(sys.argv[1:] if argv is None else argv))
    except UsageError as exc:
        print(f"crane-pin: error: {exc}", file=sys.stderr)
        return 2
    if args.version:
        from . import __version__

        print(f"crane-pin {__version__}")
        return 0
    if args.command is None:
        parser.print_help()
        return 2
    import numpy as np

    # Trial states of the implicit solvers and bad input can overflow; every result is checked for finiteness and a
    # non-finite one is reported as one error line, so numpy's floating-point warnings would only be noise here.
    try:
        with np.errstate(all="ignore"):
            return COMMANDS[args.command](args)
    except CranePinError as exc:
        print(f"crane-pin: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as stop:  # Ctrl-C, or SIGTERM/SIGHUP (simulate.Terminated) outside a run's steps
        print("crane-pin: interrupted", file=sys.stderr)
        return 128 + int(getattr(stop, "signum", 2))
    except BrokenPipeError:  # the reader of stdout went away (crane-pin ... | head): quiet, as a shell tool is
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # (no second error when Python flushes)
        return 128 + signal.SIGPIPE


def console() -> NoReturn:
    """The ``crane-pin`` command: :func:`main`, then the exit with its code.

    Before the exit, every object is frozen out of the garbage collector (gc.freeze): the interpreter's last full
    collection would otherwise walk the 10^5-10^6 objects of numba's compiler and pinocchio's bindings, 0.2-0.3 s of
    a short run's wall time, only to free memory the process returns anyway. Files are closed by then (results are
    written and closed inside main), and reference counting still frees what it frees.
    """
    code = main()
    gc.freeze()
    sys.exit(code)


if __name__ == "__main__":
    console()
