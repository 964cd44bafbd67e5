"""The truck-mounted loader crane of seed 000 (MODELS.md): statics of the three shipped load models, a short run."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import STANDARD_GRAVITY

from crane_pin.dynamics.cuts import solve_closure
from crane_pin.dynamics.data_views import DataViews
from crane_pin.results import Results
from crane_pin.scenario import load_scenario
from crane_pin.simulate import build_system, initial_state, simulate
from crane_pin.system import System

SCENARIOS = ("mobile-crane", "mobile-crane-rigid", "mobile-crane-slings")
LOAD_MASS, HOOK_MASS = 1500.0, 20.0  # [kg] (MODELS.md)
CRANE_MASS = 12000.0 + 900.0 + 600.0 + 400.0 + 250.0 + 90.0 + 50.0 + 70.0 + 40.0  # [kg], the table of MODELS.md
STROKE_STEP = 1e-5  # [m] central difference of the potential energy (error h^2: 3e-8 relative)


@pytest.fixture(scope="module", params=SCENARIOS)
def crane_at_rest(request: pytest.FixtureRequest) -> tuple[str, System, np.ndarray, dict[str, np.ndarray]]:
    """(scenario name, system, equilibrium state, its sample)."""
    system = build_system(load_scenario(request.param))
    x0, _ = initial_state(system)
    return request.param, system, x0, system.sample(0.0, x0)


def test_rope_carries_the_load_weight(crane_at_rest: tuple[str, System, np.ndarray, dict[str, np.ndarray]]) -> None:
    name, _, _, sample = crane_at_rest
    hanging = LOAD_MASS + (HOOK_MASS if name.endswith("slings") else 0.0)
    assert sample["ropes/hoist/tension"] == pytest.approx(hanging * STANDARD_GRAVITY, rel=1e-9)


def test_supports_carry_the_total_weight(crane_at_rest: tuple[str, System, np.ndarray, dict[str, np.ndarray]]) -> None:
    """Tires and outriggers together: (0, 0, m_total g); the model's mass is the table's plus load and hook."""
    name, system, _, sample = crane_at_rest
    total = CRANE_MASS + LOAD_MASS + (HOOK_MASS if name.endswith("slings") else 0.0)
    assert sum(i.mass for i in system.model.inertias) == pytest.approx(total, rel=1e-12)
    supports = [key for key in sample if key.startswith("supports/") and key.endswith("/force")]
    assert len(supports) == 10  # 6 tires, 4 outriggers
    assert all(sample[key.replace("/force", "/contact")] for key in supports)  # all carry load at rest
    force = np.sum([sample[key] for key in supports], axis=0)
    weight = total * STANDARD_GRAVITY
    assert force[2] == pytest.approx(weight, rel=1e-9)
    assert np.max(np.abs(force[:2])) < 1e-9 * weight
    assert all(sample[key][2] >= 0.0 for key in supports)  # unilateral: pads push, never pull


def test_loops_are_closed(crane_at_rest: tuple[str, System, np.ndarray, dict[str, np.ndarray]]) -> None:
    _, _, _, sample = crane_at_rest
    for loop in ("lift_cylinder", "fold_cylinder"):
        assert sample[f"loops/{loop}/residual"] < 1e-12


def _potential_energy(system: System, q0: np.ndarray, stroke: float) -> float:
    """Gravity + rope energy [J] with the lift stroke moved by ``stroke`` [m] and the loops closed again.

    The chassis and the load (or hook) stay where they are; psi2, psi3 and the cylinder pivots follow the loops.
    """
    model, data = system.model, system.model.createData()
    dq = np.zeros(model.nv)
    dq[system.crane.joints["lift_stroke"].idx_v] = stroke
    views = DataViews(model, data)
    q, residual, _ = solve_closure(model, data, views, system.loops, q0, dq, system.dependent, tol=1e-14, max_iter=50)
    assert residual < 1e-13
    pin.forwardKinematics(model, data, q)
    load = system.load
    assert load is not None
    rope = load.rope
    joint_a, local_a = system.crane.point_in_joint(rope.link_a, rope.xyz_a)
    joint_b, local_b = system.crane.point_in_joint(*load.rope_end)
    length = float(np.linalg.norm(data.oMi[joint_b].act(local_b) - data.oMi[joint_a].act(local_a)))
    assert length > rope.length  # taut
    return float(pin.computePotentialEnergy(model, data)) + 0.5 * rope.ea / rope.length * (length - rope.length) ** 2


def test_lift_cylinder_force_is_the_virtual_work_of_the_statics(
    crane_at_rest: tuple[str, System, np.ndarray, dict[str, np.ndarray]],
) -> None:
    """Virtual work at a static equilibrium: the cylinder force F = dV/ds along the closed-loop path.

    V(s) is the potential energy (gravity and rope stretch) with the loops closed at stroke s. The other free
    coordinates (chassis, load) are at a stationary point of V, so holding them while s moves does not change
    dV/ds (envelope theorem); friction carries nothing at rest (z = 0). F > 0 pushes the rod out, raising the boom.
    """
    _, system, x0, sample = crane_at_rest
    q0 = system.configuration(0.0, x0)
    h = STROKE_STEP
    slope = (_potential_energy(system, q0, h) - _potential_energy(system, q0, -h)) / (2.0 * h)
    assert slope > 0.0
    assert sample["drives/lift_stroke/load"] == pytest.approx(slope, rel=1e-6)


def test_short_lift_keeps_the_loops_closed() -> None:
    """Half a second of lifting (+20 mm of stroke, cycloidal) with radau: the loop residuals stay below 1e-10 m."""
    lift = '[{ type = "cycloidal", t0 = 0.0, T = 0.5, delta = 0.02 }]'
    overrides = ["duration=0.5", "output_rate=100", f"drives.lift_stroke.profile={lift}"]
    results = simulate("mobile-crane", overrides=overrides)
    stroke = results["joints/lift_stroke/position"]
    assert stroke[-1] - stroke[0] == pytest.approx(0.02, rel=1e-12)  # the prescribed stroke
    assert results["joints/psi2/position"][-1] - results["joints/psi2/position"][0] > 0.01  # the boom rose
    for loop in ("lift_cylinder", "fold_cylinder"):
        assert np.max(results[f"loops/{loop}/residual"]) < 1e-10


def test_switching_functions_leave_the_loops_open_exactly() -> None:
    """The pads' contact functions at a state off the closure (dq_D 1 mrad off, the truck rolled, every velocity
    nonzero) equal those of a full evaluation, which closes the loops first: the pads are on the truck, which no
    dependent coordinate moves. A dependent joint's limit function is off by at most its dq_D's offset."""
    system = build_system(load_scenario("mobile-crane"))
    x0, _ = initial_state(system)
    layout, rng = system.layout, np.random.default_rng(7)
    x = x0.copy()
    x[layout.dq.start + 3] += 0.02  # roll [rad]: the outriggers on one side unload
    x[layout.v] = 0.05 * rng.standard_normal(layout.n_free)
    x[layout.dependent] += 1e-3
    n_pads = len(system.pad_names)
    events = system.switching_functions(0.0, x)  # (t = 0: the drives at the equilibrium's positions)
    closed = system.forward(np.array([0.0]), x[None, :])
    assert closed.supports is not None
    assert np.array_equal(events[:n_pads], closed.supports.contact_function[0])
    assert np.ptp(np.sign(events[:n_pads])) == 2.0  # some pads lift off, some carry
    asm = system.assembly
    limits = np.minimum(closed.q[0, asm.limited_q] - asm.lower, asm.upper - closed.q[0, asm.limited_q])
    offset = np.max(np.abs(closed.dq[0, asm.dependent] - x[layout.dependent]))
    assert 0.0 < offset < 2e-3
    assert np.max(np.abs(events[n_pads : n_pads + len(limits)] - limits)) <= offset * (1 + 1e-9)


def _cycle_checks(r: Results) -> None:
    """A loader-crane cycle run through: the energy balance closes, the loops stay closed, the outrigger o3 lifts
    off as the slew unloads it (and the contact series says so), and the truck does not tip."""
    assert r.attrs["complete"]
    balance = (r["energy/kinetic"] + r["energy/potential"] + r["energy/elastic"]
               + r["energy/dissipated"] - r["energy/drive_work"])
    assert np.max(np.abs(balance - balance[0])) < 1e-5 * np.max(np.abs(r["energy/drive_work"]))
    for loop in ("lift_cylinder", "fold_cylinder"):
        assert np.max(r[f"loops/{loop}/residual"]) < 1e-9
    events = r.attrs["support_events"]
    lift = [e for e in events if e["support"] == "o3" and e["event"] == "lift-off"]
    assert lift and 7.0 < lift[0]["time"] < 8.5  # the slew takes the load away from o3
    time, contact = r.time, r["supports/o3/contact"].astype(bool)
    assert contact[time < lift[0]["time"] - 1e-3].all() and not contact[np.searchsorted(time, lift[0]["time"]) + 1]
    assert np.all(r["supports/o3/force"][~contact][:, 2] == 0.0)
    assert np.min(r["stability/margin"]) > 1.2


@pytest.mark.parametrize("name", ["mobile-crane", "mobile-crane-rigid", "mobile-crane-slings"])
def test_loader_cycles_run_through_the_outrigger_lift_off(name: str) -> None:
    """The shipped cycles through the telescope phase (where they used to stop at 11.9 s and 12.2 s)."""
    _cycle_checks(simulate(name, overrides=["duration=12.5"]))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["mobile-crane", "mobile-crane-rigid", "mobile-crane-slings"])
def test_loader_cycles_complete(name: str) -> None:
    """The whole 20 s cycles."""
    _cycle_checks(simulate(name))
