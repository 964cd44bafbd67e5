"""Drive profiles: analytic values, derivatives against finite differences, rest-to-rest ends, tables, validation."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from crane_pin.errors import ScenarioError
from crane_pin.profiles import (
    Cycloidal,
    Hold,
    Linear,
    Poly345,
    Profile,
    Segment,
    Step,
    Table,
    parse_segments,
)

CYCLOIDAL = Cycloidal(t0=1.0, T=3.0, delta=0.25)
POLY345 = Poly345(t0=10.0, T=4.0, delta=-1.2)
LINEAR = Linear(t0=2.0, rate=0.3)
STEP = Step(t0=5.0, delta=1500.0)
TIMES = (0.5, 1.0, 1.7, 2.5, 3.9, 4.0, 6.0, 10.0, 11.3, 12.0, 13.99, 14.0, 15.0)


def cubic(t: np.ndarray | float) -> np.ndarray | float:
    return 0.5 - 0.2 * t + 0.3 * t**2 - 0.05 * t**3


def cubic_table(interpolation: str) -> Table:
    times = tuple(float(t) for t in np.linspace(0.0, 4.0, 9))
    return Table(Path("cubic.csv"), interpolation, times, tuple(float(cubic(t)) for t in times))


def test_cycloidal_analytic_values() -> None:
    # s = 0.5: value delta/2, velocity 2 delta/T, acceleration 0
    value, velocity, acceleration = CYCLOIDAL(2.5)
    assert value == pytest.approx(0.125, rel=1e-15)
    assert velocity == pytest.approx(2 * 0.25 / 3.0, rel=1e-15)
    assert acceleration == pytest.approx(0.0, abs=1e-15)
    # s = 0.25: value delta (1/4 - 1/(2 pi)), velocity delta/T, acceleration 2 pi delta/T^2
    value, velocity, acceleration = CYCLOIDAL(1.75)
    assert value == pytest.approx(0.25 * (0.25 - 1 / (2 * math.pi)), rel=1e-14)
    assert velocity == pytest.approx(0.25 / 3.0, rel=1e-14)
    assert acceleration == pytest.approx(2 * math.pi * 0.25 / 9.0, rel=1e-14)


def test_poly345_analytic_values() -> None:
    # s = 0.5: g = 1/2, g' = 30/16, g'' = 0; s = 0.25: g = 10/64 - 15/256 + 6/1024, g'' = 60 * 0.25 * 0.75 * 0.5
    value, velocity, acceleration = POLY345(12.0)
    assert value == pytest.approx(-0.6, rel=1e-15)
    assert velocity == pytest.approx(-1.2 * 30.0 / 16.0 / 4.0, rel=1e-15)
    assert acceleration == pytest.approx(0.0, abs=1e-15)
    value, velocity, acceleration = POLY345(11.0)
    assert value == pytest.approx(-1.2 * (10 / 64 - 15 / 256 + 6 / 1024), rel=1e-14)
    assert velocity == pytest.approx(-1.2 * 30 * 0.25**2 * 0.75**2 / 4.0, rel=1e-14)
    assert acceleration == pytest.approx(-1.2 * 60 * 0.25 * 0.75 * 0.5 / 16.0, rel=1e-14)


def test_linear_and_step_values() -> None:
    assert LINEAR(1.0) == (0.0, 0.0, 0.0)
    assert LINEAR(2.0) == (0.0, 0.0, 0.0)
    assert LINEAR(4.5) == pytest.approx((0.75, 0.3, 0.0), rel=1e-15)
    assert STEP(4.999) == (0.0, 0.0, 0.0)
    assert STEP(5.0) == (1500.0, 0.0, 0.0)
    assert STEP(100.0) == (1500.0, 0.0, 0.0)
    assert Hold()(3.0) == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("ramp", [CYCLOIDAL, POLY345, Cycloidal(t0=-2.0, T=0.5, delta=3.0)])
def test_ramps_rest_to_rest_and_exact_delta(ramp: Cycloidal | Poly345) -> None:
    t0, t1 = ramp.t0, ramp.t0 + ramp.T
    assert ramp(t0) == (0.0, 0.0, 0.0)
    assert ramp(t1) == (ramp.delta, 0.0, 0.0)
    assert ramp(t1 + 7.0) == (ramp.delta, 0.0, 0.0)
    # approaching the ends from inside, velocity ~ s^2 and acceleration ~ s: they vanish continuously
    eps = 1e-6 * ramp.T
    for t in (t0 + eps, t1 - eps):
        _, velocity, acceleration = ramp(t)
        assert abs(velocity) < 1e-9 * abs(ramp.delta) / ramp.T
        assert abs(acceleration) < 1e-4 * abs(ramp.delta) / ramp.T**2


@pytest.mark.parametrize(
    "segment",
    [CYCLOIDAL, POLY345, LINEAR, cubic_table("cubic"), cubic_table("linear")],
    ids=["cycloidal", "poly345", "linear", "table-cubic", "table-linear"],
)
def test_derivatives_match_central_differences(segment: Segment) -> None:
    h = 1e-5
    rng = np.random.default_rng(7)
    starts = {Cycloidal: (1.0, 4.0), Poly345: (10.0, 14.0), Linear: (2.0, 9.0), Table: (0.0, 4.0)}
    lo, hi = starts[type(segment)]
    for t in rng.uniform(lo + 0.01, hi - 0.01, 20):
        near_knot = isinstance(segment, Table) and min(abs(t - k) for k in segment.times) < 2 * h
        if near_knot and segment.interpolation == "linear":  # type: ignore[attr-defined]
            continue  # a knot of the piecewise-linear table: the velocity jumps there
        value, velocity, acceleration = segment(float(t))
        plus, minus = segment(float(t + h)), segment(float(t - h))
        scale_v = max(abs(velocity), 1e-3)
        assert (plus[0] - minus[0]) / (2 * h) == pytest.approx(velocity, rel=1e-6, abs=1e-6 * scale_v)
        scale_a = max(abs(acceleration), 1e-3)
        assert (plus[1] - minus[1]) / (2 * h) == pytest.approx(acceleration, rel=1e-6, abs=1e-6 * scale_a)


def test_sum_of_segments_adds_to_the_start_value() -> None:
    profile = Profile((CYCLOIDAL, Hold(), LINEAR), start=0.35)
    for t in TIMES:
        a, b = CYCLOIDAL(t), LINEAR(t)
        assert profile(t) == (0.35 + a[0] + b[0], a[1] + b[1], a[2] + b[2])
    assert Profile((CYCLOIDAL,), start=0.35)(4.0) == (0.6, 0.0, 0.0)
    assert Profile((), start=-0.9)(123.0) == (-0.9, 0.0, 0.0)


def test_table_cubic_reproduces_a_cubic_polynomial() -> None:
    # the not-a-knot spline through samples of a cubic is that cubic, up to the ends of the table
    table = cubic_table("cubic")
    t = np.linspace(0.0, 4.0, 101)
    value, velocity, acceleration = table.evaluate(t)
    np.testing.assert_allclose(value, cubic(t), rtol=0, atol=1e-13)
    np.testing.assert_allclose(velocity, -0.2 + 0.6 * t - 0.15 * t**2, rtol=0, atol=1e-12)
    np.testing.assert_allclose(acceleration, 0.6 - 0.3 * t, rtol=0, atol=1e-12)
    # held outside the table: first/last value, at rest
    assert table(-1.0) == (table.values[0], 0.0, 0.0)
    assert table(5.0) == (table.values[-1], 0.0, 0.0)


def test_table_linear_is_piecewise_linear() -> None:
    table = Table(Path("ramp.csv"), "linear", (0.0, 1.0, 3.0), (0.0, 2.0, 1.0))
    assert table(0.5) == pytest.approx((1.0, 2.0, 0.0), rel=1e-15)
    assert table(2.0) == pytest.approx((1.5, -0.5, 0.0), rel=1e-15)
    assert table(1.0) == pytest.approx((2.0, -0.5, 0.0), rel=1e-15)  # a knot takes the slope that follows it
    assert table(3.0) == pytest.approx((1.0, -0.5, 0.0), rel=1e-15)
    assert table(3.5) == (1.0, 0.0, 0.0)
    assert table(-0.5) == (0.0, 0.0, 0.0)


@pytest.mark.parametrize(
    "segment",
    [Hold(), CYCLOIDAL, POLY345, LINEAR, STEP, cubic_table("cubic"), cubic_table("linear")],
    ids=["hold", "cycloidal", "poly345", "linear", "step", "table-cubic", "table-linear"],
)
def test_evaluate_equals_call_elementwise(segment: Segment) -> None:
    t = np.concatenate([np.linspace(-1.0, 16.0, 341), np.array(TIMES), np.array([0.5, 4.0, 2.0, 5.0])])
    profile = Profile((segment,), start=0.2)
    arrays = profile.evaluate(t)
    for k, time in enumerate(t):
        expected = profile(float(time))
        for array, scalar in zip(arrays, expected, strict=True):
            assert array[k] == pytest.approx(scalar, rel=1e-14, abs=1e-15)
    assert all(array.shape == t.shape for array in arrays)


# ----------------------------------------------------------------------------------------------------- parsing
def parse(raw: list[dict], base_dir: Path = Path(".")) -> tuple[Segment, ...]:
    return parse_segments(raw, source="forest.toml", element="[drives.j2] profile", base_dir=base_dir)


def test_parse_builds_every_type(tmp_path: Path) -> None:
    (tmp_path / "lift.csv").write_text("time,value\n0,0\n1,0.5\n2,0.25\n")
    segments = parse(
        [
            {"type": "hold"},
            {"type": "cycloidal", "t0": 1, "T": 3, "delta": 0.25},
            {"type": "poly345", "t0": 10.0, "T": 4.0, "delta": -1.2},
            {"type": "linear", "t0": 2.0, "rate": 0.3},
            {"type": "step", "t0": 5.0, "delta": 1500.0},
            {"type": "table", "file": "lift.csv", "interpolation": "cubic"},
            {"type": "table", "file": "lift.csv"},
        ],
        tmp_path,
    )
    assert segments[:5] == (Hold(), CYCLOIDAL, POLY345, LINEAR, STEP)
    assert segments[5] == Table(tmp_path / "lift.csv", "cubic", (0.0, 1.0, 2.0), (0.0, 0.5, 0.25))
    assert segments[6] == Table(tmp_path / "lift.csv", "linear", (0.0, 1.0, 2.0), (0.0, 0.5, 0.25))


@pytest.mark.parametrize(
    ("raw", "message"),
    [
        ({"type": "cycloidal", "t0": 1.0, "T": -1.0, "delta": 0.25}, "profile[0].T=-1.0: must be > 0"),
        ({"type": "poly345", "t0": 1.0, "T": 0.0, "delta": 0.25}, "profile[0].T=0.0: must be > 0"),
        ({"type": "cycloidal", "t0": math.nan, "T": 1.0, "delta": 0.25}, "profile[0].t0=nan: must be finite"),
        ({"type": "linear", "t0": 1.0, "rate": math.inf}, "profile[0].rate=inf: must be finite"),
        ({"type": "step", "t0": "1", "delta": 2.0}, "profile[0].t0='1': must be a number"),
        ({"type": "step", "t0": True, "delta": 2.0}, "profile[0].t0=True: must be a number"),
        ({"type": "cycloidal", "t0": 1.0, "T": 1.0}, "profile[0]: missing key 'delta' for type 'cycloidal'"),
        ({"type": "hold", "t0": 1.0}, "profile[0].t0=1.0: unknown key for type 'hold' (allowed: none)"),
        (
            {"type": "step", "t0": 1.0, "delta": 2.0, "T": 1.0},
            "profile[0].T=1.0: unknown key for type 'step' (allowed: t0, delta)",
        ),
        ({"type": "ramp"}, "profile[0].type='ramp': must be one of hold, cycloidal, poly345, linear, step, table"),
        ({"t0": 1.0}, "profile[0]: missing key 'type'"),
        (
            {"type": "table", "file": "a.csv", "interpolation": "spline"},
            "profile[0].interpolation='spline': must be one of linear, cubic",
        ),
    ],
)
def test_parse_errors_name_file_element_key_and_value(raw: dict, message: str) -> None:
    with pytest.raises(ScenarioError) as info:
        parse([raw])
    text = str(info.value)
    assert text.startswith("forest.toml: [drives.j2] ")
    assert message in text
    assert "\n" not in text


def test_parse_error_names_the_segment_index() -> None:
    with pytest.raises(ScenarioError, match=r"^forest\.toml: \[drives\.j2\] profile\[1\]\.T=-1\.0: must be > 0$"):
        parse([{"type": "hold"}, {"type": "cycloidal", "t0": 1.0, "T": -1.0, "delta": 0.25}])
    with pytest.raises(ScenarioError, match=r"profile=3: must be a list of segment tables"):
        parse_segments(3, source="forest.toml", element="[drives.j2] profile", base_dir=Path("."))  # type: ignore[arg-type]
    with pytest.raises(ScenarioError, match=r"profile\[0\]='hold': must be a table"):
        parse(["hold"])  # type: ignore[list-item]


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "file not found: "),
        ("time,value\n0,0\n", "needs at least 2 rows 'time,value', has 1"),
        ("time,value\n0,0\n2,1\n1,2\n", "drive.csv line 4: time 1.0 does not increase (previous 2.0)"),
        ("time,value\n0,0\n0,1\n", "drive.csv line 3: time 0.0 does not increase (previous 0.0)"),
        ("0,0\n1,nan\n", "drive.csv line 2: '1,nan' is not finite"),
        ("time,value\n0,0\n1,x\n", "drive.csv line 3: expected 'time,value', got '1,x'"),
        ("0,0,1\n1,1,1\n2,2,2\n", "drive.csv line 2: expected 'time,value', got '1,1,1'"),
    ],
)
def test_table_file_errors(tmp_path: Path, content: str | None, message: str) -> None:
    if content is not None:
        (tmp_path / "drive.csv").write_text(content)
    with pytest.raises(ScenarioError) as info:
        parse([{"type": "table", "file": "drive.csv"}], tmp_path)
    assert str(info.value).startswith("forest.toml: [drives.j2] profile[0].file='drive.csv': ")
    assert message in str(info.value)


def test_table_file_comments_and_blank_lines_are_skipped(tmp_path: Path) -> None:
    (tmp_path / "drive.csv").write_text("# lift of j2 [rad]\ntime, value\n\n0.0, 0.0\n# mid\n2.0, 0.25\n")
    (segment,) = parse([{"type": "table", "file": "drive.csv"}], tmp_path)
    assert segment == Table(tmp_path / "drive.csv", "linear", (0.0, 2.0), (0.0, 0.25))
    assert segment(1.0) == (0.125, 0.125, 0.0)


# ------------------------------------------------------------------------------------- the compiled evaluation
def test_drives_batch_equals_each_profiles_own_values_and_independent_formulas() -> None:
    """k encoded profiles at b times in one kernel call (the drives' hot path): each entry equals the profile's own
    call to the bit, and the closed forms computed here with numpy and scipy (independent of the kernel)."""
    from scipy.interpolate import CubicSpline

    from crane_pin.dynamics.elements.drives import evaluate_profiles
    from crane_pin.profiles import profile_table

    spline_table = cubic_table("cubic")
    linear_table = Table(Path("ramp.csv"), "linear", (0.0, 1.0, 3.0), (0.0, 2.0, 1.0))
    profiles = [Profile((CYCLOIDAL, Hold(), LINEAR), start=0.35), Profile((POLY345, STEP), start=-1.0),
                Profile((spline_table,), start=0.1), Profile((linear_table,)), Profile(())]
    table = profile_table(profiles)
    assert table is not None and table.n_profiles == 5
    rng = np.random.default_rng(7)
    times = np.concatenate([rng.uniform(-1.0, 16.0, 300), np.array(TIMES), np.array([2.0, 2.0, 2.0, 3.0])])
    values = evaluate_profiles(profiles, times, table=table)
    assert values.shape == (3, len(times), 5)
    for i, t in enumerate(times.tolist()):
        for j, profile in enumerate(profiles):
            assert tuple(values[:, i, j]) == profile(t)
    # closed forms: cycloidal + linear, 3-4-5 + step, the tables by scipy's spline and numpy's interpolation
    s = np.clip((times - 1.0) / 3.0, 0.0, 1.0)
    inside = (times > 1.0) & (times < 4.0)
    after = times > 2.0
    expected = 0.35 + 0.25 * (s - np.sin(2 * np.pi * s) / (2 * np.pi)) + np.where(after, 0.3 * (times - 2.0), 0.0)
    np.testing.assert_allclose(values[0, :, 0], expected, rtol=0, atol=1e-15)
    rate = np.where(inside, 0.25 / 3.0 * (1 - np.cos(2 * np.pi * s)), 0.0) + np.where(after, 0.3, 0.0)
    np.testing.assert_allclose(values[1, :, 0], rate, rtol=0, atol=1e-15)
    u = np.clip((times - 10.0) / 4.0, 0.0, 1.0)
    poly = -1.0 - 1.2 * (10 * u**3 - 15 * u**4 + 6 * u**5) + np.where(times >= 5.0, 1500.0, 0.0)
    np.testing.assert_allclose(values[0, :, 1], poly, rtol=0, atol=1e-12)
    spline = CubicSpline(spline_table.times, spline_table.values, bc_type="not-a-knot")
    held = np.clip(times, spline_table.times[0], spline_table.times[-1])
    np.testing.assert_allclose(values[0, :, 2], 0.1 + spline(held), rtol=0, atol=1e-14)
    in_table = (times >= 0.0) & (times <= 4.0)
    np.testing.assert_allclose(values[1, :, 2], np.where(in_table, spline(held, 1), 0.0), rtol=0, atol=1e-13)
    np.testing.assert_allclose(values[0, :, 3], np.interp(times, (0.0, 1.0, 3.0), (0.0, 2.0, 1.0)), rtol=0,
                               atol=1e-15)
    assert (values[:, :, 4] == np.array([[0.0], [0.0], [0.0]])).all()
    # held: the same values at zero rates
    rest = evaluate_profiles(profiles, times, at_rest=True, table=table)
    assert (rest[0] == values[0]).all() and not rest[1:].any()


def test_profiles_that_compute_their_own_values_are_not_encoded() -> None:
    """A subclass that overrides the call (a controller's commanded profile) or a segment that is not encoded (a
    spline of a measured motion) keeps its own values: the drives call it, in Python."""
    from crane_pin.control.commanded import CommandedProfile
    from crane_pin.profiles import profile_table

    base = Profile((CYCLOIDAL,), start=0.35)
    commanded = CommandedProfile(base, "prescribed")
    assert profile_table([base]) is not None
    assert profile_table([base, commanded]) is None

    class Sine(Segment):
        type = "sine"

        def __call__(self, t: float) -> tuple[float, float, float]:
            return math.sin(t), math.cos(t), -math.sin(t)

        def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            return np.sin(t), np.cos(t), -np.sin(t)

    mixed = Profile((CYCLOIDAL, Sine()), start=1.0)
    assert profile_table([mixed]) is None
    assert mixed(2.0) == (1.0 + CYCLOIDAL(2.0)[0] + math.sin(2.0), CYCLOIDAL(2.0)[1] + math.cos(2.0),
                          CYCLOIDAL(2.0)[2] - math.sin(2.0))
