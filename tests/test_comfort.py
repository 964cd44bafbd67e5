"""ISO 2631-1 frequency weightings W_k, W_d and the seat evaluation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from crane_pin.comfort import (
    seat_comfort,
    sos_filter,
    weighted_acceleration,
    weighted_rms,
    weighting_gain,
    weighting_sos,
)

# ISO 2631-1:1997 Table 3, weighting factors at the nominal one-third-octave band frequencies (the table prints
# factor x 1000 to three significant digits). W_d at 10 Hz is left out: it is commonly transcribed as 0.212, which
# contradicts the standard's own filter definition (0.2017) and the 1/f trend of its neighbours (f W_d ~ 2.02).
# fmt: off
TABLE3_FREQ = [0.5, 0.63, 0.8, 1, 1.25, 1.6, 2, 2.5, 3.15, 4, 5, 6.3, 8, 10, 12.5, 16, 20, 25, 31.5, 40, 50, 63, 80]
TABLE3_WK = [0.418, 0.459, 0.477, 0.482, 0.484, 0.494, 0.531, 0.631, 0.804, 0.967, 1.039, 1.054, 1.036, 0.988,
             0.902, 0.768, 0.636, 0.513, 0.405, 0.314, 0.246, 0.186, 0.132]
TABLE3_WD = [0.853, 0.944, 0.992, 1.011, 1.008, 0.968, 0.890, 0.776, 0.642, 0.512, 0.409, 0.323, 0.253, None,
             0.161, 0.125, 0.100, 0.0800, 0.0632, 0.0494, 0.0388, 0.0295, 0.0211]
# fmt: on
FS = 1000.0  # [Hz]


def _last_digit(value: float) -> float:
    """One unit of the third significant digit of a tabulated value."""
    return 10.0 ** (math.floor(math.log10(value)) - 2)


@pytest.mark.parametrize(("weighting", "table"), [("k", TABLE3_WK), ("d", TABLE3_WD)])
def test_gain_reproduces_iso_2631_table_3(weighting: str, table: list[float | None]) -> None:
    # The table is the exact filter evaluated at the nominal frequencies and rounded to 3 digits; the largest
    # deviation is 0.70 of a unit in the last digit (W_k at 16 Hz: 0.7687 vs 0.768), so 0.75 of a unit bounds it.
    pairs = [(f, value) for f, value in zip(TABLE3_FREQ, table, strict=True) if value is not None]
    gains = weighting_gain(np.array([f for f, _ in pairs]), weighting)  # type: ignore[arg-type]
    for (f, value), gain in zip(pairs, gains, strict=True):
        assert abs(gain - value) <= 0.75 * _last_digit(value), (weighting, f, gain, value)
    assert len(pairs) >= 22


def test_gain_at_characteristic_points() -> None:
    # W_k peaks at 1.054 near 6.3 Hz (Table 3); W_d is about 1 near 1 Hz and falls as f3/f above the a-v transition
    assert weighting_gain(6.3, "k") == pytest.approx(1.0544, abs=1e-4)
    assert weighting_gain(1.0, "d") == pytest.approx(1.0110, abs=1e-4)
    f = np.array([10.0, 12.5, 16.0, 20.0])  # above the a-v transition, below the 100 Hz band limit
    assert np.allclose(weighting_gain(f, "d") * f, 2.0, rtol=0.01)  # |H_t| -> omega4^2/(omega3 omega) = f4^2/(f3 f)
    assert weighting_gain(np.array([0.0]), "k")[0] == 0.0


@pytest.mark.parametrize("weighting", ["k", "d"])
@pytest.mark.parametrize("frequency", [0.5, 2.0, 5.0, 10.0, 20.0])
def test_discrete_filter_steady_state_gain_on_sinusoids(weighting: str, frequency: float) -> None:
    t = np.arange(int(30.0 * FS)) / FS
    weighted = weighted_acceleration(np.sin(2.0 * np.pi * frequency * t), FS, weighting)  # type: ignore[arg-type]
    settled = t >= 10.0  # the 0.4 Hz high-pass decays as exp(-1.78 t): below 2e-8 after 10 s
    basis = np.column_stack([np.sin(2 * np.pi * frequency * t[settled]), np.cos(2 * np.pi * frequency * t[settled])])
    coefficients, *_ = np.linalg.lstsq(basis, weighted[settled], rcond=None)
    amplitude = math.hypot(*coefficients)
    assert amplitude == pytest.approx(float(weighting_gain(frequency, weighting)), rel=2e-3)  # type: ignore[arg-type]


@pytest.mark.parametrize("weighting", ["k", "d"])
def test_digital_response_accuracy_at_1000_hz_as_documented(weighting: str) -> None:
    f = np.geomspace(0.1, 100.0, 600)
    _, response = signal.sosfreqz(weighting_sos(FS, weighting), worN=f, fs=FS)  # type: ignore[arg-type]
    error = np.abs(np.abs(response) / weighting_gain(f, weighting) - 1.0)  # type: ignore[arg-type]
    assert error[f <= 20.0].max() < 1.3e-3
    assert error[f <= 50.0].max() < 6e-3
    assert error.max() < 3.4e-2


@pytest.mark.parametrize("weighting", ["k", "d"])
@pytest.mark.parametrize("frequency", [1.0, 2.0, 5.0, 10.0, 20.0])
def test_rms_of_a_sinusoid(weighting: str, frequency: float) -> None:
    amplitude = 0.8  # [m/s^2]
    t = np.arange(int(60.0 * FS)) / FS
    rms = weighted_rms(amplitude * np.sin(2 * np.pi * frequency * t), FS, weighting)  # type: ignore[arg-type]
    expected = amplitude / math.sqrt(2.0) * float(weighting_gain(frequency, weighting))  # type: ignore[arg-type]
    assert rms == pytest.approx(expected, rel=3e-3)  # the start transient costs < 0.25 % over 60 s (at 1 Hz)


def test_seat_comfort_of_three_sinusoids() -> None:
    duration, ramp = 60.0, 10.0  # [s]; a sin^2 fade-in over `ramp` keeps the filters' start transient negligible
    t = np.arange(int(duration * FS)) / FS
    envelope = np.where(t < ramp, np.sin(0.5 * np.pi * t / ramp) ** 2, 1.0)
    amplitudes, frequencies = (0.3, 0.2, 0.5), (2.0, 1.0, 5.0)  # [m/s^2], [Hz]
    acc = np.column_stack(
        [a * envelope * np.sin(2 * np.pi * f * t) for a, f in zip(amplitudes, frequencies, strict=True)]
    )
    values = seat_comfort(acc, FS)
    # weighted amplitude A_w = A |W(f)|; with a slow envelope e(t): a_w = A_w sqrt(mean(e^2) / 2),
    # peak = A_w, VDV = A_w (3/8 integral e^4 dt)^(1/4). The filter's group delay (~0.12 s at 1 Hz for W_d) delays
    # the weighted envelope, which costs up to 0.2 % of a_w over 60 s: hence rel=3e-3.
    mean_e2 = float(np.mean(envelope**2))
    integral_e4 = float(np.sum(envelope**4) / FS)
    a_w = []
    for axis, a, f, w in zip("xyz", amplitudes, frequencies, ("d", "d", "k"), strict=True):
        peak = a * float(weighting_gain(f, w))  # type: ignore[arg-type]
        a_w.append(peak * math.sqrt(mean_e2 / 2.0))
        assert values[f"a_w{axis}"] == pytest.approx(a_w[-1], rel=3e-3)
        assert values[f"crest_{axis}"] == pytest.approx(math.sqrt(2.0 / mean_e2), rel=3e-3)
        assert values[f"vdv_{axis}"] == pytest.approx(peak * (3.0 / 8.0 * integral_e4) ** 0.25, rel=2e-3)
    a_v = math.sqrt((1.4 * values["a_wx"]) ** 2 + (1.4 * values["a_wy"]) ** 2 + values["a_wz"] ** 2)
    assert values["a_v"] == pytest.approx(a_v, rel=1e-12)
    assert values["a_v"] == pytest.approx(math.sqrt((1.4 * a_w[0]) ** 2 + (1.4 * a_w[1]) ** 2 + a_w[2] ** 2), rel=3e-3)
    assert values["duration"] == duration
    comfort_sum = seat_comfort(acc, FS, k=(1.0, 1.0, 1.0))["a_v"]
    assert comfort_sum == pytest.approx(math.sqrt(sum(v * v for v in a_w)), rel=3e-3)


def test_zero_signal_has_no_crest_factor() -> None:
    values = seat_comfort(np.zeros((100, 3)), FS)
    assert values["a_v"] == 0.0
    assert math.isnan(values["crest_z"])


def test_bad_input_messages() -> None:
    with pytest.raises(ValueError, match=r"^weighting='w': must be one of 'k', 'd'$"):
        weighting_gain(1.0, "w")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"^fs=-1.0: the sample rate must be a finite number > 0 \[Hz\]$"):
        weighted_rms(np.ones(10), -1.0, "k")
    with pytest.raises(ValueError, match=r"^acc shape=\(10, 2\): must be \(n, 3\) \[m/s\^2\]$"):
        seat_comfort(np.ones((10, 2)), FS)
    with pytest.raises(ValueError, match=r"^a: the acceleration must be a non-empty array of finite values"):
        weighted_acceleration(np.array([0.0, np.nan]), FS, "d")


@pytest.mark.parametrize("weighting", ["k", "d"])
def test_the_section_filter_equals_scipy_sosfilt_in_any_block_split(weighting: str) -> None:
    """The weighting filters run as a compiled recursion per section (comfort.sos_filter), block by block with their
    state: the same a_w as scipy.signal.sosfilt of the whole record (direct form II transposed), to 1e-9 of its
    peak, for blocks of 1, 1, 698, 1, 2299 and 2000 samples."""
    sos = weighting_sos(FS, weighting)  # type: ignore[arg-type]
    x = np.random.default_rng(7).standard_normal(5000)
    reference = signal.sosfilt(sos, x)
    state = np.zeros((len(sos), 4))
    parts = []
    for block in np.array_split(x, [1, 2, 700, 701, 3000]):
        out, state = sos_filter(sos, block, state)
        parts.append(out)
    np.testing.assert_allclose(np.concatenate(parts), reference, rtol=0, atol=1e-9 * np.abs(reference).max())
