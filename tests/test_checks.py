"""Plain-value checks (crane_pin.checks): the run's size, the step limits, the tolerance floor, the payload's mass."""

from __future__ import annotations

import numpy as np

from crane_pin.checks import (
    MAX_SAMPLES,
    MAX_STEPS,
    RTOL_FLOOR,
    mass_ratio_problem,
    output_grid_problem,
    rtol_problem,
    size_text,
    step_count_problem,
)


def test_the_output_grid_of_a_normal_run_passes_and_its_edges_hold() -> None:
    assert output_grid_problem(20.0, 1000.0) is None
    assert output_grid_problem(0.001, 1000.0) is None  # one period: the two ends are sampled
    assert output_grid_problem(1.0, MAX_SAMPLES - 1.0) is None  # exactly MAX_SAMPLES samples
    assert output_grid_problem(1.0, float(MAX_SAMPLES)) is not None


def test_an_output_grid_too_large_names_the_count_and_the_memory() -> None:
    problem = output_grid_problem(1e7, 1000.0)
    assert problem is not None and problem.startswith("1e+10 output samples, more than 1e8")
    assert "80 GB of memory" in problem
    overflow = output_grid_problem(1e300, 1e12)  # duration x rate overflows to inf
    assert overflow is not None and overflow.startswith("more than 1e308 output samples")


def test_an_output_period_longer_than_the_run_names_the_period() -> None:
    problem = output_grid_problem(20.0, 0.04)
    assert problem is not None and "1/output_rate = 25 s is longer than the run" in problem
    assert "at least 0.05 Hz" in problem


def test_a_step_count_beyond_the_limit_is_refused() -> None:
    assert step_count_problem(20.0, 1e-5) is None  # the seed's rk4: 2e6 steps
    assert step_count_problem(20.0, 20.0 / MAX_STEPS) is None
    problem = step_count_problem(20.0, 1e-300)
    assert problem is not None and problem.startswith("2e+301 steps over 20 s, more than 1e9")
    assert step_count_problem(1e300, 1e-300) is not None  # 1e600 steps: inf


def test_the_rtol_floor_is_100_machine_epsilons() -> None:
    assert RTOL_FLOOR == 100.0 * np.finfo(float).eps
    assert rtol_problem(RTOL_FLOOR) is None and rtol_problem(1e-10) is None
    assert rtol_problem(1e-300) is not None


def test_a_payload_a_million_times_the_crane_is_refused() -> None:
    assert mass_ratio_problem(5000.0, 11905.0) is None
    assert mass_ratio_problem(1e6 * 11905.0, 11905.0) is None
    problem = mass_ratio_problem(1e30, 11905.0)
    assert problem is not None and problem.startswith("8.4e+25 times the crane's own mass (11905 kg)")


def test_sizes_read_in_decimal_units() -> None:
    assert size_text(512) == "512 B"
    assert size_text(4.1e9) == "4.1 GB"
    assert size_text(float("inf")) == "more than 1e308 B"
