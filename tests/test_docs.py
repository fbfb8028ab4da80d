"""The README and docs/ stay true: the README is short and its commands parse, docs/commands.md is
the CLI's own reference, no commit hash sits outside a results page's provenance header, and every
results page regenerates byte for byte from its report.json (and from a real tiny sweep).

Regenerate docs/commands.md after changing a command:
    PYTHONPATH=. python tests/test_docs.py > docs/commands.md
"""

from __future__ import annotations

import json
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
DOCS = REPO / "docs"
RESULTS = DOCS / "results"
HEX = re.compile(r"\b[0-9a-f]{7,40}\b")


# -- the command reference ----------------------------------------------------------------------

def _commands() -> list[tuple[list[str], object]]:
    import typer

    from hypcli.cli import app

    found = []

    def walk(command: object, path: list[str]) -> None:
        subcommands = getattr(command, "commands", None)
        if subcommands:
            for name, sub in subcommands.items():
                walk(sub, [*path, name])
        else:
            found.append((path, command))

    walk(typer.main.get_command(app), [])
    return found


def _cell(text: object) -> str:
    return " ".join(str(text).split()).replace("|", "\\|")


def command_reference() -> str:
    """docs/commands.md: every command of `hyp`, each option with its default and help."""
    lines = ["# Command reference", "",
             "Every `hyp` command and option, as `--help` states them (generated from the CLI: "
             "`PYTHONPATH=. python tests/test_docs.py > docs/commands.md`; a test fails when it "
             "is stale). How the stages fit together: [design.md](design.md); experiments as "
             "specs: [sweeps.md](sweeps.md).", ""]
    for path, command in _commands():
        name = " ".join(["hyp", *path])
        lines += [f"## `{name}`", "", _cell(command.help or ""), ""]
        args = [p for p in command.params if not getattr(p, "opts", [""])[0].startswith("-")]
        opts = [p for p in command.params if p not in args and p.name != "help"]
        usage = " ".join([name, *(p.name.upper() for p in args), "[OPTIONS]" if opts else ""]).strip()
        lines += ["```", usage, "```", ""]
        rows = [(f"`{p.name.upper()}`", "required" if p.required else f"`{p.default}`", p.help or "")
                for p in args]
        for p in opts:
            flags = " / ".join(f"`{o}`" for o in [*p.opts, *p.secondary_opts])
            default = "required" if p.required else ("-" if p.default is None else f"`{p.default}`")
            rows.append((flags, default, p.help or ""))
        if rows:
            lines += ["| argument or option | default | what |", "|---|---|---|"]
            lines += [f"| {a} | {_cell(d)} | {_cell(h)} |" for a, d, h in rows]
            lines.append("")
    return "\n".join(lines)


def test_commands_md_is_the_clis_own_reference() -> None:
    assert (DOCS / "commands.md").read_text() == command_reference(), \
        "docs/commands.md is stale: PYTHONPATH=. python tests/test_docs.py > docs/commands.md"


# -- the README ---------------------------------------------------------------------------------

def _code_lines(text: str) -> list[str]:
    """The `hyp ...` commands in the text's fenced code blocks, continuations joined, comments cut."""
    commands, inside, pending = [], False, ""
    for line in text.splitlines():
        if line.startswith("```"):
            inside = not inside
            continue
        if not inside:
            continue
        line = pending + line.split(" #")[0].strip()
        if line.endswith("\\"):
            pending = line[:-1] + " "
            continue
        pending = ""
        if line.startswith("hyp "):
            commands.append(line)
    return commands


def test_readme_is_a_short_front_door() -> None:
    lines = README.read_text().splitlines()
    assert len(lines) <= 200, f"README.md has {len(lines)} lines (at most 200)"
    assert lines[:3] == ["# hypcli — `hyp`", "", "```bash"]
    assert lines[3:5] == ["make demo   # set up .venv and run the DoorMultiKey demo pipeline",
                          "make test   # set up .venv and run the test suite"]
    table = next(i for i, line in enumerate(lines) if line.startswith("| stage | command |"))
    assert table < 80, f"the pipeline table starts at line {table + 1}"


def test_every_hyp_line_in_the_readme_parses(monkeypatch, capsys) -> None:
    from cli_in_process import hyp

    from hypcli.experiments.sweep.spec import spec_names

    commands = _code_lines(README.read_text())
    assert len(commands) >= 8, commands
    for line in commands:
        args = shlex.split(line)[1:]
        if args[0] == "sweep":
            assert args[1] in spec_names(), f"{line}: no packaged spec {args[1]}"
            extra = [] if "--dry-run" in args else ["--dry-run"]
        else:
            extra = ["--help"]
        code, out, err = hyp(monkeypatch, capsys, *args, *extra)
        assert code == 0, f"{line}: exit {code}: {err.strip()}"


def test_every_spec_and_doc_the_readme_names_exists() -> None:
    from hypcli.experiments.sweep.spec import spec_names

    text = README.read_text()
    for name in re.findall(r"`((?:doormultikey|montezuma)-[a-z0-9-]+)`", text):
        assert name in spec_names() or name.rstrip("-") in {"montezuma-fig2", "montezuma-fig34"}, name
    for link in re.findall(r"\]\(([^)#]+)\)", text):
        if not link.startswith("http"):
            assert (REPO / link).exists(), f"README links to {link}, which does not exist"


def test_each_number_in_a_readme_row_that_links_a_page_is_on_that_page() -> None:
    rows = [line for line in README.read_text().splitlines()
            if line.startswith("|") and "docs/results/" in line]
    assert rows, "the README's results table links no page"
    for row in rows:
        page = REPO / re.search(r"\((docs/results/[^)]+)\)", row).group(1)
        text = page.read_text()
        shown = re.sub(r"\([^)]*\)|`[^`]*`", "", row)  # links and spec names are not results
        for number in re.findall(r"\d[\d,.]*", shown):
            assert number.rstrip(".,") in text, f"README: {number} is not on {page.name}: {row}"


def _hours(hours: float) -> str:
    return f"{hours:.2f}" if hours < 1 else f"{hours:.1f}" if hours < 100 else f"{hours:.0f}"


def test_each_cpu_hours_in_the_readmes_spec_table_is_that_specs_dry_run(tmp_path) -> None:
    from hypcli.experiments.sweep.plan import plan
    from hypcli.experiments.sweep.spec import load_spec, spec_names

    shown = {}
    for line in README.read_text().splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 4 and cells[0].strip("`") in spec_names():
            shown[cells[0].strip("`")] = cells[3]
    assert len(shown) >= 15
    for name, hours in shown.items():
        cells = plan(load_spec(name, runs=tmp_path / name))  # a fresh folder: every cell to run
        assert hours == _hours(sum(c.estimate for c in cells) / 3600), f"README's {name} row"


# -- commit hashes --------------------------------------------------------------------------------

def _is_commit(word: str) -> bool:
    if not (re.search(r"[a-f]", word) and re.search(r"[0-9]", word)):
        return False
    found = subprocess.run(["git", "cat-file", "-e", f"{word}^{{commit}}"], cwd=REPO,
                           capture_output=True).returncode == 0
    return found or len(word) == 40


def _provenance_header(path: Path) -> int:
    """How many lines at the top of a results page are its provenance header (before the first
    section); 0 for every other file."""
    if RESULTS not in path.parents or path.name != "report.md":
        return 0
    lines = path.read_text().splitlines()
    return next((i for i, line in enumerate(lines) if line.startswith("## ")), len(lines))


def _hashes(files: list[Path]) -> list[str]:
    hits = []
    for path in files:
        skip = _provenance_header(path)
        for number, line in enumerate(path.read_text().splitlines()):
            if number >= skip:
                hits += [f"{path.relative_to(REPO)}:{number + 1}: {w}" for w in HEX.findall(line)
                         if _is_commit(w)]
    return hits


def test_no_commit_hash_in_the_readme_or_docs() -> None:
    files = [README, REPO / "figures" / "README.md", REPO / "datasets" / "README.md",
             *sorted(DOCS.rglob("*.md"))]
    assert _hashes(files) == []


def test_no_commit_hash_in_the_package() -> None:
    files = sorted(p for ext in ("*.py", "*.yaml") for p in (REPO / "hypcli").rglob(ext))
    assert _hashes(files) == []


# -- results pages ----------------------------------------------------------------------------------

def _pages() -> list[Path]:
    return sorted(p.parent for p in RESULTS.glob("*/report.json"))


def test_there_are_committed_results_pages() -> None:
    assert _pages(), "no docs/results/*/report.json"


@pytest.mark.parametrize("page", _pages(), ids=lambda p: p.name)
def test_each_results_page_regenerates_byte_for_byte(page: Path) -> None:
    from hypcli.experiments.reporting.pages import load_data, render_page

    assert render_page(load_data(page)) == (page / "report.md").read_text()
    for figure in load_data(page)["figures"]:
        assert (page / figure["file"]).is_file(), f"{page.name}: {figure['file']} missing"


def test_steps_to_is_the_first_window_that_reaches_the_level() -> None:
    from hypcli.experiments.reporting.pages import steps_to

    rewards = [0.0] * 5 + [1.0] * 20 + [0.0] * 3
    episodes = [[100 * (i + 1), r, 100, 1] for i, r in enumerate(rewards)]
    # 20 in a row average 0.8 first when 16 of the last 20 are 1: the 21st episode, ending at 2,100
    assert steps_to(episodes) == 2100
    assert steps_to(episodes, level=1.0) == 2500
    assert steps_to(episodes[:19]) is None
    assert steps_to([[100, 0.5, 1, 1]] * 30) is None


def test_render_page_refuses_a_folder_without_page_data(tmp_path, monkeypatch, capsys) -> None:
    from cli_in_process import hyp

    code, _, err = hyp(monkeypatch, capsys, "render-page", tmp_path)
    assert code == 2 and "no report.json" in err and len(err.strip().splitlines()) == 1
    (tmp_path / "report.json").write_text(json.dumps({"rows": []}))
    code, _, err = hyp(monkeypatch, capsys, "render-page", tmp_path)
    assert code == 2 and "not a results page" in err and "Traceback" not in err


@pytest.fixture(scope="module")
def tiny_sweep(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """tests/specs/pages-tiny.yaml run for real (collect, train, evaluate, six agents, report)."""
    pytest.importorskip("ray")
    cwd = tmp_path_factory.mktemp("sweep")
    env = {"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin", "HOME": str(cwd)}
    result = subprocess.run([sys.executable, "-m", "hypcli", "sweep",
                             str(REPO / "tests" / "specs" / "pages-tiny.yaml"), "--num-cpus", "2"],
                            cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    return cwd / "runs" / "pages-tiny"


def test_a_real_sweeps_page_holds_its_runs_and_regenerates(tiny_sweep: Path, tmp_path, monkeypatch,
                                                           capsys) -> None:
    from cli_in_process import hyp

    from hypcli.experiments.reporting.pages import steps_to
    from hypcli.provenance import cpu

    page = tmp_path / "page"
    code, _, err = hyp(monkeypatch, capsys, "report", tiny_sweep, "--out", page)
    assert code == 0, err
    data = json.loads((page / "report.json").read_text())
    text = (page / "report.md").read_text()
    assert [s["spec"] for s in data["sweeps"]] == ["pages-tiny"] and data["sweeps"][0]["finished"]
    assert data["written"]["cpu_model"] and "- spec [`pages-tiny`](specs/pages-tiny.yaml)" in text
    [run_cpu] = data["run_cpus"]  # the runs' CPU and the instruction set torch used, in the header
    assert run_cpu.startswith(f"{cpu()['model']}, torch ") and f"- agent runs made on {run_cpu}\n" in text
    assert "the sweep record names none" not in text
    assert (page / "specs" / "pages-tiny.yaml").is_file()
    runs = sorted((tiny_sweep / "agent").glob("*/run.json"))
    assert len(data["agents"]) == len(runs) == 6
    by_folder = {Path(a["folder"]).name: a for a in data["agents"]}
    for path in runs:
        record = json.loads(path.read_text())
        episodes = json.loads((path.parent / "records.json").read_text())["episodes"]
        row = by_folder[path.parent.name]
        assert row["final_mean_reward"] == record["summary"]["final_mean_reward"]
        assert row["steps"] == record["summary"]["steps"] == 400
        assert row["steps_to_0.8"] == steps_to(episodes) and row["episodes"] == len(episodes)
    evals = sorted((tiny_sweep / "eval").glob("*/eval.json"))
    assert len(evals) == 2 and len(data["classifiers"]) == 2 * 5  # 2 seeds x 5 subgoals, one file
    first = json.loads(evals[0].read_text())["datasets"][0]["subgoals"]["OpenRedDoor"]
    row = next(r for r in data["classifiers"] if r["seed"] == 0 and r["subgoal"] == "OpenRedDoor")
    assert row["per_task_mean"] == first["per_task"]["summary"]["mean"]
    assert "| method | task 3, seed 0 | task 4, seed 1 |" in text and "figure5.png" in text

    (page / "report.md").unlink()
    code, _, err = hyp(monkeypatch, capsys, "render-page", page)
    assert code == 0, err
    assert (page / "report.md").read_text() == text
    data["agents"][0]["final_mean_reward"] = 0.123456  # the page is the JSON's, not the runs'
    (page / "report.json").write_text(json.dumps(data))
    hyp(monkeypatch, capsys, "render-page", page)
    assert "0.123" in (page / "report.md").read_text()


if __name__ == "__main__":
    sys.stdout.write(command_reference())
