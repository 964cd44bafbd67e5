"""Tests of the load-dependent LuGre joint friction (PHYSICS.md section 4, issue 3).

Every mechanism is an inline URDF (a fixed ground and one or a few bodies) written to tmp_path with its scenario.
The numbers checked are fixed by physics: the Stribeck curve of steady sliding, an independent solution of the
stick-slip benchmark of Canudas de Wit et al. 1995, the lever rule of two bearings, the statics and dynamics of a
block on an incline, the energy balance, the first-order convergence of the lagged friction loop, and the exact
error messages of bad input.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pytest
from conftest import CaseWriter
from scipy.integrate import solve_ivp

from crane_pin.cli import main
from crane_pin.dynamics.elements.friction import JointFriction
from crane_pin.errors import ModelError, ScenarioError
from crane_pin.model import load_model, load_model_text
from crane_pin.results import Results
from crane_pin.scenario import Scenario, load_scenario
from crane_pin.simulate import simulate
from crane_pin.system import System

GRAVITY = 9.81  # [m/s^2]


# ------------------------------------------------------------------------------------------------ inline models
def _link(name: str, mass: float = 0.0, com: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> str:
    """A URDF link; with mass, a small isotropic inertia about the CoM (irrelevant to the checks)."""
    if mass == 0.0:
        return f'<link name="{name}"/>'
    inertia = 1e-3 * mass  # [kg m^2]
    return (
        f'<link name="{name}"><inertial><origin xyz="{com[0]!r} {com[1]!r} {com[2]!r}"/><mass value="{mass!r}"/>'
        f'<inertia ixx="{inertia!r}" iyy="{inertia!r}" izz="{inertia!r}" ixy="0" ixz="0" iyz="0"/></inertial></link>'
    )


def _joint(name: str, kind: str, child: str, axis: str, *, parent: str = "ground", xyz: str = "0 0 0",
           rpy: str = "0 0 0", limits: tuple[float, float] = (-10.0, 10.0)) -> str:
    """A 1-DOF URDF joint (fixed joints take no axis)."""
    axis_tag = f'<axis xyz="{axis}"/>' if kind != "fixed" else ""
    limit = ""
    if kind != "fixed":
        limit = f'<limit lower="{limits[0]!r}" upper="{limits[1]!r}" effort="1e9" velocity="1e3"/>'
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{xyz}" rpy="{rpy}"/>{axis_tag}{limit}</joint>'
    )


@dataclass(frozen=True)
class LuGre:
    """LuGre parameters of one joint: sigma0 [1/m], sigma1 [s/m], sigma2 [N s/m], alpha [-], v_s [m/s], mu [-]."""

    sigma0: float = 1e5
    sigma1: float = 5.0
    sigma2: float = 0.0
    alpha: float = 2.0
    v_s: float = 5e-3
    mu_k: float = 0.1
    mu_s: float = 0.15

    def stribeck(self, v_c: np.ndarray | float) -> np.ndarray:
        """g(v) = mu_k + (mu_s - mu_k) exp(-|v/v_S|^alpha), written out here, not taken from the code under test."""
        return self.mu_k + (self.mu_s - self.mu_k) * np.exp(-(np.abs(np.asarray(v_c) / self.v_s) ** self.alpha))


def _friction(joint: str, geometry: str, normal: str = "", lugre: LuGre = LuGre(), friction_set: str = "set1") -> str:
    """A <crane:friction> tag with one friction set; geometry is the <crane:journal> or <crane:guide> element."""
    p = lugre
    return (
        f'<crane:friction joint="{joint}" sigma0="{p.sigma0!r}" sigma1="{p.sigma1!r}" sigma2="{p.sigma2!r}" '
        f'alpha="{p.alpha!r}" v_s="{p.v_s!r}"><crane:coefficients set="{friction_set}" mu_k="{p.mu_k!r}" '
        f'mu_s="{p.mu_s!r}"/>{geometry}{normal}</crane:friction>'
    )


def _robot(*parts: str) -> str:
    """A fixed-base robot (root link "ground") from links, joints and crane tags."""
    body = "\n  ".join(('<link name="ground"/>', *parts))
    return f'<robot name="test" xmlns:crane="https://crane-pin.org/urdf">\n  {body}\n</robot>\n'


def _write_case(tmp_path: Path, urdf: str, scenario: str, name: str = "case") -> Path:
    """Write model.urdf and <name>.toml (whose model key is prepended) and return the scenario's path."""
    (tmp_path / "model.urdf").write_text(urdf)
    path = tmp_path / f"{name}.toml"
    path.write_text('model = "model.urdf"\n' + scenario)
    return path


def _case(tmp_path: Path, urdf: str, scenario: str, name: str = "case") -> Scenario:
    return load_scenario(_write_case(tmp_path, urdf, scenario, name))


def _system(scenario: Scenario) -> System:
    return System(load_model(scenario.model), scenario)


# ------------------------------------------------------------------------------------------------ 1. Stribeck curve
# A revolute joint about the vertical, its body's CoG on the axis: the only load is the axial thrust W through the
# collar, so N = W d_C / (2 r) + N_0 with r = d_A / 2. A prismatic joint along x carrying its body's weight W at the
# CoG: N = |W/2| + |W/2| = W. Both driven at constant velocity (prescribed "linear" profile).
STRIBECK = LuGre(sigma2=3.0, mu_k=0.1, mu_s=0.25)
JOURNAL = '<crane:journal a="0.2" a_A="0.04" a_B="0.04" d_A="0.08" d_B="0.08" d_C="0.10"/>'
MASS_STRIBECK = 1000.0  # [kg]
PRELOAD = 500.0  # [N]
CONTACT_VELOCITIES = (-0.05, -0.006, -0.002, 0.001, 0.004, 0.02)  # [m/s], around v_S = 5e-3 m/s


def _stribeck_case(tmp_path: Path, kind: str, v_c: float) -> tuple[Scenario, float, float]:
    """(scenario, friction radius r [m] or 1, the hand normal force N [N]) of steady sliding at contact speed v_c."""
    weight = MASS_STRIBECK * GRAVITY
    if kind == "revolute":
        radius = 0.04
        urdf = _robot(_link("rotor", MASS_STRIBECK, (0.0, 0.0, 0.3)), _joint("j", "revolute", "rotor", "0 0 1"),
                      _friction("j", JOURNAL, f'<crane:normal preload="{PRELOAD!r}"/>', STRIBECK))
        normal = weight * 0.10 / (2.0 * radius) + PRELOAD
    else:
        radius = 1.0
        urdf = _robot(_link("slider", MASS_STRIBECK), _joint("j", "prismatic", "slider", "1 0 0"),
                      _friction("j", '<crane:guide length="0.5"/>', lugre=STRIBECK))
        normal = weight
    rate = v_c / radius  # [rad/s] or [m/s]
    # The bristle time constant is g / (sigma0 |v|) <= 2.5 ms here: 0.2 s is 80 of them.
    scenario = f"""duration = 0.2
output_rate = 10.0
friction_set = "set1"
[initial]
mode = "explicit"
[drives.j]
kind = "prescribed"
profile = [{{ type = "linear", t0 = 0.0, rate = {rate!r} }}]
[solver]
method = "rk4"
dt = 1e-3
"""
    return _case(tmp_path, urdf, scenario, name=f"{kind}-{v_c:g}"), radius, normal


@pytest.mark.parametrize("kind", ["revolute", "prismatic"])
def test_steady_sliding_follows_the_stribeck_curve(tmp_path: Path, kind: str) -> None:
    p = STRIBECK
    for v_c in CONTACT_VELOCITIES:
        scenario, radius, normal = _stribeck_case(tmp_path, kind, v_c)
        results = simulate(scenario)
        g = float(p.stribeck(v_c))
        z_ss = g * math.copysign(1.0, v_c) / p.sigma0  # [m]
        force = normal * g * math.copysign(1.0, v_c) + p.sigma2 * v_c  # [N] F = N g(v) sign(v) + sigma2 v
        assert results["joints/j/velocity"][-1] == pytest.approx(v_c / radius, rel=1e-12)
        assert results["joints/j/normal_force"][-1] == pytest.approx(normal, rel=1e-9)
        assert results["lugre/z"][-1, 0] == pytest.approx(z_ss, rel=1e-9)
        # the generalized friction force on the joint coordinate is -r F
        assert results["joints/j/friction"][-1] == pytest.approx(-radius * force, rel=1e-9)
        # the prescribed drive carries the friction (no inertia at constant speed, the weight is not along e)
        assert results["drives/j/load"][-1] == pytest.approx(radius * force, rel=1e-9)


@pytest.mark.parametrize("kind", ["revolute", "prismatic"])
def test_stribeck_curve_at_the_bristle_steady_state(tmp_path: Path, kind: str) -> None:
    """JointFriction itself, vectorized over many velocities, at z = z_ss = g(v) sign(v) / sigma0: dz/dt = 0."""
    scenario, radius, normal = _stribeck_case(tmp_path, kind, 0.01)
    joint = _system(scenario).friction.joints[0]
    v_c = np.concatenate([-np.geomspace(1e-4, 1.0, 40), np.geomspace(1e-4, 1.0, 40)])  # [m/s]
    friction = JointFriction([joint] * v_c.size)
    p = STRIBECK
    g = p.stribeck(v_c)
    z_ss = g * np.sign(v_c) / p.sigma0
    bristles = friction.bristle(v_c / radius, z_ss)
    np.testing.assert_allclose(bristles.rate, 0.0, atol=1e-15)
    tau, _ = friction.torques(bristles, z_ss, np.full(v_c.size, normal))
    np.testing.assert_allclose(tau, -radius * (normal * g * np.sign(v_c) + p.sigma2 * v_c), rtol=1e-12)


# ------------------------------------------------------------------------------------------------ 2. stick-slip
# Canudas de Wit, Olsson, Astrom, Lischinsky 1995 (IEEE TAC 40(3)), Table I and Fig. 3: a unit mass pulled through a
# spring k = 2 N/m whose end moves at 0.1 m/s. With N = 1 N (preload only), mu_k = Fc/N, mu_s = Fs/N and
# sigma0 [1/m] = 1e5 is the paper's 1e5 N/m. The drive "flexible" with stiffness k is the spring k (0.1 t - x).
CANUDAS = LuGre(sigma0=1e5, sigma1=math.sqrt(1e5), sigma2=0.4, alpha=2.0, v_s=1e-3, mu_k=1.0, mu_s=1.5)
SPRING = 2.0  # [N/m]
PULL = 0.1  # [m/s]
SWITCHED_OFF = '<crane:normal radial="false" bending="false" axial="false" preload="1.0"/>'  # N = N_0 = 1 N
SLIP_SPEED = 0.05  # [m/s]: a slip starts where the velocity rises through it (the peak slip speed is ~0.37 m/s)


def _canudas_reference(times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The paper's three-state ODE (x, v, z) by scipy's Radau at rtol 1e-10: (v(t), spring force(t)) on times."""
    p = CANUDAS

    def rhs(t: float, y: np.ndarray) -> list[float]:
        x, v, z = y
        g = p.mu_k + (p.mu_s - p.mu_k) * math.exp(-((abs(v) / p.v_s) ** p.alpha))  # Fc, Fs [N] at N = 1 N
        zdot = v - p.sigma0 * abs(v) * z / g
        friction = p.sigma0 * z + p.sigma1 * zdot + p.sigma2 * v
        return [v, SPRING * (PULL * t - x) - friction, zdot]

    sol = solve_ivp(rhs, (0.0, float(times[-1])), [0.0, 0.0, 0.0], method="Radau", rtol=1e-10, atol=1e-13,
                    t_eval=times)
    assert sol.success
    return sol.y[1], SPRING * (PULL * times - sol.y[0])


def _slip_times(t: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Times where v rises through SLIP_SPEED, linearly interpolated between samples [s]."""
    k = np.nonzero((v[:-1] < SLIP_SPEED) & (v[1:] >= SLIP_SPEED))[0]
    return t[k] + (SLIP_SPEED - v[k]) / (v[k + 1] - v[k]) * (t[k + 1] - t[k])


def _peak_forces(force: np.ndarray) -> np.ndarray:
    """The local maxima of a sampled force, each refined by the parabola through it and its neighbours [N]."""
    k = 1 + np.nonzero((force[1:-1] > force[:-2]) & (force[1:-1] >= force[2:]))[0]
    left, mid, right = force[k - 1], force[k], force[k + 1]
    curvature = left - 2.0 * mid + right
    return mid - (right - left) ** 2 / (8.0 * curvature)


def _run_canudas(tmp_path: Path, duration: float) -> tuple[Results, np.ndarray, np.ndarray]:
    urdf = _robot(_link("slider", 1.0), _joint("x", "prismatic", "slider", "1 0 0", limits=(-10.0, 10.0)),
                  _friction("x", '<crane:guide length="1.0"/>',
                            SWITCHED_OFF, CANUDAS, friction_set="paper"))
    scenario = f"""duration = {duration!r}
output_rate = 1000.0
gravity = [0.0, 0.0, 0.0]
friction_set = "paper"
[initial]
mode = "explicit"
[drives.x]
kind = "flexible"
stiffness = {SPRING!r}
damping = 0.0
profile = [{{ type = "linear", t0 = 0.0, rate = {PULL!r} }}]
[solver]
method = "radau"
rtol = 1e-9
atol = 1e-12
"""
    results = simulate(_case(tmp_path, urdf, scenario, "canudas"))
    v_ref, force_ref = _canudas_reference(results.time)
    return results, v_ref, force_ref


def _check_canudas(results: Results, v_ref: np.ndarray, force_ref: np.ndarray, slips: int) -> None:
    t = results.time
    v = results["joints/x/velocity"]
    force = results["drives/x/load"]  # the flexible drive's load is the spring force k (0.1 t - x)
    np.testing.assert_allclose(force, SPRING * (PULL * t - results["joints/x/position"]), rtol=0, atol=1e-12)
    slip, slip_ref = _slip_times(t, v), _slip_times(t, v_ref)
    peak, peak_ref = _peak_forces(force), _peak_forces(force_ref)
    assert len(slip_ref) == len(peak_ref) == slips
    assert len(slip) == len(slip_ref) and len(peak) == len(peak_ref)
    np.testing.assert_allclose(slip, slip_ref, rtol=1e-4)
    np.testing.assert_allclose(peak, peak_ref, rtol=1e-4)
    # the stick phase breaks away above Fs = 1.5 N, and the slip overshoots Fc = 1 N (the paper's Fig. 3)
    assert np.all((peak_ref > CANUDAS.mu_s) & (peak_ref < 1.02 * CANUDAS.mu_s))


def test_canudas_stick_slip_first_slip(tmp_path: Path) -> None:
    """0..9 s: the first stick phase and slip (fast variant of the paper's 20 s run)."""
    _check_canudas(*_run_canudas(tmp_path, 9.0), slips=1)


@pytest.mark.slow
def test_canudas_stick_slip_fig3(tmp_path: Path) -> None:
    """0..20 s, the paper's Fig. 3: two stick-slip cycles."""
    _check_canudas(*_run_canudas(tmp_path, 20.0), slips=2)


# ------------------------------------------------------------------------------------------------ 3. normal forces
# Bodies of mass M at rest (prescribed "hold"), gravity -z. The reaction (f, m) that the ground applies to a body
# through its joint, at the joint origin, balances the weight W at the CoG c: f = (0, 0, W), m = c x f.
# Revolute, axis e, bearings A at -a/2 and B at +a/2 along e: R_A + R_B = f_r and a/2 e x (R_B - R_A) = m_b, the
# lever rule of a shaft in two bearings; N = (|R_A| d_A + |R_B| d_B + |f_a| d_C) / (2 r), r = d_A / 2.
# Prismatic, guide ends at -l/2 and +l/2 along e of the slider's joint frame: the same lever rule with l; N =
# |R_A| + |R_B| + |m.e| / w.
MASS = 1000.0  # [kg]
W = MASS * GRAVITY  # [N]
SPAN, D_A, D_B, D_C = 0.2, 0.08, 0.06, 0.10  # [m] journal span, diameters (d_A != d_B to see the weights)
ARM = 0.3  # [m] CoG offset c; c > a/2, so bearing A is pulled the other way (R_A < 0)
GUIDE, GUIDE_RATE, WIDTH, Q_GUIDE = 1.0, -0.5, 0.2, 0.6  # [m], [m/m], [m], [m]: l(q) = 1.0 - 0.5 q = 0.7 m at q
SLIDER_COM = (0.5, 0.04, 0.0)  # [m]: 0.5 > l/2 (the slider tips in its guide), 0.04 off the axis (torsion)


def _split_case(tmp_path: Path) -> System:
    journal = f'<crane:journal a="{SPAN!r}" a_A="0.04" a_B="0.04" d_A="{D_A!r}" d_B="{D_B!r}" d_C="{D_C!r}"/>'
    guide = f'<crane:guide length="{GUIDE!r}" length_rate="{GUIDE_RATE!r}" width="{WIDTH!r}"/>'
    urdf = _robot(
        # horizontal axis y, the beam's CoG on the axis line at c: radial W, bending c W
        _link("along", MASS, (0.0, ARM, 0.0)), _joint("r_along", "revolute", "along", "0 1 0"),
        _friction("r_along", journal),
        # horizontal axis y, the beam's CoG at c perpendicular to it: radial W, torque c W about the axis (the drive)
        _link("across", MASS, (ARM, 0.0, 0.0)), _joint("r_across", "revolute", "across", "0 1 0", xyz="5 0 0"),
        _friction("r_across", journal),
        # vertical axis z, the CoG at c off the axis: axial W, bending c W
        _link("upright", MASS, (ARM, 0.0, 0.2)), _joint("r_upright", "revolute", "upright", "0 0 1", xyz="10 0 0"),
        _friction("r_upright", journal),
        # horizontal prismatic along x, guide shrinking with the extension
        _link("slider", MASS, SLIDER_COM), _joint("p", "prismatic", "slider", "1 0 0", xyz="15 0 0", limits=(0.0, 1.0)),
        _friction("p", guide, '<crane:normal torsion="true"/>'),
    )
    return _system(_case(tmp_path, urdf, _held_at_rest("r_along", "r_across", "r_upright", "p", q=f"p = {Q_GUIDE!r}")))


def _held_at_rest(*joints: str, q: str = "") -> str:
    """A scenario body that holds the joints where [initial] q puts them (prescribed "hold" drives), at rest."""
    holds = "".join(f'[drives.{j}]\nkind = "prescribed"\nprofile = [{{ type = "hold" }}]\n' for j in joints)
    return f'duration = 1.0\nfriction_set = "set1"\n[initial]\nmode = "explicit"\nq = {{ {q} }}\n{holds}'


def _two_bearings(force: float, moment: float, span: float) -> tuple[float, float]:
    """Lever rule: loads R_A at -span/2 and R_B at +span/2 carry a force and its moment about the middle."""
    return force / 2.0 - moment / span, force / 2.0 + moment / span


def test_normal_force_split_by_the_lever_rule(tmp_path: Path) -> None:
    system = _split_case(tmp_path)
    out = system.sample(0.0, system.initial_state())
    r = D_A / 2.0
    c = ARM

    # r_along: f = (0, 0, W), m = (0, c, 0) x (0, 0, W) = (c W, 0, 0); bending about x, no torque about y
    np.testing.assert_allclose(out["joints/r_along/reaction"], [0, 0, W, c * W, 0, 0], rtol=0, atol=1e-9 * W)
    r_a, r_b = _two_bearings(W, c * W, SPAN)  # moment of R_B at +a/2 minus R_A at -a/2 about x: (R_B - R_A) a/2
    assert r_a < 0.0 < r_b
    assert out["joints/r_along/normal_force"] == pytest.approx((abs(r_a) * D_A + abs(r_b) * D_B) / (2 * r), rel=1e-9)

    # r_across: f = (0, 0, W), m = (c, 0, 0) x (0, 0, W) = (0, -c W, 0): all about the axis, held by the drive
    np.testing.assert_allclose(out["joints/r_across/reaction"], [0, 0, W, 0, -c * W, 0], rtol=0, atol=1e-9 * W)
    assert out["drives/r_across/load"] == pytest.approx(-c * W, rel=1e-9)
    assert out["joints/r_across/normal_force"] == pytest.approx((W / 2 * D_A + W / 2 * D_B) / (2 * r), rel=1e-9)

    # r_upright: f = (0, 0, W) axial, m = (c, 0, 0.2) x (0, 0, W) = (0, -c W, 0): a couple of radial bearing loads
    np.testing.assert_allclose(out["joints/r_upright/reaction"], [0, 0, W, 0, -c * W, 0], rtol=0, atol=1e-9 * W)
    couple = c * W / SPAN  # [N] +-couple at +-a/2 along z: (a/2)(F_B - F_A) = -c W, F_A + F_B = 0
    expected = (couple * D_A + couple * D_B + W * D_C) / (2 * r)
    assert out["joints/r_upright/normal_force"] == pytest.approx(expected, rel=1e-9)

    # p: at q = 0.6 the guide is l = 0.7 m; f = (0, 0, W), m = (cx, cy, 0) x (0, 0, W) = (cy W, -cx W, 0)
    cx, cy, _ = SLIDER_COM
    length = GUIDE + GUIDE_RATE * Q_GUIDE
    assert out["joints/p/position"] == pytest.approx(Q_GUIDE, rel=1e-15)
    np.testing.assert_allclose(out["joints/p/reaction"], [0, 0, W, cy * W, -cx * W, 0], rtol=0, atol=1e-9 * W)
    r_a, r_b = _two_bearings(W, cx * W, length)  # guide ends at x = -l/2 and +l/2 carry W at x = cx
    assert r_a < 0.0 < r_b
    expected = abs(r_a) + abs(r_b) + abs(cy * W) / WIDTH
    assert out["joints/p/normal_force"] == pytest.approx(expected, rel=1e-9)


def test_switched_off_terms_contribute_nothing(tmp_path: Path) -> None:
    """Preload only (every load term off): N = N_0 = 1 N exactly, whatever the reaction (MSC Adams' preload)."""
    journal = '<crane:journal a="0.2" a_A="0.04" a_B="0.04" d_A="0.08" d_B="0.06" d_C="0.10"/>'
    urdf = _robot(
        _link("rotor", MASS, (ARM, 0.1, 0.2)), _joint("r", "revolute", "rotor", "0 1 0"),
        _friction("r", journal, SWITCHED_OFF),
        _link("slider", MASS, SLIDER_COM), _joint("p", "prismatic", "slider", "1 0 0", xyz="5 0 0"),
        _friction("p", '<crane:guide length="0.5"/>', SWITCHED_OFF),
    )
    system = _system(_case(tmp_path, urdf, _held_at_rest("r", "p")))
    out = system.sample(0.0, system.initial_state())
    assert out["joints/r/normal_force"] == pytest.approx(1.0, rel=1e-12)
    assert out["joints/p/normal_force"] == pytest.approx(1.0, rel=1e-12)


# ------------------------------------------------------------------------------------------------ 4. incline
# A block of mass M on a guide inclined by theta (the joint axis pitched down by theta), no drive. Along the axis
# gravity pulls M g sin(theta); across it the guide carries N = M g cos(theta) (CoG at the joint origin: no
# bending). With mu_s = mu_k = mu, g(v) = mu for every v:
# - mu > tan(theta): it sticks. While v >= 0, dz/dx = 1 - sigma0 z / mu, so z = (mu/sigma0)(1 - exp(-sigma0 x/mu));
#   at rest N sigma0 z = M g sin(theta), hence x_rest = -(mu/sigma0) ln(1 - tan(theta)/mu) (the bristle creep).
#   sigma1 is chosen large (overdamped bristles) so that v does not change sign on the way.
# - mu < tan(theta): it slides with z = mu/sigma0 and dz/dt = 0, acceleration g (sin(theta) - mu cos(theta)).
THETA = 0.3  # [rad]
INCLINE = LuGre(sigma0=1e5, sigma1=2000.0, sigma2=0.0, alpha=2.0, v_s=1e-2)


def _incline(tmp_path: Path, mu: float, duration: float) -> Results:
    urdf = _robot(_link("block", 100.0), _joint("s", "prismatic", "block", "1 0 0", rpy=f"0 {THETA!r} 0"),
                  _friction("s", '<crane:guide length="0.5"/>', lugre=replace(INCLINE, mu_k=mu, mu_s=mu)))
    scenario = f"""duration = {duration!r}
output_rate = 100.0
friction_set = "set1"
[initial]
mode = "explicit"
[solver]
method = "radau"
rtol = 1e-9
atol = 1e-12
"""
    return simulate(_case(tmp_path, urdf, scenario))


def test_incline_held_by_static_friction(tmp_path: Path) -> None:
    mu = 1.2 * math.tan(THETA)
    results = _incline(tmp_path, mu, 2.0)
    sigma0 = INCLINE.sigma0
    x_rest = -(mu / sigma0) * math.log(1.0 - math.tan(THETA) / mu)  # [m], 1.8 mu / sigma0
    velocity = results["joints/s/velocity"]
    assert np.all(velocity >= -1e-12)  # the creep is monotonic, as the formula for x_rest needs
    assert results["joints/s/position"][-1] == pytest.approx(x_rest, rel=1e-9)
    assert abs(velocity[-1]) < 1e-9
    # at rest the friction carries the downhill pull exactly, on the normal force of the incline
    assert results["joints/s/normal_force"][-1] == pytest.approx(100.0 * GRAVITY * math.cos(THETA), rel=1e-9)
    assert results["joints/s/friction"][-1] == pytest.approx(-100.0 * GRAVITY * math.sin(THETA), rel=1e-7)


def test_incline_slides_below_the_friction_angle(tmp_path: Path) -> None:
    mu = 0.5 * math.tan(THETA)
    results = _incline(tmp_path, mu, 1.0)
    after = results.time >= 0.2  # the bristles settle within a few ms of sliding
    expected = GRAVITY * (math.sin(THETA) - mu * math.cos(THETA))  # [m/s^2]
    np.testing.assert_allclose(results["joints/s/acceleration"][after], expected, rtol=1e-6)
    np.testing.assert_allclose(results["lugre/z"][after, 0], mu / INCLINE.sigma0, rtol=1e-6)
    # the energy balance: what the block loses in height goes into speed and friction work, mu N per metre slid
    e = {k: results[f"energy/{k}"] for k in ("kinetic", "potential", "elastic", "dissipated", "drive_work")}
    assert np.all(e["drive_work"] == 0.0)
    total = e["kinetic"] + e["potential"] + e["elastic"] + e["dissipated"]
    np.testing.assert_allclose(total, total[0], rtol=0, atol=1e-6 * e["dissipated"][-1])
    slid = results["joints/s/position"][after] - results["joints/s/position"][after][0]
    friction_work = e["dissipated"][after] - e["dissipated"][after][0]
    np.testing.assert_allclose(friction_work, mu * 100.0 * GRAVITY * math.cos(THETA) * slid, rtol=1e-6)


# ------------------------------------------------------------------------------------------------ 5. energy
def test_energy_balance_of_the_forest_crane_with_friction() -> None:
    """set1, d = 0.10 m, 0..3 s (the lift starts at 1 s): E_kin + E_pot + E_el + E_diss - W_drives stays E(0)."""
    scenario = load_scenario("forest-crane-set1-d010",
                             ["duration=3", "output_rate=100", "solver.rtol=1e-8", "solver.atol=1e-10"])
    results = simulate(scenario)
    e = {k: results[f"energy/{k}"] for k in ("kinetic", "potential", "elastic", "dissipated", "drive_work")}
    balance = e["kinetic"] + e["potential"] + e["elastic"] + e["dissipated"] - e["drive_work"]
    work = float(np.max(np.abs(e["drive_work"])))  # [J] the energy that flows through the run
    dissipated = float(np.max(e["dissipated"]))  # [J] friction and dampers
    assert work > 1e4 and dissipated > 1.0  # the lift does work and friction takes some: the balance is not trivial
    # 1e-4 of the dissipated energy (~1e-7 of the drive work): a friction power left out of E_diss would show
    np.testing.assert_allclose(balance, balance[0], rtol=0, atol=1e-4 * dissipated)


# ------------------------------------------------------------------------------------------------ 6. lagged loop
# A pendulum (10 kg at 1 m) released from the horizontal on a journal with a large friction radius: the radial
# reaction depends on the angular acceleration, which depends on the friction, so the lagged normal force (of the
# last accepted step) differs from the iterated one by O(dt).
def _pendulum(tmp_path: Path, loop: str, dt: float) -> Results:
    journal = '<crane:journal a="0.1" a_A="0.02" a_B="0.02" d_A="0.2" d_B="0.2" d_C="0.1"/>'
    urdf = _robot(_link("arm", 10.0, (1.0, 0.0, 0.0)), _joint("j", "revolute", "arm", "0 1 0"),
                  _friction("j", journal, lugre=LuGre(mu_k=0.2, mu_s=0.3)))
    scenario = f"""duration = 0.3
output_rate = 10.0
friction_set = "set1"
[initial]
mode = "explicit"
[solver]
method = "rk4"
dt = {dt!r}
friction_loop = "{loop}"
"""
    return simulate(_case(tmp_path, urdf, scenario, name=f"pendulum-{loop}"))


def test_lagged_friction_loop_converges_to_the_iterated_one(tmp_path: Path) -> None:
    steps = (1.6e-3, 8e-4, 4e-4)  # [s]: the iterated run has converged to ~1e-9 rad already at the largest
    differences = []
    for dt in steps:
        iterated = _pendulum(tmp_path, "iterate", dt)
        lagged = _pendulum(tmp_path, "lagged", dt)
        stats = iterated.attrs["solver_stats"]
        assert stats["friction_unconverged"] == 0
        assert 0.0 < stats["friction_max_residual"] <= 1e-10  # the default friction_tol
        assert stats["friction_iterations"] >= 2 * stats["system_evaluations"] - 1
        differences.append(abs(iterated["joints/j/position"][-1] - lagged["joints/j/position"][-1]))
    assert differences[-1] > 0.0
    ratios = np.array(differences[:-1]) / np.array(differences[1:])
    np.testing.assert_allclose(ratios, 2.0, rtol=0.05)  # first order in dt


# ------------------------------------------------------------------------------------------------ 7. bad input
def _model_error(urdf: str) -> str:
    with pytest.raises(ModelError) as info:
        load_model_text(urdf, source="bad.urdf")
    message = str(info.value)
    assert "\n" not in message
    return message


def _slider_with(friction: str) -> str:
    return _robot(_link("slider", 1.0), _joint("p", "prismatic", "slider", "1 0 0"), friction)


GUIDE_TAG = '<crane:guide length="1.0"/>'


def test_bad_friction_tags_are_one_line_errors() -> None:
    assert _model_error(_slider_with(_friction("p", GUIDE_TAG, lugre=LuGre(mu_k=0.2, mu_s=0.1)))) == (
        'bad.urdf: <crane:friction joint="p"><crane:coefficients set="set1"> mu_s=\'0.1\': must be >= mu_k=0.2'
    )
    assert _model_error(_slider_with(_friction("p", GUIDE_TAG, lugre=LuGre(v_s=0.0)))) == (
        "bad.urdf: <crane:friction joint=\"p\"> v_s='0.0': must be > 0"
    )
    assert _model_error(_slider_with(_friction("p", GUIDE_TAG, lugre=LuGre(v_s=-1e-3)))) == (
        "bad.urdf: <crane:friction joint=\"p\"> v_s='-0.001': must be > 0"
    )
    assert _model_error(_slider_with(_friction("p", GUIDE_TAG + JOURNAL))) == (
        "bad.urdf: <crane:friction joint=\"p\"><crane:journal>: not allowed on prismatic joint 'p'"
    )
    assert _model_error(FIXED_JOINT) == (
        "bad.urdf: <crane:friction joint=\"f\"> joint='f': is a fixed joint; friction needs a revolute or prismatic "
        "joint"
    )


FIXED_JOINT = _robot(_link("plate", 1.0), _joint("f", "fixed", "plate", ""), _friction("f", JOURNAL))


@pytest.mark.parametrize(
    ("urdf", "friction_set", "message"),
    [
        (_slider_with(_friction("p", GUIDE_TAG)), "set9",
         "{scenario}: friction_set='set9': unknown friction set (sets: none, set1)"),
        (_slider_with(_friction("p", GUIDE_TAG, lugre=LuGre(mu_k=0.3, mu_s=0.2))), "set1",
         "{model}: <crane:friction joint=\"p\"><crane:coefficients set=\"set1\"> mu_s='0.2': must be >= mu_k=0.3"),
        (_slider_with(_friction("p", GUIDE_TAG, lugre=LuGre(v_s=0.0))), "set1",
         "{model}: <crane:friction joint=\"p\"> v_s='0.0': must be > 0"),
        (_slider_with(_friction("p", GUIDE_TAG + JOURNAL)), "set1",
         "{model}: <crane:friction joint=\"p\"><crane:journal>: not allowed on prismatic joint 'p'"),
        (FIXED_JOINT, "set1",
         "{model}: <crane:friction joint=\"f\"> joint='f': is a fixed joint; friction needs a revolute or prismatic "
         "joint"),
    ],
    ids=["unknown-set", "mu_s-below-mu_k", "v_s-zero", "journal-on-prismatic", "friction-on-fixed-joint"],
)
def test_bad_friction_input_through_the_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str], urdf: str,
                                            friction_set: str, message: str) -> None:
    path = _write_case(tmp_path, urdf, f'duration = 0.1\nfriction_set = "{friction_set}"\n')
    code = main(["simulate", str(path), "--no-progress", "-o", str(tmp_path / "out.h5")])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert err == "crane-pin: error: " + message.format(scenario=path, model=tmp_path / "model.urdf")
    assert not (tmp_path / "out.h5").exists()


def test_friction_set_none_switches_friction_off(tmp_path: Path) -> None:
    """friction_set = "none": the incline block slides like a frictionless one, a = g sin(theta)."""
    urdf = _robot(_link("block", 100.0), _joint("s", "prismatic", "block", "1 0 0", rpy=f"0 {THETA!r} 0"),
                  _friction("s", GUIDE_TAG, lugre=LuGre(mu_k=10.0, mu_s=10.0)))
    scenario = _case(tmp_path, urdf, 'duration = 0.1\noutput_rate = 10.0\nfriction_set = "none"\n'
                     '[initial]\nmode = "explicit"\n')
    results = simulate(scenario)
    assert "lugre/z" not in results
    np.testing.assert_allclose(results["joints/s/acceleration"], GRAVITY * math.sin(THETA), rtol=1e-12)


def test_lagged_friction_loop_refuses_bdf(write_case: CaseWriter) -> None:
    """BDF predicts from its history and would ignore the once-per-step normal-force updates: a clear error."""
    from conftest import pendulum_urdf

    urdf = pendulum_urdf(mass=1.0, com=0.5, inertia=0.01).replace(
        "</robot>",
        '<crane:friction joint="swing" model="lugre" sigma0="1e5" sigma1="5" sigma2="0" alpha="2" v_s="0.005">'
        '<crane:coefficients set="s" mu_k="0.1" mu_s="0.15"/>'
        '<crane:journal a="0.1" a_A="0.02" a_B="0.02" d_A="0.04" d_B="0.04" d_C="0.05"/></crane:friction></robot>',
    )
    text = 'model = "model.urdf"\nduration = 0.1\nfriction_set = "s"\n[initial]\nmode = "explicit"\n'
    scenario = write_case(urdf, text + '[solver]\nmethod = "bdf"\nfriction_loop = "lagged"\n')
    with pytest.raises(ScenarioError, match="friction_loop='lagged' with method='bdf'"):
        simulate(scenario)
