"""Shared output guards: locks, stale temporary files, staged replacement, guarded reads."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from hypcli.atomic import atomic_path, write_text
from hypcli.errors import HypError
from hypcli.runfolder import check_output, claim_output, load_torch_file, read_json, replacing

HOLD = ("import sys, time; from hypcli.atomic import locked\n"
        "with locked(sys.argv[1]):\n    print('held', flush=True); time.sleep(60)\n")


@pytest.fixture
def holder(tmp_path: Path):
    """Another process holding the lock on tmp_path/out.h5 until the test ends."""
    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(tmp_path / "out.h5")],
                            stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stdout.readline().strip() == "held"
    yield proc
    proc.kill()
    proc.wait()


def test_second_writer_refuses_while_the_first_holds_the_name(tmp_path: Path, holder) -> None:
    out = tmp_path / "out.h5"
    with pytest.raises(HypError, match=f"being written by another process \\(pid {holder.pid}\\)"):
        with atomic_path(out) as tmp:
            tmp.write_text("second")
    assert not out.exists()
    holder.kill()
    holder.wait()
    write_text(out, "after")  # a dead holder's lock file is no obstacle
    assert out.read_text() == "after"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.h5"], "the lock file is removed"


def test_locks_are_reentrant_in_one_process(tmp_path: Path) -> None:
    out = tmp_path / "out.h5"
    with claim_output(out, folder=False):
        write_text(out, "x")  # atomic_path locks the name again
        assert (tmp_path / "out.h5.lock").exists()
    assert not (tmp_path / "out.h5.lock").exists()


def dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_stale_temps_of_dead_processes_are_removed_on_the_next_write(tmp_path: Path) -> None:
    out = tmp_path / "out.h5"
    stale = tmp_path / f"out.h5.tmp-{dead_pid()}"
    stale.write_text("half")
    stale_dir = tmp_path / f"run.tmp-{dead_pid()}"
    stale_dir.mkdir()
    live = tmp_path / f"out.h5.tmp-{os.getppid()}"  # a process that is alive
    live.write_text("still being written")
    other = tmp_path / f"other.h5.tmp-{dead_pid()}"  # another name: not this write's business
    other.write_text("x")
    write_text(out, "done")
    assert not stale.exists() and live.exists() and other.exists()
    with replacing(tmp_path / "run", force=False):
        pass
    assert not stale_dir.exists()


def test_force_replaces_the_old_run_only_when_the_new_one_is_complete(tmp_path: Path) -> None:
    run = tmp_path / "run"
    run.mkdir()
    (run / "old.txt").write_text("old")
    with pytest.raises(RuntimeError):
        with replacing(run, force=True) as folder:
            assert folder != run and folder.parent == tmp_path
            (folder / "new.txt").write_text("half")
            assert (run / "old.txt").exists(), "the old run stays while the new one is made"
            raise RuntimeError("killed")
    assert [p.name for p in run.iterdir()] == ["old.txt"]
    with replacing(run, force=True) as folder:
        (folder / "new.txt").write_text("new")
    assert [p.name for p in run.iterdir()] == ["new.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


@pytest.mark.parametrize("make, folder, words", [
    (lambda p: (p / "f").write_text("x") and p / "f" / "out", False, "is a file, not a folder"),
    (lambda p: (p / "d").mkdir() or p / "d", False, "is a directory"),
    (lambda p: (p / "f").write_text("x") and p / "f", True, "is a file"),
    (lambda p: Path("/proc/hyp-test/out"), True, "cannot create files in /proc"),
])
def test_unusable_outputs_are_refused(tmp_path: Path, make, folder: bool, words: str) -> None:
    with pytest.raises(HypError, match=words):
        check_output(make(tmp_path), folder=folder)


def test_damaged_files_read_as_one_line_errors(tmp_path: Path) -> None:
    text = tmp_path / "model.pt"
    text.write_text("not a model\n")
    with pytest.raises(HypError, match="model.pt: damaged or not a hypcli model file"):
        load_torch_file(text)
    with pytest.raises(HypError, match="no such file"):
        read_json(tmp_path / "run.json")
    (tmp_path / "run.json").write_text("{")
    with pytest.raises(HypError, match="run.json: damaged or not a JSON record"):
        read_json(tmp_path / "run.json")


# -- run folders ------------------------------------------------------------------------------

def test_run_folder_records_format_status_and_config(tmp_path: Path) -> None:
    from hypcli.runfolder import RunFolder, is_complete

    out = tmp_path / "run"
    with RunFolder.new(out, "hypcli.test", 3, "test run", {"steps": 5}) as run:
        record = read_json(out / "run.json")
        assert record["status"] == "training" and record["format"] == "hypcli.test"
        assert record["schema_version"] == 3 and record["config"] == {"steps": 5}
        assert "git_commit" in record["provenance"] and not is_complete(out)
        run.complete(score=1.0)
    assert is_complete(out) and read_json(out / "run.json")["score"] == 1.0
    assert RunFolder.resume(out, "hypcli.test", 3, "test run").record["score"] == 1.0
    with pytest.raises(HypError, match="exists; pass --force"):
        RunFolder(out, "hypcli.test", 3, "test run").check_new(force=False)
    with pytest.raises(HypError, match="schema version 3, this hypcli reads version 4"):
        RunFolder.resume(out, "hypcli.test", 4, "test run")
    with pytest.raises(HypError, match="is not a other run; --force only replaces those"):
        RunFolder(out, "hypcli.other", 1, "other run").check_new(force=True)


def test_staged_run_leaves_nothing_when_interrupted(tmp_path: Path) -> None:
    from hypcli.runfolder import RunFolder

    out = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        with RunFolder.new(out, "hypcli.test", 1, "test run", {}, staged=True) as run:
            assert run.path != out and (run.path / "run.json").is_file()
            raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


def test_open_continues_the_same_config_and_names_a_difference(tmp_path: Path) -> None:
    from hypcli.runfolder import RunFolder

    out = tmp_path / "run"
    RunFolder.open(out, "hypcli.test", 1, "test run", {"a": {"b": 1}, "seeds": [0]})
    (out / "cell.json").write_text("{}")
    again = RunFolder.open(out, "hypcli.test", 1, "test run", {"a": {"b": 1}, "seeds": [0, 1]},
                           may_differ=("seeds",))
    assert (again.path / "cell.json").is_file()
    assert read_json(out / "run.json")["config"]["seeds"] == [0, 1]
    with pytest.raises(HypError, match=r"holds a run with a.b = 1, this one has 2"):
        RunFolder.open(out, "hypcli.test", 1, "test run", {"a": {"b": 2}, "seeds": [0]})
    fresh = RunFolder.open(out, "hypcli.test", 1, "test run", {"a": {"b": 2}}, force=True)
    assert not (fresh.path / "cell.json").exists()
