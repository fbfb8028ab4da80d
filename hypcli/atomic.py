"""Atomic file writes: every output is built under a temporary name and renamed into place.

- `locked` holds an exclusive `fcntl.flock` on `NAME.lock` beside the output; the lock file
  is removed on release.
- `temp_name` is where this process builds an output; `remove_stale_temps` deletes the
  `NAME.tmp-PID` files and folders that a killed process left.
- `atomic_path` and the writers on it (text, JSON, CSV, PNG) never leave a half-written
  final file.
"""

from __future__ import annotations

import contextlib
import csv
import fcntl
import glob
import io
import json
import os
import shutil
import signal
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from hypcli.errors import HypError

TEMP_MARK = ".tmp-"
"""Temporary outputs are named NAME.tmp-PID: the writer's process id follows the mark."""


# -- temporary names and locks ---------------------------------------------------------------

def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


def temp_name(final: Path) -> Path:
    """Where this process builds `final` before renaming it into place."""
    return final.with_name(f"{final.name}{TEMP_MARK}{os.getpid()}")


def remove_stale_temps(final: Path) -> None:
    """Delete temporary copies of `final` whose writing process is no longer alive."""
    final = Path(final)
    prefix = final.name + TEMP_MARK
    for stale in final.parent.glob(glob.escape(prefix) + "*"):
        pid = stale.name[len(prefix):]
        if not pid.isdigit() or int(pid) == os.getpid() or _alive(int(pid)):
            continue
        if stale.is_dir() and not stale.is_symlink():
            shutil.rmtree(stale, ignore_errors=True)
        else:
            with contextlib.suppress(FileNotFoundError):
                stale.unlink()


_held: dict[str, list[int]] = {}  # lock file -> [fd, depth]: this process's locks, reentrant


@contextlib.contextmanager
def locked(path: Path) -> Iterator[None]:
    """Hold an exclusive lock on the name `path` (file or folder) while the block runs.

    Another process holding it makes this raise HypError at once. Reentrant within a process,
    so a command that claimed its output can write files under that name through atomic_path.
    """
    lock = Path(os.path.abspath(Path(path).with_name(Path(path).name + ".lock")))
    key = str(lock)
    if key in _held:
        _held[key][1] += 1
        try:
            yield
        finally:
            _held[key][1] -= 1
        return
    lock.parent.mkdir(parents=True, exist_ok=True)
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise HypError(f"{path} is being written by another process (pid {holder}); wait "
                           f"for it to finish or choose another output") from None
        try:  # the holder before us may have removed the file we opened: lock the new one
            same = os.path.samestat(os.fstat(fd), os.stat(lock))
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    os.ftruncate(fd, 0)
    os.pwrite(fd, str(os.getpid()).encode(), 0)
    _held[key] = [fd, 1]
    try:
        yield
    finally:
        del _held[key]
        with contextlib.suppress(FileNotFoundError):
            lock.unlink()
        os.close(fd)


# -- atomic writes --------------------------------------------------------------------------

@contextlib.contextmanager
def deferred_sigint() -> Iterator[list[bool]]:
    """Hold Ctrl-C as a flag while the block runs: a file being written (C libraries such as HDF5
    may otherwise swallow it), or a training step that must not stop half-way."""
    if threading.current_thread() is not threading.main_thread():
        yield [False]
        return
    received = [False]
    previous = signal.signal(signal.SIGINT, lambda *_: received.__setitem__(0, True))
    try:
        yield received
    finally:
        signal.signal(signal.SIGINT, previous)


@contextlib.contextmanager
def atomic_path(final: Path) -> Iterator[Path]:
    """Yield a temporary path beside `final`; rename it onto `final` only on success.

    An interrupted or failed write removes the temporary file, and a killed process leaves
    it under a `.tmp-<pid>` name, never under the finished name; such leftovers of dead
    processes are removed here, on the next write to the name. The name is locked while it is
    written, so a second writer refuses (HypError) instead of silently replacing the first.
    Ctrl-C during the write is honoured when the write ends: the file is discarded and
    KeyboardInterrupt raised.
    """
    final = Path(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_name(final)
    with locked(final):
        remove_stale_temps(final)
        try:
            with deferred_sigint() as interrupted:
                yield tmp
            if interrupted[0]:
                raise KeyboardInterrupt
            os.replace(tmp, final)
        finally:
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()


def write_text(path: Path, text: str) -> None:
    """Write a text file atomically."""
    with atomic_path(Path(path)) as tmp:
        tmp.write_text(text)


def save_png(fig: Any, path: Path, dpi: int) -> Path:
    """Write a matplotlib figure to the PNG `path` atomically and close it."""
    import matplotlib.pyplot as plt

    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    plt.close(fig)
    return path


def save_figure(fig: Any, path: Path, numbers: dict[str, Any], dpi: int = 120) -> Path:
    """Lay out and write a figure to the PNG `path`, and beside it (`path` with .json) the
    numbers it draws with their provenance, both atomically."""
    from hypcli.provenance import provenance

    fig.tight_layout()
    save_png(fig, path, dpi=dpi)
    with atomic_path(Path(path).with_suffix(".json")) as tmp:
        tmp.write_text(json.dumps({**numbers, "provenance": provenance()}, indent=1))
    return Path(path)


def _json_default(value: Any) -> Any:
    if isinstance(value, (np.integer, np.bool_, np.floating)):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"cannot store {type(value).__name__} as JSON")


def write_json(path: Path, record: Any) -> None:
    """Write a JSON record atomically; numpy scalars and paths are stored as plain values."""
    write_text(path, json.dumps(record, indent=2, sort_keys=True, default=_json_default) + "\n")


def write_csv(path: Path, columns: tuple[str, ...], rows: list[dict[str, Any]]) -> None:
    """Write a CSV table atomically: a header of `columns`, then one line per row (other
    fields of a row are left out)."""
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=columns, extrasaction="ignore")
    writer.writeheader()
    writer.writerows(rows)
    write_text(path, text.getvalue())
