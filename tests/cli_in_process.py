"""Run `hyp` in the test's own process, as a user would see it: exit code, stdout, stderr."""

from __future__ import annotations

import sys
import traceback

import pytest

from hypcli.cli import main


def hyp(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture, *args: str
        ) -> tuple[int, str, str]:
    """Run `hyp ARGS`; an exception escaping main() counts as a traceback on stderr."""
    monkeypatch.setattr(sys, "argv", ["hyp", *map(str, args)])
    monkeypatch.setenv("COLUMNS", "200")
    code = 0
    try:
        main()
    except SystemExit as exc:
        code = int(exc.code or 0)
    except Exception:  # noqa: BLE001 - what the user would have seen
        captured = capsys.readouterr()
        return 1, captured.out, captured.err + "Traceback\n" + traceback.format_exc()
    captured = capsys.readouterr()
    return code, captured.out, captured.err
