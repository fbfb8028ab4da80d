"""The `hyp` command line, run as a user would: exit codes, one-line errors, outputs."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import pytest

from hypcli import __version__


def hyp(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hypcli", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=300, env={**os.environ, "COLUMNS": "200"})


def assert_one_line_error(result: subprocess.CompletedProcess, *words: str) -> None:
    assert result.returncode != 0
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    for word in words:
        assert word in lines[0], lines[0]


def test_version_and_help() -> None:
    result = hyp("--version")
    assert result.returncode == 0 and __version__ in result.stdout
    result = hyp("--help")
    assert result.returncode == 0
    for command in ("collect", "inspect"):
        assert command in result.stdout


def test_collect_and_inspect(tmp_path: Path) -> None:
    out = tmp_path / "labeled.h5"
    result = hyp("collect", "minigrid", "--seeds", "0", "--out", str(out), "--random-placements", "20",
                 "--quiet")
    assert result.returncode == 0, result.stderr
    assert out.exists() and "CollectRedKey" in result.stdout
    montage = tmp_path / "montage.png"
    result = hyp("inspect", str(out), "--montage", str(montage))
    assert result.returncode == 0, result.stderr
    assert "hypcli/doormultikey/labeled-v0" in result.stdout
    assert montage.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert_one_line_error(hyp("collect", "minigrid", "--out", str(out), "--quiet"), "exists", "--force")


@pytest.fixture
def small_file(tmp_path: Path) -> Path:
    out = tmp_path / "d.h5"
    assert hyp("collect", "minigrid", "--out", str(out), "--random-placements", "0",
               "--quiet").returncode == 0
    return out


def test_bad_files(tmp_path: Path, small_file: Path) -> None:
    assert_one_line_error(hyp("inspect", str(tmp_path / "absent.h5")), "no such file")
    text = tmp_path / "text.h5"
    text.write_text("not hdf5")
    assert_one_line_error(hyp("inspect", str(text)), "not an HDF5 file")
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(small_file.read_bytes()[:100_000])
    assert_one_line_error(hyp("inspect", str(truncated)), "truncated.h5")
    with h5py.File(small_file, "a") as f:
        f.attrs["schema_version"] = 7
    assert_one_line_error(hyp("inspect", str(small_file)), "schema version 7")
    with h5py.File(small_file, "a") as f:
        f.attrs["schema_version"] = 1
        del f["labels/OpenRedDoor"]
        f["labels/OpenRedDoor"] = [0, 1]
    assert_one_line_error(hyp("inspect", str(small_file)), "labels/OpenRedDoor has shape")
    with h5py.File(small_file, "a") as f:
        del f["labels/OpenRedDoor"]
        f["labels/OpenRedDoor"] = f["labels/GoToGoal"][()]
        f["labels/FlyToMoon"] = f["labels/GoToGoal"][()]
    assert_one_line_error(hyp("inspect", str(small_file)), "unknown subgoal 'FlyToMoon'")


def test_bad_options() -> None:
    assert_one_line_error(hyp("collect", "atari"), "atari")
    assert_one_line_error(hyp("collect", "minigrid", "--seeds", "x"), "seeds")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL])
def test_interrupted_collection_leaves_no_file(tmp_path: Path, sig: signal.Signals) -> None:
    out = tmp_path / "big.h5"
    proc = subprocess.Popen([sys.executable, "-m", "hypcli", "collect", "minigrid", "--seeds", "0-9",
                             "--random-placements", "3000", "--out", str(out), "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 60
    while time.time() < deadline and not list(tmp_path.glob("big.h5.tmp-*")):
        time.sleep(0.05)  # wait until the file is being written
    proc.send_signal(sig)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode != 0
    assert not out.exists()
    if sig == signal.SIGINT:
        assert "Traceback" not in stderr
        assert list(tmp_path.iterdir()) == [], "a clean interrupt removes its temp file"


def test_help_reads_at_80_columns() -> None:
    """Every command's --help at 80 columns: no line longer, and every option's names and its
    default, as click writes them, whole (a line break between words is not a cut)."""
    import re

    import typer.main
    from typer.testing import CliRunner

    from hypcli.cli import app

    root = typer.main.get_command(app)
    commands = [([name], cmd) for name, cmd in root.commands.items() if not hasattr(cmd, "commands")]
    commands += [([group, name], cmd) for group, sub in root.commands.items()
                 if hasattr(sub, "commands") for name, cmd in sub.commands.items()]
    assert len(commands) >= 12
    for words, command in commands:
        result = CliRunner().invoke(app, [*words, "--help"], env={"COLUMNS": "80"})
        assert result.exit_code == 0, (words, result.output)
        text = result.output
        assert max(map(len, text.splitlines())) <= 80, words
        assert "…" not in text, words
        flat = " ".join(text.split())
        with command.context_class(command, info_name=words[-1]) as ctx:
            for param in command.params:
                record = param.get_help_record(ctx)
                if record is None:
                    continue
                names, help_ = record
                assert " ".join(names.split()) in flat, (words, names)
                extra = re.search(r"\[[^\[\]]*\]$", help_.strip())
                if extra:
                    assert " ".join(extra.group(0).split()) in flat, (words, extra.group(0))
                default = re.search(r"\(default: [^()]*\)", help_)
                if default:
                    assert " ".join(default.group(0).split()) in flat, (words, default.group(0))
