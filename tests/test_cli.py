"""The `hyp` command line as a user sees it: exit codes, one-line errors, outputs. Most run
in-process (tests/cli_in_process.py); the real executable is run where the process is the
point: its exit code and stderr, and interruption by a signal."""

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

sys.path.insert(0, str(Path(__file__).parent))
from cli_in_process import hyp as hyp_in_process  # noqa: E402


def hyp(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    """`python -m hypcli ARGS` in a fresh interpreter."""
    return subprocess.run([sys.executable, "-m", "hypcli", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=300, env={**os.environ, "COLUMNS": "200"})


def assert_one_line_error(result: subprocess.CompletedProcess | tuple[int, str, str], *words: str) -> None:
    code, stderr = (result[0], result[2]) if isinstance(result, tuple) else (result.returncode, result.stderr)
    assert code != 0
    assert "Traceback" not in stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    for word in words:
        assert word in lines[0], lines[0]


def test_version_and_help(monkeypatch, capsys) -> None:
    code, stdout, _ = hyp_in_process(monkeypatch, capsys, "--version")  # the real executable: test_bad_options
    assert code == 0 and stdout.strip() == f"hyp {__version__}"
    code, stdout, _ = hyp_in_process(monkeypatch, capsys, "--help")
    assert code == 0
    for command in ("collect", "inspect"):
        assert command in stdout


def test_the_command_line_imports_no_torch() -> None:
    """`hyp --help` stays quick: the CLI reads its configs from modules free of torch and
    minigrid (`hypcli.agent.config`, ...), and a command imports them only when its stage runs."""
    code = "import sys, hypcli.cli; print(sorted(m for m in ('torch', 'pfrl', 'minigrid') if m in sys.modules))"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]"


def test_collect_and_inspect(tmp_path: Path, monkeypatch, capsys) -> None:
    out = tmp_path / "labeled.h5"
    code, stdout, stderr = hyp_in_process(monkeypatch, capsys, "collect", "minigrid", "--seeds", "0",
                                          "--out", out, "--random-placements", "20", "--quiet")
    assert code == 0, stderr
    assert out.exists() and "CollectRedKey" in stdout
    montage = tmp_path / "montage.png"
    code, stdout, stderr = hyp_in_process(monkeypatch, capsys, "inspect", out, "--montage", montage)
    assert code == 0, stderr
    assert "hypcli/doormultikey/labeled-v0" in stdout
    assert montage.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert_one_line_error(hyp_in_process(monkeypatch, capsys, "collect", "minigrid", "--out", out,
                                         "--quiet"), "exists", "--force")


@pytest.fixture
def small_file(tmp_path: Path, monkeypatch, capsys) -> Path:
    out = tmp_path / "d.h5"
    assert hyp_in_process(monkeypatch, capsys, "collect", "minigrid", "--out", out,
                          "--random-placements", "0", "--quiet")[0] == 0
    return out


def test_bad_files(tmp_path: Path, small_file: Path, monkeypatch, capsys) -> None:
    def inspect(path: Path) -> tuple[int, str, str]:
        return hyp_in_process(monkeypatch, capsys, "inspect", path)

    assert_one_line_error(inspect(tmp_path / "absent.h5"), "no such file")
    text = tmp_path / "text.h5"
    text.write_text("not hdf5")
    assert_one_line_error(inspect(text), "not an HDF5 file")
    truncated = tmp_path / "truncated.h5"
    truncated.write_bytes(small_file.read_bytes()[:100_000])
    assert_one_line_error(inspect(truncated), "truncated.h5")
    with h5py.File(small_file, "a") as f:
        f.attrs["schema_version"] = 7
    assert_one_line_error(inspect(small_file), "schema version 7")
    with h5py.File(small_file, "a") as f:
        f.attrs["schema_version"] = 1
        del f["labels/OpenRedDoor"]
        f["labels/OpenRedDoor"] = [0, 1]
    assert_one_line_error(inspect(small_file), "labels/OpenRedDoor has shape")
    with h5py.File(small_file, "a") as f:
        del f["labels/OpenRedDoor"]
        f["labels/OpenRedDoor"] = f["labels/GoToGoal"][()]
        f["labels/FlyToMoon"] = f["labels/GoToGoal"][()]
    assert_one_line_error(inspect(small_file), "unknown subgoal 'FlyToMoon'")


def test_bad_options(monkeypatch, capsys) -> None:
    assert_one_line_error(hyp("collect", "atari"), "atari")  # the real executable's stderr
    assert_one_line_error(hyp_in_process(monkeypatch, capsys, "collect", "minigrid", "--seeds", "x"),
                          "seeds")


def test_interrupted_collection_leaves_no_file(tmp_path: Path) -> None:
    """Ctrl-C while the file is being written: no file, no temp file, no traceback (SIGKILL,
    which leaves a temp file for the next write to remove: tests/test_probe.py)."""
    out = tmp_path / "big.h5"
    proc = subprocess.Popen([sys.executable, "-m", "hypcli", "collect", "minigrid", "--seeds", "0-9",
                             "--random-placements", "3000", "--out", str(out), "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 600  # generous: a loaded machine takes a minute to start it
    while time.time() < deadline and proc.poll() is None and not list(tmp_path.glob("big.h5.tmp-*")):
        time.sleep(0.05)  # wait until the file is being written
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=600)
    assert proc.returncode != 0
    assert not out.exists()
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
