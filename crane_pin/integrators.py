"""Integrators behind one interface: a Stepper advances (t, x) one step and interpolates inside the last step.

The driver (simulate.py) owns the loop, the output samples, the progress bar and interruption; a stepper only
knows the right-hand side f(t, x) and, optionally, its Jacobian and a stiff diagonal linear part. Methods:

- ``rk4``: fixed step. Without a linear part it is the classical Runge-Kutta method of order 4 (seed 001's method).
  With a stiff diagonal part L(x) (the LuGre bristles: dz/dt = v_c - lambda z, lambda = sigma0 |v_c| / g(v_c)),
  the components of L are integrated exponentially by ETDRK4 (Cox & Matthews, J. Comput. Phys. 176, 2002) with L
  frozen at the start of each step; x' = L x + N(x) with N = f - L x. It is of order 4 too, reduces to the
  classical method where L = 0, and is exact for z' = c - lambda z, so that the bristles stay stable at any step.
- ``dopri`` (Dormand-Prince 5(4), scipy RK45), ``dop853``: adaptive explicit.
- ``radau`` (Radau IIA, order 5), ``bdf`` (variable order BDF), ``lsoda``: adaptive, stiff, with the Jacobian the
  system supplies. Given a batched right-hand side, radau evaluates the three stages of each Newton iteration as
  one batch (radau.py).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from .errors import ScenarioError, SolverError
from .methods import METHODS, SCIPY_METHODS

if TYPE_CHECKING:  # scipy.integrate costs 0.3 s to import: only a run that steps with it imports it
    from .radau import BatchRhs

__all__ = ["Stepper", "RK4Stepper", "ScipyStepper", "EventStepper", "make_stepper", "METHODS", "phi_functions"]

Rhs = Callable[[float, np.ndarray], np.ndarray]
LinearPart = Callable[[float, np.ndarray], tuple[slice, np.ndarray]]



class Stepper(Protocol):
    """One integrator in the middle of a run."""

    steps: int

    @property
    def t(self) -> float:
        """Current time [s]."""

    @property
    def x(self) -> np.ndarray:
        """Current state."""

    def step(self) -> None:
        """Advance one step (raises SolverError on failure)."""

    def interpolate(self, t: np.ndarray) -> np.ndarray:
        """The states at times inside the last step, shape (len(t), n)."""

    def stats(self) -> dict[str, Any]:
        """Counters of the run."""

    def reset(self, x: np.ndarray) -> None:
        """Replace the current state (after an update of the lagged states)."""

    @property
    def proposed_step(self) -> float:
        """The step the method would take next [s] (where a restart can start)."""

    def extend(self, t_bound: float) -> None:
        """Continue past the end time reached to a later t_bound [s], with all the method's state (no restart)."""

    def restart(self, t_bound: float) -> bool:
        """Continue to t_bound [s] after a jump of the right-hand side at t, in place; False if the method cannot."""


def phi_functions(z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """phi_1, phi_2, phi_3 of z (elementwise), phi_k(z) = sum_j z^j / (j + k)!.

    The closed forms phi_1 = (e^z - 1)/z, phi_2 = (e^z - 1 - z)/z^2, phi_3 = (e^z - 1 - z - z^2/2)/z^3 cancel
    badly for small |z|, where the Taylor series (to z^15) is used instead.

    Args:
        z: Arguments h L (real, typically <= 0), any shape.

    Returns:
        (phi_1, phi_2, phi_3), each of the shape of z.
    """
    z = np.asarray(z, dtype=float)
    small = np.abs(z) < 0.5
    zs = np.where(small, z, 0.0)
    series = []
    for k in (1, 2, 3):
        total = np.zeros_like(z)
        term = np.full_like(z, 1.0 / math.factorial(k))
        for j in range(16):
            total += term
            term = term * zs / (j + 1 + k)
        series.append(total)
    zl = np.where(small, 1.0, z)
    ez = np.exp(zl)
    phi1 = np.where(small, series[0], (ez - 1.0) / zl)
    phi2 = np.where(small, series[1], (ez - 1.0 - zl) / zl**2)
    phi3 = np.where(small, series[2], (ez - 1.0 - zl - 0.5 * zl**2) / zl**3)
    return phi1, phi2, phi3


class RK4Stepper:
    """Fixed-step RK4 (ETDRK4 on the stiff diagonal part, when one is given)."""

    def __init__(
        self, fun: Rhs, t0: float, x0: np.ndarray, t_bound: float, dt: float, *, linear: LinearPart | None = None
    ) -> None:
        """Start the integration.

        Args:
            fun: Right-hand side f(t, x).
            t0: Start time [s].
            x0: Start state.
            t_bound: End time [s]; the last step is shortened to land on it.
            dt: Step [s].
            linear: Optional stiff diagonal part: (t, x) -> (slice of x, L values on that slice), L <= 0.
        """
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ScenarioError(f"[solver] dt={dt!r}: must be a finite number > 0")
        self.fun, self.linear = fun, linear
        self.t, self.x, self.t_bound, self.dt = float(t0), np.array(x0, dtype=float), float(t_bound), float(dt)
        self.t_old, self.x_old = self.t, self.x.copy()
        self.f_old = np.zeros_like(self.x)
        self._f_now: np.ndarray | None = None
        self.steps = 0
        self.evaluations = 0

    def _f(self, t: float, x: np.ndarray) -> np.ndarray:
        self.evaluations += 1
        return self.fun(t, x)

    def reset(self, x: np.ndarray) -> None:
        """Replace the current state."""
        self.x = np.array(x, dtype=float)
        self._f_now = None

    @property
    def proposed_step(self) -> float:
        """The fixed step dt [s]."""
        return self.dt

    def extend(self, t_bound: float) -> None:
        """Continue to a later end time [s]."""
        self.t_bound = float(t_bound)

    def restart(self, t_bound: float) -> bool:
        """Continue to t_bound [s] after a jump of f at t: RK4 keeps nothing across a step but its dt."""
        self.t_bound = float(t_bound)
        self._f_now = None
        return True

    def step(self) -> None:
        """Advance one step of dt (shortened to hit t_bound)."""
        t, x = self.t, self.x
        h = min(self.dt, self.t_bound - t)
        if self.t_bound - (t + h) < 1e-12 * max(1.0, abs(self.t_bound)):
            h = self.t_bound - t
        k1 = self._f_now if self._f_now is not None else self._f(t, x)
        if self.linear is None:
            k2 = self._f(t + 0.5 * h, x + 0.5 * h * k1)
            k3 = self._f(t + 0.5 * h, x + 0.5 * h * k2)
            k4 = self._f(t + h, x + h * k3)
            x_new = x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
        else:
            x_new = self._etdrk4(t, x, h, k1)
        if not np.all(np.isfinite(x_new)):
            raise SolverError(f"rk4: the state is not finite at t={t + h:.6g} s (dt={h:.3g} s is too large)")
        self.t_old, self.x_old, self.f_old = t, x, k1
        self.t, self.x = t + h, x_new
        self._f_now = None
        self.steps += 1

    def _etdrk4(self, t: float, x: np.ndarray, h: float, f0: np.ndarray) -> np.ndarray:
        """One ETDRK4 step for x' = L x + N(x), L diagonal on one slice and frozen at (t, x)."""
        assert self.linear is not None
        part, lam = self.linear(t, x)
        n = x.size
        L = np.zeros(n)
        L[part] = lam
        e2 = np.exp(0.5 * h * L)
        e1 = e2 * e2
        half_phi1 = phi_functions(0.5 * h * L)[0]
        phi1, phi2, phi3 = phi_functions(h * L)

        def nonlinear(tt: float, xx: np.ndarray, f: np.ndarray | None = None) -> np.ndarray:
            return (self._f(tt, xx) if f is None else f) - L * xx

        n0 = nonlinear(t, x, f0)
        xa = e2 * x + 0.5 * h * half_phi1 * n0
        na = nonlinear(t + 0.5 * h, xa)
        xb = e2 * x + 0.5 * h * half_phi1 * na
        nb = nonlinear(t + 0.5 * h, xb)
        xc = e2 * xa + 0.5 * h * half_phi1 * (2.0 * nb - n0)
        nc = nonlinear(t + h, xc)
        b1 = phi1 - 3.0 * phi2 + 4.0 * phi3
        b2 = 2.0 * (phi2 - 2.0 * phi3)
        b4 = 4.0 * phi3 - phi2
        return e1 * x + h * (b1 * n0 + b2 * (na + nb) + b4 * nc)

    def interpolate(self, t: np.ndarray) -> np.ndarray:
        """Cubic Hermite interpolation inside the last step (exact at its ends), shape (len(t), n)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        h = self.t - self.t_old
        s = np.clip((t - self.t_old) / h, 0.0, 1.0)[:, None] if h > 0.0 else np.ones((len(t), 1))
        if np.all((s <= 1e-12) | (s >= 1.0 - 1e-12)):
            return np.where(s >= 1.0 - 1e-12, self.x, self.x_old)
        if self._f_now is None:
            self._f_now = self._f(self.t, self.x)
        h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
        h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
        return h00 * self.x_old + h10 * h * self.f_old + h01 * self.x + h11 * h * self._f_now

    def stats(self) -> dict[str, Any]:
        """Steps and evaluations."""
        return {"method": "rk4", "dt": self.dt, "steps": self.steps, "evaluations": self.evaluations}


def lapack_lu(solver: Any) -> None:
    """Give a scipy Radau or BDF solver LU factorizations that call LAPACK directly (getrf, getrs).

    scipy's lu_factor and lu_solve wrap each call in several layers of argument handling: 16-17 us for the 25
    states of the forest crane, against 2-7 us for the LAPACK routines themselves, and BDF solves 2-3 times per
    step. The results are LAPACK's, the same as scipy's; so are the checks: a non-finite matrix or right-hand side
    raises scipy's ValueError, and the factorizations are counted in the solver's nlu (the routines of
    :func:`crane_pin.radau.lapack_factor` and :func:`~crane_pin.radau.lapack_solve`, which radau.py steps with).
    """
    from .radau import lapack_factor, lapack_solve

    def lu(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        solver.nlu += 1
        return lapack_factor(matrix)

    if not isinstance(getattr(solver, "I", None), np.ndarray):  # (a sparse Jacobian's solver keeps splu)
        return
    solver.lu, solver.solve_lu = lu, lapack_solve


class ScipyStepper:
    """An OdeSolver stepped by hand: scipy's RK45, DOP853, Radau, LSODA, or bdf.py's BDF (scipy's without scipy).

    A bdf run without a Jacobian (none is supplied) takes scipy's BDF, with its finite-difference Jacobian.
    """

    def __init__(
        self,
        fun: Rhs,
        t0: float,
        x0: np.ndarray,
        t_bound: float,
        method: str,
        *,
        rtol: float,
        atol: float | np.ndarray,
        max_step: float | None = None,
        jac: Callable[[float, np.ndarray], np.ndarray] | None = None,
        first_step: float | None = None,
        names: list[str] | None = None,
        fun_batch: BatchRhs | None = None,
    ) -> None:
        """Start the integration.

        Args:
            fun: Right-hand side f(t, x).
            t0: Start time [s].
            x0: Start state.
            t_bound: End time [s].
            method: One of the keys of SCIPY_METHODS.
            rtol: Relative tolerance [-].
            atol: Absolute tolerance (scalar or per component).
            max_step: Largest step [s], or None.
            jac: Jacobian df/dx (implicit methods), or None for scipy's finite differences.
            first_step: First step [s], or None for scipy's choice.
            names: Names of the state components (the failure message names the fastest one).
            fun_batch: f of a batch of states (times (k,), states (k, n)) -> (k, n): radau then evaluates the
                three stages of each Newton iteration as one batch (:class:`~crane_pin.radau.StageBatchedRadau`).
        """
        self.method = method
        self.names = names
        self._rtol, self._atol = rtol, atol
        self.evaluations = 0
        self.jacobians = 0
        self.steps = 0

        def counted(t: float, x: np.ndarray) -> np.ndarray:
            self.evaluations += 1
            return fun(t, x)

        options: dict[str, Any] = {"rtol": rtol, "atol": atol}
        if max_step is not None:
            options["max_step"] = max_step
        if first_step is not None:
            options["first_step"] = first_step
        if jac is not None and method in ("radau", "bdf", "lsoda"):

            def counted_jac(t: float, x: np.ndarray) -> np.ndarray:
                self.jacobians += 1
                return jac(t, x)

            options["jac"] = counted_jac
        self.solver: Any
        if method == "radau" and fun_batch is not None and jac is not None:  # scipy's algorithm, stages batched
            from .radau import StageBatchedRadau

            def counted_batch(times: np.ndarray, states: np.ndarray) -> np.ndarray:
                self.evaluations += len(times)
                return fun_batch(times, states)

            self.solver = StageBatchedRadau(counted, t0, np.array(x0, dtype=float), t_bound,
                                            fun_batch=counted_batch, **options)
        elif method == "bdf" and jac is not None:  # scipy's algorithm without scipy, with its own LU (bdf.py)
            from .bdf import BDF

            self.solver = BDF(counted, t0, np.array(x0, dtype=float), t_bound, **options)
        else:
            from scipy import integrate as sp_integrate

            cls = getattr(sp_integrate, SCIPY_METHODS[method])
            self.solver = cls(counted, t0, np.array(x0, dtype=float), t_bound, **options)
            if method in ("radau", "bdf"):
                lapack_lu(self.solver)
        self._dense: Any = None

    @property
    def t(self) -> float:
        """Current time [s]."""
        return float(self.solver.t)

    @property
    def x(self) -> np.ndarray:
        """Current state."""
        return np.asarray(self.solver.y)

    def reset(self, x: np.ndarray) -> None:
        """Replace the current state between steps (the lagged normal forces).

        Radau and the explicit methods restart from (t, y, f): y and f are replaced. BDF and LSODA predict from
        their history, which would ignore the change: they refuse.
        """
        if self.method in ("bdf", "lsoda"):
            raise ScenarioError(
                f"[solver] method={self.method!r}: cannot take the lagged friction loop's state updates "
                "(friction_loop='lagged' works with rk4, dopri, dop853 and radau)"
            )
        self.solver.y[:] = x
        self.solver.f = self.solver.fun(self.solver.t, self.solver.y)
        self._dense = None

    @property
    def proposed_step(self) -> float:
        """The step size scipy proposes for the next step [s] (h_abs; nan before the first step of LSODA)."""
        return float(getattr(self.solver, "h_abs", math.nan) or math.nan)

    def extend(self, t_bound: float) -> None:
        """Continue to a later end time [s]: scipy's solver keeps its step size, history and Jacobian."""
        self.solver.t_bound = float(t_bound)
        self.solver.status = "running"

    def restart(self, t_bound: float) -> bool:
        """Continue to t_bound [s] after a jump of f at t, in place: radau only (a one-step method).

        Radau keeps what stays valid: its step size, its Jacobian and LU factors (they steer Newton's iteration,
        not the solution it converges to), the last step's polynomial (Newton's first guess: 10 % fewer evaluations
        than none over the forest cycle at 100 Hz); f(t, y) is evaluated anew with the first stages of the next
        step, and the step-size controller forgets the last error (its prediction would halve the steps across the
        jump: twice the steps). The other methods return False: start a new stepper.
        """
        from .radau import StageBatchedRadau

        if not isinstance(self.solver, StageBatchedRadau):
            return False
        self.extend(t_bound)
        solver: Any = self.solver
        solver.f = None
        solver.h_abs_old = solver.error_norm_old = None  # the step-size history of the other right-hand side
        self._dense = None
        return True

    def step(self) -> None:
        """Advance one adaptive step."""
        message = self.solver.step()
        if self.solver.status == "failed":
            raise SolverError(f"{self.method}: step failed at t={self.solver.t:.6g} s: {message}{self._offender()}")
        self.steps += 1
        self._dense = None

    def _offender(self) -> str:
        """"; fastest: <name> ..." for the state component whose rate is largest in units of its tolerance."""
        if self.names is None:
            return ""
        try:
            y = np.asarray(self.solver.y)
            rate = np.abs(np.asarray(self.solver.fun(self.solver.t, y)))
        except (ArithmeticError, ValueError, RuntimeError, np.linalg.LinAlgError, SolverError):
            return ""
        scale = np.asarray(self._atol) + self._rtol * np.abs(y)
        worst = int(np.argmax(rate / scale))
        return (f"; fastest state: {self.names[worst]} = {y[worst]:.6g} changing at {rate[worst]:.3g}/s "
                "(the element or joint that drove the step size down)")

    def interpolate(self, t: np.ndarray) -> np.ndarray:
        """The solver's dense output inside the last step, shape (len(t), n)."""
        if self._dense is None:
            self._dense = self.solver.dense_output()
        return np.asarray(self._dense(np.atleast_1d(np.asarray(t, dtype=float)))).T

    def stats(self) -> dict[str, Any]:
        """Steps, evaluations (the Jacobian's own included), Jacobians, LU decompositions."""
        stats: dict[str, Any] = {
            "method": self.method,
            "steps": self.steps,
            "evaluations": self.evaluations,
            "jacobians": self.jacobians or int(getattr(self.solver, "njev", 0)),
        }
        if hasattr(self.solver, "nlu"):
            stats["lu_decompositions"] = int(self.solver.nlu)
        if hasattr(self.solver, "batched_calls"):  # StageBatchedRadau: the evaluations of its stages, 3 states a call
            stats["stage_batches"] = self.solver.batched_calls
        return stats


def make_stepper(
    method: str,
    fun: Rhs,
    t0: float,
    x0: np.ndarray,
    t_bound: float,
    *,
    dt: float = 1e-5,
    rtol: float = 1e-6,
    atol: float | np.ndarray = 1e-8,
    max_step: float | None = None,
    jac: Callable[[float, np.ndarray], np.ndarray] | None = None,
    linear: LinearPart | None = None,
    events: Callable[[float, np.ndarray], np.ndarray] | None = None,
    on_event: Callable[[float, np.ndarray, np.ndarray], np.ndarray] | None = None,
    names: list[str] | None = None,
    fun_batch: BatchRhs | None = None,
    first_step: float | None = None,
) -> Stepper:
    """Create the stepper of a method by name.

    Args:
        method: One of METHODS.
        fun: Right-hand side f(t, x).
        t0: Start time [s].
        x0: Start state.
        t_bound: End time [s].
        dt: Step of rk4 [s].
        rtol: Relative tolerance of the adaptive methods.
        atol: Absolute tolerance of the adaptive methods.
        max_step: Largest step of the adaptive methods [s].
        jac: Jacobian for the implicit methods.
        linear: Stiff diagonal part for rk4 (exponential integration of the bristles).
        events: Switching functions g(t, x) (shape (k,)): every sign change is located and the integration
            restarts there (:class:`EventStepper`).
        on_event: Called at each event with (t, x, indices of the switched functions); returns the state to
            restart from (a jump, e.g. a new chart), or raises to stop the run.
        names: Names of the state components, for the message of a failed step (the fastest component).
        fun_batch: f of a batch of states, (times (k,), states (k, n)) -> (k, n): radau evaluates its three
            stages per Newton iteration as one batch.
        first_step: First step of the adaptive methods [s] (a restart that keeps the step size it had), or None
            for scipy's choice; the steppers of later event restarts choose their own.

    Returns:
        The stepper, positioned at (t0, x0).
    """
    if method not in METHODS:
        raise ScenarioError(f"[solver] method={method!r}: unknown method (methods: {', '.join(METHODS)})")

    def start(t: float, x: np.ndarray, first: float | None = None, bound: float = t_bound) -> Stepper:
        if method == "rk4":
            return RK4Stepper(fun, t, x, bound, dt, linear=linear)
        return ScipyStepper(fun, t, x, bound, method, rtol=rtol, atol=atol, max_step=max_step, jac=jac,
                            names=names, fun_batch=fun_batch, first_step=first)

    stepper = start(t0, x0, first_step)
    if events is None:
        return stepper
    return EventStepper(start, stepper, events, on_event)  # type: ignore[return-value]


EVENT_TOL = 1e-10  # [s] events are located to this time


class EventStepper:
    """A stepper that locates the sign changes of switching functions and restarts the integration there.

    After every step, g(t, x) is compared with its value at the step's start. Where a component changed sign,
    the earliest root in the step is found by Brent's method on the step's dense output (to EVENT_TOL), the step is
    cut there, and a new stepper starts from the event's state on the far side of the switch: no step spans a
    switch, and an implicit method never differentiates across one. Samples inside the cut step come from its
    dense output.

    Attributes:
        events: (t [s], component, direction) of every located event; direction +1: g rose through 0.
    """

    def __init__(self, start: Callable[..., Stepper], stepper: Stepper,
                 functions: Callable[[float, np.ndarray], np.ndarray],
                 on_event: Callable[[float, np.ndarray, np.ndarray], np.ndarray] | None = None) -> None:
        self._start, self._stepper, self._functions = start, stepper, functions
        self._on_event = on_event
        self._last: Stepper = stepper  # the stepper whose last step interpolate() reads
        self._g = np.asarray(functions(stepper.t, stepper.x), dtype=float)
        self._t, self._x = stepper.t, np.array(stepper.x)
        self._done: list[dict[str, Any]] = []
        self._t_bound: float | None = None  # a later end time than start's own (extend): start(t, x, None, bound)
        self.events: list[tuple[float, int, int]] = []

    @property
    def steps(self) -> int:
        """Steps of all the stepper's restarts."""
        return sum(int(s["steps"]) for s in self._done) + self._stepper.steps

    @property
    def t(self) -> float:
        """Current time [s]."""
        return self._t

    @property
    def x(self) -> np.ndarray:
        """Current state."""
        return self._x

    def step(self) -> None:
        """Advance one step, cut at the first switch inside it."""
        stepper = self._stepper
        t_old = stepper.t
        stepper.step()
        self._last = stepper
        g = np.asarray(self._functions(stepper.t, stepper.x), dtype=float)
        # a function that was exactly 0 at the step's start (a pad just touching at t0) has not crossed
        changed = np.flatnonzero((np.sign(g) != np.sign(self._g)) & (self._g != 0.0))
        if not len(changed):
            self._t, self._x, self._g = stepper.t, np.array(stepper.x), g
            return
        t_event, right = stepper.t, g
        for k in changed:
            def component(t: float, k: int = int(k)) -> float:
                return float(self._functions(t, stepper.interpolate(np.array([t]))[0])[k])

            t_k = _first_root(component, t_old, stepper.t, float(self._g[k]))
            if t_k < t_event:
                t_event = t_k
        x_event = stepper.interpolate(np.array([t_event]))[0]
        right = np.asarray(self._functions(t_event, x_event), dtype=float)
        switched = np.flatnonzero(np.sign(right) != np.sign(self._g))
        for k in switched:
            self.events.append((t_event, int(k), 1 if right[k] > self._g[k] else -1))
        self._t, self._x = t_event, np.array(x_event)  # the state at the event stays the last one if on_event raises
        if self._on_event is not None:
            x_event = np.asarray(self._on_event(t_event, x_event, switched), dtype=float)
            right = np.asarray(self._functions(t_event, x_event), dtype=float)
        self._t, self._x, self._g = t_event, np.array(x_event), right
        self._done.append(stepper.stats())
        self._stepper = self._start(t_event, x_event) if self._t_bound is None else self._start(
            t_event, x_event, None, self._t_bound)

    def interpolate(self, t: np.ndarray) -> np.ndarray:
        """The states at times inside the last (possibly cut) step."""
        return self._last.interpolate(t)

    def reset(self, x: np.ndarray) -> None:
        """Replace the current state."""
        self._stepper.reset(x)
        self._x = np.array(x)

    @property
    def proposed_step(self) -> float:
        """The step the current stepper proposes [s]."""
        return self._stepper.proposed_step

    def extend(self, t_bound: float) -> None:
        """Continue to a later end time [s] (the steppers started at later events end there too)."""
        self._stepper.extend(t_bound)
        self._t_bound = float(t_bound)

    def restart(self, t_bound: float) -> bool:
        """Continue to t_bound [s] after a jump of f at t, in place if the current stepper can."""
        if not self._stepper.restart(t_bound):
            return False
        self._t_bound = float(t_bound)
        return True

    def stats(self) -> dict[str, Any]:
        """Counters summed over the restarts, and the number of events."""
        stats = dict(self._stepper.stats())
        for done in self._done:
            for key, value in done.items():
                if isinstance(value, (int, np.integer)) and not isinstance(value, bool) and key in stats:
                    stats[key] = stats[key] + value
        stats["events"] = len(self.events)
        stats["restarts"] = len(self._done)
        return stats


def _first_root(function: Callable[[float], float], a: float, b: float, g_a: float) -> float:
    """The right end of a bracket [t0, t1] of width EVENT_TOL around the first root of function in [a, b].

    The function changes sign between a (value g_a) and b; bisection-safe Brent (scipy) refines the root, and the
    right end puts the restart on the far side of the switch.
    """
    from scipy.optimize import brentq

    if function(b) * g_a > 0.0:  # an even number of crossings inside: scan for the first
        grid = np.linspace(a, b, 9)
        values = [function(float(t)) for t in grid]
        for t0, t1, v1 in zip(grid[:-1], grid[1:], values[1:], strict=True):
            if v1 * g_a <= 0.0:
                a, b = float(t0), float(t1)
                break
        else:
            return b
    if g_a == 0.0:
        return a
    root = float(brentq(function, a, b, xtol=EVENT_TOL, rtol=4 * np.finfo(float).eps))
    for nudge in (EVENT_TOL, 4 * EVENT_TOL, 16 * EVENT_TOL):  # onto the far side of the switch
        t = min(b, root + nudge)
        if function(t) * g_a <= 0.0:
            return t
    return b
