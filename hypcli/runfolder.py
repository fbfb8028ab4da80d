"""Outputs and inputs every command shares: checked, locked and staged output paths, and
guarded reads of JSON and model files.

- `claim_output` checks an output path is usable before any work starts and locks its name
  for the whole command, so a second writer refuses at once instead of overwriting.
- `replacing` builds a new run folder beside an old one and swaps it in only when complete.
- `RunFolder` is every stage's output folder: its `run.json` names the format and schema
  version that wrote it, the config, provenance and status ("training" until "complete").
- `loading`, `read_json` and `load_torch_file` turn damaged files into one-line `HypError`s.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import json
import os
import pickle
import shutil
import tempfile
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from hypcli.atomic import locked, remove_stale_temps, temp_name, write_json
from hypcli.errors import HypError
from hypcli.provenance import provenance

DAMAGED = (OSError, EOFError, pickle.UnpicklingError, zipfile.BadZipFile, KeyError, IndexError,
           ValueError, TypeError, AttributeError, RuntimeError, UnicodeDecodeError)
"""What torch, pickle, numpy and json raise on truncated, foreign or garbage files."""


# -- output paths -----------------------------------------------------------------------------

def check_output(path: Path, *, folder: bool) -> None:
    """Refuse an output that cannot be written, before the work that would fill it starts.

    `folder` says whether the output is a folder (a run, figures) or a file. Refused: a file
    where a folder is wanted and the reverse, a parent that is a file, and a place this
    process cannot create files in (read-only, /proc, no permission).
    """
    path = Path(path)
    if path.is_dir() and not folder:
        raise HypError(f"{path} is a directory; name a file to write")
    if path.exists() and not path.is_dir() and folder:
        raise HypError(f"{path} is a file; name a folder to write into")
    base = path if folder and path.is_dir() else path.parent
    while not base.exists() and base != base.parent:
        base = base.parent
    if not base.is_dir():
        raise HypError(f"cannot write {path}: {base} is a file, not a folder")
    try:
        fd, probe = tempfile.mkstemp(dir=base, prefix=".hyp-write-check-")
    except OSError as exc:
        raise HypError(f"cannot write {path}: cannot create files in {base} "
                       f"({exc.strerror or exc.__class__.__name__})") from None
    os.close(fd)
    os.unlink(probe)


@contextlib.contextmanager
def claim_output(path: Path, *, folder: bool) -> Iterator[Path]:
    """`check_output`, then `locked` for the rest of the command; yields `path`."""
    check_output(path, folder=folder)
    with locked(path):
        yield Path(path)


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths in one step (Linux renameat2); False where the system cannot."""
    try:
        renameat2 = ctypes.CDLL(None, use_errno=True).renameat2
    except AttributeError:
        return False
    if renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.ENOSYS, errno.EINVAL, errno.EOPNOTSUPP):
        return False
    raise OSError(code, os.strerror(code), str(b))


def replace_folder(new: Path, old: Path) -> None:
    """Put folder `new` in the place of `old` (which may exist); the old one is deleted after.

    The swap is a single step where Linux allows it; a process killed right after leaves the
    old run under `new`'s temporary name, removed by the next write to that name.
    """
    if old.exists():
        if not _exchange(new, old):
            shutil.rmtree(old)
            new.rename(old)
            return
        shutil.rmtree(new)
    else:
        new.rename(old)


@contextlib.contextmanager
def replacing(out: Path, force: bool, staged: bool = False) -> Iterator[Path]:
    """Yield the folder a new run is written into.

    Without an existing `out` that is `out` itself. With one and `force` (or always, with
    `staged`), it is a temporary folder beside it that replaces `out` only when the block
    finishes: a run that fails or is killed leaves the old run (or nothing) as it was. The
    caller checks that `out` may be replaced.
    """
    out = Path(out)
    remove_stale_temps(out)
    if not (staged or (force and out.exists())):
        yield out
        return
    staging = temp_name(out)
    staging.mkdir(parents=True)
    try:
        yield staging
        replace_folder(staging, out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


# -- run folders ------------------------------------------------------------------------------

RECORD = "run.json"
TRAINING, COMPLETE = "training", "complete"


class RunFolder:
    """A stage's run folder and its record, `run.json`: format marker, schema version, status,
    config (what decides the result, as JSON), provenance and whatever the stage adds.

    Open one with `RunFolder.new` (a fresh run), `RunFolder.resume` (continue one in place) or
    `RunFolder.open` (continue it where the config matches, else start fresh). `path` is where
    the files go: the run's own folder, or the staging folder that replaces it on success.
    """

    def __init__(self, out: Path, fmt: str, version: int, what: str, path: Path | None = None,
                 record: dict[str, Any] | None = None) -> None:
        self.out, self.format, self.version, self.what = Path(out), fmt, version, what
        self.path = Path(path) if path is not None else self.out
        self.record: dict[str, Any] = dict(record or {})

    def read(self) -> dict[str, Any]:
        """The record in `out`, checked for this format and schema version."""
        record = read_json(self.out / RECORD, "run record")
        if not isinstance(record, dict) or record.get("format") != self.format:
            raise HypError(f"{self.out} is not a {self.what}")
        if record.get("schema_version") != self.version:
            raise HypError(f"{self.out}: a {self.what} of schema version {record.get('schema_version')}, "
                           f"this hypcli reads version {self.version}")
        return record

    def write(self, status: str = TRAINING, **fields: Any) -> None:
        """Update the record (atomically): `fields` are added, `status` set."""
        self.record.update(fields, status=status)
        write_json(self.path / RECORD, self.record)

    def complete(self, **fields: Any) -> None:
        self.write(COMPLETE, **fields)

    def cell(self, key: str, expect: dict[str, Any]) -> dict[str, Any] | None:
        """Finished cell `key` of a run made of cells (cells/KEY.json, whose "key" is `key`), if
        its fields include `expect`; else None (missing, damaged or from other inputs: to redo)."""
        try:
            row = json.loads((self.path / "cells" / f"{key}.json").read_text())
        except (OSError, ValueError):
            return None
        wanted = {"key": key, **expect}
        return row if isinstance(row, dict) and all(row.get(k) == v for k, v in wanted.items()) else None

    def cells(self) -> list[dict[str, Any]]:
        """Every finished cell, by key."""
        rows = []
        for path in sorted((self.path / "cells").glob("*.json")):
            rows.append(read_json(path, "cell record"))
        return rows

    def save_cell(self, key: str, row: dict[str, Any]) -> None:
        write_json(self.path / "cells" / f"{key}.json", row)

    def _start(self, config: dict[str, Any]) -> None:
        self.path.mkdir(parents=True, exist_ok=True)
        self.record = {"format": self.format, "schema_version": self.version, "config": config,
                       "provenance": provenance()}
        self.write(TRAINING)

    def check_new(self, force: bool, resumable: bool = False) -> None:
        """Refuse a new run in `out` unless it is absent or empty, or with `force` holds a run
        of this format; stages call it before long work, `new` calls it again."""
        if self.out.exists() and not self.out.is_dir():
            raise HypError(f"{self.out} is a file; name a folder for the run")
        if not self.out.is_dir() or not any(self.out.iterdir()):
            return
        if not force:
            raise HypError(f"{self.out} exists; pass --force to replace it"
                           + (" or --resume to continue it" if resumable else ""))
        try:
            self.read()
        except HypError:
            raise HypError(f"{self.out} is not a {self.what}; --force only replaces those, choose "
                           f"another output") from None

    @classmethod
    @contextlib.contextmanager
    def new(cls, out: Path, fmt: str, version: int, what: str, config: dict[str, Any], *,
            force: bool = False, staged: bool = False, resumable: bool = False) -> Iterator[RunFolder]:
        """A fresh run. `out` must be absent or empty, or with `force` hold a run of this
        format, which the new one replaces only once the block finishes. With `staged` the run
        is always built under a temporary name and renamed into place at the end, so an
        interrupted run leaves nothing; otherwise a new run is written in place and its record
        says "training" until it is complete (`resumable` stages continue it)."""
        run = cls(out, fmt, version, what)
        run.check_new(force, resumable)
        with replacing(run.out, force, staged) as path:
            run.path = path
            run._start(config)
            yield run
        run.path = run.out

    @classmethod
    def resume(cls, out: Path, fmt: str, version: int, what: str) -> RunFolder:
        """The run in `out`, to continue in place."""
        run = cls(out, fmt, version, what)
        run.record = run.read()
        return run

    @classmethod
    def open(cls, out: Path, fmt: str, version: int, what: str, config: dict[str, Any], *,
             force: bool = False, may_differ: tuple[str, ...] = ()) -> RunFolder:
        """Continue the run in `out` when its config is this one (but for the keys in
        `may_differ`, which the new values replace); start one when `out` is absent or empty,
        or with `force`. Another config is a one-line HypError naming the first difference."""
        run = cls(out, fmt, version, what)
        if run.out.is_dir() and any(run.out.iterdir()):
            record = run.read()
            if force:
                shutil.rmtree(run.out)
            else:
                old, new = _flatten(record.get("config") or {}), _flatten(config)
                for key in sorted(set(old) | set(new)):
                    if key.split(".")[0] not in may_differ and old.get(key) != new.get(key):
                        raise HypError(f"{run.out} holds a run with {key} = {old.get(key)!r}, this one "
                                       f"has {new.get(key)!r}; pass --force to start over or choose "
                                       f"another output")
                run.record = record
                run.write(TRAINING, config=config)
                return run
        elif run.out.exists() and not run.out.is_dir():
            raise HypError(f"{run.out} is a file; name a folder for the run")
        run._start(config)
        return run


def is_complete(path: Path) -> bool:
    """Whether `path` is a run folder whose record says it is complete."""
    try:
        record = json.loads((Path(path) / RECORD).read_text())
    except (OSError, ValueError):
        return False
    return isinstance(record, dict) and record.get("status") == COMPLETE


def _flatten(record: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in record.items():
        if isinstance(value, dict):
            flat.update(_flatten(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


# -- reading ----------------------------------------------------------------------------------

def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    line = text.splitlines()[0] if text else ""
    return f"{exc.__class__.__name__}: {line[:120]}" if line else exc.__class__.__name__


@contextlib.contextmanager
def loading(path: Path, what: str = "a hypcli file") -> Iterator[None]:
    """Turn what a damaged, truncated or foreign file raises while read into one HypError."""
    try:
        yield
    except HypError:
        raise
    except FileNotFoundError as exc:
        raise HypError(f"{path}: missing {Path(exc.filename).name if exc.filename else 'file'}"
                       ) from None
    except DAMAGED as exc:
        raise HypError(f"{path}: damaged or not {what} ({_first_line(exc)})") from None


def read_json(path: Path, what: str = "JSON record") -> Any:
    """A JSON file's content; one-line HypError when it is missing or not valid JSON."""
    path = Path(path)
    if not path.is_file():
        raise HypError(f"{path}: no such file" if not path.exists() else f"{path}: not a file")
    with loading(path, f"a {what}"):
        return json.loads(path.read_text())


def load_torch_file(path: Path, what: str = "a hypcli model file") -> Any:
    """torch.load of a hypcli file (weights only, on the CPU) through the `loading` guard."""
    import torch

    path = Path(path)
    if not path.is_file():
        raise HypError(f"{path}: no such file")
    with loading(path, what):
        return torch.load(path, map_location="cpu", weights_only=True)
