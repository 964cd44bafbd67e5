"""Static equilibrium of the forest crane: support forces against the weight, the sag, the held boom's moment."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
import pytest
from conftest import STANDARD_GRAVITY, CaseWriter, pendulum_urdf

from crane_pin.equilibrium import Equilibrium, static_equilibrium
from crane_pin.scenario import load_scenario
from crane_pin.simulate import build_system
from crane_pin.system import System

SUPPORTS = [f"s{k}" for k in range(1, 9)]
SUPPORT_KZ = 1.5e6  # [N/m] vertical stiffness of each of the 8 legs (MODELS.md)
SUPPORT_Z = -0.4  # [m] the legs' height in the platform frame
MOMENT_LENGTH = 1.0  # [m] length scale of the moment check: |M| <= 1e-9 W * 1 m


@dataclass(frozen=True)
class Static:
    """The forest crane (friction none, every drive at rest at t = 0) at its static equilibrium."""

    system: System
    equilibrium: Equilibrium
    q: np.ndarray
    data: pin.Data
    sample: Mapping[str, Any]
    weight: float


@pytest.fixture(scope="module")
def static() -> Static:
    """Build the system once, solve the equilibrium, and evaluate the kinematics at it."""
    system = build_system(load_scenario("forest-crane-nofriction"))
    equilibrium = static_equilibrium(system)
    q = system.configuration(0.0, equilibrium.x)
    data = system.model.createData()
    pin.forwardKinematics(system.model, data, q)
    pin.updateFramePlacements(system.model, data)
    weight = STANDARD_GRAVITY * sum(inertia.mass for inertia in system.model.inertias)  # [N]
    return Static(system, equilibrium, q, data, system.sample(0.0, equilibrium.x), weight)


def _support_forces(static: Static) -> np.ndarray:
    return np.array([static.sample[f"supports/{name}/force"] for name in SUPPORTS])


def _support_positions(static: Static) -> np.ndarray:
    """World positions of the legs' points on the platform at the equilibrium [m], shape (8, 3)."""
    placement = static.data.oMi[1]  # the free-flyer joint carries the platform
    by_name = {s.name: s for s in static.system.crane.tags.supports}
    return np.array([placement.act(np.asarray(by_name[name].xyz, dtype=float)) for name in SUPPORTS])


def test_total_mass_is_the_sum_of_the_bodies(static: Static) -> None:
    """MODELS.md: 9000 + 800 + 450 + 300 + 160 + 15 + 210 + 970 (payload trunk) = 11905 kg."""
    assert sum(inertia.mass for inertia in static.system.model.inertias) == pytest.approx(11905.0, rel=1e-15)


def test_equilibrium_is_at_rest(static: Static) -> None:
    """Newton converged to 1e-11 of the weight, and the state is at rest: v = 0 and x' = (v, a) = 0."""
    assert static.equilibrium.relative_residual <= 1e-11
    assert static.equilibrium.residual == pytest.approx(static.equilibrium.relative_residual * static.weight, rel=1e-12)
    layout = static.system.layout
    assert np.all(static.equilibrium.x[layout.v] == 0.0)
    rate = static.system.evaluate(0.0, static.equilibrium.x)
    assert np.all(rate[layout.dq] == 0.0)
    assert np.max(np.abs(rate[layout.v])) <= 1e-9  # [m/s^2] or [rad/s^2]


def test_support_forces_carry_the_weight(static: Static) -> None:
    """Sum of the leg forces = (0, 0, m g): the legs carry the weight, horizontally nothing."""
    total = _support_forces(static).sum(axis=0)
    assert total[2] == pytest.approx(static.weight, rel=1e-9)
    assert abs(total[0]) <= 1e-9 * static.weight
    assert abs(total[1]) <= 1e-9 * static.weight


def test_support_moment_about_the_cog_vanishes(static: Static) -> None:
    """Gravity acts at the system CoG, so the leg forces have no moment about it: sum (r_i - c) x f_i = 0.

    Tolerance 1e-9 of W * 1 m (the platform's half-width is 1.1 m, its half-length 2.2 m).
    """
    cog = pin.centerOfMass(static.system.model, static.system.model.createData(), static.q)
    moment = np.cross(_support_positions(static) - cog, _support_forces(static)).sum(axis=0)
    assert np.max(np.abs(moment)) <= 1e-9 * static.weight * MOMENT_LENGTH
    # The check is not empty: each leg's force has a moment about the CoG of order W/8 * 1 m.
    single = np.cross(_support_positions(static)[0] - cog, _support_forces(static)[0])
    assert np.linalg.norm(single) > 0.05 * static.weight * MOMENT_LENGTH


def test_sag_is_weight_over_vertical_stiffness(static: Static) -> None:
    """The legs are linear springs anchored where they stand unloaded, so sum f_z = -kz sum dz_i = W gives the
    mean leg deflection (the sag of the legs' centroid) W / (8 kz) exactly; the platform origin, 0.4 m above the
    legs' plane, differs from it by 0.4 m (1 - cos pitch), a second-order term (7e-4 relative here)."""
    sag = static.weight / (8 * SUPPORT_KZ)
    centroid = _support_positions(static).mean(axis=0)
    assert SUPPORT_Z - centroid[2] == pytest.approx(sag, rel=1e-9)
    assert -static.q[2] == pytest.approx(sag, rel=1e-3)
    assert np.asarray(static.sample["q"])[2] == static.q[2]


def test_held_boom_carries_the_static_moment_beyond_it(static: Static) -> None:
    """Drive j2 at rest delivers the moment of the weight of everything beyond it about its axis:

        tau_j2 = sum_i m_i g ((c_i - p_j2) x e_z) . e_axis     over boom, jib, telescope, link, rotator, trunk

    from pinocchio's per-body CoG (oMi * lever) and the joint's world axis (the drive's load is what it delivers,
    the opposite of the moment of gravity).
    """
    model, data = static.system.model, static.data
    j2 = model.getJointId("j2")
    placement = data.oMi[j2]
    axis = placement.rotation @ np.array([0.0, -1.0, 0.0])
    beyond = list(model.subtrees[j2])
    assert sorted(model.names[j] for j in beyond) == ["j2", "j3", "j4", "j5", "j6", "j7"]
    moment = 0.0
    for j in beyond:
        inertia = model.inertias[j]
        cog = data.oMi[j].act(inertia.lever)
        moment += inertia.mass * STANDARD_GRAVITY * float(np.cross(cog - placement.translation, [0.0, 0.0, 1.0]) @ axis)
    assert moment > 5e4  # the boom lifts about 4.7 t m of crane and trunk
    assert static.sample["drives/j2/load"] == pytest.approx(moment, rel=1e-9)


def test_a_drive_that_moves_at_t0_is_held_at_rest_for_the_equilibrium() -> None:
    """The equilibrium is at rest with the drives at their values at t = 0 (PHYSICS.md section 9), whatever their
    rates there. The luff j2 ramping through 0.85 rad at 0.5 rad/s at t = 0 (started at 0.35 rad at t = -1 s; a
    measured motion's noise also moves at t = 0) gives the equilibrium of the boom held at 0.85 rad; the rate used
    to enter as the Coriolis and centrifugal terms of the prescribed motion (and a measured motion with noise
    failed: "no convergence after 50 Newton iterations, residual 541 of the weight")."""
    moving = build_system(load_scenario("forest-crane-nofriction", [
        'drives.j2.profile=[{ type = "linear", t0 = -1.0, rate = 0.5 }]', "duration=0.1"]))
    held = build_system(load_scenario("forest-crane-nofriction", ["initial.q.j2=0.85", "duration=0.1"]))
    position, rate, _ = moving.assembly.drives.prescribed_motion(np.zeros(1))[:, 0, 1]
    assert (position, rate) == pytest.approx((0.85, 0.5), abs=1e-15)
    assert held.assembly.drives.prescribed_motion(np.zeros(1))[:, 0, 1] == pytest.approx((0.85, 0.0, 0.0), abs=1e-15)
    assert np.allclose(static_equilibrium(moving).x, static_equilibrium(held).x, rtol=0.0, atol=1e-12)


def test_a_flexible_drive_balances_gravity_by_its_spring_alone_at_rest(write_case: CaseWriter) -> None:
    """A 2 kg bob whose CoG lies 1 m out along x at q = 0, on a servo k = 200 N m/rad, c = 50 N m s/rad whose
    reference passes 0.5 rad at 2 rad/s at t = 0 (from 0 at t = -0.25 s): at rest the damper carries nothing, so
    k (0.5 - q) = -m g c cos q (hand statics; the reference's rate used to add c 2 rad/s = 100 N m)."""
    from scipy.optimize import brentq

    mass, arm, k = 2.0, 1.0, 200.0
    scenario = write_case(pendulum_urdf(mass=mass, com=arm, inertia=0.01, com_xyz="1.0 0 0"), """
model = "model.urdf"
duration = 0.1
[drives.swing]
kind = "flexible"
stiffness = 200.0
damping = 50.0
profile = [{ type = "linear", t0 = -0.25, rate = 2.0 }]
""", name="servo")
    system = build_system(scenario)
    q = system.configuration(0.0, static_equilibrium(system).x)[0]
    gravity = mass * STANDARD_GRAVITY * arm  # [N m]
    expected = brentq(lambda x: k * (0.5 - x) + gravity * np.cos(x), -1.5, 1.5, xtol=1e-14)
    assert q == pytest.approx(expected, abs=1e-9)


def test_an_equilibrium_outside_a_joint_limit_is_refused() -> None:
    """The telescope j4 on a zero-force drive (passive) slides along the inclined boom until gravity has nothing left
    to pull: the static solve puts it far below its lower limit 0 m. A limit is an event only when it is crossed, so a
    run that started there went on outside [0, 2] m; it is refused now, naming the joint, its value and its limits."""
    from crane_pin.errors import ScenarioError
    from crane_pin.simulate import simulate

    with pytest.raises(ScenarioError) as info:
        simulate(load_scenario("forest-crane-nofriction", ["drives.j4.kind=force", "duration=0.1"]))
    text = str(info.value)
    assert "\n" not in text and "[initial] mode = 'equilibrium': the static equilibrium puts joint 'j4' at " in text
    assert "outside its limits [0, 2]" in text
    assert float(text.split("joint 'j4' at ")[1].split(",")[0]) < 0.0
