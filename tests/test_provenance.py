"""Provenance records and atomic writes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from hypcli import __version__
from hypcli.atomic import atomic_path
from hypcli.provenance import provenance
from hypcli.runfolder import RunFolder


def test_provenance_names_versions_and_commit() -> None:
    record = provenance()
    assert record["versions"]["hypcli"] == __version__
    assert "torch" in record["versions"] and "numpy" in record["versions"]
    assert isinstance(record["git_commit"], str) and record["git_commit"]


def test_records_name_the_cpu_and_the_instruction_set_torch_uses(tmp_path: Path) -> None:
    """Float results differ between CPU models: every record says which CPU and which kernels."""
    record = provenance()["cpu"]
    assert isinstance(record["model"], str) and record["model"] and record["model"] != "unknown"
    assert record["torch_threads"] >= 1
    with RunFolder.new(tmp_path / "run", "test.run", 1, "test run", {}) as run:
        run.complete()
    assert json.loads((tmp_path / "run" / "run.json").read_text())["provenance"]["cpu"]["model"] == record["model"]
    # torch held to its plain kernels, and oneDNN limited: the record says so
    env = {**os.environ, "ATEN_CPU_CAPABILITY": "default", "ONEDNN_MAX_CPU_ISA": "AVX2"}
    code = "import json; from hypcli.provenance import provenance; print(json.dumps(provenance()['cpu']))"
    limited = json.loads(subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                                        check=True).stdout)
    assert limited["torch_capability"] == "DEFAULT" and limited["onednn_max_isa"] == "AVX2"
    assert limited["model"] == record["model"]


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
