"""What every output records about how it was made, and the plain JSON form of a config."""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as _dt
import hashlib
import json
import platform
import subprocess
from collections.abc import Iterator
from importlib import metadata
from pathlib import Path
from typing import Any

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
