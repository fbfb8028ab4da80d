"""Provenance records and atomic writes."""

from __future__ import annotations

from pathlib import Path

import pytest

from hypcli import __version__
from hypcli.atomic import atomic_path
from hypcli.provenance import provenance


def test_provenance_names_versions_and_commit() -> None:
    record = provenance()
    assert record["versions"]["hypcli"] == __version__
    assert "torch" in record["versions"] and "numpy" in record["versions"]
    assert isinstance(record["git_commit"], str) and record["git_commit"]


def test_atomic_path_renames_on_success(tmp_path: Path) -> None:
    final = tmp_path / "out.txt"
    with atomic_path(final) as tmp:
        tmp.write_text("done")
        assert not final.exists()
    assert final.read_text() == "done"
    assert list(tmp_path.iterdir()) == [final]


def test_atomic_path_leaves_nothing_when_interrupted(tmp_path: Path) -> None:
    final = tmp_path / "out.txt"
    final.write_text("old")
    with pytest.raises(KeyboardInterrupt):
        with atomic_path(final) as tmp:
            tmp.write_text("half")
            raise KeyboardInterrupt
    assert final.read_text() == "old", "the finished file is untouched"
    assert list(tmp_path.iterdir()) == [final]
