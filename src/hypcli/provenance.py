"""What every output records about how it was made, and atomic file writes."""

from __future__ import annotations

import contextlib
import datetime as _dt
import os
import platform
import signal
import subprocess
import threading
from collections.abc import Iterator
from importlib import metadata
from pathlib import Path

from hypcli import __version__

_PACKAGES = ("torch", "numpy", "gymnasium", "minigrid", "h5py", "pfrl", "ale-py")


def git_commit() -> str:
    """The commit of the hypcli checkout, with '-dirty' if it has changes, or 'unknown'."""
    root = Path(__file__).resolve().parent
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, check=True, timeout=5
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=root, capture_output=True, text=True, check=True, timeout=5,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return sha + ("-dirty" if dirty else "")


def versions() -> dict[str, str]:
    """Versions of hypcli, Python and the libraries that shape results."""
    found = {"hypcli": __version__, "python": platform.python_version()}
    for name in _PACKAGES:
        with contextlib.suppress(metadata.PackageNotFoundError):
            found[name] = metadata.version(name)
    return found


def provenance() -> dict[str, object]:
    """A record to store beside any output: versions, git commit, host and time."""
    return {
        "versions": versions(),
        "git_commit": git_commit(),
        "host": platform.node(),
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    }


@contextlib.contextmanager
def _deferred_sigint() -> Iterator[list[bool]]:
    """Hold Ctrl-C while a file is written; C libraries (HDF5) may otherwise swallow it."""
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
    it under a `.tmp-<pid>` name, never under the finished name. Ctrl-C during the write is
    honoured when the write ends: the file is discarded and KeyboardInterrupt raised.
    """
    final = Path(final)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = final.with_name(f"{final.name}.tmp-{os.getpid()}")
    try:
        with _deferred_sigint() as interrupted:
            yield tmp
        if interrupted[0]:
            raise KeyboardInterrupt
        os.replace(tmp, final)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
