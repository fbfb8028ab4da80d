"""The issue's agent target: a 15-option divdis agent, today's code against an earlier commit's.

The agent is `hyp run-agent --method divdis` on a `minigrid-cells` classifier run (3 members
x 5 subgoals = 15 options, intra-option learning) on test task 3. The classifier run is
trained here, small (seed 0's labels, seeds 1-2 unlabeled, one epoch), unless `--classifiers`
names one: the agent's cost does not depend on how good its members are, only on how many
distinct states they classify.

Each variant runs in its own process with its code on PYTHONPATH: the baseline is the tree of
`--baseline` (default: the last commit before the speed work, found by its subject line),
extracted with `git archive`; the others are this checkout with a setting (a `DQNConfig`
field) changed. A process trains WARM env steps untimed (the replay fills, the first updates
run), then `--steps` more, timed in CPU seconds of that process (the machine is shared, so
CPU time is the steadier figure), torch on 1 thread. Variants run interleaved for ROUNDS
rounds, so that a change in machine load hits all; medians, and each variant's ratio to the
baseline per round. The variants' records (the episodes' rewards and lengths) say whether a
setting changed the agent's numbers.
Run: .venv/bin/python benchmarks/bench_agent_speed.py [--steps N] [--rounds R]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import torch

REPO = Path(__file__).resolve().parent.parent
BASELINE_SUBJECT = "plots: one list of methods, their order and their line styles"
"""The last commit before the speed work: the issue's 'today'."""
TASK, WARM = 3, 1500
VARIANTS = {"now": {}, "now-tiles": {"torso": "tiles"}}
"""This checkout's variants: the DQNConfig settings each changes."""


def part(steps: int, warm: int, classifiers: str, dqn: dict) -> dict:
    """In the variant's process: train the agent WARM steps, then time `steps` more."""
    torch.set_num_threads(1)
    from hypcli.agent.hierarchical import AgentConfig, HierarchicalAgent
    from hypcli.envs.doormultikey import DoorMultiKeyEnv
    from hypcli.options import DQNConfig
    from hypcli.options.pfrl_util import import_pfrl

    import_pfrl().utils.set_random_seed(0)
    env = DoorMultiKeyEnv(task_seed=TASK)
    env.reset(seed=TASK)
    config = AgentConfig(method="divdis", classifiers=Path(classifiers), out=Path("unused"),
                         steps=warm + steps, dqn=DQNConfig(**dqn))
    agent = HierarchicalAgent(config, env)
    agent.train(warm, show_progress=False)
    cpu = time.process_time()
    agent.train(warm + steps, show_progress=False)
    cpu = time.process_time() - cpu
    return {"cpu_s_per_1k": cpu / steps * 1000, "episodes": [list(e) for e in agent.records.episodes],
            "choices": agent.records.choices.tolist()}


def run_part(code: Path, steps: int, warm: int, classifiers: Path, dqn: dict) -> dict:
    env = {**os.environ, "PYTHONPATH": str(code)}
    proc = subprocess.run([sys.executable, __file__, "--part", json.dumps([steps, warm, str(classifiers), dqn])],
                          capture_output=True, text=True, env=env, cwd=code)
    if proc.returncode != 0:
        raise SystemExit(f"the agent under {code} failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def hyp(code: Path, *args: str) -> None:
    proc = subprocess.run([sys.executable, "-m", "hypcli", *args], capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(code)}, cwd=code)
    if proc.returncode != 0:
        raise SystemExit(f"hyp {args[0]} failed:\n{proc.stderr[-3000:]}")


def train_classifiers(folder: Path, code: Path) -> Path:
    """A small minigrid-cells divdis run (seed 0 labeled, seeds 1-2 unlabeled, one epoch), made
    by the baseline's code `code`, so that its config holds only keys every variant reads."""
    hyp(code, "collect", "minigrid", "--seeds", "0", "--random-placements", "100", "--out", str(folder / "labeled.h5"))
    hyp(code, "collect", "minigrid", "--seeds", "1,2", "--unlabeled", "--random-placements", "100",
        "--out", str(folder / "unlabeled.h5"))
    hyp(code, "train-classifiers", "--preset", "minigrid-cells", "--method", "divdis", "--epochs", "1",
        "--labeled", str(folder / "labeled.h5"), "--unlabeled", str(folder / "unlabeled.h5"),
        "--threads", "1", "--out", str(folder / "classifiers"), "--quiet")
    return folder / "classifiers"


def baseline_tree(rev: str | None, folder: Path) -> tuple[str, Path]:
    """The baseline commit (`rev`, or the one with BASELINE_SUBJECT) and its extracted tree."""
    if rev is None:
        found = subprocess.run(["git", "log", "--format=%h", "--fixed-strings", f"--grep={BASELINE_SUBJECT}", "HEAD"],
                               capture_output=True, text=True, cwd=REPO, check=True).stdout.split()
        if not found:
            raise SystemExit(f"no commit with the subject '{BASELINE_SUBJECT}' here; pass --baseline REV")
        rev = found[-1]
    return rev, tree_of(rev, folder)


def tree_of(rev: str, folder: Path) -> Path:
    """The files of commit `rev`, extracted under `folder`."""
    tree = folder / rev.replace("/", "_")
    tree.mkdir()
    archive = subprocess.run(["git", "archive", rev], capture_output=True, cwd=REPO, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(tree)], input=archive, check=True)
    return tree


def main() -> None:
    if len(sys.argv) == 3 and sys.argv[1] == "--part":
        print(json.dumps(part(*json.loads(sys.argv[2]))))
        return
    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", type=int, default=3000, help="timed env steps per round and variant")
    parser.add_argument("--warm", type=int, default=WARM, help="untimed env steps before them")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--baseline", help="the commit to compare against (default: the last before the speed work)")
    parser.add_argument("--revs", nargs="*", default=[],
                        help="more commits to run beside the baseline (a lever's gain), each REV or REV:SETTINGS, "
                             "SETTINGS a JSON object of DQNConfig fields")
    parser.add_argument("--only", nargs="*", help="run only these of this checkout's variants (default: all)")
    parser.add_argument("--classifiers", type=Path, help="a minigrid-cells divdis run (default: train a small one)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    sys.path.insert(0, str(Path(__file__).parent))
    from common import machine_line  # not at the top: a baseline's process runs this file under older code

    print(machine_line())
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        rev, base = baseline_tree(args.baseline, folder)
        trees: dict[str, Path] = {}

        def tree(commit: str) -> Path:
            if commit not in trees:
                trees[commit] = tree_of(commit, folder)
            return trees[commit]

        classifiers = args.classifiers or train_classifiers(folder, base)
        codes = {f"baseline {rev}": (base, {})} | {
            rev: (tree(rev.split(":")[0]), json.loads(rev.split(":", 1)[1]) if ":" in rev else {}) for rev in args.revs} | {
            name: (REPO, dqn) for name, dqn in VARIANTS.items() if args.only is None or name in args.only}
        print(f"15-option divdis agent (minigrid-cells run {classifiers.name}), task {TASK}: {args.steps} timed env "
              f"steps after {args.warm}, {args.rounds} interleaved rounds, torch threads 1 in every process")
        results: dict[str, list[dict]] = {name: [] for name in codes}
        for round_ in range(args.rounds):
            for name, (code, dqn) in codes.items():
                results[name].append(run_part(code, args.steps, args.warm, classifiers, dqn))
            print(f"round {round_}: " + ", ".join(f"{n} {r[-1]['cpu_s_per_1k']:.2f}" for n, r in results.items())
                  + " CPU-s / 1k steps", flush=True)
    base_name = next(iter(codes))
    base_times = [r["cpu_s_per_1k"] for r in results[base_name]]
    for name, runs in results.items():
        times = [r["cpu_s_per_1k"] for r in runs]
        ratios = [b / t for b, t in zip(base_times, times)]
        same = runs[0]["episodes"] == results[base_name][0]["episodes"]
        print(f"{name:>24}: {statistics.median(times):6.2f} CPU-s / 1k steps, {statistics.median(ratios):5.2f}x "
              f"baseline (rounds {min(ratios):.2f}-{max(ratios):.2f}), episodes "
              f"{'identical to' if same else 'differ from'} the baseline's ({len(runs[0]['episodes'])})")


if __name__ == "__main__":
    main()
