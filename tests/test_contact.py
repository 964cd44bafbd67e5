"""Unilateral pads and tires: the contact law (stick, slide, bounce), the lift-off events and the tipping margin.

Every case is an inline model: a box or a platform on four pads, built through the public API.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import STANDARD_GRAVITY, CaseWriter

from crane_pin.dynamics.elements.supports import Supports
from crane_pin.simulate import build_system, simulate

BOX_MASS = 100.0  # [kg]
HALF = 0.5  # [m] the pads sit at (+-HALF, +-HALF, -0.25) in the box frame


def _box(mu: float, kz: float = 1e7, cz: float = 1e4, kt: float = 1e6, ct: float = 2e3) -> str:
    pads = "\n".join(
        f'  <crane:support name="p{k}" link="box" xyz="{x} {y} -0.25" stiffness="{kt} {kt} {kz}" '
        f'damping="{ct} {ct} {cz}" unilateral="true" mu="{mu}"/>'
        for k, (x, y) in enumerate([(-HALF, -HALF), (HALF, -HALF), (-HALF, HALF), (HALF, HALF)])
    )
    return f"""<robot name="box" xmlns:crane="https://crane-pin.org/urdf">
  <link name="box"><inertial><origin xyz="0 0 0"/><mass value="{BOX_MASS}"/>
    <inertia ixx="10" iyy="10" izz="16" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <crane:base link="box" type="floating"/>
{pads}
</robot>"""


def _scenario(gravity: tuple[float, float, float], mode: str, duration: float, rate: float = 200.0,
              method: str = "radau", rtol: float = 1e-9, atol: float = 1e-11) -> str:
    return f"""model = "model.urdf"
duration = {duration!r}
output_rate = {rate!r}
gravity = [{gravity[0]!r}, {gravity[1]!r}, {gravity[2]!r}]
[initial]
mode = "{mode}"
[solver]
method = "{method}"
rtol = {rtol!r}
atol = {atol!r}
"""


def _ramp(theta: float) -> tuple[float, float, float]:
    """Gravity of a ramp inclined by theta about y: the ground stays z = 0, gravity tilts [m/s^2]."""
    return (STANDARD_GRAVITY * math.sin(theta), 0.0, -STANDARD_GRAVITY * math.cos(theta))


def test_pad_law_never_pulls_and_is_bounded_by_friction() -> None:
    """The law itself: no pull when the total would pull (damping leaving), |f_t| <= mu f_n, and f_t -> 0 with f_n."""
    pads = Supports(["p"], np.zeros((1, 3)), np.array([[1e5, 1e5, 1e6]]), np.array([[1e3, 1e3, 1e4]]),
                    np.array([True]), np.array([0.4]))
    delta = np.linspace(-1e-3, 2e-3, 301)
    position = np.zeros((len(delta), 1, 3))
    position[:, 0, 0] = 0.01  # 10 mm horizontal deflection: k_t e = 1 kN, far above mu f_n near lift-off
    position[:, 0, 2] = -delta
    velocity = np.zeros_like(position)
    velocity[:, 0, 2] = 0.5  # leaving at 0.5 m/s: c d(delta)/dt = -5 kN
    out = pads.forces(position, velocity)
    normal = out.force[:, 0, 2]
    expected = np.where(delta > 0.0, np.maximum(0.0, 1e6 * delta - 1e4 * 0.5), 0.0)
    np.testing.assert_allclose(normal, expected, rtol=0, atol=1e-9)
    tangential = np.hypot(out.force[:, 0, 0], out.force[:, 0, 1])
    assert np.all(tangential <= 0.4 * normal * (1 + 1e-12) + 1e-12)
    np.testing.assert_allclose(tangential[normal > 0], 0.4 * normal[normal > 0], rtol=1e-12)  # saturated
    assert np.all(out.contact[:, 0] == (normal > 0.0))
    assert np.all((out.contact_function[:, 0] > 0.0) == (normal > 0.0))


def test_pad_on_a_ramp_sticks_when_mu_exceeds_the_slope(write_case: CaseWriter) -> None:
    """mu = 0.5 > tan(0.2): at the static equilibrium the tangential forces balance m g sin(theta) to 1e-6, and the
    box stays where it is."""
    theta = 0.2
    scenario = write_case(_box(mu=0.5), _scenario(_ramp(theta), "equilibrium", 0.5))
    results = simulate(scenario)
    weight = BOX_MASS * STANDARD_GRAVITY
    total = sum(results[f"supports/p{k}/force"] for k in range(4))
    np.testing.assert_allclose(total[:, 0], -weight * math.sin(theta), rtol=1e-6)
    np.testing.assert_allclose(total[:, 2], weight * math.cos(theta), rtol=1e-6)
    for k in range(4):  # below the friction limit: sticking
        force = results[f"supports/p{k}/force"]
        assert np.all(np.hypot(force[:, 0], force[:, 1]) < 0.5 * force[:, 2])
    drift = results["bodies/box/com_position"] - results["bodies/box/com_position"][0]
    assert np.max(np.abs(drift)) < 1e-9  # [m]


def test_pad_on_a_ramp_slides_at_g_sin_minus_mu_cos(write_case: CaseWriter) -> None:
    """mu = 0.1 < tan(0.2): once the pads slide, a = g (sin(theta) - mu cos(theta)) to 1e-4."""
    theta, mu = 0.2, 0.1
    scenario = write_case(_box(mu=mu), _scenario(_ramp(theta), "explicit", 1.5))
    results = simulate(scenario)
    late = results.time >= 0.75
    acceleration = results["bodies/box/com_acceleration"][late, 0]
    expected = STANDARD_GRAVITY * (math.sin(theta) - mu * math.cos(theta))
    np.testing.assert_allclose(acceleration, expected, rtol=1e-4)
    # the contact patches have slid with the box: no spring force beyond the friction limit is left over
    force = results["supports/p0/force"][late]
    np.testing.assert_allclose(np.hypot(force[:, 0], force[:, 1]), mu * force[:, 2], rtol=1e-6)


def test_box_dropped_on_four_pads_bounces_and_settles(write_case: CaseWriter) -> None:
    """Dropped from h = 5 cm: the first touch-down at sqrt(2 h / g) to 1e-6 s, it bounces (lift-offs and
    touch-downs in turn), settles at the static deflection m g / (4 kz), and the energy balance closes to 1e-6."""
    height, kz, cz = 0.05, 1e6, 3e3
    scenario = write_case(_box(mu=0.5, kz=kz, cz=cz), _scenario((0.0, 0.0, -STANDARD_GRAVITY), "explicit", 1.5,
                                                               rate=1000.0, rtol=1e-10, atol=1e-12))
    system = build_system(scenario)
    x0 = system.initial_state()
    x0[2] = height  # the base's dq: z up
    results = simulate(scenario, x0=x0)
    events = results.attrs["support_events"]
    first = [e for e in events if e["event"] == "touch-down"][:4]
    assert {e["support"] for e in first} == {"p0", "p1", "p2", "p3"}
    for event in first:
        assert event["time"] == pytest.approx(math.sqrt(2.0 * height / STANDARD_GRAVITY), abs=1e-6)
    assert any(e["event"] == "lift-off" for e in events)  # it bounces
    deflection = BOX_MASS * STANDARD_GRAVITY / (4.0 * kz)
    assert results["bodies/box/com_position"][-1, 2] == pytest.approx(-deflection, rel=1e-6)
    for k in range(4):
        assert results[f"supports/p{k}/contact"][-1]
    energy = (results["energy/kinetic"] + results["energy/potential"] + results["energy/elastic"]
              + results["energy/dissipated"])
    scale = BOX_MASS * STANDARD_GRAVITY * height
    assert np.max(np.abs(energy - energy[0])) < 1e-6 * scale
    assert results["energy/dissipated"][-1] > 0.99 * scale  # the bounces took the drop's energy


PLATFORM = """<robot name="platform" xmlns:crane="https://crane-pin.org/urdf">
  <link name="platform"><inertial><origin xyz="0 0 0.1"/><mass value="1000"/>
    <inertia ixx="300" iyy="500" izz="700" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="slider"><inertial><origin xyz="0 0 0"/><mass value="600"/>
    <inertia ixx="5" iyy="5" izz="5" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="shift" type="prismatic"><parent link="platform"/><child link="slider"/>
    <origin xyz="0 0 0.2"/><axis xyz="1 0 0"/><limit lower="-1" upper="5" effort="1e6" velocity="10"/></joint>
  <crane:base link="platform" type="floating"/>
""" + "\n".join(
    f'  <crane:support name="{name}" link="platform" xyz="{x} {y} 0" stiffness="1e6 1e6 1e7" '
    f'damping="1e4 1e4 1e5" unilateral="true"/>'
    for name, x, y in (("rear_left", -1.0, 0.8), ("rear_right", -1.0, -0.8), ("front_left", 1.0, 0.8),
                       ("front_right", 1.0, -0.8))
) + "\n</robot>"


def test_platform_lifts_off_where_the_hand_statics_say(write_case: CaseWriter) -> None:
    """A 600 kg slider moved out at 0.5 m/s on a 1000 kg platform: the rear pads lift off when the CoG of both
    crosses the front edge, s* = (1000 + 600) 1.0 / 600 m, at t* = s* / 0.5 m/s (to 1e-4); the stability margin
    about the front edge crosses 1 at the same time."""
    rate = 0.5  # [m/s]
    text = _scenario((0.0, 0.0, -STANDARD_GRAVITY), "equilibrium", 5.6, rate=100.0, method="bdf", rtol=1e-8,
                     atol=1e-10)
    text += f'[drives.shift]\nkind = "prescribed"\nprofile = [{{ type = "linear", t0 = 0.0, rate = {rate!r} }}]\n'
    scenario = write_case(PLATFORM, text)
    results = simulate(scenario)
    expected = (1000.0 + 600.0) * 1.0 / 600.0 / rate
    lift = [e for e in results.attrs["support_events"] if e["event"] == "lift-off"]
    assert {e["support"] for e in lift} == {"rear_left", "rear_right"}
    for event in lift:
        assert event["time"] == pytest.approx(expected, rel=1e-4)
    margin, t = results["stability/margin"], results.time
    crossing = np.flatnonzero((margin[:-1] >= 1.0) & (margin[1:] < 1.0))
    assert len(crossing) >= 1
    k = crossing[0]
    t_cross = t[k] + (1.0 - margin[k]) / (margin[k + 1] - margin[k]) * (t[k + 1] - t[k])
    assert t_cross == pytest.approx(expected, rel=1e-4)
    lines = results.dataset_attrs("stability/tipping_line")["tipping_lines"]
    assert set(lines[int(results["stability/tipping_line"][k])].split("-")) == {"front_left", "front_right"}
    assert results["stability/min_support_force"][k + 1] == pytest.approx(0.0, abs=1e-6 * 1600 * STANDARD_GRAVITY)


def test_a_non_finite_pad_velocity_gives_a_non_finite_contact_function() -> None:
    """phi = min(k delta, k delta + c d(delta)/dt) propagates a nan rate as numpy's minimum does, so that a diverged
    state is not taken for a pad in contact (Python's min would drop a nan second argument)."""
    pads = Supports(["p"], np.zeros((1, 3)), np.array([[1e5, 1e5, 1e6]]), np.array([[1e3, 1e3, 1e4]]),
                    np.array([True]), np.array([0.4]))
    position = np.array([[[0.0, 0.0, -1e-3]]])  # 1 mm compressed: k delta = 1 kN
    velocity = np.array([[[0.0, 0.0, np.nan]]])
    out = pads.forces(position, velocity)
    assert np.isnan(out.contact_function[0, 0])
    assert out.force[0, 0, 2] == 0.0  # not in contact: no normal force
    finite = pads.forces(position, np.zeros((1, 1, 3)))
    assert finite.contact_function[0, 0] == 1e6 * 1e-3  # [N], at rest: phi = k delta
