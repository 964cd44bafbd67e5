"""The right-hand side against the corpus: x' of recorded states, made by the numpy core before the kernels.

tests/data/corpus_<case>.npz holds states of real runs (forest crane set 1, set 2, friction off; loader crane with
the point load, the rigid box, the slings), a Jacobian's finite-difference batch, stress states (bristles x100,
random velocities) and the loader crane's states at the pads' lift-offs, each with its x' and the friction loop's
iteration and fallback counts, as the commit in the file's ``commit`` computed them (tests/data/make_corpus.py).
Every block of x' (dq, v, z, slip, energies, dependent dq) must agree to 1e-9 of the block's peak, and the counts
must be equal: the kernels change how the physics is computed, not what.

The same states evaluated with NUMBA_DISABLE_JIT=1 (the kernels as plain Python) must give the same x'.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from crane_pin.scenario import load_scenario
from crane_pin.simulate import build_system

DATA = Path(__file__).resolve().parent / "data"
CASES = sorted(p.stem.removeprefix("corpus_") for p in DATA.glob("corpus_*.npz"))
RELATIVE = 1e-9  # of each block's peak over the case


def _corpus(case: str) -> dict[str, np.ndarray]:
    with np.load(DATA / f"corpus_{case}.npz") as data:
        return {k: data[k] for k in data.files}


def _system(corpus: dict[str, np.ndarray], overrides: list[str] | None = None):
    extra = [str(o) for o in corpus["overrides"]] if overrides is None else overrides
    return build_system(load_scenario(str(corpus["scenario"]), overrides=extra))


def _assert_blocks(corpus: dict[str, np.ndarray], got: np.ndarray, want: np.ndarray, what: str) -> None:
    peaks = {}
    for start, stop in corpus["blocks"]:
        if stop <= start:
            continue
        ref = [corpus[k][:, start:stop] for k in ("xdot", "stress_xdot", "columns_xdot", "liftoff_xdot") if k in corpus]
        peaks[(start, stop)] = max(float(np.abs(r).max()) for r in ref)
    for (start, stop), peak in peaks.items():
        error = float(np.abs(got[:, start:stop] - want[:, start:stop]).max())
        scale = max(peak, 1e-300)
        assert error <= RELATIVE * scale, (
            f"{what}: x'[{start}:{stop}] differs by {error:.3g}, {error / scale:.3g} of its peak {peak:.3g}")


def _singles(system, times: np.ndarray, states: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    xdot, iterations, unconverged = [], [], []
    for t, x in zip(times, states, strict=True):
        before = system.stats.friction_iterations, system.stats.friction_unconverged
        xdot.append(system.evaluate(float(t), x))
        iterations.append(system.stats.friction_iterations - before[0])
        unconverged.append(system.stats.friction_unconverged - before[1])
    return np.array(xdot), np.array(iterations), np.array(unconverged)


@pytest.mark.parametrize("case", CASES)
def test_single_states_match_the_corpus(case: str) -> None:
    corpus = _corpus(case)
    system = _system(corpus)
    for prefix in ("", "stress_"):
        xdot, iterations, unconverged = _singles(system, corpus[f"{prefix}times"], corpus[f"{prefix}states"])
        _assert_blocks(corpus, xdot, corpus[f"{prefix}xdot"], f"{case} {prefix or 'run '}states")
        np.testing.assert_array_equal(iterations, corpus[f"{prefix}iterations"])
        np.testing.assert_array_equal(unconverged, corpus[f"{prefix}unconverged"])


@pytest.mark.parametrize("case", CASES)
def test_jacobian_batch_matches_the_corpus(case: str) -> None:
    corpus = _corpus(case)
    system = _system(corpus)
    states = corpus["columns_states"]
    before = system.stats.friction_iterations, system.stats.friction_unconverged
    xdot = system.forward(np.full(len(states), float(corpus["columns_t"])), states,
                          shared=system._jacobian_shared).xdot
    _assert_blocks(corpus, xdot, corpus["columns_xdot"], f"{case} Jacobian batch")
    assert system.stats.friction_iterations - before[0] == int(corpus["columns_iterations"])
    assert system.stats.friction_unconverged - before[1] == int(corpus["columns_unconverged"])


def test_pads_at_lift_off_match_the_corpus() -> None:
    corpus = _corpus("mobile-point")
    heavy = _system(corpus, ["load.mass=5000"])
    times, states = corpus["liftoff_times"], corpus["liftoff_states"]
    switching = np.array([heavy.switching_functions(float(t), x) for t, x in zip(times, states, strict=True)])
    scale = float(np.abs(corpus["liftoff_switching"]).max())
    assert np.abs(switching - corpus["liftoff_switching"]).max() <= RELATIVE * scale
    xdot, iterations, unconverged = _singles(heavy, times, states)
    _assert_blocks(corpus, xdot, corpus["liftoff_xdot"], "mobile-point lift-off states")
    np.testing.assert_array_equal(iterations, corpus["liftoff_iterations"])
    np.testing.assert_array_equal(unconverged, corpus["liftoff_unconverged"])


_NO_JIT_SCRIPT = """
import json, sys
import numpy as np
sys.path.insert(0, {tests!r})
from test_corpus import _corpus, _system, _singles
out = {{}}
for case in {cases!r}:
    corpus = _corpus(case)
    system = _system(corpus)
    xdot, iterations, _ = _singles(system, corpus["times"][:3], corpus["states"][:3])
    out[case] = [xdot.tolist(), iterations.tolist()]
print(json.dumps(out))
"""


def test_the_kernels_as_plain_python_give_the_same_derivatives() -> None:
    cases = [c for c in ("forest-set1", "mobile-point") if c in CASES]
    script = _NO_JIT_SCRIPT.format(tests=str(Path(__file__).resolve().parent), cases=cases)
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    plain = json.loads(done.stdout.strip().splitlines()[-1])
    for case in cases:
        corpus = _corpus(case)
        compiled, iterations, _ = _singles(_system(corpus), corpus["times"][:3], corpus["states"][:3])
        _assert_blocks(corpus, np.array(plain[case][0]), compiled, f"{case} without JIT")
        assert plain[case][1] == iterations.tolist()
