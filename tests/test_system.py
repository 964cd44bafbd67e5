"""System: conservation of energy, the pendulum's elliptic period, drive loads of held joints, inverse dynamics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import STANDARD_GRAVITY, CaseWriter, pendulum_urdf
from scipy.optimize import brentq
from scipy.special import ellipk

from crane_pin.equilibrium import static_equilibrium
from crane_pin.inverse import inverse_drive_loads
from crane_pin.results import Results
from crane_pin.scenario import load_scenario
from crane_pin.simulate import build_system, simulate

FOREST_START_Q = "{ j1 = 0.0, j2 = 0.35, j3 = -0.90, j4 = 1.5, j7 = 0.0 }"  # [rad], j4 [m] (MODELS.md)
FOREST_DRIVES_HELD = "\n".join(
    f'[drives.{joint}]\nkind = "prescribed"\nprofile = [{{ type = "hold" }}]\n'
    for joint in ("j1", "j2", "j3", "j4", "j7")
)
SUPPORT_DAMPING = 'damping="2e3 2e3 1.5e4"'  # [N s/m], as every support of the shipped forest crane has it


def _energy_scenario() -> str:
    """Forest crane, no friction, every drive held; the base starts at its unloaded position (0.97 cm above its
    equilibrium) and the two passive swing joints with a velocity [rad/s]."""
    return f"""
model = "model.urdf"
duration = 5.0                 # [s]
output_rate = 100.0            # [Hz]
friction_set = "none"

[initial]
mode = "explicit"
q = {FOREST_START_Q}
v = {{ j5 = 0.3, j6 = -0.2 }}

{FOREST_DRIVES_HELD}
[solver]
method = "dopri"
rtol = 1e-10
atol = 1e-12
"""


def _total_energy(results: Results) -> np.ndarray:
    """Kinetic + gravitational potential + elastic energy [J], shape (n,)."""
    return results["energy/kinetic"] + results["energy/potential"] + results["energy/elastic"]


@pytest.fixture(scope="module")
def undamped_run(write_case: CaseWriter, forest_urdf_text: str) -> Results:
    """5 s of the forest crane on undamped supports (dopri, rtol 1e-10, atol 1e-12)."""
    assert forest_urdf_text.count(SUPPORT_DAMPING) == 8
    urdf = forest_urdf_text.replace(SUPPORT_DAMPING, 'damping="0 0 0"')
    return simulate(write_case(urdf, _energy_scenario(), name="undamped"))


@pytest.fixture(scope="module")
def damped_run(write_case: CaseWriter, forest_urdf_text: str) -> Results:
    """The same motion with the shipped support dampers."""
    return simulate(write_case(forest_urdf_text, _energy_scenario(), name="damped"))


def test_energy_conserved_without_damping(undamped_run: Results) -> None:
    """With no damper, no friction and no drive moving, E = T + V + U_elastic is a constant of the motion.

    The drift is measured against the largest kinetic energy of the run (about 2.7 kJ, the energy that actually
    sloshes between the forms), not against E itself, whose size depends on the height of the potential's zero.
    """
    energy = _total_energy(undamped_run)
    kinetic = undamped_run["energy/kinetic"]
    assert undamped_run.time[-1] == pytest.approx(5.0, abs=1e-12)
    assert kinetic.max() > 1e3  # the motion exchanges kJ between the forms of energy
    assert np.max(np.abs(energy - energy[0])) / kinetic.max() < 1e-6
    assert np.all(undamped_run["energy/dissipated"] == 0.0)
    assert np.all(undamped_run["energy/drive_work"] == 0.0)  # held drives do no work


def test_energy_never_increases_with_damping(damped_run: Results) -> None:
    """Dampers only take energy out: E(t_k+1) <= E(t_k), and E + E_dissipated is conserved."""
    energy = _total_energy(damped_run)
    dissipated = damped_run["energy/dissipated"]
    scale = damped_run["energy/kinetic"].max()
    assert np.all(np.diff(energy) <= 1e-9 * abs(energy[0]))
    assert dissipated[-1] > 0.1 * scale  # the dampers did take out a sizable share
    assert np.max(np.abs(energy + dissipated - energy[0])) / scale < 1e-6


# --------------------------------------------------------------------------------------------------- pendulum
PENDULUM_MASS = 2.0  # [kg]
PENDULUM_COM = 1.0  # [m] pivot to CoG
PENDULUM_INERTIA = 0.01  # [kg m^2] about the CoG


def _pendulum_scenario(duration: float) -> str:
    return f"""
model = "model.urdf"
duration = {duration!r}        # [s]
output_rate = 1000.0           # [Hz]
friction_set = "none"

[initial]
mode = "explicit"
q = {{ swing = {math.pi / 2!r} }}   # [rad]: horizontal, at rest

[solver]
rtol = 1e-12
atol = 1e-12
"""


def _zero_crossings(time: np.ndarray, angle: np.ndarray, rate: np.ndarray) -> np.ndarray:
    """Times where the angle crosses zero, from the cubic Hermite interpolant of (angle, rate) on each sample
    interval (its error is O(h^4 d4q/dt4) ~ 1e-13 rad at 1 kHz), solved by Brent's method [s]."""
    crossings = []
    for index in np.nonzero(np.sign(angle[:-1]) * np.sign(angle[1:]) < 0)[0]:
        k = int(index)
        h = float(time[k + 1] - time[k])

        def hermite(t: float, k: int = k, h: float = h) -> float:
            s = (t - time[k]) / h
            return float(
                (2 * s**3 - 3 * s**2 + 1) * angle[k] + (s**3 - 2 * s**2 + s) * h * rate[k]
                + (-2 * s**3 + 3 * s**2) * angle[k + 1] + (s**3 - s**2) * h * rate[k + 1]
            )

        crossings.append(brentq(hermite, time[k], time[k + 1], xtol=1e-15, rtol=4 * np.finfo(float).eps))
    return np.array(crossings)


def test_pendulum_period_is_the_elliptic_integral(write_case: CaseWriter) -> None:
    """A rigid pendulum released at rest at 90 degrees: T = 4 sqrt(L/g) K(k^2 = sin^2 45 deg).

    The link is a physical pendulum: its equivalent length is L = I_pivot / (m c) = (I_c + m c^2) / (m c).
    The zero crossings are at T/4 + j T/2; a least-squares fit of that line gives T.
    """
    length = (PENDULUM_INERTIA + PENDULUM_MASS * PENDULUM_COM**2) / (PENDULUM_MASS * PENDULUM_COM)
    period = 4.0 * math.sqrt(length / STANDARD_GRAVITY) * float(ellipk(math.sin(math.pi / 4) ** 2))
    urdf = pendulum_urdf(mass=PENDULUM_MASS, com=PENDULUM_COM, inertia=PENDULUM_INERTIA)
    results = simulate(write_case(urdf, _pendulum_scenario(round(2.2 * period, 3)), name="pendulum"),
                       method="dop853")
    crossings = _zero_crossings(results.time, results["q"][:, 0], results["v"][:, 0])
    assert len(crossings) == 4
    slope, intercept = np.polyfit(np.arange(4), crossings, 1)
    assert 2.0 * slope == pytest.approx(period, rel=1e-6)
    assert intercept == pytest.approx(period / 4.0, rel=1e-6)
    assert results["q"][0, 0] == math.pi / 2 and results["v"][0, 0] == 0.0


def test_pendulum_zero_crossing_measurement_is_exact_for_a_cosine() -> None:
    """The crossing finder itself: on samples of cos(w t) at 1 kHz it finds pi/(2w) + j pi/w to 1e-10 s."""
    omega = 3.0  # [rad/s]
    time = np.arange(3001) / 1000.0
    crossings = _zero_crossings(time, np.cos(omega * time), -omega * np.sin(omega * time))
    expected = (np.arange(len(crossings)) + 0.5) * math.pi / omega
    assert len(crossings) == 3
    np.testing.assert_allclose(crossings, expected, rtol=0, atol=1e-10)


# --------------------------------------------------------------------------------------------------- drive loads
ARM_MASS = 12.0  # [kg]
ARM_COM = 0.8  # [m] along the link


@pytest.mark.parametrize("theta", [0.0, 0.6, -1.1, 2.5])
def test_held_arm_carries_m_g_c_cos_theta(write_case: CaseWriter, theta: float) -> None:
    """A 1-link arm (joint about -y: a positive angle raises it) held at theta: the drive delivers m g c cos(theta)."""
    urdf = pendulum_urdf(mass=ARM_MASS, com=ARM_COM, inertia=0.3, axis="0 -1 0", com_xyz=f"{ARM_COM!r} 0 0")
    scenario = write_case(urdf, f"""
model = "model.urdf"
duration = 1.0
friction_set = "none"
[initial]
q = {{ swing = {theta!r} }}
[drives.swing]
kind = "prescribed"
profile = [{{ type = "hold" }}]
""", name="arm")
    system = build_system(scenario)
    equilibrium = static_equilibrium(system)
    load = system.sample(0.0, equilibrium.x)["drives/swing/load"]
    assert load == pytest.approx(ARM_MASS * STANDARD_GRAVITY * ARM_COM * math.cos(theta), rel=1e-12, abs=1e-12)


def test_inverse_dynamics_reproduces_forward_drive_loads() -> None:
    """Inverse dynamics (rnea on the recorded q, v, a) gives the loads the forward run found, during the lift."""
    scenario = load_scenario("forest-crane-nofriction", ["duration=2.0", "output_rate=100.0"])
    forward = simulate(scenario, method="dopri")
    inverse = inverse_drive_loads(forward, scenario)
    assert sorted(inverse) == ["j1", "j2", "j3", "j4", "j7"]
    lift = forward["joints/j2/velocity"]
    assert lift[100] == 0.0 and lift[150] > 0.01  # the lift starts at t = 1 s
    # Relative to the largest drive load (the boom's, ~1e5 N m): the slewing drive j1 carries no gravity moment.
    scale = max(float(np.max(np.abs(forward[f"drives/{joint}/load"]))) for joint in inverse)
    assert scale > 1e4
    for joint, load in inverse.items():
        assert np.max(np.abs(load - forward[f"drives/{joint}/load"])) <= 1e-6 * scale, joint


FREE_BODY = """<robot name="free_body" xmlns:crane="https://crane-pin.org/urdf">
  <crane:base link="body" type="floating"/>
  <link name="body"><inertial><origin xyz="0 0 0"/><mass value="5"/>
    <inertia ixx="2" iyy="2" izz="2" ixy="0" ixz="0" iyz="0"/></inertial></link>
</robot>"""

FREE_SCENARIO = """model = "model.urdf"
duration = 2.5
output_rate = 100.0
gravity = [0.0, 0.0, 0.0]
[initial]
mode = "explicit"
[solver]
method = "dop853"
rtol = 1e-11
atol = 1e-13
"""


def test_free_body_spins_past_half_a_turn_exactly(write_case: CaseWriter) -> None:
    """A torque-free body with an isotropic inertia spins at a constant rate: after 5 rad (more than pi) its
    orientation is exp(w t) about z and it moves straight on (the base's dq grows past the wrap of log6)."""
    scenario = write_case(FREE_BODY, FREE_SCENARIO)
    system = build_system(scenario)
    x0 = system.initial_state()
    x0[system.layout.v] = [0.3, 0.0, 0.0, 0.0, 0.0, 2.0]  # body-frame linear and angular velocity
    results = simulate(scenario, x0=x0)
    angle = 2.0 * results.time  # [rad]
    quaternion = results["q"][:, 3:7]  # x, y, z, w; q and -q are the same rotation
    expected = np.stack([0 * angle, 0 * angle, np.sin(angle / 2), np.cos(angle / 2)], axis=1)
    assert np.max(np.abs(np.abs(np.einsum("ni,ni->n", quaternion, expected)) - 1.0)) < 1e-10
    # no force: the centre of mass goes straight on at its initial world velocity (0.3, 0, 0)
    x, y = results["q"][:, 0], results["q"][:, 1]
    assert np.max(np.abs(x - 0.3 * results.time)) < 1e-8
    assert np.max(np.abs(y)) < 1e-8
