"""Results: time series by name, HDF5 read/write (atomic) and CSV export.

A :class:`Results` is an immutable snapshot: the time series of one simulation, keyed by their HDF5 dataset paths
(``time``, ``q``, ``joints/j4/reaction``, ``points/seat/acceleration``; ARCHITECTURE.md lists the names), plus
attributes of the run (model URDF text, scenario TOML text, version, solver statistics) and attributes per dataset
(e.g. ``joint_names`` of ``lugre/z``, ``unit`` of ``drives/j4/load``).

HDF5 layout (format version 1):

* every time series is a float64 dataset at its path; its first axis is the sample, ``time`` has shape ``(n,)``;
* the root carries the attributes ``crane_pin_format = "results"`` and ``crane_pin_format_version = 1``;
* an attribute whose value is a ``str``, ``int``, ``float`` or ``bool``, or a non-empty list of values all of one of
  these types, is a native HDF5 attribute (strings as variable-length UTF-8, which keeps them in the global heap, so
  the 64 kB limit of an object header does not bound them: a URDF of hundreds of kB is fine);
* any other value (a dict, an empty or mixed list, a string holding a NUL character) is stored as JSON text in the
  attribute ``<key>.json`` and decoded on reading. So ``attrs["solver_stats"] = {"nfev": 120, "method": "radau"}``
  appears in the file as the string attribute ``solver_stats.json``.

Root attributes belong to the run, dataset attributes to their dataset; both follow the same encoding. Reading a file
written by :meth:`Results.write` gives back equal arrays (bit for bit) and equal attributes (tuples come back as
lists, numpy scalars as Python scalars: that normalization already happens in ``__init__``).
"""

from __future__ import annotations

import contextlib
import csv
import difflib
import glob
import json
import math
import os
import re
import signal
import socket
import stat
import sys
import tempfile
import threading
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Any

import h5py
import numpy as np

from crane_pin.errors import ResultsError, where

HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
"""The first 8 bytes of an HDF5 file (a results file, as opposed to a scenario or a URDF)."""


def is_hdf5(path: str | Path) -> bool:
    """Whether a file starts with the HDF5 signature (False for a directory or a file that cannot be read)."""
    try:
        with open(path, "rb") as stream:
            return stream.read(len(HDF5_SIGNATURE)) == HDF5_SIGNATURE
    except OSError:
        return False

__all__ = [
    "Results",
    "ResultsWriter",
    "atomic_output",
    "check_output",
    "deferred_signals",
    "is_hdf5",
    "partial_path",
    "remove_stale_temporaries",
]

FORMAT_KEY = "crane_pin_format"
FORMAT_VERSION_KEY = "crane_pin_format_version"
FORMAT_VALUE = "results"
FORMAT_VERSION = 1
JSON_SUFFIX = ".json"
_RESERVED_KEYS = (FORMAT_KEY, FORMAT_VERSION_KEY)
_SCALAR_TYPES = (str, int, float, bool)
_NAME_PART = re.compile(r"[^/\s]+")
_DEFERRED = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))


@contextlib.contextmanager
def deferred_signals(signums: Sequence[int] = _DEFERRED) -> Iterator[None]:
    """Hold Ctrl-C, SIGTERM and SIGHUP until the block is done, then deliver the first one that came.

    The last steps of a write (closing the file, the rename) must not be cut in half: a signal arriving there would
    leave neither the new file nor the old one. Outside the main thread (where handlers cannot be set) the block
    runs unprotected.

    Args:
        signums: The signals to hold.

    Yields:
        Nothing; the signals are held while the block runs.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []

    def hold(signum: int, frame: object) -> None:
        pending.append(signum)

    previous = {signum: signal.signal(signum, hold) for signum in signums}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        if pending:
            signal.raise_signal(pending[0])


def check_output(path: str | Path, *, stdout: bool = False) -> Path | None:
    """Check an output path before anything is computed, and find the file to write.

    * ``-`` means standard output, where the writer supports it (``stdout=True``, CSV): returns None.
    * A symbolic link is followed: the file written is its target (the link stays a link).
    * An existing path that is not a regular file (a directory, a FIFO, a device) is refused: replacing it would
      destroy it, and writing into it is not what an output file means.
    * The directory must exist and take a new file (checked by creating and removing an empty temporary file, which
      also covers read-only file systems and the permissions of root).

    Args:
        path: The output path the user gave.
        stdout: Whether ``-`` (standard output) is allowed.

    Returns:
        The resolved file to write, or None for standard output.

    Raises:
        ResultsError: One line naming the path and the problem.
    """
    if str(path) == "-":
        if stdout:
            return None
        raise ResultsError("-: cannot write: standard output is only for CSV (export --csv -)")
    given = Path(path)
    target = Path(os.path.realpath(given))
    try:
        mode = os.stat(target).st_mode
    except FileNotFoundError:
        mode = None
    except OSError as exc:
        raise ResultsError(f"{given}: cannot write: {exc.strerror or exc}") from None
    if mode is not None and not stat.S_ISREG(mode):
        raise ResultsError(f"{given}: cannot write: exists and is {_file_kind(mode)}, not a regular file")
    if not target.parent.is_dir():
        raise ResultsError(f"{given}: cannot write: No such file or directory")
    try:
        fd, probe = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".probe", dir=target.parent)
    except OSError as exc:
        raise ResultsError(f"{given}: cannot write: {exc.strerror or exc}") from None
    os.close(fd)
    os.unlink(probe)
    return target


def _file_kind(mode: int) -> str:
    """What a file that is not a regular file is, for messages."""
    kinds = ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
             (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))
    return next((text for test, text in kinds if test(mode)), "a special file")


def partial_path(target: Path) -> Path:
    """Where the samples of a run that did not complete go: ``out.h5`` -> ``out.partial.h5``, beside the target."""
    return target.with_name(f"{target.stem}.partial{target.suffix or '.h5'}")


def _new_file_mode(target: Path) -> int:
    """The permissions of the file that replaces ``target``: the existing file's, else ``0o666 & ~umask``."""
    try:
        return stat.S_IMODE(os.stat(target).st_mode)
    except OSError:
        return 0o666 & ~_umask()


def _owner_tag() -> str:
    """Who writes a temporary file, in its name: ``<host>-<pid>`` (the host without characters a name cannot hold)."""
    host = re.sub(r"[^A-Za-z0-9_.-]", "_", socket.gethostname()) or "host"
    return f"{host}-{os.getpid()}"


def _process_gone(pid: int) -> bool:
    """Whether no process of that id runs on this host (a process of another user runs: it is not gone)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        return False
    return False


def remove_stale_temporaries(target: Path) -> list[Path]:
    """Remove the temporary files of ``target`` that a killed writer left behind (``out.h5.<host>-<pid>.<random>.tmp``).

    A writer killed by SIGKILL (or a power cut) cannot remove its temporary file; the next writer of the same target
    does, but only those whose writing process is gone: written on this host, by a process id that no longer runs.
    A file of a live writer (another run of the same output), of another host (a shared disk) or without a
    writer in its name is left alone.

    Args:
        target: The file the temporaries were to replace.

    Returns:
        The files removed.
    """
    host, _, _ = _owner_tag().rpartition("-")
    removed = []
    for candidate in target.parent.glob(f"{glob.escape(target.name)}.*.tmp"):
        owner = candidate.name[len(target.name) + 1 : -len(".tmp")].rpartition(".")[0]  # <host>-<pid>
        owner_host, _, pid = owner.rpartition("-")
        if owner_host == host and pid.isdigit() and int(pid) != os.getpid() and _process_gone(int(pid)):
            with contextlib.suppress(FileNotFoundError):
                candidate.unlink()
                removed.append(candidate)
    return removed


def _temporary_beside(target: Path, given: Path) -> Path:
    """An empty temporary file in the target's directory (same file system: the final rename is atomic).

    Its name says who writes it (:func:`remove_stale_temporaries`); the stale ones of killed writers go first.
    """
    remove_stale_temporaries(target)
    try:
        fd, name = tempfile.mkstemp(prefix=f"{target.name}.{_owner_tag()}.", suffix=".tmp", dir=target.parent)
    except OSError as exc:
        raise ResultsError(f"{given}: cannot write: {exc.strerror or exc}") from None
    os.close(fd)
    return Path(name)


def _take_ownership(tmp: Path, model: Path) -> None:
    """Give ``tmp`` the permissions and the group of ``model`` when it exists, else ``0o666 & ~umask``.

    The group first (a change of group may clear the set-group-ID bit). A group this process may not give (one it is
    not a member of) stays the process's: the permissions are still the model's.
    """
    try:
        group = os.stat(model).st_gid
    except OSError:
        group = None
    if group is not None and group != os.stat(tmp).st_gid:
        with contextlib.suppress(PermissionError):
            os.chown(tmp, -1, group)
    os.chmod(tmp, _new_file_mode(model))


def _commit(tmp: Path, destination: Path, beside: Path | None = None) -> None:
    """Fsync the written temporary file, give it the permissions and group it inherits, rename it into place.

    It inherits them from the file it replaces, else from the file it stands beside (a partial file from its complete
    one), else it gets ``0o666 & ~umask`` and the process's group. Signals are held during the rename (see
    :func:`deferred_signals`): the destination is the old file or the new one, never neither.
    """
    fd = os.open(tmp, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
    model = beside if beside is not None and beside.exists() and not destination.exists() else destination
    with deferred_signals():
        _take_ownership(tmp, model)
        os.replace(tmp, destination)
    _fsync_directory(destination.parent)


@contextlib.contextmanager
def atomic_output(path: str | Path) -> Iterator[Path]:
    """Write a file atomically: yield a temporary path next to the target, then move it onto the target.

    The target is checked first (:func:`check_output`: symbolic links are followed, a directory, FIFO or device is
    refused, the directory must be writable). The temporary file is created in the target's directory, so that
    ``os.replace`` is an atomic rename on the same file system. After the body of the ``with`` block has written it,
    the file is fsynced, given the permissions and the group of the file it replaces (or ``0o666 & ~umask`` and the
    process's group for a new file) and renamed onto the target; the directory is fsynced too. The temporary file's
    name says which process writes it; one that a killed writer left is removed by the next writer of the same
    target (:func:`remove_stale_temporaries`). If the body raises, the temporary file is removed and an
    existing target stays untouched.

    Args:
        path: The file to write.

    Yields:
        The temporary path to write to.

    Raises:
        ResultsError: The path cannot be written (one line naming the file).
    """
    given = Path(path)
    target = check_output(given)
    assert target is not None  # "-" is refused without stdout=True
    tmp = _temporary_beside(target, given)
    try:
        yield tmp
        _commit(tmp, target)
    except BaseException as exc:
        tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise ResultsError(f"{given}: cannot write: {exc.strerror or exc}") from exc
        raise


class ResultsWriter:
    """Append samples to an HDF5 results file while a run goes; rename it into place when the run is complete.

    The samples go into resizable, chunked float64 datasets (``CHUNK_ROWS`` samples per chunk) of a temporary file
    beside the target, so memory does not grow with the run's length. Each dataset buffers its rows from a chunk
    boundary on and writes them as whole chunks, raw (h5py's write_direct_chunk: the file's layout of an unfiltered
    float64 chunk is the buffer's C order). That skips HDF5's selection and conversion, about two thirds of the
    cost of a plain write; the last, partial chunk is written padded with zeros beyond the extent and written again
    when its rows are complete. :meth:`finish` writes the attributes and
    renames the file onto the target (atomically, signals held); :meth:`abandon` writes what was appended, with the
    attribute ``complete = False``, to ``out.partial.h5`` (:func:`partial_path`) and leaves an existing ``out.h5``
    alone; :meth:`discard` removes the temporary file. The file format is that of :meth:`Results.write`. The file
    written keeps the permissions and group of the one it replaces; a partial file takes those of the complete file
    it stands beside. The temporary files of writers killed before they could remove them go when the next writer of
    the same target starts (:func:`remove_stale_temporaries`).

    Args:
        path: The target file (checked by :func:`check_output` at once, before any sample exists).
        rows: The samples the run will append, if known: the datasets are made that long at once, and trimmed to
            what was appended when the file is closed (one resize per dataset instead of one per write: 87 resizes
            per write cost a fifth of a cycle's appends). Chunks are allocated as they are written, so the file
            holds only what was appended.

    Raises:
        ResultsError: The path cannot be written.
    """

    CHUNK_ROWS = 4096
    """Samples per HDF5 chunk (and per block when a Results is copied): one chunk per write of WRITE_ROWS samples.
    A third of the writer's time of a 20 s cycle at 1 kHz went to 1024-row chunks (their calls and index)."""
    WRITE_ROWS = 4096
    """Samples buffered before they are written: few h5py calls per dataset; memory stays bounded (twice this many
    rows of every dataset: about 20 MB for the forest crane's hundred datasets)."""
    CHUNK_BYTES = 1 << 18
    """Largest chunk [bytes]: a dataset of wide rows gets fewer rows per chunk."""
    CACHE_BYTES = 1 << 17
    """HDF5 chunk cache per dataset [bytes]. The writer's chunks go to the file raw and whole, past the cache; h5py's
    default (1 MB per dataset) would be memory that the run's hundred datasets never use."""

    def __init__(self, path: str | Path, rows: int = 0) -> None:
        self.given = Path(path)
        self._expected = max(0, int(rows))
        target = check_output(self.given)
        assert target is not None  # "-" is refused without stdout=True
        self.target = target
        self.rows = 0
        self._tmp = _temporary_beside(self.target, self.given)
        try:
            self._h5: h5py.File | None = h5py.File(self._tmp, "w", rdcc_nbytes=self.CACHE_BYTES)
        except OSError as exc:
            self._tmp.unlink(missing_ok=True)
            raise ResultsError(f"{self.given}: cannot write: {exc}") from None
        self._h5.attrs[FORMAT_KEY] = FORMAT_VALUE
        self._h5.attrs[FORMAT_VERSION_KEY] = FORMAT_VERSION
        self._h5.attrs["complete"] = False  # until finish(): a file left by a killed process says what it is
        self._datasets: dict[str, h5py.Dataset] = {}
        self._buffers: dict[str, _ChunkBuffer] = {}
        self._pending_rows = 0

    @property
    def partial(self) -> Path:
        """Where :meth:`abandon` puts the samples (``out.partial.h5``)."""
        return partial_path(self.target)

    def append(self, arrays: Mapping[str, np.ndarray]) -> None:
        """Append the next samples: one array per dataset, first axis the samples (the same names every time).

        Args:
            arrays: Samples by dataset path, ``time`` included; each of shape ``(k, ...)`` with one k.

        Raises:
            ResultsError: The names or the trailing shapes differ from the first call's.
        """
        assert self._h5 is not None, "append after finish/abandon/discard"
        if not self._datasets:
            for name, values in arrays.items():
                shape = np.shape(values)[1:]
                row_bytes = 8 * int(np.prod(shape, dtype=np.int64))
                chunk = max(1, min(self.CHUNK_ROWS, self.CHUNK_BYTES // max(row_bytes, 1)))
                self._datasets[name] = self._h5.create_dataset(
                    name, shape=(self._expected, *shape), maxshape=(None, *shape), chunks=(chunk, *shape),
                    dtype=np.float64
                )
                self._buffers[name] = _ChunkBuffer(chunk, shape, self.WRITE_ROWS, self._expected)
        if set(arrays) != set(self._datasets):
            raise ResultsError(f"{self.given}: the samples appended name other datasets than the first ones")
        rows = len(arrays["time"])
        for name, value in arrays.items():
            buffer = self._buffers[name]
            if buffer.filled + rows > len(buffer.rows):
                buffer.write(self._datasets[name])
                buffer.reserve(rows)
            buffer.add(value)
        self._pending_rows += rows
        if self._pending_rows >= self.WRITE_ROWS:
            self._write_pending()

    def add_whole(self, arrays: Mapping[str, np.ndarray]) -> None:
        """Write datasets whole, over every sample appended so far (the held commands of a controller, at the end).

        Args:
            arrays: Dataset path -> array whose first axis is the samples appended.

        Raises:
            ResultsError: An array's first axis is not the number of samples, or the name is taken.
        """
        assert self._h5 is not None, "add_whole after finish/abandon/discard"
        self._write_pending()
        for name, values in arrays.items():
            array = np.asarray(values, dtype=np.float64)
            if array.shape[:1] != (self.rows,) or name in self._datasets:
                raise ResultsError(f"{self.given}: dataset {name!r}: not a new series of the {self.rows} samples")
            shape = array.shape[1:]
            self._datasets[name] = self._h5.create_dataset(
                name, data=array, maxshape=(None, *shape), chunks=(max(1, min(self.CHUNK_ROWS, self.rows)), *shape)
            )

    def _write_pending(self) -> None:
        """Write the buffered samples: per dataset one resize and a raw write per chunk (:class:`_ChunkBuffer`)."""
        if not self._pending_rows:
            return
        for name, dataset in self._datasets.items():
            self._buffers[name].write(dataset)
        self.rows += self._pending_rows  # only now: an append cut short by a signal is trimmed away by finish/abandon
        self._pending_rows = 0

    def finish(
        self, attrs: Mapping[str, Any], dataset_attrs: Mapping[str, Mapping[str, Any]] | None = None
    ) -> Path:
        """Write the attributes and move the file onto the target (signals held until it is there).

        Args:
            attrs: Attributes of the run (see :class:`Results`).
            dataset_attrs: Attributes per dataset path.

        Returns:
            The file written (symbolic links resolved).
        """
        with deferred_signals():
            return self._close_into(self.target, attrs, dataset_attrs)

    def abandon(
        self, attrs: Mapping[str, Any], dataset_attrs: Mapping[str, Mapping[str, Any]] | None = None
    ) -> Path:
        """Keep the samples of a run that did not complete in ``out.partial.h5`` (attribute ``complete = False``).

        Args:
            attrs: Attributes of the run; ``complete`` is set to False.
            dataset_attrs: Attributes per dataset path.

        Returns:
            The partial file written.
        """
        with deferred_signals():
            return self._close_into(self.partial, {**attrs, "complete": False}, dataset_attrs)

    def discard(self) -> None:
        """Close and remove the temporary file (nothing is written)."""
        if self._h5 is not None:
            with contextlib.suppress(Exception):
                self._h5.close()
            self._h5 = None
        self._tmp.unlink(missing_ok=True)

    def _close_into(
        self, destination: Path, attrs: Mapping[str, Any], dataset_attrs: Mapping[str, Mapping[str, Any]] | None
    ) -> Path:
        h5 = self._h5
        assert h5 is not None, "the writer is closed"
        try:
            self._write_pending()
            for dataset in self._datasets.values():
                dataset.resize(self.rows, axis=0)
            del h5.attrs["complete"]  # the placeholder; the run's own attributes say what it is
            _write_attrs(h5.attrs, _normalize_attrs(attrs, str(self.given)))
            for name, mapping in (dataset_attrs or {}).items():
                if name in self._datasets:
                    _write_attrs(self._datasets[name].attrs, _normalize_attrs(mapping, f"{self.given}: {name!r}"))
            h5.close()
            self._h5 = None
            _commit(self._tmp, destination, beside=self.target)
        except BaseException as exc:
            self.discard()
            if isinstance(exc, OSError):
                raise ResultsError(f"{destination}: cannot write: {exc.strerror or exc}") from exc
            raise
        return destination


class _ChunkBuffer:
    """The rows of one dataset of a :class:`ResultsWriter` from its last chunk boundary on, written as whole chunks.

    ``rows[:filled]`` are the dataset's rows from ``base`` (a multiple of ``chunk``) on; :meth:`write` extends the
    dataset to ``base + filled`` rows (if it is shorter: one made as long as the run is not) and writes every chunk
    of the buffer raw (the last one padded with zeros), then keeps the last chunk's rows, if it is partial, at the
    buffer's start (it is written again, completed, next time).
    """

    def __init__(self, chunk: int, shape: tuple[int, ...], rows: int, extent: int = 0) -> None:
        self.chunk, self.shape = chunk, shape
        self.base = self.filled = 0
        self.extent = extent  # the dataset's rows (h5py's shape costs 30 us a read)
        self.rows = np.zeros((self._capacity(rows), *shape))

    def _capacity(self, rows: int) -> int:
        """Whole chunks for the rows and a partial chunk kept from the last write."""
        return (-(-rows // self.chunk) + 1) * self.chunk

    def reserve(self, rows: int) -> None:
        """Room for rows more (after :meth:`write`: a larger append than the writer's batch)."""
        if self.filled + rows > len(self.rows):
            grown = np.zeros((self._capacity(self.filled + rows), *self.shape))
            grown[: self.filled] = self.rows[: self.filled]
            self.rows = grown

    def add(self, values: np.ndarray) -> None:
        """Append rows (the caller has made room)."""
        k = len(values)
        self.rows[self.filled : self.filled + k] = values
        self.filled += k

    def write(self, dataset: h5py.Dataset) -> None:
        """Extend the dataset to base + filled rows and write the buffer's chunks into it."""
        if not self.filled:
            return
        chunk, filled = self.chunk, self.filled
        end = -(-filled // chunk) * chunk
        self.rows[filled:end] = 0.0  # (the padding beyond the extent: defined bytes)
        if self.extent < self.base + filled:
            self.extent = self.base + filled
            dataset.resize(self.extent, axis=0)
        zeros = (0,) * len(self.shape)
        for start in range(0, end, chunk):
            dataset.id.write_direct_chunk((self.base + start, *zeros), self.rows[start : start + chunk])
        kept = filled % chunk
        done = filled - kept
        if kept:
            self.rows[:kept] = self.rows[done:filled]
        self.base += done
        self.filled = kept


def _umask() -> int:
    """The process's file mode creation mask (read by setting and restoring it)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _fsync_directory(directory: Path) -> None:
    """Persist a rename: fsync the directory (where the platform allows opening one)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _natural_key(text: str) -> list[Any]:
    """Sort key that orders embedded numbers by value: ``j2`` before ``j10``."""
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", text)]


def _normalize_value(value: Any, context: str) -> Any:
    """Check an attribute value and bring it to plain Python types (copying containers).

    Args:
        value: str, int, float, bool, a sequence of those (or nested), a mapping with str keys, or a 1-D numpy array.
        context: Where the value sits, for the error message.

    Returns:
        The value with numpy scalars as Python scalars, tuples and arrays as lists, mappings as dicts.

    Raises:
        ResultsError: The value has another type.
    """
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, _SCALAR_TYPES):
        return value
    if isinstance(value, Mapping):
        out: dict[str, Any] = {}
        for key, item in value.items():
            if not isinstance(key, str):
                raise ResultsError(f"{context}: key {key!r}: attribute keys must be str")
            out[key] = _normalize_value(item, f"{context}[{key!r}]")
        return out
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return [_normalize_value(item, f"{context}[{i}]") for i, item in enumerate(value)]
    raise ResultsError(f"{context}={value!r}: an attribute must be str, int, float, bool, a list or a dict of those")


def _normalize_attrs(attrs: Mapping[str, Any] | None, context: str) -> dict[str, Any]:
    """Check attribute keys and values (see :func:`_normalize_value`)."""
    out: dict[str, Any] = {}
    for key, value in (attrs or {}).items():
        if not isinstance(key, str) or not key or "/" in key or key.endswith(JSON_SUFFIX) or key in _RESERVED_KEYS:
            raise ResultsError(
                f"{context} attribute {key!r}: a key must be a non-empty str without '/', not ending in "
                f"{JSON_SUFFIX!r} and not one of {', '.join(_RESERVED_KEYS)}"
            )
        out[key] = _normalize_value(value, f"{context} attribute {key!r}")
    return out


def _is_native(value: Any) -> bool:
    """Whether a normalized value maps onto a native HDF5 attribute (else it is stored as JSON)."""
    if isinstance(value, str):
        return "\x00" not in value
    if isinstance(value, (bool, int, float)):
        return not isinstance(value, int) or isinstance(value, bool) or -(2**63) <= value < 2**63
    if isinstance(value, list) and value:
        kind = type(value[0])
        return kind in _SCALAR_TYPES and all(type(item) is kind and _is_native(item) for item in value)
    return False


def _write_attrs(target: h5py.AttributeManager, attrs: Mapping[str, Any]) -> None:
    """Store normalized attributes on an HDF5 object (native where possible, else ``<key>.json``)."""
    for key, value in attrs.items():
        if not _is_native(value):
            target[key + JSON_SUFFIX] = json.dumps(value, allow_nan=True)
        elif isinstance(value, list) and isinstance(value[0], str):
            target[key] = np.array(value, dtype=h5py.string_dtype("utf-8"))
        elif isinstance(value, str):
            target.create(key, value, dtype=h5py.string_dtype("utf-8"))
        else:
            target[key] = np.asarray(value)


def _read_value(value: Any) -> Any:
    """Convert what h5py returns for an attribute back to plain Python types."""
    if isinstance(value, bytes):
        return value.decode("utf-8")
    if isinstance(value, np.ndarray):
        return [_read_value(item) for item in value.tolist()] if value.ndim else _read_value(value.item())
    if isinstance(value, np.generic):
        return value.item()
    return value


def _read_attrs(source: h5py.AttributeManager, skip: Sequence[str] = ()) -> dict[str, Any]:
    """Decode the attributes of an HDF5 object written by :func:`_write_attrs`."""
    out: dict[str, Any] = {}
    for key in source:
        if key in skip:
            continue
        value = _read_value(source[key])
        if key.endswith(JSON_SUFFIX):
            out[key[: -len(JSON_SUFFIX)]] = json.loads(value)
        else:
            out[key] = value
    return out


class Results:
    """Time series by name (HDF5 dataset paths like ``time``, ``q``, ``joints/j4/reaction``) plus attributes.

    Every array has the sample as its first axis, with ``n = len(time)`` samples; ``time`` [s] has shape ``(n,)`` and
    increases strictly. Arrays are float64 copies, stored read-only, so a Results never changes after construction.

    A Results is either in memory (built from arrays, or :meth:`read`) or backed by its file (:meth:`open`): then
    only the shapes and attributes are in memory, and each ``results[name]`` reads that dataset from the file.
    :meth:`write` and :meth:`to_csv` copy block by block in both cases, so their memory does not grow with the run.

    Args:
        arrays: Time series by dataset path; must contain ``time``. Anything ``numpy.asarray`` turns into a real array.
        attrs: Attributes of the run: str, int, float, bool, lists and (nested) dicts of those.
        dataset_attrs: Attributes per dataset path (each path must be in ``arrays``), e.g.
            ``{"lugre/z": {"joint_names": ["j1", "j2"]}}``.
        source: The file the results came from (used in error messages); set by :meth:`read`.

    Raises:
        ResultsError: ``time`` is missing or not 1-D increasing, an array's first axis is not ``n``, a name is not a
            valid path, or an attribute has an unsupported type.
    """

    def __init__(
        self,
        arrays: Mapping[str, np.ndarray],
        attrs: Mapping[str, Any] | None = None,
        dataset_attrs: Mapping[str, Mapping[str, Any]] | None = None,
        *,
        source: str | Path | None = None,
    ) -> None:
        self._source = str(source) if source is not None else "<results>"
        self._file: Path | None = None
        data: dict[str, np.ndarray] = {}
        for name, values in arrays.items():
            self._check_name(name)
            try:
                array = np.array(values, dtype=np.float64)
            except (TypeError, ValueError) as exc:
                raise ResultsError(f"{where(self._source, f'dataset {name!r}')}: not a real array ({exc})") from exc
            array.setflags(write=False)
            data[name] = array
        if "time" in data:
            _check_time(data["time"], self._source)
        self._arrays: Mapping[str, np.ndarray] = MappingProxyType(data)
        self._setup({name: array.shape for name, array in data.items()}, attrs, dataset_attrs)

    def _setup(
        self,
        shapes: Mapping[str, tuple[int, ...]],
        attrs: Mapping[str, Any] | None,
        dataset_attrs: Mapping[str, Mapping[str, Any]] | None,
    ) -> None:
        """Check the shapes, names and attributes common to both kinds of Results and store them."""
        if "time" not in shapes:
            raise ResultsError(f"{self._source}: dataset 'time': missing (every Results needs a time axis)")
        for name, shape in shapes.items():
            if not shape:
                raise ResultsError(f"{where(self._source, f'dataset {name!r}')}: a time series needs a sample axis")
        if len(shapes["time"]) != 1:
            raise ResultsError(f"{where(self._source, 'dataset time', 'shape', shapes['time'])}: must be (n,)")
        n = shapes["time"][0]
        for name, shape in shapes.items():
            if shape[0] != n:
                raise ResultsError(
                    f"{where(self._source, f'dataset {name!r}', 'shape', shape)}: first axis must be the "
                    f"{n} samples of time"
                )
        groups = {name[:i] for name in shapes for i, char in enumerate(name) if char == "/"}
        conflicts = sorted(groups.intersection(shapes))
        if conflicts:
            raise ResultsError(f"{self._source}: dataset {conflicts[0]!r}: is also a group of other datasets")
        self._shapes: Mapping[str, tuple[int, ...]] = MappingProxyType(dict(shapes))
        self._attrs: Mapping[str, Any] = MappingProxyType(_normalize_attrs(attrs, self._source))
        per_dataset: dict[str, Mapping[str, Any]] = {}
        for name, mapping in (dataset_attrs or {}).items():
            if name not in shapes:
                raise ResultsError(f"{where(self._source, f'dataset {name!r}')}: has attributes but no data")
            per_dataset[name] = MappingProxyType(_normalize_attrs(mapping, f"{self._source}: dataset {name!r}"))
        self._dataset_attrs: Mapping[str, Mapping[str, Any]] = MappingProxyType(per_dataset)

    def _check_name(self, name: object) -> None:
        """Check that a dataset name is a relative HDF5 path of non-blank parts."""
        if not isinstance(name, str) or not all(_NAME_PART.fullmatch(part) for part in name.split("/")):
            raise ResultsError(f"{self._source}: dataset {name!r}: a name must be a path like 'joints/j4/reaction'")

    def _missing(self, name: str) -> ResultsError:
        """The error for a dataset that is not there, listing the closest names."""
        close = difflib.get_close_matches(name, self.names(), n=3, cutoff=0.8)
        hint = f"; close names: {', '.join(close)}" if close else ""
        return ResultsError(f"{where(self._source, f'dataset {name!r}')}: not in the results{hint}")

    def _rows(self, name: str, start: int, stop: int) -> np.ndarray:
        """Samples start..stop of a dataset (from memory, or read from the file)."""
        if self._file is None:
            return self._arrays[name][start:stop]
        with h5py.File(self._file, "r") as h5:
            array = np.asarray(h5[name][start:stop], dtype=np.float64)
        array.setflags(write=False)
        return array

    def __getitem__(self, name: str) -> np.ndarray:
        """The time series ``name``, shape ``(n, ...)`` (read-only)."""
        if name not in self._shapes:
            raise self._missing(name)
        return self._rows(name, 0, self._shapes[name][0])

    def __contains__(self, name: object) -> bool:
        """Whether a dataset of that name exists."""
        return name in self._shapes

    def __repr__(self) -> str:
        return f"Results({self._source!r}, {len(self)} samples, {len(self._shapes)} datasets)"

    def __len__(self) -> int:
        """The number of samples n."""
        return self._shapes["time"][0]

    @property
    def source(self) -> str:
        """The file the results were read from, or ``<results>``."""
        return self._source

    @property
    def backed_by_file(self) -> bool:
        """Whether the arrays are read from the file on each access (:meth:`open`) instead of held in memory."""
        return self._file is not None

    def names(self) -> list[str]:
        """All dataset paths, sorted."""
        return sorted(self._shapes)

    def shape(self, name: str) -> tuple[int, ...]:
        """The shape ``(n, ...)`` of a dataset, without reading it."""
        if name not in self._shapes:
            raise self._missing(name)
        return self._shapes[name]

    def group(self, prefix: str) -> list[str]:
        """The immediate children of a group, in natural order (``j2`` before ``j10``).

        Args:
            prefix: A group path such as ``joints`` or ``points/seat``; ``""`` for the top level.

        Returns:
            The names of the datasets and subgroups directly below ``prefix``, e.g. ``group("joints")`` ->
            ``["j1", "j2", ...]``; empty if there is no such group.
        """
        start = prefix.strip("/") + "/" if prefix.strip("/") else ""
        children = {name[len(start) :].split("/", 1)[0] for name in self._shapes if name.startswith(start)}
        return sorted(children, key=_natural_key)

    @property
    def time(self) -> np.ndarray:
        """Sample times [s], shape ``(n,)``."""
        return self["time"]

    @property
    def attrs(self) -> Mapping[str, Any]:
        """Attributes of the run (read-only mapping)."""
        return self._attrs

    def dataset_attrs(self, name: str) -> Mapping[str, Any]:
        """Attributes of dataset ``name`` (empty if it has none).

        Raises:
            ResultsError: There is no dataset ``name``.
        """
        if name not in self._shapes:
            raise self._missing(name)
        return self._dataset_attrs.get(name, MappingProxyType({}))

    def truncated(self, n: int) -> Results:
        """The first ``n`` samples of every time series (for interrupted runs), with the same attributes, in memory.

        Raises:
            ResultsError: ``n`` is not in ``0 .. len(time)``.
        """
        if not 0 <= n <= len(self):
            raise ResultsError(f"{where(self._source, 'truncated', 'n', n)}: must be in 0..{len(self)}")
        return Results(
            {name: self._rows(name, 0, n) for name in self._shapes},
            self._attrs,
            self._dataset_attrs,
            source=self._source,
        )

    def blocks(self, names: Sequence[str] | None = None, rows: int = ResultsWriter.CHUNK_ROWS) -> Iterator[
        dict[str, np.ndarray]
    ]:
        """The samples in consecutive blocks of ``rows`` (at least one block, empty if there are no samples).

        Args:
            names: Datasets to include (default: all).
            rows: Samples per block.

        Yields:
            Dicts of dataset path -> array of shape ``(k, ...)``, k <= rows.
        """
        chosen = self.names() if names is None else list(names)
        n = len(self)
        if self._file is None:
            for start in range(0, max(n, 1), rows):
                yield {name: self._arrays[name][start : start + rows] for name in chosen}
            return
        with h5py.File(self._file, "r") as h5:
            for start in range(0, max(n, 1), rows):
                yield {name: np.asarray(h5[name][start : start + rows], dtype=np.float64) for name in chosen}

    def write(self, path: str | Path) -> Path:
        """Write the results to an HDF5 file, atomically (see :class:`ResultsWriter` and the module docstring).

        Args:
            path: The target file; its directory must exist. A symbolic link is followed; an existing file keeps
                its permissions and group; a directory, FIFO or device is refused.

        Returns:
            The path written.

        Raises:
            ResultsError: The file cannot be written.
        """
        writer = ResultsWriter(path, len(self.time))
        try:
            for block in self.blocks():
                writer.append(block)
        except BaseException:
            writer.discard()
            raise
        writer.finish(self._attrs, self._dataset_attrs)
        return Path(path)

    @classmethod
    def read(cls, path: str | Path) -> Results:
        """Read a results file written by :meth:`write` into memory.

        Args:
            path: The HDF5 file.

        Returns:
            The results, with ``source`` set to ``path``.

        Raises:
            ResultsError: The file is missing, unreadable, not HDF5, not a crane-pin results file, or inconsistent.
        """
        file = Path(path)
        arrays: dict[str, np.ndarray] = {}

        def load(h5: h5py.File, name: str) -> None:
            arrays[name] = np.asarray(h5[name][()], dtype=np.float64)

        attrs, dataset_attrs, _ = _scan(file, load)
        return cls(arrays, attrs, dataset_attrs, source=file)

    @classmethod
    def open(cls, path: str | Path) -> Results:
        """Open a results file without loading its arrays: each ``results[name]`` reads that dataset from the file.

        For runs too long for memory (see ``simulate(..., output=...)``). ``time`` is checked block by block.

        Args:
            path: The HDF5 file.

        Returns:
            The file-backed results (:attr:`backed_by_file`), with ``source`` set to ``path``.

        Raises:
            ResultsError: As for :meth:`read`.
        """
        file = Path(path)
        attrs, dataset_attrs, shapes = _scan(file, None)
        results = cls.__new__(cls)
        results._source = str(file)
        results._file = Path(os.path.realpath(file))
        results._arrays = MappingProxyType({})
        results._setup(shapes, attrs, dataset_attrs)
        last = -math.inf
        for block in results.blocks(["time"], rows=1 << 16):
            time = block["time"]
            _check_time(np.concatenate(([last], time)) if math.isfinite(last) else time, results._source)
            last = float(time[-1]) if len(time) else last
        return results

    def csv_columns(self, names: Sequence[str] | None = None) -> tuple[list[str], list[str]]:
        """The datasets and the column names :meth:`to_csv` writes.

        A column is named by its dataset and, for arrays, by the component: the dataset attribute ``columns`` (one
        label per component, e.g. the joint names of ``q``) gives ``q/j2``; without it the index, ``q[0]`` or
        ``name[i,j]``. The dataset attribute ``units`` (one string, or one per component) is appended in brackets:
        ``q/j2 [rad]``, ``time [s]``.

        Args:
            names: Datasets to export; ``None`` for every time series. ``time`` always comes first, once.

        Returns:
            ``(datasets, columns)``: the dataset paths in column order, and one column name per scalar component.

        Raises:
            ResultsError: A name is not in the results.
        """
        chosen = self.names() if names is None else list(names)
        for name in chosen:
            if name not in self._shapes:
                raise self._missing(name)
        datasets = ["time"] + [name for name in dict.fromkeys(chosen) if name != "time"]
        columns: list[str] = []
        for name in datasets:
            shape = self._shapes[name][1:]
            count = int(np.prod(shape, dtype=np.int64))
            meta = self._dataset_attrs.get(name, {})
            labels = meta.get("columns")
            if not shape:
                parts = [name]
            elif isinstance(labels, list) and len(labels) == count:
                parts = [f"{name}/{label}" for label in labels]
            else:
                parts = [f"{name}[{','.join(map(str, index))}]" for index in np.ndindex(*shape)]
            units = meta.get("units")
            if isinstance(units, str) and units:
                parts = [f"{part} [{units}]" for part in parts]
            elif isinstance(units, list) and len(units) == len(parts):
                parts = [f"{part} [{unit}]" if unit else part for part, unit in zip(parts, units, strict=True)]
            columns.extend(parts)
        return datasets, columns

    def to_csv(self, path: str | Path, names: Sequence[str] | None = None) -> Path | None:
        """Export time series to CSV: one header row, one row per sample, lossless (``%.17g``), block by block.

        Args:
            path: The CSV file to write, atomically (:func:`atomic_output`); ``-`` for standard output.
            names: Datasets to export (see :meth:`csv_columns`); ``None`` for every time series.

        Returns:
            The path written, or None for standard output.

        Raises:
            ResultsError: A name is not in the results, or the file cannot be written.
            BrokenPipeError: Standard output's reader went away (``| head``); the command line ends quietly with
                exit 141 then, as shell tools do.
        """
        datasets, columns = self.csv_columns(names)
        if check_output(path, stdout=True) is None:
            self._write_csv(sys.stdout, datasets, columns)
            sys.stdout.flush()
            return None
        with atomic_output(path) as tmp, open(tmp, "w", newline="", encoding="utf-8") as stream:
            self._write_csv(stream, datasets, columns)
        return Path(path)

    def _write_csv(self, stream: Any, datasets: list[str], columns: list[str]) -> None:
        csv.writer(stream, lineterminator="\n").writerow(columns)
        for block in self.blocks(datasets):
            k = len(block["time"])
            if k:
                np.savetxt(stream, np.column_stack([block[name].reshape(k, -1) for name in datasets]),
                           fmt="%.17g", delimiter=",")

    def sample_rate(self) -> float:
        """The mean sample rate ``(n - 1) / (t[-1] - t[0])`` [Hz]; NaN with fewer than two samples."""
        n = len(self)
        if n < 2:
            return math.nan
        first, last = self._rows("time", 0, 1)[0], self._rows("time", n - 1, n)[0]
        return (n - 1) / float(last - first)


def _check_time(time: np.ndarray, source: str) -> None:
    """``time`` is 1-D, finite and strictly increasing."""
    if time.ndim != 1:
        raise ResultsError(f"{where(source, 'dataset time', 'shape', time.shape)}: must be (n,)")
    if not np.all(np.isfinite(time)) or np.any(np.diff(time) <= 0.0):
        raise ResultsError(f"{source}: dataset 'time': must be finite and strictly increasing")


def _scan(
    file: Path, load: Any
) -> tuple[dict[str, Any], dict[str, dict[str, Any]], dict[str, tuple[int, ...]]]:
    """Check a results file and collect its attributes and dataset shapes; ``load(h5, name)`` per dataset if given."""
    if not file.is_file():
        raise ResultsError(f"{file}: cannot read: no such file")
    if not h5py.is_hdf5(file):
        raise ResultsError(f"{file}: not a crane-pin results file: not an HDF5 file")
    dataset_attrs: dict[str, dict[str, Any]] = {}
    shapes: dict[str, tuple[int, ...]] = {}
    try:
        with h5py.File(file, "r") as h5:
            if _read_value(h5.attrs.get(FORMAT_KEY)) != FORMAT_VALUE:
                raise ResultsError(f"{file}: not a crane-pin results file: no attribute {FORMAT_KEY}='results'")
            version = _read_value(h5.attrs.get(FORMAT_VERSION_KEY))
            if version != FORMAT_VERSION:
                raise ResultsError(f"{where(file, 'root', FORMAT_VERSION_KEY, version)}: this reader knows 1")
            attrs = _read_attrs(h5.attrs, skip=_RESERVED_KEYS)

            def visit(name: str, item: object) -> None:
                if isinstance(item, h5py.Dataset):
                    if item.dtype.kind not in "fiub":
                        location = where(file, f"dataset {name!r}", "dtype", str(item.dtype))
                        raise ResultsError(f"{location}: not a real array")
                    shapes[name] = tuple(item.shape)
                    if load is not None:
                        load(h5, name)
                    if item.attrs:
                        dataset_attrs[name] = _read_attrs(item.attrs)

            h5.visititems(visit)
    except (OSError, KeyError, ValueError, json.JSONDecodeError) as exc:
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ResultsError(f"{file}: not a crane-pin results file: {message}") from exc
    return attrs, dataset_attrs, shapes
