"""What every output records about how it was made, and atomic file writes."""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import datetime as _dt
import hashlib
import io
import json
import os
import platform
import signal
import subprocess
import threading
from collections.abc import Iterator
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from hypcli import __version__
from hypcli.runfolder import locked, remove_stale_temps, temp_name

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


NEUTRAL = "neutral"
"""Field metadata of a setting added after runs were made: the value at which it behaves as the
code did before it existed (`field(default=1, metadata={NEUTRAL: 1})`)."""


def jsonable(value: Any, drop_neutral: bool = False) -> Any:
    """A config as plain JSON values: dataclasses as dicts, paths as strings, tuples as lists.

    `drop_neutral` leaves out each field at its NEUTRAL value: the record a sweep digests, so
    that adding a setting does not make finished cells run again.
    """
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: jsonable(getattr(value, f.name), drop_neutral)
                for f in dataclasses.fields(value)
                if not (drop_neutral and NEUTRAL in f.metadata
                        and getattr(value, f.name) == f.metadata[NEUTRAL])}
    if isinstance(value, dict):
        return {str(k): jsonable(v, drop_neutral) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v, drop_neutral) for v in value]
    if isinstance(value, Path):
        return str(value)
    return value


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


def sha256(path: Path) -> str:
    """The sha256 of a file's bytes, read in blocks."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def find_records(root: Path, name: str, fmt: str) -> Iterator[tuple[Path, dict[str, Any]]]:
    """Every JSON file called `name` under `root` whose "format" is `fmt`, parsed, in path
    order; files that cannot be read, or hold something else, are skipped."""
    for path in sorted(Path(root).rglob(name)):
        try:
            record = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        if isinstance(record, dict) and record.get("format") == fmt:
            yield path, record
