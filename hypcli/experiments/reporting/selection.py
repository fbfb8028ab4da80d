"""Does the controller pick the right hypothesis? Selection measured from an agent run's records.

Per run, subgoal and member (from `terminations.npz`, one row per execution, and
`visited.npz`, every distinct visited state with each member's answer):
- its share of the subgoal's choices in each `WINDOW` env steps and over the whole run;
- its balanced accuracy on the states the run visited (each distinct state once; the ground
  truth is computed here, for scoring only);
- which member is right: the true one of a planted ensemble (run.json's `planted`), else the
  most accurate (every member tied at the best accuracy counts as right);
- the right member's share of the last `TAIL` of the subgoal's choices, whether it is the most
  chosen at the end, and the first env step from which it stays the most chosen (cumulative
  choice counts, strictly above every other member's);
- whether task reward can tell the members apart at all: the mean reward of the episodes each
  member ran in, over the run's second half. Where a decoy's episodes earn as much as the right
  member's (another option makes up for it), reward gives the controller nothing to select by;
- whether the controller still uses the subgoal: the share of the second half's episodes in which
  any of its members ran. An option's policy learns whatever leads to its own subgoal, so one
  (GoToGoal's, which opens the door on its way) can do the work of the subgoals before it, and
  which of their members is most chosen then decides nothing.

Runs with one member per subgoal have nothing to select and are left out; learned runs
recorded before `visited.npz` existed have no accuracies and are left out too.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hypcli.agent.visits import load_visited  # noqa: E402
from hypcli.atomic import atomic_path, save_figure, save_png  # noqa: E402
from hypcli.envs.layout import make_layout  # noqa: E402
from hypcli.envs.predicates import predicate_table  # noqa: E402
from hypcli.experiments.reporting.labels import classifier_setting, run_label, selection_rule, setting  # noqa: E402
from hypcli.provenance import provenance  # noqa: E402
from hypcli.runfolder import loading  # noqa: E402

WINDOW = 10_000
"""Env steps per choice-share window."""
TAIL = 0.1
"""The closing fraction of a subgoal's choices that the right member's final share is taken over."""
NEEDED = ("CollectRedKey", "OpenRedDoor", "GoToGoal")
"""The subgoals the task needs, in order."""
LATE = 0.5
"""`late_reward`: the fraction of the run (by env step) after which episodes are scored."""
SEPARATES, MIN_EPISODES = 0.1, 10
"""Reward separates a subgoal's members when the right members' late episodes earn at least
SEPARATES more than those of every wrong member that ran in MIN_EPISODES late episodes or more.
When the right members, or every wrong member, ran in fewer, there is too little to tell."""
USED = 0.5
"""A subgoal is still used when its members ran in at least this share of the run's second-half
episodes (`late_use`): the controller runs it in most episodes. Some measured uses lie close to
the bar (the "Selection per run" table of docs/results/minigrid-planted-decay), so read the row
beside that table."""
LEVEL, LEVEL_EPISODES = 0.8, 20
"""`steps_to`: the results pages' measure, the first env step at which LEVEL_EPISODES consecutive
episodes averaged at least LEVEL."""


def balanced_accuracy(pred: np.ndarray, truth: np.ndarray) -> float | None:
    """(recall on positives + recall on negatives) / 2; None when a class is absent."""
    pred, truth = np.asarray(pred, dtype=bool), np.asarray(truth, dtype=bool)
    if truth.all() or not truth.any():
        return None
    return float((pred[truth].mean() + (~pred[~truth]).mean()) / 2)


def stays_most_from(sequence: np.ndarray, right: set[int], members: list[int],
                    starts: np.ndarray) -> int | None:
    """The env step of the first choice from which a right member's cumulative count stays
    strictly above every other member's; None when it is not so at the end."""
    counts = np.zeros((len(sequence), len(members)), dtype=np.int64)
    for j, m in enumerate(members):
        counts[:, j] = np.cumsum(sequence == m)
    is_right = np.array([m in right for m in members])
    if is_right.all() or not is_right.any():
        return int(starts[0]) if len(starts) and is_right.all() else None
    ahead = counts[:, is_right].max(axis=1) > counts[:, ~is_right].max(axis=1)
    if not len(ahead) or not ahead[-1]:
        return None
    behind = np.flatnonzero(~ahead)
    return int(starts[behind[-1] + 1 if len(behind) else 0])


def steps_to(episodes: list[list[float]], level: float = LEVEL, n: int = LEVEL_EPISODES) -> int | None:
    """The end step of the last of the first `n` consecutive episodes whose mean reward is at
    least `level`; None if never."""
    rewards = np.array([e[1] for e in episodes], dtype=float)
    if len(rewards) < n:
        return None
    means = np.convolve(rewards, np.ones(n) / n, mode="valid")
    hit = np.flatnonzero(means >= level - 1e-12)
    return int(episodes[hit[0] + n - 1][0]) if len(hit) else None


def late_reward(skill: np.ndarray, episode_of: np.ndarray, rewards: np.ndarray,
                members: list[int]) -> tuple[float | None, int]:
    """The mean reward of the distinct episodes in which any of `members` ran (executions given
    as their skill and episode index), and how many there were."""
    episodes = np.unique(episode_of[np.isin(skill, members)])
    return (float(rewards[episodes].mean()) if len(episodes) else None), int(len(episodes))


def reward_separates(right: tuple[float | None, int], wrong: list[tuple[float | None, int]]) -> bool | None:
    """Whether the right members' late episodes out-earn every often-run wrong member's by
    SEPARATES; None when the right members, or all the wrong ones, ran in fewer than
    MIN_EPISODES late episodes."""
    often = [r for r, n in wrong if n >= MIN_EPISODES]
    if right[1] < MIN_EPISODES or not often:
        return None
    return all(right[0] - r >= SEPARATES - 1e-12 for r in often)


def run_selection(run: dict[str, Any]) -> dict[str, Any] | None:
    """The selection measures of one agent run (a `find_agent_runs` entry); None when it has
    nothing to select or no accuracies to score by. Perfect's several options per subgoal (its
    `policies`) all end on the true predicate, so none of them is more right than another."""
    if run["method"] == "perfect":
        return None
    skills = list(run["records"]["skills"])
    groups: dict[str, list[int]] = {}
    for i, name in enumerate(skills):
        if "/" in name:
            groups.setdefault(name.split("/")[0], []).append(i)
    if not groups or all(len(g) < 2 for g in groups.values()):
        return None
    folder = Path(run["folder"])
    planted = run.get("planted")
    with loading(folder, "an agent run's records"):
        visited = load_visited(folder)
        with np.load(folder / "terminations.npz") as npz:
            term = {k: npz[k] for k in ("skill", "steps", "env_step")}
    if visited is None and planted is None:
        return None
    layout = make_layout(int(run["task_seed"]), int(run["config"]["grid_size"]))
    truth = predicate_table(visited["states"], layout) if visited is not None else None
    starts_all = term["env_step"] - term["steps"]
    total = int(run["summary"]["steps"])
    episodes = run["records"]["episodes"]
    ends = np.array([e[0] for e in episodes], dtype=np.int64)
    rewards = np.array([e[1] for e in episodes], dtype=float)
    episode_of = np.searchsorted(ends, term["env_step"], side="left")  # an execution ends inside its episode
    late = (starts_all >= LATE * total) & (episode_of < len(ends))
    late_skill, late_episode = term["skill"][late], episode_of[late]
    late_total = len(np.unique(late_episode))
    windows = max(1, -(-total // WINDOW))
    out: dict[str, Any] = {"folder": str(folder), "method": run["method"],
                           "classifier": classifier_setting(run), "task_seed": int(run["task_seed"]),
                           "seed": int(run["seed"]), "k": max(len(g) for g in groups.values()),
                           "selection": selection_rule(run["config"]),
                           "setting": setting(run), "late_episodes": late_total, "subgoals": {}}
    for subgoal, members in groups.items():
        if len(members) < 2:
            continue
        acc = [balanced_accuracy(visited["fires"][:, m], truth[subgoal]) if truth is not None else None
               for m in members]
        if planted is not None:  # each member is followed by its policy copies, if any
            copies = int(run["config"].get("policies", 1))
            member_of = [j // copies for j in range(len(members))]
            right = {m for m, n in zip(members, member_of) if n == int(planted[subgoal]["true"])}
            kinds = [planted[subgoal]["members"][n]["kind"] for n in member_of]
        else:
            if any(a is None for a in acc):
                continue
            best = max(acc)
            right = {m for m, a in zip(members, acc) if a >= best - 1e-9}
            kinds = [None] * len(members)
        mine = np.isin(term["skill"], members)
        sequence, starts = term["skill"][mine], starts_all[mine]
        window_of = np.minimum(starts // WINDOW, windows - 1)
        rows = []
        for j, m in enumerate(members):
            shares = []
            for w in range(windows):
                inside = window_of == w
                shares.append(float((sequence[inside] == m).mean()) if inside.any() else None)
            rows.append({"name": skills[m], "kind": kinds[j], "right": m in right,
                         "choices": int((sequence == m).sum()),
                         "share": float((sequence == m).mean()) if len(sequence) else None,
                         "share_by_window": shares, "balanced_accuracy": acc[j]})
            rows[-1]["late_reward"], rows[-1]["late_episodes"] = late_reward(
                late_skill, late_episode, rewards, [m])
        right_late = late_reward(late_skill, late_episode, rewards, sorted(right))
        wrong_late = [(r["late_reward"], r["late_episodes"]) for r in rows if not r["right"]]
        tail = sequence[-max(1, int(round(len(sequence) * TAIL))):] if len(sequence) else sequence
        counts = [int((sequence == m).sum()) for m in members]
        most = members[int(np.argmax(counts))] if len(sequence) else None
        tied = most is not None and counts.count(max(counts)) > 1  # then no member counts as right
        used = late_reward(late_skill, late_episode, rewards, members)[1]
        out["subgoals"][subgoal] = {
            "members": rows, "choices": int(len(sequence)),
            "late_use": used / late_total if late_total else None,
            "right_tail_share": float(np.isin(tail, list(right)).mean()) if len(tail) else None,
            "most_chosen": skills[most] if most is not None else None,
            "most_chosen_is_right": bool(most in right and not tied) if most is not None else False,
            "most_chosen_tied": tied,
            "stays_most_from": stays_most_from(sequence, right, members, starts) if len(sequence) else None,
            "right_late_reward": right_late[0], "right_late_episodes": right_late[1],
            "reward_separates": reward_separates(right_late, wrong_late)}
    return out if out["subgoals"] else None


def selection_table(runs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """`run_selection` of every run that has something to select."""
    return [s for s in (run_selection(r) for r in runs) if s is not None]


def chosen_and_best(pair: dict[str, Any]) -> tuple[float, float] | None:
    """The balanced accuracy of a subgoal's most chosen member and the best of its members' (one
    `run_selection` subgoal entry); None when nothing was chosen or a member has no accuracy. The
    difference says how far a wrong choice is from the right one: a member 0.001 behind the best
    counts as wrong by `most_chosen_is_right`."""
    accs = {m["name"]: m["balanced_accuracy"] for m in pair["members"]}
    if pair["most_chosen"] is None or any(a is None for a in accs.values()):
        return None
    return float(accs[pair["most_chosen"]]), float(max(accs.values()))


def right_pairs(table: list[dict[str, Any]], subgoals: tuple[str, ...] = NEEDED,
                separates: bool | None | str = "any", used: bool | None = None) -> list[bool]:
    """Per (run, needed subgoal) pair: whether the most chosen member is the right one; with
    `separates` True, False or None, only the pairs whose `reward_separates` is that; with `used`
    True or False, only the pairs whose subgoal is (or is not) still used (`USED`)."""
    def still_used(entry: dict[str, Any]) -> bool:
        return (entry.get("late_use") or 0.0) >= USED

    return [entry["subgoals"][s]["most_chosen_is_right"] for entry in table for s in subgoals
            if s in entry["subgoals"]
            and (separates == "any" or entry["subgoals"][s].get("reward_separates") is separates)
            and (used is None or still_used(entry["subgoals"][s]) is used)]


def selection_figure(table: list[dict[str, Any]], out: Path) -> Path | None:
    """Figure 6's selection panel: each member's share of its subgoal's choices against its
    balanced accuracy on the visited states, pooled over runs; right members filled."""
    points = [(row["balanced_accuracy"], row["share"], row["right"], entry["subgoals"][s])
              for entry in table for s in entry["subgoals"] for row in entry["subgoals"][s]["members"]
              if row["balanced_accuracy"] is not None and row["share"] is not None]
    if not points:
        return None
    acc, share, right = (np.array([p[i] for p in points], dtype=float) for i in range(3))
    right = right.astype(bool)
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    ax.scatter(acc[~right], share[~right], s=18, facecolors="none", edgecolors="tab:red", label="other members")
    ax.scatter(acc[right], share[right], s=18, c="tab:green", label="right member (true, or most accurate)")
    ax.set_xlabel("balanced accuracy on the states the run visited")
    ax.set_ylabel("share of the subgoal's choices")
    ax.set_xlim(0.0, 1.02)
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(f"Selection: {len(points)} members of {len(table)} runs", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = Path(out) / "figure6_selection.png"
    save_png(fig, path, dpi=120)
    return path


def k_figure(runs: list[dict[str, Any]], out: Path) -> tuple[Path, list[dict[str, Any]]] | None:
    """Env steps to 0.8 against the planted K (one point per run; never: drawn at the run's
    budget, hollow), with perfect's runs at K=1 for reference; also k_steps.json."""
    rows = []
    for r in runs:
        if r["method"] not in ("planted", "perfect"):
            continue
        k = int(r["config"].get("planted_k", 1)) if r["method"] == "planted" else 1
        rows.append({"method": r["method"], "k": k, "selection": selection_rule(r["config"]),
                     "task_seed": int(r["task_seed"]), "seed": int(r["seed"]),
                     "steps_to": steps_to(r["records"]["episodes"]), "budget": int(r["summary"]["steps"])})
    if not any(row["method"] == "planted" for row in rows):
        return None
    fig, ax = plt.subplots(figsize=(5.5, 4.2))
    for method, marker in (("perfect", "s"), ("planted", "o")):
        sel = [row for row in rows if row["method"] == method]
        reached = [row for row in sel if row["steps_to"] is not None]
        missed = [row for row in sel if row["steps_to"] is None]
        ax.scatter([r["k"] for r in reached], [r["steps_to"] for r in reached], marker=marker, label=method)
        if missed:
            ax.scatter([r["k"] for r in missed], [r["budget"] for r in missed], marker=marker,
                       facecolors="none", edgecolors="gray", label=f"{method}, never (at budget)")
    ax.set_xlabel("members per subgoal K")
    ax.set_ylabel(f"env steps to a mean reward of {LEVEL}")
    ax.set_title("The cost of hypotheses", fontsize=10)
    ax.legend(fontsize=8)
    return save_figure(fig, Path(out) / "k_steps.png", {"runs": rows}), rows


def choice_perplexity(skill: np.ndarray, env_step: np.ndarray, n_skills: int, total: int,
                      window: int = WINDOW) -> list[float | None]:
    """The perplexity (exp of the entropy) of the controller's choices in each `window` env
    steps, by the step each execution ended: n for a uniform choice among n options, 1 for one
    option alone; None for a window without a choice. Its fall before any reward is PPO
    following noise (standardised advantages of zero rewards), which starves options."""
    out: list[float | None] = []
    for start in range(0, total, window):
        counts = np.bincount(skill[(env_step > start) & (env_step <= start + window)], minlength=n_skills)
        if not counts.sum():
            out.append(None)
            continue
        p = counts[counts > 0] / counts.sum()
        out.append(float(np.exp(-(p * np.log(p)).sum())))
    return out


def choices_figure(runs: list[dict[str, Any]], out: Path) -> Path | None:
    """choices.png: the perplexity of each option run's choices per `WINDOW` env steps, one line
    per run, a colour per setting; also choices.json. None without runs over options."""
    rows = []
    for run in runs:
        skills = run["records"]["skills"]
        if not any("/" in name for name in skills):
            continue
        with loading(Path(run["folder"]), "an agent run's records"):
            with np.load(Path(run["folder"]) / "terminations.npz") as npz:
                skill, env_step = npz["skill"], npz["env_step"]
        rows.append({"label": run_label(run), "task_seed": int(run["task_seed"]), "seed": int(run["seed"]),
                     "options": len(skills), "window": WINDOW,
                     "perplexity": choice_perplexity(skill, env_step, len(skills), int(run["summary"]["steps"]))})
    if not rows:
        return None
    labels = sorted({row["label"] for row in rows})
    colours = dict(zip(labels, plt.get_cmap("tab10").colors * 3))
    fig, ax = plt.subplots(figsize=(10, 4.2))
    for label in labels:
        for i, row in enumerate(r for r in rows if r["label"] == label):
            x = [(j + 0.5) * WINDOW for j, v in enumerate(row["perplexity"]) if v is not None]
            y = [v for v in row["perplexity"] if v is not None]
            ax.plot(x, y, color=colours[label], alpha=0.8, label=label if i == 0 else None)
    ax.set_xlabel("env steps")
    ax.set_ylabel(f"perplexity of choices per {WINDOW:,} env steps")
    ax.set_title("The controller's choices (uniform among n options: n)", fontsize=10)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))  # beside the lines, not over them
    return save_figure(fig, Path(out) / "choices.png", {"runs": rows})


def write_selection(table: list[dict[str, Any]], out: Path) -> Path:
    """selection.json: the table, for the report and for reading by hand."""
    path = Path(out) / "selection.json"
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps({"runs": table, "provenance": provenance()}, indent=1))
    return path
