"""The `hyp` command line: parses options and calls one stage function per command."""

from __future__ import annotations

import contextlib
import functools
import inspect
import sys
import typing
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, Optional

import typer
import typer.core
from rich.console import Console

from hypcli import __version__
from hypcli.agent.config import AgentConfig
from hypcli.classifiers.config import PRESET_KEYS, ClassifierConfig, EvalConfig
from hypcli.data.collect_minigrid import MiniGridCollectConfig
from hypcli.data.collect_montezuma import MontezumaCollectConfig
from hypcli.envs.ladders import PAPER_ROOM_STEPS
from hypcli.errors import HypError
from hypcli.experiments.stages.montezuma.config import (MontezumaClassifierConfig,
                                                        MontezumaPolicyConfig)
from hypcli.options.config import TrainOptionsConfig
from hypcli.runfolder import claim_output
from hypcli.settings import FiniteFloat, default, field_type, given, option
from hypcli.validation import MAX_SEED

NO_BREAK_HYPHEN = "\u2011"


class HelpFormatter(typer.Context.formatter_class):  # type: ignore[misc,name-defined]
    """click's plain help layout (rich's tables cut option names at 80 columns), never breaking
    a line at a hyphen, so that a default such as no-random-start or a path stays whole."""

    def write_dl(self, rows: Any, *args: Any, **kwargs: Any) -> None:
        super().write_dl([(a, b.replace("-", NO_BREAK_HYPHEN)) for a, b in rows], *args, **kwargs)

    def getvalue(self) -> str:
        return super().getvalue().replace(NO_BREAK_HYPHEN, "-")


class HelpContext(typer.Context):
    formatter_class = HelpFormatter


class Command(typer.core.TyperCommand):
    context_class = HelpContext


class Group(typer.core.TyperGroup):
    context_class = HelpContext


app = typer.Typer(name="hyp", no_args_is_help=True, add_completion=False, cls=Group,
                  pretty_exceptions_enable=False, rich_markup_mode=None,  # see HelpFormatter
                  help="Learn subgoal hypotheses, turn them into options, and let an agent choose.")
collect_app = typer.Typer(no_args_is_help=True, rich_markup_mode=None, cls=Group,
                          help="Collect subgoal datasets (HDF5).")
app.add_typer(collect_app, name="collect")

out = Console()
err = Console(stderr=True)


def parse_seeds(text: str, what: str = "seeds") -> list[int]:
    """'0', '1,2' or '3-9' (ranges inclusive) -> a list of distinct seeds in 0..MAX_SEED."""
    seeds: list[int] = []
    for part in (p.strip() for p in text.split(",")):
        if part.startswith("-"):
            raise HypError(f"cannot read {what} '{text}': {what} are non-negative integers")
        lo, dash, hi = part.partition("-")
        try:
            first, last = int(lo), int(hi) if dash else int(lo)
        except ValueError:
            raise HypError(f"cannot read {what} '{text}': use e.g. 0, 1,2 or 3-9") from None
        if last < first:
            raise HypError(f"cannot read {what} '{text}': the range {part} is reversed; "
                           f"write {last}-{first}")
        if last > MAX_SEED:
            raise HypError(f"cannot read {what} '{text}': {last} is too large (at most {MAX_SEED})")
        seeds.extend(range(first, last + 1))
    repeated = sorted(s for s, n in Counter(seeds).items() if n > 1)
    if repeated:
        raise HypError(f"cannot read {what} '{text}': {repeated[0]} is given more than once")
    return seeds


def seed_option(help: str) -> Any:
    """A seed option that is no config field: a non-negative integer no larger than MAX_SEED."""
    return typer.Option(min=0, max=MAX_SEED, help=help)


def float_option(help: str) -> Any:
    """A float option that is no config field, checked by FiniteFloat."""
    return typer.Option(parser=FiniteFloat(), help=help)


DQN_SETTINGS = ("count_bonus", "exploration", "count_over", "epsilon_decay_steps",
                "replay_start_size", "target_update_interval", "epsilon_from_reward",
                "epsilon_rewards", "torso", "explorer_seeks_goal")
"""The options' DQN settings that train-options and run-agent take."""


def _comma_list(text: str) -> tuple[str, ...]:
    return tuple(s.strip() for s in text.split(","))


def with_settings(config: type, *names: str, nested: dict[str, tuple[str, ...]] | None = None,
                  flags: dict[str, str] | None = None, omitted: dict[str, str] | None = None,
                  parse: dict[str, Callable[[Any], Any]] | None = None,
                  make: bool = True) -> Callable[[Callable[..., None]], Callable[..., None]]:
    """A command with one option per field `names` of `config`, written once: the field's name
    (--field-name), type, default and docstring (`option`), before the command's own options.

    The command is handed `config(**values)` as keyword `config`, or with `make=False` the
    dict of values as keyword `settings` (None for a field left out). `nested` maps a field
    holding a config (dqn) to those of its fields that get options too; `flags` replaces a
    field's option declarations; `omitted` says what leaving a field out means where that is
    not its default (`option`); `parse` turns a field's text into its value (a list field is
    read as comma-separated text).
    """
    flags, omitted, parse = flags or {}, omitted or {}, parse or {}
    groups = [(config, names, None), *((field_type(config, f), fs, f) for f, fs in (nested or {}).items())]

    def parameter(cls: type, name: str) -> inspect.Parameter:
        kind = field_type(cls, name)
        sequence = typing.get_origin(kind) in (list, tuple)
        value = default(cls, name)
        if kind is bool and name not in flags:
            decls = (f"--{name.replace('_', '-')}" + (f"/--no-{name.replace('_', '-')}" if value else ""),)
        else:
            decls = (flags[name],) if name in flags else ()
        if sequence and name not in parse:
            parse[name] = _comma_list
        kind = str if sequence else kind
        if name in omitted or value is None:
            kind = Optional[kind]
        return inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, annotation=kind,
                                 default=option(cls, name, *decls, omitted=omitted.get(name)))

    def wrap(command: Callable[..., None]) -> Callable[..., None]:
        signature = inspect.signature(command, eval_str=True)
        own = [p.replace(kind=inspect.Parameter.KEYWORD_ONLY) for p in signature.parameters.values()
               if p.name not in ("config", "settings")]
        added = [parameter(cls, name) for cls, fs, _ in groups for name in fs]

        @functools.wraps(command)
        def run(**given: Any) -> None:
            def value(name: str) -> Any:
                text = given.pop(name)
                return parse[name](text) if name in parse and text is not None else text

            values = {name: value(name) for name in names}
            for cls, fs, holder in groups[1:]:
                values[holder] = cls(**{name: value(name) for name in fs})
            if make:
                command(config=config(**values), **given)
            else:
                command(settings=values, **given)

        run.__signature__ = signature.replace(parameters=added + own)
        run.__annotations__ = {p.name: p.annotation for p in run.__signature__.parameters.values()}
        return run
    return wrap


def _version(value: bool) -> None:
    if value:
        out.print(f"hyp {__version__}")
        raise typer.Exit()


@app.callback()
def root(version: Annotated[Optional[bool], typer.Option(
        "--version", callback=_version, is_eager=True, help="Print the version and exit.")] = None) -> None:
    """hyp: the whole subgoal-hypotheses pipeline, from environments to figures."""


@collect_app.command("minigrid")
@with_settings(MiniGridCollectConfig, "seeds", "out", "unlabeled", "random_placements", "rng_seed",
               "force", parse={"seeds": parse_seeds})
def collect_minigrid_cmd(
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
    *, config: MiniGridCollectConfig,
) -> None:
    """Collect DoorMultiKey states with all five subgoal labels."""
    from hypcli.data.collect_minigrid import collect_minigrid
    from hypcli.data.inspect import describe
    from hypcli.data.schema import open_dataset

    with claim_output(config.out, folder=False):
        if config.out.exists() and not config.force:
            raise HypError(f"{config.out} exists; pass --force to overwrite it")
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

    with claim_output(montage, folder=False) if montage is not None else contextlib.nullcontext():
        ds = open_dataset(file, load_observations=montage is not None)
        for table in describe(ds):
            out.print(table)
        if montage is not None:
            out.print(f"montage: {save_montage(ds, montage, per_class=per_class)}")


def parse_rooms(text: str) -> list[int] | None:
    """'all' (None: the command's default rooms) or rooms as seeds are written: 1,0,4 or 3-9."""
    return None if text.strip().lower() == "all" else parse_seeds(text, "rooms")


@collect_app.command("montezuma")
@with_settings(MontezumaCollectConfig, "rooms", "out", "unlabeled", "seed", "offset",
               "placement_steps", "explore_episodes", "explore_steps", "force",
               omitted={"rooms": "every ladder room (labeled), every room 0-23 (--unlabeled)"},
               parse={"rooms": parse_rooms})
def collect_montezuma_cmd(
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
    *, config: MontezumaCollectConfig,
) -> None:
    """Collect Montezuma's Revenge states labeled for ClimbDownLadder (from the game's RAM)."""
    from rich.table import Table

    from hypcli.data.collect_montezuma import collect_montezuma
    from hypcli.data.inspect import describe
    from hypcli.data.schema import open_dataset

    with claim_output(config.out, folder=False):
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


PRESET = "the preset's"
"""What a train-classifiers setting left out takes (a resumed run: the run's)."""


@app.command("train-classifiers")
@with_settings(ClassifierConfig, "subgoals", "method", "seed", "preset", "arch", "members", "lr",
               "diversity_weight", "marginal_weight", "l2", "batch_size", "unlabeled_batch_size",
               "epochs", "class_weights", "threads", "patch_lookup",
               flags={"subgoals": "--subgoal", "patch_lookup": "--patch-lookup/--no-patch-lookup"},
               omitted={"subgoals": "all", "method": "divdis", "seed": "0",
                        "preset": "the data's domain", "threads": "torch's",
                        **{name: PRESET for name in PRESET_KEYS}},
               parse={"subgoals": str}, make=False)
def train_classifiers_cmd(
    labeled: Annotated[Optional[list[Path]], typer.Option(
        help="Labeled dataset(s) from `hyp collect` (repeat the option for several).")] = None,
    unlabeled: Annotated[Optional[list[Path]], typer.Option(
        help="Unlabeled dataset(s) for divdis and dbat; their labels are never read.")] = None,
    out_path: Annotated[Optional[Path], typer.Option(
        "--out", help="Run folder. (default: runs/classifiers/METHOD-sSEED)")] = None,
    resume: Annotated[bool, typer.Option(
        "--resume", help="Continue the run in --out from its last epoch checkpoint.")] = False,
    force: Annotated[bool, typer.Option("--force", help="Replace an existing run in --out.")] = False,
    print_config: Annotated[bool, typer.Option(
        "--print-config", help="Print the resolved config as YAML (a preset to copy) and exit.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
    *, settings: dict[str, Any],
) -> None:
    """Train subgoal classifiers: one CNN, a standard ensemble, or a DivDis / D-BAT ensemble."""
    from hypcli.classifiers.commands import train_command

    subgoal = settings.pop("subgoals")
    train_command(labeled=list(labeled or []), unlabeled=list(unlabeled or []), subgoal=subgoal,
                  out=out_path, settings=given(ClassifierConfig, **settings), resume=resume,
                  force=force, quiet=quiet, print_config=print_config, console=out)


@app.command("eval-classifiers")
def eval_classifiers_cmd(
    run: Annotated[Path, typer.Argument(help="A classifier run folder.")],
    data: Annotated[list[Path], typer.Option(help="Dataset(s) to evaluate on (repeat for several).")],
    json_out: Annotated[Optional[Path], typer.Option(
        "--json", help="JSON output. (default: RUN/eval/<data stems>.json)")] = None,
    best_by: str = option(EvalConfig, "best_by"),
    threshold: float = option(EvalConfig, "threshold"),
) -> None:
    """Accuracy, balanced accuracy, precision and recall per member, dataset and subgoal."""
    from hypcli.classifiers.commands import eval_command

    eval_command(run, data, json_out, best_by, threshold, out)


@app.command("saliency")
def saliency_cmd(
    run: Annotated[Path, typer.Argument(help="A classifier run folder.")],
    data: Annotated[Path, typer.Option(help="Dataset to draw examples from.")],
    out_dir: Annotated[Path, typer.Option("--out", help="Folder for the PNGs.")] = Path("saliency"),
    subgoal: Annotated[Optional[str], typer.Option(
        help="Subgoal(s), comma-separated, or all. (default: all)")] = None,
    num: Annotated[int, typer.Option(min=1, help="Examples per subgoal, half positive.")] = 6,
    indices: Annotated[Optional[str], typer.Option(help="Explicit sample indices, e.g. 0,5,17.")] = None,
    seed: Annotated[int, seed_option("Seed of the example choice.")] = 0,
    smooth: Annotated[float, float_option(
        "Gaussian blur (pixels) of the drawn maps; 0 draws raw gradients.")] = 1.5,
) -> None:
    """Input-gradient saliency of every member (red raises, blue lowers p(subgoal holds))."""
    from hypcli.classifiers.commands import saliency_cmd as run_saliency

    with claim_output(out_dir, folder=True):
        run_saliency(run, data, out_dir, subgoal, num, indices, seed, smooth, out)


@app.command("train-options")
@with_settings(TrainOptionsConfig, "out", "classifiers", "task_seed", "steps", "seed", "timeout",
               "eval_episodes", "chain_starts", "subgoals", "learning", "force",
               nested={"dqn": DQN_SETTINGS})
def train_options_cmd(
    threads: Annotated[int, typer.Option(min=1, help="torch threads.")] = 1,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
    *, config: TrainOptionsConfig,
) -> None:
    """Train one DQN option per hypothesis of a classifier run in one task, and evaluate them."""
    import torch
    from rich.table import Table

    from hypcli.options.train import run_train_options

    torch.set_num_threads(threads)
    with claim_output(config.out, folder=True):
        path = run_train_options(config, show_progress=not quiet)
    import json as _json

    table = Table(title=f"options in task {config.task_seed} ({config.eval_episodes} executions each)")
    for col in ("option", "fired", "truth", "truth when fired", "mean steps"):
        table.add_column(col, justify="right")
    for row in _json.loads((path / "run.json").read_text())["summary"]:
        table.add_row(row["option"], f"{row['fired']:.2f}", f"{row['truth']:.2f}",
                      f"{row['truth_when_fired']:.2f}", f"{row['mean_steps']:.1f}")
    out.print(table)
    out.print(f"wrote {path}")


def options_folder(path: Path) -> Path:
    """A train-options run or its options/ folder -> the folder holding options.json."""
    return path / "options" if (path / "options" / "options.json").is_file() else path


@app.command("run-agent")
@with_settings(AgentConfig, "method", "out", "classifiers", "task_seed", "steps", "seed", "timeout",
               "learning", "mask", "random_start", "options_dir", "max_episode_steps",
               "checkpoint_every", "planted_k", "decoys", "selection", "bandit_discount", "policies",
               "resume", "force",
               nested={"dqn": DQN_SETTINGS, "ppo": ("standardize_advantages",)},
               flags={"options_dir": "--options",
                      "random_start": "--random-start/--no-random-start"},
               parse={"options_dir": options_folder})
def run_agent_cmd(
    threads: Annotated[int, typer.Option(min=1, help="torch threads.")] = 1,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
    *, config: AgentConfig,
) -> None:
    """Train the hierarchical agent (PPO over options) or a flat baseline on one task."""
    import json as _json

    import torch

    from hypcli.agent import run_agent

    torch.set_num_threads(threads)
    with claim_output(config.out, folder=True):
        path = run_agent(config, show_progress=not quiet)
    summary = _json.loads((path / "run.json").read_text())["summary"]
    out.print(f"{config.method} on task {config.task_seed}: {summary['episodes']} episodes, final mean reward "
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
    from hypcli.experiments.reporting.plots import make_figures

    with claim_output(out_dir, folder=True):
        paths, table = make_figures(runs, out_dir, subgoal=subgoal, method=method)
    for row in table:
        out.print(f"{row['method']:>9}: final mean reward {row['final_mean_reward']:.3f} "
                  f"+- {row['final_se']:.3f} over {row['runs']} runs")
    for path in paths:
        out.print(f"wrote {path}")


def format_room_steps(steps: tuple[tuple[int, ...], ...]) -> str:
    """Room steps as the command line writes them: 1,2+6,0+4+10."""
    return ",".join("+".join(map(str, step)) for step in steps)


PAPER_STEPS_TEXT = f"the authors' steps {format_room_steps(PAPER_ROOM_STEPS)}"


def parse_room_steps(text: str) -> tuple[int | tuple[int, ...], ...]:
    """'1,0,4' (one room per step) or '1,2+6,0+4+10' ('+' joins the rooms of one step)."""
    try:
        steps = [tuple(int(r) for r in part.split("+")) for part in text.split(",")]
    except ValueError:
        raise HypError(f"cannot read rooms '{text}': use e.g. 1,0,4 or 1,2+6,0+4+10") from None
    return tuple(step[0] if len(step) == 1 else step for step in steps)


@app.command("montezuma-classifier")
def montezuma_classifier_cmd(
    scale: str = option(MontezumaClassifierConfig, "scale"),
    seeds: str = option(MontezumaClassifierConfig, "seeds"),
    out_path: Path = option(MontezumaClassifierConfig, "out", "--out"),
    methods: str = option(MontezumaClassifierConfig, "methods"),
    rooms: Optional[str] = option(MontezumaClassifierConfig, "rooms", omitted=PAPER_STEPS_TEXT),
    room_counts: Optional[str] = option(MontezumaClassifierConfig, "room_counts", omitted="every step"),
    epochs: Optional[int] = option(MontezumaClassifierConfig, "epochs"),
    members: Optional[int] = option(MontezumaClassifierConfig, "members"),
    diversity_weight: Optional[float] = option(MontezumaClassifierConfig, "diversity_weight"),
    marginal_weight: Optional[float] = option(MontezumaClassifierConfig, "marginal_weight"),
    threads: int = option(MontezumaClassifierConfig, "threads"),
    force: bool = option(MontezumaClassifierConfig, "force", "--force"),
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
) -> None:
    """Figure 2: add ladder rooms step by step, retrain each method, score on all ladder rooms."""
    from rich.table import Table

    from hypcli.experiments.stages.montezuma.commands import run_montezuma_classifier
    from hypcli.experiments.stages.montezuma.classifier import read_cells, summarize

    config = MontezumaClassifierConfig(
        out=out_path, scale=scale, seeds=tuple(parse_seeds(seeds)),
        methods=tuple(m.strip() for m in methods.split(",") if m.strip()), epochs=epochs,
        members=members, diversity_weight=diversity_weight, marginal_weight=marginal_weight,
        room_counts=tuple(parse_seeds(room_counts, "room counts")) if room_counts else None,
        threads=threads, force=force, show_progress=not quiet,
        **({"rooms": parse_room_steps(rooms)} if rooms is not None else {}))
    with claim_output(out_path, folder=True):
        path = run_montezuma_classifier(config)
    summary = summarize(read_cells(path / "cells"))
    last = max(e["n_rooms"] for e in summary)
    table = Table(title="best member, mean +- std over seeds (Figure 2 at 1 and at "
                        f"{last} rooms)")
    for col in ("method", "rooms", "balanced acc.", "accuracy", "unseen rooms bal.", "seeds"):
        table.add_column(col, justify="right")
    for e in summary:
        if e["n_rooms"] in (1, last):
            table.add_row(e["method"], str(e["n_rooms"]), *(
                f"{e[m + '_mean']:.3f} +- {e[m + '_std']:.3f}" for m in
                ("best_balanced_accuracy", "best_accuracy", "unseen_best_balanced_accuracy")),
                str(e["seeds"]))
    out.print(table)
    out.print(f"wrote {path / 'results.csv'}, {path / 'figure2.png'}", soft_wrap=True)


@app.command("montezuma-policy")
def montezuma_policy_cmd(
    scale: str = option(MontezumaPolicyConfig, "scale"),
    classifiers: Path = option(MontezumaPolicyConfig, "classifiers"),
    out_path: Path = option(MontezumaPolicyConfig, "out", "--out"),
    seeds: Optional[str] = option(MontezumaPolicyConfig, "seeds", omitted="the scale's"),
    methods: Optional[str] = option(MontezumaPolicyConfig, "methods",
                                    omitted="every method of the classifier experiment"),
    steps: Optional[int] = option(MontezumaPolicyConfig, "steps"),
    executions: Optional[int] = option(MontezumaPolicyConfig, "executions"),
    threads: int = option(MontezumaPolicyConfig, "threads"),
    force: bool = option(MontezumaPolicyConfig, "force", "--force"),
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
) -> None:
    """Figures 3 and 4: DQN options from every ladder top, terminated by each method's best member."""
    from rich.table import Table

    from hypcli.experiments.stages.montezuma.commands import run_montezuma_policy
    from hypcli.experiments.stages.montezuma.classifier import read_cells
    from hypcli.experiments.stages.montezuma.policy import OPTION_FORMAT, summarize

    config = MontezumaPolicyConfig(
        classifiers=classifiers, out=out_path, scale=scale,
        seeds=tuple(parse_seeds(seeds)) if seeds is not None else None,
        methods=tuple(m.strip() for m in methods.split(",") if m.strip()) if methods else None,
        steps=steps, executions=executions, threads=threads, force=force, show_progress=not quiet)
    with claim_output(out_path, folder=True):
        path = run_montezuma_policy(config)
    summary = summarize(read_cells(path / "cells", OPTION_FORMAT))
    table = Table(title="mean distance from the options' own terminations to the nearest ladder base (Figure 3)")
    for col in ("method", "rooms", "mean distance", "terminated", "in target room", "unscored", "seeds"):
        table.add_column(col, justify="right")
    for e in summary:
        table.add_row(e["method"], str(e["n_rooms"]),
                      f"{e['mean_distance_mean']:.1f} +- {e['mean_distance_std']:.1f}",
                      f"{e['fired_fraction']:.2f}", f"{e['in_target_fraction']:.2f}",
                      str(e["unscored"]), str(e["seeds"]))
    out.print(table)
    out.print(f"wrote {path / 'results.csv'}, {path / 'figure3.png'}, {path / 'figure4.png'}",
              soft_wrap=True)


@app.command("sweep")
def sweep_cmd(
    spec: Annotated[str, typer.Argument(help="A packaged spec name (e.g. doormultikey-demo) or a "
                                             "YAML file.")],
    runs: Annotated[Optional[Path], typer.Option(help="Runs folder, instead of the spec's.")] = None,
    set_vars: Annotated[Optional[list[str]], typer.Option(
        "--set", help="Set a spec variable, e.g. --set steps=50000 (repeat for several).")] = None,
    address: Annotated[Optional[str], typer.Option(
        help="Join a running Ray cluster (e.g. HEAD:6379, or 'auto'); default: start a local Ray.")]
        = None,
    num_cpus: Annotated[Optional[int], typer.Option(
        min=1, help="CPUs of the local Ray, i.e. cells at a time (default: all).")] = None,
    dry_run: Annotated[bool, typer.Option(
        "--dry-run", help="List the cells and their estimated CPU-hours; run nothing.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", help="No live view.")] = False,
    reuse: Annotated[Optional[list[Path]], typer.Option(
        help="Another sweep's runs folder: a cell without inputs that it finished with the same "
             "config is copied from there, not run (repeat for several).")] = None,
    stage: Annotated[Optional[list[str]], typer.Option(
        help="Run only this stage's cells and the cells they read from (repeat for several); the "
             "rest wait, untouched, for a later sweep of the same spec.")] = None,
) -> None:
    """Run an experiment spec: every cell a Ray task, finished cells skipped, failures reported."""
    import os

    import yaml
    from rich.table import Table

    from hypcli.experiments.sweep.driver import rate_assumptions, run_sweep
    from hypcli.experiments.sweep.execute import is_done
    from hypcli.experiments.sweep.plan import LEFT_OUT, needed, plan
    from hypcli.experiments.sweep.reuse import finished_cells, match
    from hypcli.experiments.sweep.spec import load_spec
    from hypcli.progress import format_seconds
    from hypcli.runfolder import check_output

    overrides = {}
    for item in set_vars or []:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise HypError(f"--set {item}: use NAME=VALUE, e.g. --set steps=50000")
        overrides[name.strip()] = yaml.safe_load(value)
    parsed = load_spec(spec, runs=runs, overrides=overrides)
    if not dry_run or parsed.runs.is_file():  # a dry run writes nothing, but reads the folder
        check_output(parsed.runs, folder=True)
    if dry_run:
        cells = plan(parsed)
        of = ""
        if stage:
            wanted = needed(cells, stage)
            of = f" of its {len(cells)} (--stage)"
            cells = [c for c in cells if c.index in wanted]
        finished = finished_cells(list(reuse or []), parsed.runs)
        table = Table(title=f"{parsed.name}: {len(cells)} cells{of} in {parsed.runs}")
        for col in ("cell", "stage type", "state", "est. CPU-h"):
            table.add_column(col, justify="right" if col == "est. CPU-h" else "left")
        states = {c.index: "done" if is_done(c, parsed.runs) else
                  "reused" if match(c, parsed.runs, finished) else "to run" for c in cells}
        for cell in cells:
            table.add_row(cell.id, cell.stage.type, states[cell.index], f"{cell.estimate / 3600:.3f}")
        out.print(table)
        todo = [c for c in cells if states[c.index] == "to run"]
        total = sum(c.estimate for c in todo)
        cpus = num_cpus or os.cpu_count() or 1
        copied = sum(state == "reused" for state in states.values())
        out.print(f"to run: {len(todo)} of {len(cells)} cells"
                  + (f" ({copied} copied from --reuse)" if copied else "")
                  + f", estimated {total / 3600:.2f} CPU-hours (at least "
                  f"{format_seconds(total / cpus)} on {cpus} CPUs)")
        out.print("assumptions (measured on a 2-core x86_64 machine, 1 torch thread per cell): "
                  + "; ".join(rate_assumptions()) + "; cells of plots and reports: 10-20 s",
                  soft_wrap=True)
        return
    outcome = run_sweep(parsed, address=address, num_cpus=num_cpus, show_progress=not quiet,
                        reuse=reuse, stages=stage)
    counts = {s: sum(v == s for v in outcome.status.values()) for s in
              ("done", "skipped", "failed", "blocked", LEFT_OUT)}
    copied = f" ({len(outcome.reused)} copied from --reuse)" if outcome.reused else ""
    left = f", {counts[LEFT_OUT]} left out (--stage)" if counts[LEFT_OUT] else ""
    out.print(f"{parsed.name}: {counts['done']} cells run, {counts['skipped']} done before{copied}, "
              f"{counts['failed']} failed, {counts['blocked']} blocked{left}; wall "
              f"{format_seconds(outcome.wall_seconds)}, Ray start-up {outcome.ray_start_seconds:.1f} s")
    for cell in outcome.failed:
        err.print(f"[bold red]{outcome.status[cell.index]}:[/] {cell.id}: "
                  f"{outcome.errors.get(cell.index, '')}", highlight=False, soft_wrap=True)
    if outcome.failed:
        raise typer.Exit(1)


@app.command("report")
def report_cmd(
    runs: Annotated[Path, typer.Argument(help="A runs folder (searched recursively).")],
    out_dir: Annotated[Path, typer.Option(
        "--out", help="Folder for the page: report.md, report.json, figures.")] = Path("report"),
) -> None:
    """Write the results page: each claim of the paper checked, every run's table, the figures."""
    from hypcli.experiments.reporting.report import write_report

    with claim_output(out_dir, folder=True):
        path = write_report(runs, out_dir)
    out.print(f"wrote {path}")


@app.command("render-page")
def render_page_cmd(
    page: Annotated[Path, typer.Argument(help="A results page folder (holds report.json).")],
) -> None:
    """Rewrite a results page's report.md from its report.json alone (no runs read)."""
    from hypcli.experiments.reporting.pages import render_folder

    out.print(f"wrote {render_folder(page)}")


for _info in [*app.registered_commands, *collect_app.registered_commands]:
    if _info.cls in (None, typer.core.TyperCommand):
        _info.cls = Command  # every command's help through HelpFormatter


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
