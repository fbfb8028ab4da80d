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


@collect_app.command("montezuma")
def collect_montezuma_cmd(
    rooms: Annotated[Optional[str], typer.Option(
        help="Rooms: '1', '1,0,4' or '3-9'. Default: every ladder room (labeled), every room "
             "0-23 (--unlabeled).")] = None,
    out_path: Annotated[Path, typer.Option("--out", help="Output HDF5 file.")] =
        Path("datasets/montezuma-labeled.h5"),
    unlabeled: Annotated[bool, typer.Option(
        "--unlabeled", help="Mark the file as unlabeled (labels kept for evaluation only); "
                            "rooms without ladders are allowed.")] = False,
    seed: Annotated[int, typer.Option(min=0, help="Seed of the placements and random walks.")] = 0,
    offset: Annotated[int, typer.Option(
        min=0, help="Placements at x offsets -OFFSET..+OFFSET around each ladder base and top.")] = 14,
    placement_steps: Annotated[int, typer.Option(
        min=0, help="Random steps recorded after each placement.")] = 6,
    explore_episodes: Annotated[int, typer.Option(min=0, help="Random walks per room.")] = 16,
    explore_steps: Annotated[int, typer.Option(min=0, help="Steps per random walk.")] = 40,
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing output file.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
) -> None:
    """Collect Montezuma's Revenge states labeled for ClimbDownLadder (from the game's RAM)."""
    from rich.table import Table

    from hypcli.data.collect_montezuma import MontezumaCollectConfig, collect_montezuma
    from hypcli.data.inspect import describe
    from hypcli.data.schema import open_dataset

    room_list: Optional[list[int]] = None
    if rooms is not None and rooms.strip().lower() != "all":
        try:
            room_list = parse_seeds(rooms)
        except HypError:
            raise HypError(f"cannot read rooms '{rooms}': use e.g. 1, 1,0,4 or 3-9") from None
    config = MontezumaCollectConfig(rooms=room_list, out=out_path, unlabeled=unlabeled, seed=seed,
                                    offset=offset, placement_steps=placement_steps,
                                    explore_episodes=explore_episodes, explore_steps=explore_steps,
                                    force=force)
    result = collect_montezuma(config, show_progress=not quiet)
    table = Table(title="rooms")
    for col in ("room", "states", "positive", "descents settled"):
        table.add_column(col, justify="right")
    for s in result.rooms:
        table.add_row(str(s.room), str(s.states), str(s.positives),
                      f"{s.descents_settled}/{s.descents}" if s.descents else "-")
    ds = open_dataset(result.path, load_observations=False)
    out.print(table)
    out.print(describe(ds)[1])
    out.print(f"wrote {result.path} ({len(ds)} states)")


@app.command("train-options")
def train_options_cmd(
    out_path: Annotated[Path, typer.Option("--out", help="Output folder.")],
    classifiers: Annotated[Optional[Path], typer.Option(
        help="A classifier run (`hyp train-classifiers`); omit for ground-truth (perfect) options.")] = None,
    task_seed: Annotated[int, typer.Option(min=0, help="The task (layout seed) to train in.")] = 3,
    steps: Annotated[int, typer.Option(min=1, help="Env steps of training per option.")] = 20_000,
    seed: Annotated[int, typer.Option(min=0, help="Seed of networks, exploration and replay.")] = 0,
    timeout: Annotated[int, typer.Option(min=1, help="Option timeout T_o in steps.")] = 50,
    eval_episodes: Annotated[int, typer.Option(min=1, help="Evaluation executions per option.")] = 100,
    subgoals: Annotated[Optional[str], typer.Option(help="Comma-separated subset of subgoals.")] = None,
    epsilon_decay_steps: Annotated[int, typer.Option(min=1, help="Epsilon 1 -> 0.01 over this many steps.")] = 8_000,
    replay_start_size: Annotated[int, typer.Option(min=1, help="Transitions before DQN updates start.")] = 1_000,
    threads: Annotated[int, typer.Option(min=1, help="torch threads.")] = 1,
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing output folder.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
) -> None:
    """Train one DQN option per hypothesis of a classifier run in one task, and evaluate them."""
    import torch
    from rich.table import Table

    from hypcli.options import DQNConfig, TrainOptionsConfig, run_train_options

    torch.set_num_threads(threads)
    names = tuple(s.strip() for s in subgoals.split(",")) if subgoals else None
    config = TrainOptionsConfig(out=out_path, classifiers=classifiers, task_seed=task_seed, steps=steps,
                                seed=seed, timeout=timeout, eval_episodes=eval_episodes, subgoals=names,
                                dqn=DQNConfig(epsilon_decay_steps=epsilon_decay_steps,
                                              replay_start_size=replay_start_size), force=force)
    path = run_train_options(config, show_progress=not quiet)
    import json as _json

    table = Table(title=f"options in task {task_seed} ({eval_episodes} executions each)")
    for col in ("option", "fired", "truth", "truth when fired", "mean steps"):
        table.add_column(col, justify="right")
    for row in _json.loads((path / "run.json").read_text())["summary"]:
        table.add_row(row["option"], f"{row['fired']:.2f}", f"{row['truth']:.2f}",
                      f"{row['truth_when_fired']:.2f}", f"{row['mean_steps']:.1f}")
    out.print(table)
    out.print(f"wrote {path}")


@app.command("run-agent")
def run_agent_cmd(
    method: Annotated[str, typer.Option(
        help="divdis, standard, cnn, perfect, flat-dqn or flat-ppo.")],
    out_path: Annotated[Path, typer.Option("--out", help="Output folder.")],
    classifiers: Annotated[Optional[Path], typer.Option(
        help="The classifier run whose members become options (divdis, standard, cnn).")] = None,
    task_seed: Annotated[int, typer.Option(min=0, help="The task (layout seed); use seeds the "
                                                       "classifiers never saw (3-9).")] = 3,
    steps: Annotated[int, typer.Option(min=1, help="Env steps to train for, in all.")] = 200_000,
    seed: Annotated[int, typer.Option(min=0, help="Seed of networks, exploration and replay.")] = 0,
    timeout: Annotated[int, typer.Option(min=1, help="Option timeout T_o in steps.")] = 50,
    options: Annotated[Optional[Path], typer.Option(
        help="Start the options from `hyp train-options` output (its options/ folder or the run).")] = None,
    max_episode_steps: Annotated[Optional[int], typer.Option(
        min=1, help="Episode step limit (default: the env's, 10 x size^2).")] = None,
    epsilon_decay_steps: Annotated[int, typer.Option(min=1, help="Epsilon 1 -> 0.01 over this many steps.")] = 8_000,
    replay_start_size: Annotated[int, typer.Option(min=1, help="Transitions before DQN updates start.")] = 1_000,
    threads: Annotated[int, typer.Option(min=1, help="torch threads.")] = 1,
    resume: Annotated[bool, typer.Option("--resume", help="Continue the run in --out up to --steps.")] = False,
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing output folder.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
) -> None:
    """Train the hierarchical agent (PPO over options) or a flat baseline on one task."""
    import json as _json

    import torch

    from hypcli.agent import AgentConfig, run_agent
    from hypcli.options import DQNConfig

    torch.set_num_threads(threads)
    if options is not None and (options / "options" / "options.json").is_file():
        options = options / "options"
    config = AgentConfig(method=method, out=out_path, classifiers=classifiers, task_seed=task_seed,
                         steps=steps, seed=seed, timeout=timeout, options_dir=options,
                         max_episode_steps=max_episode_steps, resume=resume, force=force,
                         dqn=DQNConfig(epsilon_decay_steps=epsilon_decay_steps,
                                       replay_start_size=replay_start_size))
    path = run_agent(config, show_progress=not quiet)
    summary = _json.loads((path / "run.json").read_text())["summary"]
    out.print(f"{method} on task {task_seed}: {summary['episodes']} episodes, final mean reward "
              f"{summary['final_mean_reward']:.3f}, most chosen {summary['most_chosen']}")
    out.print(f"wrote {path}")


@app.command("plot")
def plot_cmd(
    runs: Annotated[Path, typer.Argument(help="A folder holding `hyp run-agent` outputs (searched recursively).")],
    out_dir: Annotated[Path, typer.Option("--out", help="Folder for the figures.")] = Path("figures"),
    subgoal: Annotated[str, typer.Option(help="Subgoal whose hypotheses Figure 6 shows.")] = "CollectRedKey",
    method: Annotated[Optional[str], typer.Option(
        help="Method of the run Figure 6 shows (default: divdis, else standard).")] = None,
) -> None:
    """Draw Figure 5 (reward over training per method) and Figure 6 (termination positions)."""
    from hypcli.experiments.plots import make_figures

    paths, table = make_figures(runs, out_dir, subgoal=subgoal, method=method)
    for row in table:
        out.print(f"{row['method']:>9}: final mean reward {row['final_mean_reward']:.3f} "
                  f"+- {row['final_se']:.3f} over {row['runs']} runs")
    for path in paths:
        out.print(f"wrote {path}")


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
