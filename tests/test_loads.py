"""``crane-pin loads`` in its three modes (--from, --motion, the scenario's profiles; --rigid / --follow).

Every case is built inline: a URDF written to the test's directory and a scenario from ``loads_scenario(text)``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import brentq

from crane_pin.cli import main
from crane_pin.inverse import drive_loads, loads_from
from crane_pin.motion import Motion, SplineSegment, read_motion, smoothing_spline
from crane_pin.results import Results
from crane_pin.scenario import Scenario, load_scenario, loads_scenario
from crane_pin.simulate import build_system, initial_state, simulate

GRAVITY = 9.81  # [m/s^2], the scenarios' gravity (0, 0, -9.81)


# ------------------------------------------------------------------------------------------------ inline models
def _inertial(mass: float, com: str, moment: float) -> str:
    return (f'<inertial><origin xyz="{com}"/><mass value="{mass!r}"/><inertia ixx="{moment!r}" iyy="{moment!r}" '
            f'izz="{moment!r}" ixy="0" ixz="0" iyz="0"/></inertial>')


def _joint(name: str, kind: str, parent: str, child: str, axis: str, xyz: str = "0 0 0") -> str:
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}"/><axis xyz="{axis}"/><limit lower="-10" upper="10" effort="1e9" velocity="1e3"/>'
            "</joint>")


def _robot(*parts: str) -> str:
    body = "\n  ".join(parts)
    return f'<robot name="case" xmlns:crane="https://crane-pin.org/urdf">\n  {body}\n</robot>\n'


def _scenario(tmp_path: Path, urdf: str, text: str, name: str = "case") -> Scenario:
    """The scenario ``text`` on the model ``urdf`` (written to the test's directory), by loads_scenario."""
    model = tmp_path / f"{name}.urdf"
    model.write_text(urdf, encoding="utf-8")
    return loads_scenario(f'model = "{model}"\n{text}', base_dir=tmp_path, name=name)


BOOM_MASS, BOOM_ARM = 80.0, 1.7  # [kg], [m]: the boom's centre of mass along x from its pivot
BOOM = _robot('<link name="column"/>', f'<link name="boom">{_inertial(BOOM_MASS, f"{BOOM_ARM} 0 0", 2.0)}</link>',
              _joint("luff", "revolute", "column", "boom", "0 1 0"), '<crane:base link="column" type="fixed"/>')
HELD = """duration = 0.2
output_rate = 100.0
[initial]
mode = "explicit"
[drives.luff]
kind = "prescribed"
"""


def _motion_csv(path: Path, times: np.ndarray, columns: dict[str, np.ndarray]) -> Path:
    lines = ["time," + ",".join(columns)]
    lines += [",".join(repr(float(x)) for x in (t, *(values[i] for values in columns.values())))
              for i, t in enumerate(times)]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def test_held_boom_drive_torque_is_m_g_l_in_every_mode(tmp_path: Path) -> None:
    """A horizontal boom held by its drive: the drive delivers -m g l about +y (its weight turns it about +y).

    The same number, and the same datasets, from --rigid and --follow of the scenario's hold profile, from --from of
    a simulate run, and from a motion file that holds still.
    """
    scenario = _scenario(tmp_path, BOOM, HELD)
    expected = -BOOM_MASS * GRAVITY * BOOM_ARM  # [N m]
    run = tmp_path / "run.h5"
    simulate(scenario).write(run)
    times = np.linspace(0.0, 0.2, 21)
    motion = read_motion(_motion_csv(tmp_path / "still.csv", times, {"luff": np.zeros_like(times)}), ["luff"])
    late = read_motion(run, ["luff"])  # a results file is a motion file (joints/luff/position) ...
    late = Motion(late.source, late.times[5:], late.joints, late.positions[5:])  # ... here from t = 0.05 s on
    modes = {
        "rigid": drive_loads(scenario, mode="rigid"),
        "follow": drive_loads(scenario, mode="follow"),
        "from": loads_from(run),
        "motion": drive_loads(scenario, mode="rigid", motion=motion),
        "motion-follow": drive_loads(scenario, mode="follow", motion=late),
    }
    assert modes["motion-follow"].time[0] == pytest.approx(0.05)
    for label, loads in modes.items():
        assert loads.attrs["loads_mode"] == {"motion": "rigid", "motion-follow": "follow"}.get(label, label)
        np.testing.assert_allclose(loads["drives/luff/load"], expected, rtol=1e-12, err_msg=label)
        # the joint carries the weight: reaction force m g up on the boom, in the joint frame
        np.testing.assert_allclose(loads["joints/luff/reaction"][:, 2], BOOM_MASS * GRAVITY, rtol=1e-12)
    names = {label: set(loads.names()) for label, loads in modes.items()}
    assert names["rigid"] == names["follow"] == names["from"] == names["motion"] == names["motion-follow"]
    assert modes["from"].dataset_attrs("drives/luff/load")["units"] == "N m"


# ------------------------------------------------------------------------------------------------ --from
def _assert_equals_recorded(loads: Results, recorded: Results, scale: float) -> int:
    """Every dataset the loads share with the run equals it to 1e-6 of its peak.

    A signal that is zero up to rounding (a floating base's root reaction, ~1e-15 of the weight ``scale``) has no
    peak to speak of: it is compared to 1e-12 of the weight.
    """
    compared = 0
    for name in loads.names():
        if name == "time" or name not in recorded:
            continue
        reference = np.asarray(recorded[name])
        tolerance = max(1e-6 * float(np.max(np.abs(reference))), 1e-12 * scale)
        assert float(np.max(np.abs(loads[name] - reference))) <= tolerance, name
        compared += 1
    return compared


def test_from_equals_what_simulate_recorded_forest_crane_with_friction(tmp_path: Path) -> None:
    """The forest crane through the start of its lift (friction set 1): drive loads, reactions, normal forces,
    friction, support forces and z recomputed from the file agree with the run to 1e-6 of each signal's peak."""
    run = tmp_path / "forest.h5"
    recorded = simulate("forest-crane", overrides=["duration=1.6", "output_rate=100"], output=run)
    loads = loads_from(run)
    assert recorded.attrs["scenario"] == loads.attrs["scenario"]
    weight = build_system(load_scenario("forest-crane")).weight_scale
    assert np.ptp(recorded["drives/j2/load"]) > 1e3  # the lift changes the boom's load
    assert _assert_equals_recorded(loads, recorded, weight) > 40
    assert loads.attrs["max_load_difference"] <= 1e-6 * np.max(np.abs(recorded["drives/j2/load"]))


def test_from_equals_what_simulate_recorded_loader_crane_with_loops(tmp_path: Path) -> None:
    """The loader crane (two cylinder loops, the load on its rope, friction in the rod eyes) through its lift."""
    run = tmp_path / "mobile.h5"
    recorded = simulate("mobile-crane", overrides=["duration=1.5", "output_rate=100"], output=run)
    loads = loads_from(run)
    weight = build_system(load_scenario("mobile-crane")).weight_scale
    assert np.ptp(recorded["drives/lift_stroke/load"]) > 1e3
    assert _assert_equals_recorded(loads, recorded, weight) > 40
    assert "ropes/hoist/tension" in loads and "joints/lift_cylinder/normal_force" in loads


# ------------------------------------------------------------------------------------------------ --rigid
def test_rigid_still_motion_gives_the_static_loads_of_the_loader_crane(tmp_path: Path) -> None:
    """A motion file that holds the driven joints at their start values: the loads are the static equilibrium's
    (platform on its tires and outriggers, cylinders closed, the load on its rope carrying m g) at every sample."""
    scenario = load_scenario("mobile-crane")
    system = build_system(scenario)
    equilibrium, _ = initial_state(system)
    static = system.sample(0.0, equilibrium)
    times = np.linspace(0.0, 2.0, 41)
    columns = {drive.joint: np.full_like(times, system.q_ref[drive.idx_q]) for drive in system.drives.prescribed}
    motion = read_motion(_motion_csv(tmp_path / "still.csv", times, columns), list(columns))
    loads = drive_loads(scenario, mode="rigid", motion=motion)
    for joint in columns:
        name = f"drives/{joint}/load"
        np.testing.assert_allclose(loads[name], static[name], rtol=1e-9, atol=1e-9 * system.weight_scale)
    assert abs(static["drives/lift_stroke/load"]) > 1e5  # [N]: the lift cylinder carries the boom and the load
    np.testing.assert_allclose(loads["ropes/hoist/tension"], scenario.load.mass * GRAVITY, rtol=1e-9)  # type: ignore
    total = sum(loads[f"supports/{name}/force"][:, 2] for name in system.supports.names)
    np.testing.assert_allclose(total, system.weight_scale, rtol=1e-9)  # the supports carry the whole weight


def test_rigid_carries_the_load_with_the_rope_and_keeps_the_loads_near_the_static_ones() -> None:
    """The loader crane's lift and slew held rigid: the load translates with the rope's upper end, so the rope stays
    vertical at its static tension m g, and the cylinder forces stay within a few percent of the static ones (the
    crane's own inertia on a slow cycle), as they do in the followed run."""
    overrides = ["duration=8", "output_rate=50"]
    scenario = load_scenario("mobile-crane", overrides)
    loads = drive_loads(scenario, mode="rigid")
    weight = scenario.load.mass * GRAVITY  # type: ignore[union-attr]
    np.testing.assert_allclose(loads["ropes/hoist/tension"], weight, rtol=1e-9)
    np.testing.assert_allclose(loads["ropes/hoist/sway"], 0.0, atol=1e-9)
    assert np.ptp(loads["joints/psi1/position"]) > 0.9  # [rad]: it slews (pi/3 over 4..9 s)
    # the carried load's velocity and acceleration are the derivatives of its path (central differences, 50 Hz)
    ref = build_system(scenario).crane.joints["load_joint"]
    path = loads["q"][:, ref.idx_q : ref.idx_q + 3]
    velocity, acceleration = loads["v"][:, ref.idx_v : ref.idx_v + 3], loads["a"][:, ref.idx_v : ref.idx_v + 3]
    step = 1.0 / scenario.output_rate
    np.testing.assert_allclose(np.gradient(path, step, axis=0)[1:-1], velocity[1:-1], rtol=0,
                               atol=2e-3 * np.max(np.abs(velocity)))
    np.testing.assert_allclose(np.gradient(velocity, step, axis=0)[1:-1], acceleration[1:-1], rtol=0,
                               atol=2e-2 * np.max(np.abs(acceleration)))
    static = loads["drives/lift_stroke/load"][0]
    assert abs(static) > 1e5  # [N]
    assert np.max(np.abs(loads["drives/lift_stroke/load"] - static)) < 0.1 * abs(static)


def test_held_motion_without_loops_is_system_rigid_motion() -> None:
    """The array-built held motion of a crane without loops is System.rigid_motion's, bit for bit (forest cycle)."""
    from crane_pin.inverse import _held

    scenario = load_scenario("forest-crane")
    system = build_system(scenario)
    x0 = initial_state(system)[0]
    times = np.linspace(0.0, 20.0, 401)
    fast = _held(system, times, x0)
    core = system.rigid_motion(times, np.repeat(x0[None, :], len(times), axis=0))
    assert np.ptp(core[0][:, system.crane.joints["j1"].idx_q]) == pytest.approx(math.pi / 2)  # it slews
    for mine, reference in zip(fast, core, strict=True):
        np.testing.assert_array_equal(mine, reference)


PLATFORM_MASS = 1500.0  # [kg]
SUPPORT_SPAN = 1.0  # [m] half the distance between the supports, in x and y
SUPPORT_STIFFNESS = (2e5, 2e5, 1.5e6)  # [N/m] the forest crane's supports


def _platform_crane(scale: float) -> str:
    """A floating platform on four supports (the forest crane's stiffness times ``scale``), a luffing boom on it."""
    k = " ".join(f"{value * scale:g}" for value in SUPPORT_STIFFNESS)
    c = " ".join(f"{value * math.sqrt(scale) * 1e-2:g}" for value in SUPPORT_STIFFNESS)  # ~5 % of critical
    supports = [f'<crane:support name="s{i}" link="platform" xyz="{x} {y} -0.3" stiffness="{k}" damping="{c}"/>'
                for i, (x, y) in enumerate(((-SUPPORT_SPAN, -SUPPORT_SPAN), (-SUPPORT_SPAN, SUPPORT_SPAN),
                                            (SUPPORT_SPAN, -SUPPORT_SPAN), (SUPPORT_SPAN, SUPPORT_SPAN)))]
    return _robot(f'<link name="platform">{_inertial(PLATFORM_MASS, "0 0 0", 500.0)}</link>',
                  f'<link name="boom">{_inertial(BOOM_MASS * 5, f"{BOOM_ARM} 0 0", 50.0)}</link>',
                  _joint("luff", "revolute", "platform", "boom", "0 -1 0", xyz="0 0 1.0"),
                  '<crane:base link="platform" type="floating"/>', *supports)


SLOW_LUFF = """duration = 2.0
output_rate = 50.0
[drives.luff]
kind = "prescribed"
profile = [{ type = "cycloidal", t0 = 0.2, T = 1.6, delta = 0.4 }]
[solver]
method = "radau"
rtol = 1e-8
atol = 1e-12
"""


def _rigid_follow_gap(tmp_path: Path, scale: float) -> tuple[float, float]:
    """(max |rigid - follow| drive load / peak, the platform's largest tilt in the followed run [rad])."""
    scenario = _scenario(tmp_path, _platform_crane(scale), SLOW_LUFF, name=f"platform{scale:g}")
    rigid = drive_loads(scenario, mode="rigid")
    follow = drive_loads(scenario, mode="follow")
    load_r, load_f = rigid["drives/luff/load"], follow["drives/luff/load"]
    quaternion = follow["q"][:, 3:7]  # root_joint: x y z qx qy qz qw
    tilt = 2.0 * np.arcsin(np.linalg.norm(quaternion[:, :3], axis=1))
    return float(np.max(np.abs(load_r - load_f)) / np.max(np.abs(load_f))), float(np.max(tilt))


def test_rigid_equals_follow_on_stiff_supports_to_their_compliance(tmp_path: Path) -> None:
    """Slow luffing (0.4 rad over 1.6 s) on supports 1e4 times stiffer than the forest crane's: the held-rigid
    loads equal the followed ones to the supports' compliance. The followed platform tilts by ~1e-7 rad (W l / (k
    a^2)), which changes the boom's moment by about that fraction, and its accelerations are of the order of that
    tilt times the luffing's omega^2: the gap is a few 1e-7 of the load (1e-5 allowed, the forward run's own
    tolerance is rtol 1e-8). On the forest crane's soft supports the platform tilts 1e4 times more and the gap is
    ~1e4 times larger: what the tolerance measures is the compliance.

    The followed run's atol bounds its support forces' error by atol k: with four supports of k = 1.5e10 N/m, atol
    1e-10 m allows ~6 N of a 7850 N load (8e-4, round-off decides where in it a run lands), so the run takes
    atol = 1e-12 (0.06 N, 8e-6)."""
    stiff, stiff_tilt = _rigid_follow_gap(tmp_path, 1e4)
    soft, soft_tilt = _rigid_follow_gap(tmp_path, 1.0)
    assert stiff_tilt < 1e-6 and soft_tilt > 1e3 * stiff_tilt
    assert stiff < 1e-5
    assert soft > 1e3 * stiff


# ------------------------------------------------------------------------------------------------ consistency
ARM = _robot(
    '<link name="ground"/>', f'<link name="upper">{_inertial(30.0, "0.6 0 0.05", 1.5)}</link>',
    f'<link name="lower">{_inertial(12.0, "0.4 0.02 0", 0.4)}</link>',
    _joint("shoulder", "revolute", "ground", "upper", "0 1 0"),
    _joint("elbow", "revolute", "upper", "lower", "0 1 0.2", xyz="1.2 0 0"),
    '<crane:base link="ground" type="fixed"/>',
)
ARM_MOTION = """duration = 1.0
output_rate = 200.0
[initial]
mode = "explicit"
q = { shoulder = 0.3, elbow = -0.5 }
[drives.shoulder]
kind = "prescribed"
profile = [{ type = "cycloidal", t0 = 0.1, T = 0.7, delta = 1.2 }]
[drives.elbow]
kind = "prescribed"
profile = [{ type = "poly345", t0 = 0.0, T = 0.9, delta = -0.8 }]
"""


def test_inverse_then_forward_dynamics_reproduces_the_accelerations(tmp_path: Path) -> None:
    """The drive torques of a two-link arm's motion, fed to pinocchio's aba, give back the motion's accelerations."""
    scenario = _scenario(tmp_path, ARM, ARM_MOTION)
    loads = drive_loads(scenario, mode="rigid")
    system = build_system(scenario)
    model, data = system.model, system.model.createData()
    tau = np.zeros(model.nv)
    worst = 0.0
    for i in range(len(loads)):
        for drive in system.drives.prescribed:
            tau[drive.idx_v] = loads[f"drives/{drive.joint}/load"][i]
        acceleration = pin.aba(model, data, loads["q"][i], loads["v"][i], tau)
        worst = max(worst, float(np.max(np.abs(acceleration - loads["a"][i]))))
    assert np.max(np.abs(loads["a"])) > 1.0  # [rad/s^2]
    assert worst < 1e-9 * np.max(np.abs(loads["a"]))


CYLINDER_MASS, CYLINDER_COG = 600.0, 2.25  # [kg], [m] along the boom
PIVOT = np.array([0.4, 0.0, -1.9])  # barrel pivot in the column (world) frame [m]
EYE = np.array([1.3, 0.0, -0.3])  # rod eye on the boom, boom frame [m]
LUFF = 0.5  # [rad] about -y
CYLINDER = _robot(
    '<link name="column"/>', f'<link name="boom">{_inertial(CYLINDER_MASS, f"{CYLINDER_COG} 0 0", 10.0)}</link>',
    '<link name="barrel"/>', '<link name="rod"/>',
    _joint("luff", "revolute", "column", "boom", "0 -1 0"),
    _joint("pivot", "revolute", "column", "barrel", "0 -1 0", xyz=" ".join(map(str, PIVOT))),
    '<joint name="stroke" type="prismatic"><parent link="barrel"/><child link="rod"/><origin xyz="0.1 0 0"/>'
    '<axis xyz="1 0 0"/><limit lower="0" upper="3" effort="1" velocity="1"/></joint>',
    f'<crane:loop name="eye" type="planar" link_a="rod" xyz_a="1.5 0 0" link_b="boom" xyz_b="{" ".join(map(str, EYE))}"'
    ' axis="0 -1 0"/>',
    '<crane:base link="column" type="fixed"/>',
)


def _about_minus_y(angle: float) -> np.ndarray:
    return pin.AngleAxis(angle, np.array([0.0, -1.0, 0.0])).matrix()


def _luff_of_stroke(stroke: float) -> float:
    """The boom angle at which the pin-to-pin length 0.1 + stroke + 1.5 [m] reaches from the pivot to the eye."""
    return float(brentq(lambda luff: np.linalg.norm(_about_minus_y(luff) @ EYE - PIVOT) - 1.6 - stroke, 0.0, 1.2))


def test_cylinder_static_force_is_the_lever_arm_statics(tmp_path: Path) -> None:
    """A luffing cylinder (closed loop) holds a boom; a motion file holds the stroke still, 0.1 m longer than at
    the start: the loop puts the boom at the angle where the cylinder reaches, and the cylinder force F times the
    pivot's distance to the cylinder line balances the boom's weight moment m g x_CoG there."""
    reach = _about_minus_y(LUFF) @ EYE - PIVOT
    start, barrel = float(np.linalg.norm(reach)) - 1.6, float(np.arctan2(reach[2], reach[0]))  # barrel about -y
    text = f"""duration = 0.5
output_rate = 20.0
[initial]
mode = "explicit"
q = {{ luff = {LUFF} }}
guess = {{ pivot = {barrel + 0.05}, stroke = {start - 0.05} }}
[drives.stroke]
kind = "prescribed"
"""
    scenario = _scenario(tmp_path, CYLINDER, text)
    times = np.linspace(0.0, 0.5, 11)
    held = start + 0.1
    motion = read_motion(_motion_csv(tmp_path / "stroke.csv", times, {"stroke": np.full_like(times, held)}))
    loads = drive_loads(scenario, mode="rigid", motion=motion)
    luff = _luff_of_stroke(held)
    assert luff - LUFF > 0.05  # [rad]: the longer stroke raised the boom
    eye = _about_minus_y(luff) @ EYE
    cog = _about_minus_y(luff) @ np.array([CYLINDER_COG, 0.0, 0.0])
    line = (eye - PIVOT) / np.linalg.norm(eye - PIVOT)
    lever = np.cross(PIVOT, line)[1]  # [m] moment about the boom pivot (origin) of a unit push along the line
    push = -np.cross(cog, np.array([0.0, 0.0, -CYLINDER_MASS * GRAVITY]))[1] / lever  # [N]
    assert abs(push) > 1e4
    np.testing.assert_allclose(loads["joints/luff/position"], luff, rtol=1e-9)
    np.testing.assert_allclose(loads["drives/stroke/load"], push, rtol=1e-9)


# ------------------------------------------------------------------------------------------------ friction
SIGMA0, SIGMA1, SIGMA2, V_S, MU_K, MU_S = 1e5, 5.0, 3.0, 5e-3, 0.10, 0.25  # [1/m], [s/m], [N s/m], [m/s], [-], [-]
SLIDER_MASS = 1000.0  # [kg]


def _slider(friction_set: str, velocity: float) -> tuple[str, str]:
    """A mass sliding along x on a guide at constant speed (prescribed linear profile): URDF and scenario."""
    urdf = _robot(
        '<link name="ground"/>', f'<link name="slider">{_inertial(SLIDER_MASS, "0 0 0", 1.0)}</link>',
        _joint("j", "prismatic", "ground", "slider", "1 0 0"), '<crane:base link="ground" type="fixed"/>',
        f'<crane:friction joint="j" sigma0="{SIGMA0!r}" sigma1="{SIGMA1!r}" sigma2="{SIGMA2!r}" alpha="2" '
        f'v_s="{V_S!r}"><crane:coefficients set="set1" mu_k="{MU_K!r}" mu_s="{MU_S!r}"/>'
        '<crane:guide length="0.5"/></crane:friction>',
    )
    text = f"""duration = 0.3
output_rate = 1000.0
friction_set = "{friction_set}"
[initial]
mode = "explicit"
[drives.j]
kind = "prescribed"
profile = [{{ type = "linear", t0 = 0.0, rate = {velocity!r} }}]
"""
    return urdf, text


@pytest.mark.parametrize("velocity", [-0.02, 0.003, 0.05])
def test_friction_raises_the_load_at_steady_sliding_by_the_lugre_steady_state(tmp_path: Path,
                                                                               velocity: float) -> None:
    """At steady sliding the bristles integrated along the motion reach z = g(v) sign(v) / sigma0, and the drive
    carries F = N g(v) sign(v) + sigma2 v more than without friction (docs/friction.md), N = m g on the guide."""
    loads = {}
    for friction_set in ("set1", "none"):
        urdf, text = _slider(friction_set, velocity)
        loads[friction_set] = drive_loads(_scenario(tmp_path, urdf, text, name=f"slider-{friction_set}"), mode="rigid")
    g = MU_K + (MU_S - MU_K) * math.exp(-((velocity / V_S) ** 2))
    force = SLIDER_MASS * GRAVITY * g * math.copysign(1.0, velocity) + SIGMA2 * velocity  # [N]
    with_friction, without = loads["set1"], loads["none"]
    assert with_friction["lugre/z"][-1, 0] == pytest.approx(g * math.copysign(1.0, velocity) / SIGMA0, rel=1e-9)
    assert with_friction["joints/j/normal_force"][-1] == pytest.approx(SLIDER_MASS * GRAVITY, rel=1e-9)
    assert without["drives/j/load"][-1] == pytest.approx(0.0, abs=1e-9)  # no inertia at constant speed
    assert with_friction["drives/j/load"][-1] - without["drives/j/load"][-1] == pytest.approx(force, rel=1e-9)


# ------------------------------------------------------------------------------------------------ the spline
@pytest.mark.parametrize(("order", "smooth"), [(5, 0.0), (5, 1e-3), (3, 0.0), (3, 1e-2)])
def test_spline_derivatives_are_exact_on_a_polynomial(order: int, smooth: float) -> None:
    """q = sum c_k t^k of degree = the spline's order: position, velocity and acceleration are reproduced to
    rounding, with or without smoothing (a polynomial has a zero residual without interior knots)."""
    coefficients = np.array([0.3, -1.1, 0.8, 0.25, -0.12, 0.02])[: order + 1]  # [rad], c_0 ... c_k
    times = np.linspace(0.5, 4.5, 81)
    power = np.polynomial.Polynomial(coefficients)
    spline = smoothing_spline(times, power(times), smooth=smooth, order=order)
    segment = SplineSegment(spline=spline, base=0.3, start=float(times[0]), stop=float(times[-1]))
    grid = np.linspace(0.5, 4.5, 397)
    value, velocity, acceleration = segment.evaluate(grid)
    scale = np.max(np.abs(power.deriv(2)(grid)))
    np.testing.assert_allclose(value + 0.3, power(grid), rtol=0, atol=1e-10 * np.max(np.abs(power(grid))))
    np.testing.assert_allclose(velocity, power.deriv(1)(grid), rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(acceleration, power.deriv(2)(grid), rtol=0, atol=1e-8 * scale)
    for t in (0.5, 1.37, 3.999, 4.5):  # the scalar path of the integrators, by Horner's rule
        f, df, ddf = segment(t)
        assert f + 0.3 == pytest.approx(power(t), rel=1e-10)
        assert df == pytest.approx(power.deriv(1)(t), rel=1e-9, abs=1e-9 * scale)
        assert ddf == pytest.approx(power.deriv(2)(t), rel=1e-8, abs=1e-8 * scale)
    assert segment(5.0) == (pytest.approx(power(4.5) - 0.3), 0.0, 0.0)  # held after the last sample


def test_smoothing_a_noisy_measured_cycloid_recovers_its_acceleration() -> None:
    """A cycloidal lift (0.25 rad over 3 s) sampled at 1 kHz with encoder noise of r.m.s. sigma = 1e-4 rad: with
    --smooth sigma the spline stays sigma from the samples (FITPACK's bound, to its 1e-3 tolerance) and its
    acceleration is the cycloid's to 2 % of the peak; the interpolating spline (sigma = 0) differentiates the noise
    into accelerations a thousand times the motion's."""
    times = np.arange(0.0, 4.0005, 1e-3)
    phase = np.clip((times - 0.5) / 3.0, 0.0, 1.0)
    exact = 0.25 * (phase - np.sin(2 * np.pi * phase) / (2 * np.pi))  # [rad]
    acceleration = 0.25 * 2 * np.pi * np.sin(2 * np.pi * phase) / 3.0**2  # [rad/s^2]
    sigma = 1e-4
    samples = exact + sigma * np.random.default_rng(1).standard_normal(len(times))
    inside = (times > 0.7) & (times < 3.3)  # the cycloid's jerk jumps at its ends
    peak = np.max(np.abs(acceleration))
    smoothed = smoothing_spline(times, samples, smooth=sigma, order=5)
    assert np.sqrt(np.mean((smoothed(times) - samples) ** 2)) == pytest.approx(sigma, rel=2e-3)
    assert np.max(np.abs(smoothed(times, 2) - acceleration)[inside]) < 0.02 * peak
    interpolated = smoothing_spline(times, samples, smooth=0.0, order=5)
    assert np.max(np.abs(interpolated(times) - samples)) < 1e-12
    assert np.max(np.abs(interpolated(times, 2) - acceleration)[inside]) > 1e3 * peak


# ------------------------------------------------------------------------------------------------ bad input
def _one_line(capsys: pytest.CaptureFixture[str], argv: list[str], *parts: str) -> None:
    code = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1, err
    for part in parts:
        assert part in err[0], (part, err[0])


def test_bad_input_is_one_line_and_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scenario = tmp_path / "boom.toml"
    (tmp_path / "boom.urdf").write_text(BOOM, encoding="utf-8")
    scenario.write_text('model = "boom.urdf"\n' + HELD, encoding="utf-8")
    out = str(tmp_path / "out.h5")

    def motion(name: str, text: str) -> str:
        (tmp_path / name).write_text(text, encoding="utf-8")
        return str(tmp_path / name)

    base = ["loads", str(scenario), "-o", out, "--motion"]
    _one_line(capsys, [*base, str(tmp_path / "missing.csv")], "missing.csv", "not found")
    _one_line(capsys, [*base, motion("unknown.csv", "time,luff,jib\n0,0,0\n1,0,0\n2,0,0\n3,0,0\n4,0,0\n5,0,0\n")],
              "unknown.csv", "column 'jib'", "not a driven joint")
    _one_line(capsys, [*base, motion("none.csv", "time,other\n0,0\n")], "none.csv", "column 'other'")
    _one_line(capsys, [*base, motion("nan.csv", "time,luff\n0,0\n0.1,nan\n0.2,0\n0.3,0\n0.4,0\n0.5,0\n")],
              "nan.csv", "line 3", "'luff'", "not finite")
    _one_line(capsys, [*base, motion("back.csv", "time,luff\n0,0\n0.2,0\n0.1,0\n0.3,0\n0.4,0\n0.5,0\n")],
              "back.csv", "line 4", "column 'time': 0.1 does not increase (previous 0.2)")
    _one_line(capsys, [*base, motion("few.csv", "time,luff\n0,0\n0.1,0\n0.2,0\n")], "few.csv", "3 samples",
              "degree 5 needs at least 6")
    _one_line(capsys, [*base, motion("text.csv", "time,luff\n0,zero\n")], "text.csv", "line 2", "'zero'")
    _one_line(capsys, ["loads", "--from", str(tmp_path / "none.h5"), "-o", out], "none.h5", "no such file")
    bare = tmp_path / "bare.h5"
    Results({"time": np.arange(3.0), "drives/luff/load": np.zeros(3)},
            {"scenario": f'model = "{tmp_path / "boom.urdf"}"\n{HELD}'}).write(bare)
    _one_line(capsys, ["loads", "--from", str(bare), "-o", out], "bare.h5", "dataset 'q': missing")
    _one_line(capsys, ["loads", "--from", str(bare), "--rigid", "-o", out], "--from takes")
    other = tmp_path / "other.h5"  # the boom's scenario with the arrays of a two-joint model
    Results({"time": np.arange(3.0), "q": np.zeros((3, 2)), "v": np.zeros((3, 2)), "a": np.zeros((3, 2))},
            {"scenario": f'model = "{tmp_path / "boom.urdf"}"\n{HELD}'}).write(other)
    _one_line(capsys, ["loads", "--from", str(other), "-o", out], "other.h5", "dataset 'q'", "another model")
    assert not Path(out).exists()
