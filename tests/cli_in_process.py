"""Run `hyp` in the test's own process, as a user would see it: exit code, stdout, stderr."""

from __future__ import annotations

import io
import sys
import traceback
from contextlib import redirect_stderr, redirect_stdout

import pytest

from hypcli.cli import main


def _exit_code(monkeypatch: pytest.MonkeyPatch, args: tuple[str, ...]) -> tuple[int, str]:
    """main() on ARGS: its exit code, and a traceback's text where an exception escaped it."""
    monkeypatch.setattr(sys, "argv", ["hyp", *map(str, args)])
    monkeypatch.setenv("COLUMNS", "200")
    try:
        main()
    except SystemExit as exc:
        return int(exc.code or 0), ""
    except Exception:  # noqa: BLE001 - what the user would have seen
        return 1, "Traceback\n" + traceback.format_exc()
    return 0, ""


def hyp(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture, *args: str
        ) -> tuple[int, str, str]:
    """Run `hyp ARGS` in a test; an exception escaping main() counts as a traceback on stderr."""
    code, trace = _exit_code(monkeypatch, args)
    captured = capsys.readouterr()
    return code, captured.out, captured.err + trace


def hyp_outside_a_test(*args: str) -> tuple[int, str, str]:
    """`hyp` for a fixture of module or session scope, where capsys and monkeypatch are not."""
    out, err = io.StringIO(), io.StringIO()
    with pytest.MonkeyPatch.context() as monkeypatch, redirect_stdout(out), redirect_stderr(err):
        code, trace = _exit_code(monkeypatch, args)
    return code, out.getvalue(), err.getvalue() + trace
