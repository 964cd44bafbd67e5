"""The controller in the loop: sensors -> commands at the control rate, held between the instants.

A controller is any object with ``rate`` [Hz] and ``__call__(t, sensors) -> commands``, and optionally ``reset()``
(called once before the first instant). At each instant t_k = t_start + k / rate it reads the sensors at t_k
(:class:`~crane_pin.control.sensors.Sensors`) and returns the commands held over [t_k, t_k+1)
(:meth:`Session.advance <crane_pin.control.session.Session.advance>`).
"""

from __future__ import annotations

import importlib.util
import inspect
import math
import signal
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import ControlError, ScenarioError
from ..results import Results
from ..scenario import Scenario
from .session import Session

__all__ = ["ControlLoop", "load_controller", "resolve_controller", "run_controller"]

_GRID = 1e-9  # relative: a ratio of rates this close to an integer is one


@dataclass(frozen=True)
class ControlLoop:
    """A controller and the rate it runs at.

    Attributes:
        controller: The controller object.
        label: How messages name it: ``FILE.py:NAME`` or the object's class name.
        rate: Control rate [Hz] > 0.
    """

    controller: Any
    label: str
    rate: float


def load_controller(spec: str, base: Path | None = None) -> tuple[Any, str]:
    """The controller ``NAME`` of the Python file ``FILE.py`` (``FILE.py:NAME``); a class is instantiated.

    Args:
        spec: ``FILE.py:NAME``.
        base: The folder a relative FILE is found in (default: the working directory).

    Returns:
        (the controller, its label for messages: the spec as given).

    Raises:
        ScenarioError: The spec is malformed, the file is missing or fails to import, NAME is not in it, or the
            class cannot be instantiated without arguments.
    """
    file, sep, name = spec.rpartition(":")
    if not sep or not file.endswith(".py") or not name.isidentifier():
        raise ScenarioError(f"controller {spec!r}: must be FILE.py:NAME (a Python file and a class or object in it)")
    path = Path(file) if base is None else base / file
    if not path.is_file():
        raise ScenarioError(f"controller {spec!r}: file not found: {path}")
    module_name = f"crane_pin_controller_{abs(hash(str(path.resolve())))}"
    loader = importlib.util.spec_from_file_location(module_name, path)
    assert loader is not None and loader.loader is not None
    module = importlib.util.module_from_spec(loader)
    sys.modules[module_name] = module  # dataclasses and pickling look their module up
    try:
        loader.loader.exec_module(module)
    except Exception as exc:  # the user's code: any exception is a bad input of this run
        raise ScenarioError(f"controller {spec!r}: importing {path} raised {_described(exc)}") from None
    if not hasattr(module, name):
        found = [n for n, v in vars(module).items() if inspect.isclass(v) and v.__module__ == module_name]
        raise ScenarioError(f"controller {spec!r}: {path} has no {name!r} (classes: {', '.join(found) or 'none'})")
    controller = getattr(module, name)
    if inspect.isclass(controller):
        try:
            controller = controller()
        except Exception as exc:
            raise ScenarioError(f"controller {spec!r}: {name}() raised {_described(exc)}") from None
    return controller, spec


def resolve_controller(controller: Any, scenario: Scenario) -> ControlLoop | None:
    """The controller of a run: the argument (an object or ``FILE.py:NAME``), else the scenario's ``[control]``.

    The rate is ``[control] rate`` if the scenario gives it, else the controller's ``rate`` attribute; it must
    divide the output rate, so that every instant is an output sample and every command is in the results.

    Returns:
        The loop, or None for a run without a controller.

    Raises:
        ScenarioError: No usable controller or rate (one line naming the controller and the value).
    """
    control = scenario.control
    if controller is None:
        if control is None or control.controller is None:
            if control is not None and control.rate is not None:
                raise ScenarioError(f"{scenario.source_of('control')}: [control] rate={control.rate:g} Hz: no "
                                    "controller (give [control] controller or --controller FILE.py:NAME)")
            return None
        controller, label = load_controller(control.controller)
    elif isinstance(controller, str | Path):
        controller, label = load_controller(str(controller))
    else:
        label = type(controller).__name__
    if not callable(controller):
        raise ScenarioError(f"controller {label}: {type(controller).__name__} object is not callable (t, sensors)")
    given = control.rate if control is not None and control.rate is not None else getattr(controller, "rate", None)
    if isinstance(given, bool) or not isinstance(given, int | float) or not (math.isfinite(given) and given > 0):
        raise ScenarioError(f"controller {label}: rate={given!r}: must be a number > 0 [Hz] (the controller's "
                            "rate attribute, or [control] rate)")
    rate = float(given)
    ratio = scenario.output_rate / rate
    if abs(ratio - round(ratio)) > _GRID * ratio or round(ratio) < 1:
        raise ScenarioError(f"controller {label}: rate={rate:g} Hz: must divide output_rate={scenario.output_rate:g}"
                            " Hz (every control instant an output sample)")
    return ControlLoop(controller, label, rate)


def run_controller(session: Session, loop: ControlLoop) -> Results:
    """Run the session to its end with the controller in the loop.

    Bad input from the controller (it raises; it returns something that is not a mapping, a NaN, an unknown
    drive, a command of the wrong kind) stops the run with one line naming the controller, t and the value; the
    samples so far are kept as for an interrupt (``<stem>.partial.h5``).

    Returns:
        The results, with ``control/commands/<drive>`` and ``control/sensors/<dataset>``.

    Raises:
        SimulationInterrupted: Bad controller output, a solver failure or an interrupt.
    """
    controller, label = loop.controller, loop.label
    start, period = session.t, 1.0 / loop.rate
    k = 0
    try:
        reset = getattr(controller, "reset", None)
        if callable(reset):
            try:
                reset()
            except Exception as exc:
                session.stop(f"controller {label}: reset() raised {_described(exc)}")
        while session.t < session.duration * (1.0 - 1e-12):
            t = session.t
            try:
                commands = controller(t, session.sensors)
            except Exception as exc:
                session.stop(f"controller {label}: t={t:.6g} s: raised {_described(exc)}")
            k += 1
            t_next = min(start + k * period, session.duration)
            try:
                session.advance(t_next, commands)
            except ControlError as exc:
                session.stop(f"controller {label}: {exc}")
    except KeyboardInterrupt as exc:
        signum = int(getattr(exc, "signum", signal.SIGINT))
        by = "" if signum == signal.SIGINT else f" by {signal.Signals(signum).name}"
        session.stop(f"interrupted{by} at t={session.t:.6g} s", signum)
    return session.finish()


def _described(exc: BaseException) -> str:
    """``TypeError: message`` on one line."""
    message = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {message}" if message else type(exc).__name__
