"""URDF <dynamics> damping and Coulomb friction, joint limits during a run, the planar cut's assembly check, free
bodies that turn through several turns, and the solver's message naming the state that drove the step size down."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from conftest import STANDARD_GRAVITY, CaseWriter, pendulum_urdf
from test_loops import SLIDER_CRANK, SLIDER_SCENARIO

from crane_pin.cli import main
from crane_pin.errors import ScenarioError, SolverError
from crane_pin.integrators import ScipyStepper
from crane_pin.simulate import SimulationInterrupted, build_system, simulate

DRIVEN = """model = "model.urdf"
duration = 1.0
output_rate = 100.0
friction_set = "{friction_set}"
[initial]
mode = "explicit"
[drives.swing]
kind = "prescribed"
profile = [{{ type = "linear", t0 = 0.0, rate = {rate!r} }}]
[solver]
method = "radau"
rtol = 1e-9
atol = 1e-11
"""


def _with_dynamics(urdf: str, damping: float, friction: float) -> str:
    dynamics = f'<dynamics damping="{damping}" friction="{friction}"/>'
    return urdf.replace('<axis xyz="0 1 0"/>', f'<axis xyz="0 1 0"/>{dynamics}')


def test_urdf_damping_and_coulomb_friction_load_a_turning_drive(write_case: CaseWriter) -> None:
    """A balanced wheel (CoG on the axis) turned at 0.8 rad/s: the drive delivers c w + F_c (viscous plus sliding
    Coulomb friction), and the dissipated power is the drive's."""
    damping, friction, rate = 3.0, 5.0, 0.8
    urdf = _with_dynamics(pendulum_urdf(mass=2.0, com=0.0, inertia=0.1), damping, friction)
    scenario = write_case(urdf, DRIVEN.format(friction_set="set", rate=rate))
    results = simulate(scenario)
    late = results.time > 0.5  # past the bristles' breakaway
    np.testing.assert_allclose(results["drives/swing/load"][late], damping * rate + friction, rtol=1e-6)
    np.testing.assert_allclose(results["joints/swing/normal_force"], friction, rtol=1e-12)  # constant N = F_c
    work, dissipated, elastic = (results["energy/drive_work"], results["energy/dissipated"],
                                 results["energy/elastic"])
    # at constant speed the drive's work goes into the dampers, the sliding and the bristles' deflection
    assert dissipated[-1] + elastic[-1] - elastic[0] == pytest.approx(work[-1], rel=1e-6)


def test_friction_set_none_switches_the_urdf_coulomb_friction_off(write_case: CaseWriter) -> None:
    urdf = _with_dynamics(pendulum_urdf(mass=2.0, com=0.0, inertia=0.1), 3.0, 5.0)
    results = simulate(write_case(urdf, DRIVEN.format(friction_set="none", rate=0.8)))
    np.testing.assert_allclose(results["drives/swing/load"][results.time > 0.0], 3.0 * 0.8, rtol=1e-9)


def test_urdf_coulomb_friction_holds_a_pendulum_below_breakaway(write_case: CaseWriter) -> None:
    """Released at 0.3 rad with F_c above m g c sin(0.3): static friction holds it (pre-sliding only)."""
    mass, com = 2.0, 0.5
    holding = 1.2 * mass * STANDARD_GRAVITY * com * math.sin(0.3)
    urdf = _with_dynamics(pendulum_urdf(mass=mass, com=com, inertia=0.01), 0.0, holding)
    text = DRIVEN.format(friction_set="set", rate=0.0).split("[drives.swing]")[0]
    text = text.replace('mode = "explicit"', 'mode = "explicit"\nq = { swing = 0.3 }')
    results = simulate(write_case(urdf, text + '[solver]\nmethod = "radau"\nrtol = 1e-9\natol = 1e-11\n'))
    assert np.max(np.abs(results["joints/swing/position"] - 0.3)) < 1e-3  # the bristle deflection: ~1e-4 rad


def test_a_crane_friction_tag_takes_precedence_over_the_urdf_coulomb_friction(write_case: CaseWriter) -> None:
    urdf = _with_dynamics(pendulum_urdf(mass=1.0, com=0.5, inertia=0.01), 0.0, 50.0).replace(
        "</robot>",
        '<crane:friction joint="swing" model="lugre" sigma0="1e5" sigma1="5" sigma2="0" alpha="2" v_s="0.005">'
        '<crane:coefficients set="s" mu_k="0.1" mu_s="0.15"/>'
        '<crane:journal a="0.1" a_A="0.02" a_B="0.02" d_A="0.04" d_B="0.04" d_C="0.05"/></crane:friction></robot>',
    )
    text = 'model = "model.urdf"\nduration = 0.1\nfriction_set = "s"\n[initial]\nmode = "explicit"\n'
    scenario = write_case(urdf, text)
    system = build_system(scenario)
    assert system.friction.n == 1
    assert system.friction.joints[0].mu_k == 0.1 and system.friction.joints[0].preload == 0.0


def test_a_joint_that_reaches_its_limit_stops_the_run_by_name(write_case: CaseWriter, tmp_path: Path,
                                                            capsys: pytest.CaptureFixture[str]) -> None:
    """A pendulum released at 0.4 rad swings to -0.4 rad; with limits [-0.3, 1] it reaches the lower one at the
    time of the free swing, acos-law: theta(t) = 0.4 cos(w t) for small angles (here located, not approximated)."""
    urdf = pendulum_urdf(mass=1.0, com=0.5, inertia=0.0).replace('lower="-10" upper="10"', 'lower="-0.3" upper="1"')
    text = ('model = "model.urdf"\nduration = 2.0\noutput_rate = 1000.0\n[initial]\nmode = "explicit"\n'
            'q = { swing = 0.4 }\n[solver]\nmethod = "dop853"\nrtol = 1e-10\natol = 1e-12\n')
    scenario = write_case(urdf, text)
    with pytest.raises(SimulationInterrupted) as stop:
        simulate(scenario)
    message = str(stop.value)
    assert "joint 'swing' reached its lower limit -0.3" in message
    partial = stop.value.results
    assert partial["joints/swing/position"].min() >= -0.3 - 1e-6
    # the same free swing without the limit passes -0.3 rad at the located time
    free = simulate(write_case(pendulum_urdf(mass=1.0, com=0.5, inertia=0.0), text))
    theta, t = free["joints/swing/position"], free.time
    k = int(np.flatnonzero(theta < -0.3)[0])
    t_cross = t[k - 1] + (-0.3 - theta[k - 1]) / (theta[k] - theta[k - 1]) * (t[k] - t[k - 1])
    located = float(message.split("t=")[1].split(" s")[0])
    assert located == pytest.approx(t_cross, abs=1e-5)
    assert scenario.path is not None
    code = main(["simulate", str(scenario.path), "--no-progress", "-o", str(tmp_path / "limit.h5")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and "reached its lower limit" in err[-1]


def test_a_planar_cut_with_an_out_of_plane_gap_is_refused(write_case: CaseWriter) -> None:
    """The planar cut's rows are in-plane; the out-of-plane distance must be closed too, at the assembly."""
    urdf = SLIDER_CRANK.replace("{kind}", "planar").replace('link_b="slider" xyz_b="0 0 0"',
                                                              'link_b="slider" xyz_b="0 0.3 0"')
    with pytest.raises(ScenarioError, match=r"<crane:loop name='wrist'> \(planar cut\).*out-of-plane gap 0.3"):
        build_system(write_case(urdf, SLIDER_SCENARIO))


def test_a_free_body_spins_through_several_turns(write_case: CaseWriter) -> None:
    """A torque-free body spinning at 3 rad/s about its axis of largest inertia, tilted, for 12 s (about 6 turns):
    its angular momentum in the world stays constant to 1e-8, through the renewed charts of its rotation."""
    urdf = """<robot name="free_body" xmlns:crane="https://crane-pin.org/urdf">
  <crane:base link="body" type="floating"/>
  <link name="body"><inertial><origin xyz="0 0 0"/><mass value="5"/>
    <inertia ixx="1" iyy="2" izz="3" ixy="0" ixz="0" iyz="0"/></inertial></link>
</robot>"""
    text = ('model = "model.urdf"\nduration = 12.0\noutput_rate = 50.0\ngravity = [0.0, 0.0, 0.0]\n[initial]\n'
            'mode = "explicit"\n[solver]\nmethod = "dop853"\nrtol = 1e-12\natol = 1e-14\n')
    scenario = write_case(urdf, text)
    system = build_system(scenario)
    x0 = system.initial_state()
    x0[system.layout.v] = [0.2, 0.0, 0.1, 0.05, 0.02, 3.0]  # body-frame twist: a spin with a small wobble
    results = simulate(scenario, x0=x0)
    assert results.attrs["solver_stats"]["restarts"] >= 5  # once a turn (|theta| = pi): the chart was renewed
    quaternion, twist = results["q"][:, 3:7], results["v"]
    x, y, z, w = quaternion.T
    rotation = np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], 1)
    momentum = np.einsum("nij,j,nj->ni", rotation, np.array([1.0, 2.0, 3.0]), twist[:, 3:])
    drift = np.linalg.norm(momentum - momentum[0], axis=1)
    assert np.max(drift) < 1e-8 * np.linalg.norm(momentum[0])


def test_a_failed_step_names_the_fastest_state() -> None:
    """x0' = x0^2 blows up at t = 1: the failure message names x0, not the quiet x1."""
    stepper = ScipyStepper(lambda t, x: np.array([x[0] ** 2, 1.0]), 0.0, np.array([1.0, 0.0]), 2.0, "dopri",
                           rtol=1e-8, atol=1e-10, names=["dq[boom]", "v[quiet]"])
    with pytest.raises(SolverError, match=r"fastest state: dq\[boom\]"):
        while stepper.t < 2.0:
            stepper.step()
