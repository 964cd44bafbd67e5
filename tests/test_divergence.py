"""RK4's stability limit (crane_pin.divergence): the published edges of its stability region, and a pendulum whose
small-angle mode sets it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import STANDARD_GRAVITY, CaseWriter, pendulum_urdf

from crane_pin.divergence import rk4_amplification, rk4_diagnosis, rk4_stable_step
from crane_pin.simulate import build_system, initial_state

REAL_AXIS_EDGE = 2.785293563405282  # |z| where RK4's region meets the negative real axis (Hairer & Wanner IV.2)
IMAGINARY_EDGE = 2.0 * math.sqrt(2.0)  # |R(iy)|^2 = 1 - y^6/72 + y^8/576 = 1 at y = 2 sqrt(2)
RESOLUTION = 1e-4 / IMAGINARY_EDGE  # relative: the ray is scanned in steps of |z| = 1e-4


def test_the_amplification_on_the_imaginary_axis_is_the_closed_form() -> None:
    y = np.linspace(0.0, 3.0, 31)
    assert rk4_amplification(1j * y) ** 2 == pytest.approx(1.0 - y**6 / 72.0 + y**8 / 576.0, rel=1e-12)


@pytest.mark.parametrize(("direction", "edge"), [(-1.0, REAL_AXIS_EDGE), (1j, IMAGINARY_EDGE)])
def test_the_stable_step_of_one_mode_is_the_edge_of_the_region(direction: complex, edge: float) -> None:
    rate = 46.8  # [1/s]
    step, mode = rk4_stable_step(np.array([direction * rate, np.conj(direction) * rate, 0.0]))
    assert mode is not None and abs(mode) == pytest.approx(rate)
    assert step == pytest.approx(edge / rate, rel=RESOLUTION)
    assert step <= edge / rate  # on the stable side


def test_the_fastest_mode_sets_the_step_and_growing_modes_set_none() -> None:
    """A mode that grows by itself (Re lambda > 0) is no step's fault; a rigid mode (0) limits nothing."""
    step, mode = rk4_stable_step(np.array([3j, -3j, 40j, -40j, 0.7, 0.0]))
    assert mode is not None and abs(mode) == pytest.approx(40.0)
    assert step == pytest.approx(IMAGINARY_EDGE / 40.0, rel=RESOLUTION)
    assert rk4_stable_step(np.array([0.7, 0.0])) == (math.inf, None)


def test_the_diagnosis_of_a_pendulum_names_its_mode_and_its_limit(write_case: CaseWriter) -> None:
    """Small swings of a pendulum: lambda = +- i omega, omega^2 = m g c / (I + m c^2); RK4 is stable for
    dt <= 2 sqrt(2) / omega. Above it the diagnosis says so; below it there is none."""
    mass, com, inertia = 2.0, 1.0, 0.01  # [kg], [m], [kg m^2]
    scenario = write_case(pendulum_urdf(mass=mass, com=com, inertia=inertia),
                          'model = "model.urdf"\nduration = 1.0\nfriction_set = "none"\n', name="pendulum")
    system = build_system(scenario)
    x0, _ = initial_state(system)
    omega = math.sqrt(mass * STANDARD_GRAVITY * com / (inertia + mass * com**2))  # [rad/s]
    limit = IMAGINARY_EDGE / omega
    assert rk4_diagnosis(system, 0.0, x0, 0.99 * limit) is None
    text = rk4_diagnosis(system, 0.0, x0, 1.01 * limit)
    assert text is not None and text.startswith(f"rk4 diverged: dt={1.01 * limit:g} s is above its stability limit")
    assert f"{limit:.3g} s" in text and f"{omega / (2 * math.pi):.3g} Hz" in text
