"""The `hyp` command line: parses options and calls one stage function per command."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.console import Console

from hypcli import __version__
from hypcli.errors import HypError

app = typer.Typer(name="hyp", no_args_is_help=True, add_completion=False,
                  pretty_exceptions_enable=False,
                  help="Learn subgoal hypotheses, turn them into options, and let an agent choose.")
collect_app = typer.Typer(no_args_is_help=True, help="Collect subgoal datasets (HDF5).")
app.add_typer(collect_app, name="collect")

out = Console()
err = Console(stderr=True)


def parse_seeds(text: str) -> list[int]:
    """'0', '1,2' or '3-9' (ranges inclusive) -> a list of seeds."""
    seeds: list[int] = []
    try:
        for part in text.split(","):
            part = part.strip()
            if "-" in part[1:]:
                lo, hi = part.split("-", 1) if not part.startswith("-") else (part, part)
                seeds.extend(range(int(lo), int(hi) + 1))
            else:
                seeds.append(int(part))
    except ValueError:
        raise HypError(f"cannot read seeds '{text}': use e.g. 0, 1,2 or 3-9") from None
    if not seeds or any(s < 0 for s in seeds):
        raise HypError(f"cannot read seeds '{text}': seeds are non-negative integers")
    return seeds


def _version(value: bool) -> None:
    if value:
        out.print(f"hyp {__version__}")
        raise typer.Exit()


@app.callback()
def root(version: Annotated[Optional[bool], typer.Option(
        "--version", callback=_version, is_eager=True, help="Print the version and exit.")] = None) -> None:
    """hyp: the whole subgoal-hypotheses pipeline, from environments to figures."""


@collect_app.command("minigrid")
def collect_minigrid_cmd(
    seeds: Annotated[str, typer.Option(help="Task seeds (layouts): '0', '1,2' or '3-9'.")] = "0",
    out_path: Annotated[Path, typer.Option("--out", help="Output HDF5 file.")] =
        Path("datasets/doormultikey-labeled.h5"),
    unlabeled: Annotated[bool, typer.Option(
        "--unlabeled", help="Mark the file as unlabeled: its true labels are kept for evaluation only.")] = False,
    random_placements: Annotated[int, typer.Option(
        min=0, help="Random agent/key/door placements per seed, beyond the systematic states.")] = 500,
    rng_seed: Annotated[int, typer.Option(help="Seed of the random placements.")] = 0,
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing output file.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
) -> None:
    """Collect DoorMultiKey states with all five subgoal labels."""
    from hypcli.data.collect_minigrid import MiniGridCollectConfig, collect_minigrid
    from hypcli.data.inspect import describe
    from hypcli.data.schema import open_dataset

    config = MiniGridCollectConfig(seeds=parse_seeds(seeds), out=out_path, unlabeled=unlabeled,
                                   random_placements=random_placements, rng_seed=rng_seed, force=force)
    if out_path.exists() and not force:
        raise HypError(f"{out_path} exists; pass --force to overwrite it")
    path = collect_minigrid(config, show_progress=not quiet)
    ds = open_dataset(path, load_observations=False)
    out.print(describe(ds)[1])
    out.print(f"wrote {path} ({len(ds)} states)")


@app.command("inspect")
def inspect_cmd(
    file: Annotated[Path, typer.Argument(help="A dataset written by `hyp collect`.")],
    montage: Annotated[Optional[Path], typer.Option(help="Save a PNG of positive and negative examples.")] = None,
    per_class: Annotated[int, typer.Option(min=1, help="Examples per class in the montage.")] = 4,
) -> None:
    """Show a dataset's shapes, label counts, seeds and metadata."""
    from hypcli.data.inspect import describe, save_montage
    from hypcli.data.schema import open_dataset

    ds = open_dataset(file, load_observations=montage is not None)
    for table in describe(ds):
        out.print(table)
    if montage is not None:
        out.print(f"montage: {save_montage(ds, montage, per_class=per_class)}")


def main() -> None:
    """Entry point: problems become one line on stderr and a non-zero exit, never a traceback."""
    try:
        code = app(standalone_mode=False)  # returns the exit code of an Exit, e.g. 130 on Ctrl-C
    except HypError as exc:
        err.print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
        sys.exit(2)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except typer.Abort:
        err.print("interrupted", highlight=False)
        sys.exit(130)
    except typer.TyperException as exc:
        if not exc.format_message():  # help was shown (e.g. `hyp` alone); nothing more to say
            sys.exit(0)
        err.print(f"[bold red]error:[/] {exc.format_message()}", highlight=False, soft_wrap=True)
        sys.exit(exc.exit_code)
    except KeyboardInterrupt:
        err.print("interrupted", highlight=False)
        sys.exit(130)
    if isinstance(code, int) and code:
        if code == 130:
            err.print("interrupted", highlight=False)
        sys.exit(code)
