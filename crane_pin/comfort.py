"""What the operator feels: frequency-weighted seat acceleration after ISO 2631-1:1997.

The weightings are the standard's analogue filters (ISO 2631-1:1997 Annex A; ISO 8041 tabulates the same parameters,
reproduced e.g. in Table 3.1 of the Larson Davis HVM200 reference manual), a cascade of, with ``p = j 2 pi f`` and
``omega_i = 2 pi f_i``:

    band-limiting high-pass   H_h(p) = 1 / (1 + sqrt(2) omega_1 / p + (omega_1 / p)^2)
    band-limiting low-pass    H_l(p) = 1 / (1 + sqrt(2) p / omega_2 + (p / omega_2)^2)
    a-v transition            H_t(p) = (1 + p / omega_3) / (1 + p / (Q_4 omega_4) + (p / omega_4)^2)
    upward step               H_s(p) = (1 + p / (Q_5 omega_5) + (p / omega_5)^2)
                                       / (1 + p / (Q_6 omega_6) + (p / omega_6)^2) * (omega_5 / omega_6)^2
    W(p) = H_h H_l H_t H_s

with f_1 = 0.4 Hz, f_2 = 100 Hz (Q_1 = Q_2 = 1/sqrt(2)) and

    W_k (vertical z, seated):      f_3 = f_4 = 12.5 Hz, Q_4 = 0.63, f_5 = 2.37 Hz, Q_5 = 0.91, f_6 = 3.35 Hz, Q_6 = 0.91
    W_d (horizontal x, y, seated): f_3 = f_4 = 2.0 Hz,  Q_4 = 0.63, no upward step (H_s = 1)

|W(j 2 pi f)| evaluated at the *nominal* one-third-octave frequencies reproduces the standard's Table 3 to its three
digits (e.g. W_k: 0.482 at 1 Hz, 1.054 at 6.3 Hz; W_d: 1.011 at 1 Hz, 0.253 at 8 Hz). One entry of Table 3 as it is
commonly transcribed, W_d at 10 Hz = 0.212, disagrees with the filter (0.2017) and with its neighbours; the filter
definition is normative, so crane-pin follows the filter.

In the time domain each analogue section becomes a digital biquad by the bilinear transform, prewarped at the
section's characteristic frequency (f_1, f_2, f_4 and sqrt(f_5 f_6)) so that the digital gain is exact there;
a section whose frequency is not below fs/4 is transformed without prewarping (its corner lies near or above the
Nyquist frequency, where a sampled signal holds nothing to weight). At fs = 1000 Hz the digital gain agrees with
|W| within 0.13 % from 0.1 Hz to 20 Hz, 0.6 % to 50 Hz and 3.4 % to 100 Hz (at fs = 500 Hz: 0.5 %, 2.3 %, 14 %;
tests/test_comfort.py checks the 1000 Hz figures).
Filtering starts from rest (zero initial state), i.e. the signal is taken as zero before its first sample.

Evaluation (ISO 2631-1 clause 6): r.m.s. a_w = sqrt(1/T integral a_w(t)^2 dt), crest factor = max|a_w| / a_w,
vibration dose value VDV = (integral a_w(t)^4 dt)^(1/4), and the vector sum over the seat's axes
a_v = sqrt((k_x a_wx)^2 + (k_y a_wy)^2 + (k_z a_wz)^2) with k = (1.4, 1.4, 1) for a seated person (health, 7.2.3).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import cache
from typing import TYPE_CHECKING, Literal

import numpy as np

from .scenario import DEFAULT_COMFORT_POINT

if TYPE_CHECKING:
    from .results import Results

__all__ = [
    "Weighting",
    "WEIGHTINGS",
    "weighting_gain",
    "weighting_sos",
    "weighted_acceleration",
    "weighted_rms",
    "seat_comfort",
    "SeatComfort",
    "SEAT_COMFORT_ATTR",
    "COMFORT_KEYS",
    "comfort_dataset",
    "uniform_samples",
    "seat_comfort_values",
]

WeightingName = Literal["k", "d"]

SQRT_HALF = 1.0 / math.sqrt(2.0)
AXIS_WEIGHTINGS: tuple[WeightingName, WeightingName, WeightingName] = ("d", "d", "k")  # seat x, y, z


@dataclass(frozen=True)
class Weighting:
    """Parameters of one ISO 2631-1 Annex A frequency weighting.

    Attributes:
        name: ``"k"`` or ``"d"``.
        f1: Band-limiting high-pass corner [Hz] (Q = 1/sqrt(2)).
        f2: Band-limiting low-pass corner [Hz] (Q = 1/sqrt(2)).
        f3: a-v transition numerator corner [Hz].
        f4: a-v transition denominator corner [Hz].
        q4: a-v transition quality factor [-].
        f5: Upward step numerator corner [Hz]; ``None`` for no upward step.
        q5: Upward step numerator quality factor [-].
        f6: Upward step denominator corner [Hz].
        q6: Upward step denominator quality factor [-].
    """

    name: str
    f1: float
    f2: float
    f3: float
    f4: float
    q4: float
    f5: float | None = None
    q5: float = 1.0
    f6: float | None = None
    q6: float = 1.0

    def sections(self) -> list[tuple[np.ndarray, np.ndarray, float]]:
        """The analogue sections as ``(numerator, denominator, f_char)``: polynomials in s, highest power first.

        Returns:
            One entry per section (high-pass, low-pass, a-v transition, upward step if any), each polynomial of
            length 3, and the frequency [Hz] at which the section is prewarped.
        """
        w1, w2, w3, w4 = (2.0 * math.pi * f for f in (self.f1, self.f2, self.f3, self.f4))
        out = [
            (np.array([1.0, 0.0, 0.0]), np.array([1.0, w1 / SQRT_HALF, w1 * w1]), self.f1),
            (np.array([0.0, 0.0, w2 * w2]), np.array([1.0, w2 / SQRT_HALF, w2 * w2]), self.f2),
            (np.array([0.0, w4 * w4 / w3, w4 * w4]), np.array([1.0, w4 / self.q4, w4 * w4]), self.f4),
        ]
        if self.f5 is not None and self.f6 is not None:
            w5, w6 = 2.0 * math.pi * self.f5, 2.0 * math.pi * self.f6
            # (1 + p/(Q5 w5) + p^2/w5^2) (w5/w6)^2 / (1 + p/(Q6 w6) + p^2/w6^2), multiplied through by w6^2
            out.append(
                (
                    np.array([1.0, w5 / self.q5, w5 * w5]),
                    np.array([1.0, w6 / self.q6, w6 * w6]),
                    math.sqrt(self.f5 * self.f6),
                )
            )
        return out


WEIGHTINGS: dict[str, Weighting] = {
    "k": Weighting("k", f1=0.4, f2=100.0, f3=12.5, f4=12.5, q4=0.63, f5=2.37, q5=0.91, f6=3.35, q6=0.91),
    "d": Weighting("d", f1=0.4, f2=100.0, f3=2.0, f4=2.0, q4=0.63),
}


def _weighting(weighting: str) -> Weighting:
    """Look up a weighting by name."""
    try:
        return WEIGHTINGS[weighting]
    except KeyError:
        raise ValueError(f"weighting={weighting!r}: must be one of {', '.join(map(repr, WEIGHTINGS))}") from None


def weighting_gain(f: np.ndarray | float, weighting: WeightingName) -> np.ndarray:
    """Gain |W(j 2 pi f)| of the analogue weighting filter (the module docstring gives W).

    Args:
        f: Frequencies [Hz], any shape.
        weighting: ``"k"`` (vertical) or ``"d"`` (horizontal).

    Returns:
        The gain [-], same shape as ``f``.
    """
    s = 2j * math.pi * np.asarray(f, dtype=np.float64)
    response = np.ones_like(s)
    for numerator, denominator, _ in _weighting(weighting).sections():
        response *= np.polyval(numerator, s) / np.polyval(denominator, s)
    return np.abs(response)


def weighting_sos(fs: float, weighting: WeightingName) -> np.ndarray:
    """The digital weighting filter at sample rate ``fs``, as second-order sections (:func:`sos_filter`).

    Each analogue section is mapped by the bilinear transform s = c (z - 1) / (z + 1) with
    c = omega_p / tan(omega_p / (2 fs)) (prewarped at its characteristic frequency f_p = omega_p / (2 pi)) when
    f_p < fs / 4, else c = 2 fs (plain bilinear).

    Args:
        fs: Sample rate [Hz], > 0.
        weighting: ``"k"`` or ``"d"``.

    Returns:
        Array of shape ``(n_sections, 6)``: ``[b0, b1, b2, 1, a1, a2]`` per row.
    """
    _check_rate(fs)
    rows = []
    for numerator, denominator, f_char in _weighting(weighting).sections():
        omega = 2.0 * math.pi * f_char
        c = omega / math.tan(omega / (2.0 * fs)) if f_char < fs / 4.0 else 2.0 * fs
        # scipy's bilinear uses s = 2 fs' (z - 1)/(z + 1): fs' = c / 2 realizes the prewarped map
        b, a = bilinear(numerator, denominator, c)
        rows.append(np.concatenate([np.pad(b, (3 - len(b), 0)), np.pad(a, (3 - len(a), 0))]))
    return np.array(rows)


def bilinear(numerator: np.ndarray, denominator: np.ndarray, c: float) -> tuple[np.ndarray, np.ndarray]:
    """The digital filter of an analogue b(s)/a(s) under s = c (z - 1) / (z + 1).

    With N the order, B(z) = sum_p b_p c^p (z - 1)^p (z + 1)^(N - p) (and A likewise), normalized to A's leading
    coefficient 1; the coefficients in powers of z^-1, highest-first polynomials as ``np.polyval`` takes them.

    Args:
        numerator: b(s), highest power first.
        denominator: a(s), highest power first.
        c: The map's constant [1/s] (2 fs for the plain bilinear transform).

    Returns:
        (b, a), each of length N + 1, a[0] = 1.
    """
    order = max(len(numerator), len(denominator)) - 1

    def mapped(poly: np.ndarray) -> np.ndarray:
        out = np.zeros(order + 1)
        degree = len(poly) - 1
        for i, coefficient in enumerate(np.asarray(poly, dtype=float)):
            p = degree - i
            out += coefficient * c**p * np.polymul(np.poly(np.ones(p)), np.poly(-np.ones(order - p)))
        return out

    b, a = mapped(numerator), mapped(denominator)
    return b / a[0], a / a[0]


def _filter_sections(sos: np.ndarray, x: np.ndarray, state: np.ndarray, out: np.ndarray, sums: np.ndarray) -> None:
    """The kernel of :func:`sos_filter`: x (n,) through the sections into out (n,), state (k, 4) carried in place.

    Each section's recursion, sample by sample in the order of a forward substitution of its banded system,
    y[n] = ((b0 x[n] + b1 x[n-1] + b2 x[n-2]) - a2 y[n-2]) - a1 y[n-1]. With sums (3,): sums of out^2 and out^4
    and the peak |out| accumulated (SeatComfort); (0,): none.
    """
    n = x.shape[0]
    for i in range(n):
        out[i] = x[i]
    for k in range(sos.shape[0]):
        b0, b1, b2, a1, a2 = sos[k, 0], sos[k, 1], sos[k, 2], sos[k, 4], sos[k, 5]
        x1, x2, y1, y2 = state[k, 0], state[k, 1], state[k, 2], state[k, 3]
        for i in range(n):
            value = out[i]
            y = ((b0 * value + b1 * x1 + b2 * x2) - a2 * y2) - a1 * y1
            x2, x1, y2, y1 = x1, value, y1, y
            out[i] = y
        state[k, 0], state[k, 1], state[k, 2], state[k, 3] = x1, x2, y1, y2
    if sums.shape[0]:
        square, fourth, peak = 0.0, 0.0, sums[2]
        for i in range(n):
            e2 = out[i] * out[i]
            square += e2
            fourth += e2 * e2
            peak = max(peak, abs(out[i]))
        sums[0] += square
        sums[1] += fourth
        sums[2] = peak


@cache
def _compiled_filter() -> Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray], None]:
    """:func:`_filter_sections` as a numba kernel, made on first use (reading stored results needs no numba)."""
    from .dynamics.jit import kernel

    return kernel(_filter_sections)


_NO_SUMS = np.zeros(0)


def sos_filter(sos: np.ndarray, x: np.ndarray, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Filter x through second-order sections, each y[n] = b0 x[n] + b1 x[n-1] + b2 x[n-2] - a1 y[n-1] - a2 y[n-2].

    The sections run one after the other over the block, each its recursion sample by sample (a compiled kernel);
    the state carries the last two inputs and outputs of every section from block to block (zero: from rest), so
    that any split of a record into blocks gives the same bits.

    Args:
        sos: Sections ``[b0, b1, b2, 1, a1, a2]``, shape (k, 6).
        x: Samples, shape (n,).
        state: ``[x[-1], x[-2], y[-1], y[-2]]`` per section, shape (k, 4).

    Returns:
        The filtered samples (n,), and the new state (k, 4).
    """
    signal = np.ascontiguousarray(x, dtype=float)
    new_state = np.array(state, dtype=float)
    out = np.empty(len(signal))
    _compiled_filter()(np.ascontiguousarray(sos, dtype=float), signal, new_state, out, _NO_SUMS)
    return out, new_state


def _check_rate(fs: float) -> None:
    """Reject a sample rate that is not a positive finite number."""
    if not (isinstance(fs, (int, float, np.floating)) and math.isfinite(fs) and fs > 0.0):
        raise ValueError(f"fs={fs!r}: the sample rate must be a finite number > 0 [Hz]")


def _check_signal(a: np.ndarray, name: str) -> np.ndarray:
    """Return a finite, non-empty float64 array."""
    array = np.asarray(a, dtype=np.float64)
    if array.size == 0 or not np.all(np.isfinite(array)):
        raise ValueError(f"{name}: the acceleration must be a non-empty array of finite values [m/s^2]")
    return array


def weighted_acceleration(a: np.ndarray, fs: float, weighting: WeightingName) -> np.ndarray:
    """Frequency-weighted acceleration a_w(t): the sampled acceleration filtered by W (digital, from rest).

    Args:
        a: Acceleration [m/s^2], shape ``(n,)`` or ``(n, m)`` (columns filtered independently).
        fs: Sample rate [Hz].
        weighting: ``"k"`` or ``"d"``.

    Returns:
        a_w [m/s^2], same shape as ``a``.
    """
    array = _check_signal(a, "a")
    sos = weighting_sos(fs, weighting)
    columns = array.reshape(len(array), -1)
    out = np.column_stack([sos_filter(sos, columns[:, i], np.zeros((len(sos), 4)))[0]
                           for i in range(columns.shape[1])])
    return out.reshape(array.shape)


def weighted_rms(a: np.ndarray, fs: float, weighting: WeightingName) -> float:
    """R.m.s. of the weighted acceleration over the whole record: a_w = sqrt(mean(a_w(t)^2)) [m/s^2].

    Args:
        a: Acceleration [m/s^2], shape ``(n,)``.
        fs: Sample rate [Hz].
        weighting: ``"k"`` or ``"d"``.

    Returns:
        a_w [m/s^2].
    """
    weighted = weighted_acceleration(a, fs, weighting)
    return float(np.sqrt(np.mean(weighted * weighted)))


def seat_comfort(acc: np.ndarray, fs: float, k: tuple[float, float, float] = (1.4, 1.4, 1.0)) -> dict[str, float]:
    """ISO 2631-1 evaluation of a seat acceleration in x, y (W_d) and z (W_k).

    Args:
        acc: Seat acceleration [m/s^2] in the seat's x, y, z axes, shape ``(n, 3)``.
        fs: Sample rate [Hz].
        k: Multiplying factors of the vector sum (1.4, 1.4, 1 for a seated person, health; 1, 1, 1 for comfort).

    Returns:
        ``a_wx, a_wy, a_wz`` r.m.s. weighted accelerations [m/s^2]; ``a_v`` their vector sum [m/s^2];
        ``crest_x, crest_y, crest_z`` crest factors [-] (NaN where a_w = 0); ``vdv_x, vdv_y, vdv_z`` vibration dose
        values [m/s^1.75]; ``duration`` n / fs [s].
    """
    evaluation = SeatComfort(fs, k)
    evaluation.add(acc)
    return evaluation.values()


class SeatComfort:
    """The ISO 2631-1 seat evaluation of :func:`seat_comfort`, fed block by block (a run that streams its samples).

    The filters carry their state from block to block (:func:`sos_filter`, starting from rest),
    and the sums of a_w^2 and a_w^4 and the peak |a_w| accumulate, so any split of the record into blocks gives the
    values of the whole record (up to the rounding of the sums' order).

    Args:
        fs: Sample rate [Hz].
        k: Multiplying factors of the vector sum (see :func:`seat_comfort`).
    """

    def __init__(self, fs: float, k: tuple[float, float, float] = (1.4, 1.4, 1.0)) -> None:
        _check_rate(fs)
        self.fs = float(fs)
        self.k = k
        self._sos = [weighting_sos(self.fs, w) for w in AXIS_WEIGHTINGS]
        self._state = [np.zeros((sos.shape[0], 4)) for sos in self._sos]
        self._sums = np.zeros((3, 3))  # per axis: sum of a_w^2, sum of a_w^4, peak |a_w|
        self.count = 0

    def add(self, acc: np.ndarray) -> None:
        """Take the next samples.

        Args:
            acc: Seat acceleration [m/s^2] in the seat's x, y, z axes, shape ``(m, 3)``, finite.
        """
        array = _check_signal(acc, "acc")
        if array.ndim != 2 or array.shape[1] != 3:
            raise ValueError(f"acc shape={array.shape}: must be (n, 3) [m/s^2]")
        columns = np.ascontiguousarray(array.T)
        weighted = np.empty(array.shape[0])
        run = _compiled_filter()
        for i in range(3):
            run(self._sos[i], columns[i], self._state[i], weighted, self._sums[i])
        self.count += array.shape[0]

    def values(self) -> dict[str, float]:
        """The evaluation of every sample so far (the dict of :func:`seat_comfort`).

        Raises:
            ValueError: No samples were added.
        """
        if self.count == 0:
            raise ValueError("acc: the acceleration must be a non-empty array of finite values [m/s^2]")
        rms = np.sqrt(self._sums[:, 0] / self.count)
        vdv = (self._sums[:, 1] / self.fs) ** 0.25
        out: dict[str, float] = {}
        for i, axis in enumerate("xyz"):
            out[f"a_w{axis}"] = float(rms[i])
        out["a_v"] = float(math.sqrt(sum((self.k[i] * rms[i]) ** 2 for i in range(3))))
        for i, axis in enumerate("xyz"):
            out[f"crest_{axis}"] = float(self._sums[i, 2] / rms[i]) if rms[i] > 0.0 else math.nan
        for i, axis in enumerate("xyz"):
            out[f"vdv_{axis}"] = float(vdv[i])
        out["duration"] = self.count / self.fs
        return out


# ------------------------------------------------------------------------------------------------ results files
SEAT_COMFORT_ATTR = "seat_comfort"  # the results attribute with the run's ISO 2631-1 values
COMFORT_KEYS = ("a_wx", "a_wy", "a_wz", "a_v")


def comfort_dataset(results: Results) -> str:
    """The comfort point's acceleration dataset: in the point's own axes if the run wrote them, else in world axes.

    The point is the attribute ``comfort_point`` (the scenario's ``[outputs] comfort_point``), default ``seat``.
    """
    point = str(results.attrs.get("comfort_point", DEFAULT_COMFORT_POINT))
    local = f"points/{point}/acceleration_local"
    return local if local in results else f"points/{point}/acceleration"


def uniform_samples(time: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, float]:
    """Values on a uniform time grid and its rate [Hz] (linear interpolation if the samples are not uniform)."""
    rate = (len(time) - 1) / float(time[-1] - time[0])
    steps = np.diff(time)
    if np.max(np.abs(steps * rate - 1.0)) < 1e-6:
        return values, rate
    grid = np.linspace(time[0], time[-1], len(time))
    return np.column_stack([np.interp(grid, time, values[:, i]) for i in range(values.shape[1])]), rate


def seat_comfort_values(results: Results) -> dict[str, float] | None:
    """ISO 2631-1 values of the comfort point: the attribute ``seat_comfort`` if the run stored them, else computed.

    Computed by :func:`seat_comfort` from :func:`comfort_dataset` at fs = 1/dt of ``time`` (resampled linearly onto
    a uniform grid when the samples are not uniform).

    Args:
        results: The results.

    Returns:
        The dict of :func:`seat_comfort` (at least a_wx, a_wy, a_wz, a_v [m/s^2]), or ``None`` when there is no
        comfort point acceleration or fewer than two samples.
    """
    stored = results.attrs.get(SEAT_COMFORT_ATTR)
    if isinstance(stored, Mapping) and all(isinstance(stored.get(key), (int, float)) for key in COMFORT_KEYS):
        return {key: float(value) for key, value in stored.items() if isinstance(value, (int, float))}
    name = comfort_dataset(results)
    if name not in results or len(results.time) < 2:
        return None
    values, rate = uniform_samples(results.time, results[name])
    return seat_comfort(values, rate)
