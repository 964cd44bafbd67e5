"""Safe output (issue 9): what sits at an output path is not destroyed, results stream to disk, and memory is capped.

Every case runs in a temporary directory; the "device" case is a FIFO and a directory (never /dev).
"""

from __future__ import annotations

import math
import os
import stat
from collections.abc import Sequence
from pathlib import Path

import h5py
import numpy as np
import pytest
from conftest import CaseWriter, pendulum_urdf

import crane_pin.simulate as simulate_module
from crane_pin.cli import main
from crane_pin.errors import ResultsError
from crane_pin.results import Results, ResultsWriter, check_output, partial_path
from crane_pin.scenario import Scenario
from crane_pin.simulate import simulate

RATE = 100.0  # [Hz]
DURATION = 0.5  # [s]
SAMPLES = 51  # DURATION * RATE + 1


def _run(argv: Sequence[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _one_line(code: int, err: str, *parts: str) -> None:
    assert code == 2
    assert len(err.splitlines()) == 1, err
    for part in parts:
        assert part in err, (part, err)


@pytest.fixture(scope="module")
def pendulum(write_case: CaseWriter) -> Scenario:
    """A pendulum released at 90 degrees: 0.5 s at 100 Hz, RK4 at dt = 1 ms."""
    return write_case(pendulum_urdf(mass=2.0, com=1.0, inertia=0.01), f"""
model = "model.urdf"
duration = {DURATION!r}
output_rate = {RATE!r}
[initial]
mode = "explicit"
q = {{ swing = {math.pi / 2!r} }}
[solver]
method = "rk4"
dt = 1e-3
""", name="safe")


@pytest.fixture(scope="module")
def reference(pendulum: Scenario) -> Results:
    """The run in memory (no file)."""
    return simulate(pendulum)


def _no_build(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fail the test if a System is built: the output path must be refused before the run's work."""

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("the run started although its output path is unusable")

    monkeypatch.setattr(simulate_module, "build_system", refuse)


# ----------------------------------------------------------------------------------------- what sits at the path
def test_a_fifo_is_refused_and_stays_a_fifo(reference: Results, tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    """``export --csv FIFO``: exit 2, one line; the FIFO is still a FIFO (a reader would have got nothing)."""
    results_file = reference.write(tmp_path / "run.h5")
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    code, _, err = _run(["export", str(results_file), "--csv", str(fifo)], capsys)
    _one_line(code, err, str(fifo), "a FIFO", "not a regular file")
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


def test_a_directory_is_refused_before_the_run(pendulum: Scenario, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    """``simulate -o DIR``: exit 2, one line, before any System is built; the directory keeps its file."""
    folder = tmp_path / "results"
    folder.mkdir()
    (folder / "keep.txt").write_text("keep")
    _no_build(monkeypatch)
    assert pendulum.path is not None
    code, _, err = _run(["simulate", str(pendulum.path), "--no-progress", "-o", str(folder)], capsys)
    _one_line(code, err, str(folder), "a directory")
    assert folder.is_dir() and (folder / "keep.txt").read_text() == "keep"


def test_a_missing_directory_is_refused_before_the_run(pendulum: Scenario, tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    """``simulate -o /nonexistent/x.h5`` fails at once (it used to run the whole cycle first)."""
    _no_build(monkeypatch)
    target = tmp_path / "nonexistent" / "x.h5"
    assert pendulum.path is not None
    code, _, err = _run(["simulate", str(pendulum.path), "--no-progress", "-o", str(target)], capsys)
    _one_line(code, err, str(target), "No such file or directory")
    with pytest.raises(ResultsError, match="No such file or directory"):
        simulate(pendulum, output=target)


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only directories")
def test_a_read_only_directory_is_refused(tmp_path: Path) -> None:
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        with pytest.raises(ResultsError, match="Permission denied"):
            check_output(folder / "x.h5")
    finally:
        folder.chmod(0o700)


def test_a_symlink_is_followed(reference: Results, tmp_path: Path) -> None:
    """Writing to a link writes its target; the link stays a link (it used to become a regular file)."""
    target = tmp_path / "store" / "run.h5"
    target.parent.mkdir()
    target.write_bytes(b"old")
    link = tmp_path / "link.h5"
    link.symlink_to(target)
    reference.write(link)
    assert link.is_symlink() and os.readlink(link) == str(target)
    back = Results.read(target)
    np.testing.assert_array_equal(back["q"], reference["q"])
    csv_target = tmp_path / "store" / "run.csv"
    csv_link = tmp_path / "link.csv"
    csv_link.symlink_to(csv_target)  # dangling: the CSV is created at the target
    reference.to_csv(csv_link, ["q"])
    assert csv_link.is_symlink() and csv_target.read_text().splitlines()[0] == "time [s],q/swing [rad]"


@pytest.mark.parametrize("mode", [0o600, 0o640, 0o444])
def test_the_existing_file_keeps_its_mode(reference: Results, tmp_path: Path, mode: int) -> None:
    """A file with mode 600 comes back 600 (it used to come back 644, world-readable); CSV too."""
    for name, write in (("run.h5", reference.write), ("run.csv", reference.to_csv)):
        path = tmp_path / name
        path.write_bytes(b"old")
        path.chmod(mode)
        write(path)
        assert stat.S_IMODE(path.stat().st_mode) == mode
        assert path.read_bytes() != b"old"


def test_csv_to_standard_output(reference: Results, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``export --csv -`` writes the same text as the file export to standard output."""
    results_file = reference.write(tmp_path / "run.h5")
    code, out, _ = _run(["export", str(results_file), "--csv", "-", "--names", "q", "energy/kinetic"], capsys)
    assert code == 0
    file = tmp_path / "run.csv"
    code, _, _ = _run(["export", str(results_file), "--csv", str(file), "--names", "q", "energy/kinetic"], capsys)
    assert code == 0 and out == file.read_text()
    table = np.loadtxt(file, delimiter=",", skiprows=1)
    np.testing.assert_array_equal(table[:, 1], reference["q"][:, 0])


# --------------------------------------------------------------------------------------------------- streaming
def test_the_samples_are_streamed_into_chunked_resizable_datasets(pendulum: Scenario, reference: Results,
                                                                  tmp_path: Path) -> None:
    """simulate(output=...) writes the file itself; its datasets are chunked and resizable along the samples, and
    equal (bit for bit) to the run kept in memory."""
    out = tmp_path / "run.h5"
    results = simulate(pendulum, output=out)
    with h5py.File(out, "r") as h5:
        assert h5["q"].chunks is not None and h5["q"].maxshape == (None, 1)
        assert h5["time"].maxshape == (None,) and h5["time"].shape == (SAMPLES,)
        assert h5.attrs["complete"]
    back = Results.read(out)
    for name in reference.names():
        np.testing.assert_array_equal(back[name], reference[name], err_msg=name)
        np.testing.assert_array_equal(results[name], reference[name], err_msg=name)


@pytest.mark.parametrize("announced", [0, 88, 200, 30])
@pytest.mark.parametrize("complete", [True, False])
def test_the_writer_s_whole_chunks_hold_every_row_appended(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                          complete: bool, announced: int) -> None:
    """Rows appended in batches of every size against small chunks (8 rows; by CHUNK_BYTES = 96 B, 4 for the
    3-wide dataset and 3 for the (2, 2) one) and a small write buffer (20 rows), a batch larger than the buffer
    among them: the file holds exactly the rows appended, bit for bit, in datasets chunked as CHUNK_ROWS and
    CHUNK_BYTES say, complete (finish) or partial (abandon); whatever the writer was told of the run's rows (none,
    the 88 appended, more: a run cut short, fewer: datasets that grow past it)."""
    monkeypatch.setattr(ResultsWriter, "CHUNK_ROWS", 8)
    monkeypatch.setattr(ResultsWriter, "WRITE_ROWS", 20)
    monkeypatch.setattr(ResultsWriter, "CHUNK_BYTES", 96)  # 4 rows of 3 floats, 3 rows of (2, 2)
    rng = np.random.default_rng(7)
    batches = [1, 7, 8, 2, 45, 3, 16, 5, 1]  # 88 rows: partial chunks, whole ones, and 45 > WRITE_ROWS
    appended: dict[str, list[np.ndarray]] = {"time": [], "q": [], "wide": []}
    writer = ResultsWriter(tmp_path / "chunks.h5", announced)
    start = 0
    for rows in batches:
        batch = {"time": np.arange(start, start + rows, dtype=float), "q": rng.standard_normal((rows, 3)),
                 "wide": rng.standard_normal((rows, 2, 2))}
        writer.append(batch)
        for name, values in batch.items():
            appended[name].append(values)
        start += rows
    path = writer.finish({"scenario": "chunks"}) if complete else writer.abandon({"scenario": "chunks"})
    assert path == (tmp_path / "chunks.h5" if complete else partial_path(tmp_path / "chunks.h5"))
    with h5py.File(path, "r") as h5:
        assert (h5["time"].chunks, h5["q"].chunks, h5["wide"].chunks) == ((8,), (4, 3), (3, 2, 2))
        assert h5["q"].maxshape == (None, 3) and bool(h5.attrs.get("complete", True)) is complete
        for name, parts in appended.items():
            expected = np.concatenate(parts)
            assert h5[name].shape == expected.shape == (88, *expected.shape[1:])
            assert h5[name][()].tobytes() == expected.tobytes(), name


def test_a_run_beyond_the_memory_cap_completes_from_the_file(pendulum: Scenario, reference: Results,
                                                             tmp_path: Path) -> None:
    """With memory_limit below the run's size the samples live only in the file: the returned Results reads them
    from there, and they equal the in-memory run's bit for bit."""
    out = tmp_path / "run.h5"
    results = simulate(pendulum, output=out, memory_limit=1000)  # [bytes]: far less than 51 samples
    assert results.backed_by_file and len(results) == SAMPLES
    for name in reference.names():
        np.testing.assert_array_equal(results[name], reference[name], err_msg=name)
    assert results.attrs["complete"] is True
    with pytest.raises(ResultsError, match=r"51 samples x \d+ B = .* > memory_limit=1 kB; give output="):
        simulate(pendulum, memory_limit=1000)


def test_a_run_that_cannot_fit_on_the_disk_says_so_before_it_starts(
    pendulum: Scenario, reference: Results, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The estimate is the number of samples times the bytes of one sample (8 per scalar of every dataset)."""
    row = 8 * sum(int(np.prod(reference.shape(name)[1:], dtype=np.int64)) for name in reference.names())

    class Full:
        free = SAMPLES * row  # [bytes]: just too little with the 5 % margin

    monkeypatch.setattr(simulate_module.shutil, "disk_usage", lambda path: Full)
    steps = []
    with pytest.raises(ResultsError) as error:
        simulate(pendulum, output=tmp_path / "run.h5", progress=lambda t, n: steps.append(n))
    assert f"{SAMPLES} samples x {row} B" in str(error.value) and "does not fit on the disk" in str(error.value)
    assert steps == []  # not one step
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no temporary file left


def test_a_failed_run_writes_the_partial_file_beside_the_good_one(pendulum: Scenario, tmp_path: Path) -> None:
    """A run that stops (here: a callback raising Ctrl-C at t >= 0.2 s) never replaces a complete out.h5."""
    out = tmp_path / "out.h5"
    simulate(pendulum, output=out)
    good = out.read_bytes()

    def ctrl_c(t: float, steps: int) -> None:
        if t >= 0.2:
            raise KeyboardInterrupt

    with pytest.raises(simulate_module.SimulationInterrupted) as stop:
        simulate(pendulum, output=out, progress=ctrl_c)
    assert stop.value.path == partial_path(out) == tmp_path / "out.partial.h5"
    assert out.read_bytes() == good
    partial = Results.read(stop.value.path)
    assert partial.attrs["complete"] is False and len(partial) == 21  # 0, 0.01, ..., 0.2 s
    np.testing.assert_array_equal(partial["q"], Results.read(out)["q"][:21])


def test_an_interrupted_write_leaves_the_old_file(reference: Results, tmp_path: Path,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """Ctrl-C while the datasets are written: the previous file stays as it was, no temporary file is left."""
    target = tmp_path / "run.h5"
    reference.write(target)
    before = target.read_bytes()

    def interrupted(self: ResultsWriter, arrays: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(ResultsWriter, "append", interrupted)
    with pytest.raises(KeyboardInterrupt):
        reference.truncated(3).write(target)
    assert target.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.h5"]


def test_an_interrupt_during_the_rename_leaves_the_complete_file(reference: Results, tmp_path: Path,
                                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    """Ctrl-C arriving just as the new file is renamed into place is held until it is there, then delivered."""
    import crane_pin.results as results_module

    target = tmp_path / "run.h5"
    reference.truncated(3).write(target)
    real_replace = os.replace

    def replace_with_ctrl_c(source: str | Path, destination: str | Path) -> None:
        import signal

        signal.raise_signal(signal.SIGINT)  # held by deferred_signals
        real_replace(source, destination)

    monkeypatch.setattr(results_module.os, "replace", replace_with_ctrl_c)
    with pytest.raises(KeyboardInterrupt):
        reference.write(target)
    assert len(Results.read(target)) == SAMPLES  # the complete new file, not the old 3 samples, not nothing
