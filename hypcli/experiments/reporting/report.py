"""`hyp report RUNS --out DIR`: report.md, one row per claim of the paper, with the figures.

Every record under RUNS is read: `hyp run-agent` folders (run.json, records.json,
terminations.npz), the Montezuma classifier and option cells (of `hyp montezuma-classifier`,
`hyp montezuma-policy` or a sweep; pooled over cells with the same settings), and the sweep records
in RUNS/**/.sweep/ (spec, machine, budget, git commit). Each claim is checked against the
numeric criteria below; a claim whose runs are missing is "not run".

Criteria (the paper gives no numbers; these make "near", "clearly" and "fail" explicit):
- Figure 2, one room: the CNN's best-member balanced accuracy is within CHANCE_BAND of chance
  (0.5), and the better ensemble's best member is at least CLEAR_GAP above the CNN.
- Figure 2, more rooms: at the largest room count, the methods' means lie within CONVERGED.
- Diversity study (when one was run): the best ensemble setting's best member is at least
  CLEAR_GAP above the CNN at one room step.
- Figure 3: at one room, DivDis's mean termination distance is at most HALVED x the CNN's.
- Figure 5 (final mean reward, last 10% of episodes): perfect reaches SOLVED (the claim
  presumes it solves the task); divdis and standard are each within NEAR of perfect; cnn is
  at least BELOW under the lower of divdis and standard; flat-dqn and flat-ppo are at most FAIL.
- Figure 6 (divdis runs, subgoal FIGURE6_SUBGOAL): the most chosen hypothesis fires (ends its
  execution itself, not by the option timeout) where the subgoal truly holds at least MOST_TRUE
  of the time, the least chosen at most LEAST_TRUE (mean over runs).
- Selection (`hypcli.experiments.reporting.selection`): in planted runs with PPO's choice,
  the most chosen member of each needed subgoal is the true one in at least MOST_RIGHT of
  (run, subgoal) pairs, and so among the pairs where task reward separates the members
  (`selection.reward_separates`) and among those whose subgoal the controller still uses
  (`selection.USED`); planted K=3 ends within PLANTED_NEAR of perfect; planted K=10 reaches
  0.8 in at most K_COST x perfect's env steps. The single-CNN claim reads "holds" only when the
  ensembles' most chosen members are their most accurate ones (MOST_RIGHT of the pairs where
  members differ by more than DIFFER); otherwise its row says what produced the gap. The same
  measure gets a row of its own for learned ensembles (divdis, standard), with how far the
  chosen members' accuracies fall below the best ("members agree" when no pair differs). The
  explorer alone (a control) is at most FAIL. These rows come once for the default agent
  settings and once more for each other setting the runs have (`labels.setting`).
- Redundancy control (when perfect ran with several policies per termination): perfect with
  P policies against perfect with one on the same (task, seed) pairs, within PLANTED_NEAR or
  not, and standard and divdis beside them where they ran on those pairs: an ensemble whose
  members agree is perfect with several policies, so a gain of the ensembles that perfect
  with as many policies shares is redundancy, not a better hypothesis.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hypcli.errors import HypError
from hypcli.experiments.reporting.labels import classifier_setting
from hypcli.experiments.reporting.pages import page_data, write_page
from hypcli.provenance import find_records

CHANCE_BAND = 0.05
CLEAR_GAP = 0.05
CONVERGED = 0.05
HALVED = 0.6
SOLVED = 0.5
NEAR = 0.1
BELOW = 0.1
FAIL = 0.1
MOST_TRUE = 0.8
LEAST_TRUE = 0.5
FIGURE6_SUBGOAL = "CollectRedKey"
MOST_RIGHT = 0.9
PLANTED_NEAR = 0.05
K_COST = 2.0
DIFFER = 0.05

CLASSIFIER_FORMAT = "hypcli.experiments.montezuma_classifier.cell"
POLICY_FORMAT = "hypcli.experiments.montezuma_policy.cell"


@dataclass
class Row:
    """One claim: the paper's statement, our measurement, the verdict and its criterion."""

    claim: str
    paper: str
    measurement: str
    verdict: str
    criterion: str


def mean_se(values: list[float]) -> tuple[float, float]:
    """Mean and standard error (nan for one value)."""
    arr = np.asarray(values, dtype=float)
    se = float(arr.std(ddof=1) / np.sqrt(len(arr))) if len(arr) > 1 else float("nan")
    return float(arr.mean()), se


def fmt(values: list[float]) -> str:
    mean, se = mean_se(values)
    return f"{mean:.3f} ± {se:.3f}" if np.isfinite(se) else f"{mean:.3f} (one run)"


def verdict(ok: bool) -> str:
    return "holds" if ok else "does not hold"


# -- reading ------------------------------------------------------------------------------------

def agent_runs(root: Path) -> list[dict[str, Any]]:
    from hypcli.experiments.reporting.plots import find_agent_runs

    try:
        return find_agent_runs(root)
    except HypError:
        return []


def pooled_results(root: Path, fmt_name: str) -> dict[str, Any] | None:
    """The cells of one Montezuma experiment (classifier or option cells of format `fmt_name`)
    under `root`, pooled over folders with the same settings (the group with the most cells);
    None when there is none. A method that group lacks joins it when all its cells share one
    settings of their own (D-BAT at its own weight beside cnn and divdis), and `joined` names
    that setting; a method run at several settings (a diversity study) stays out."""
    from hypcli.experiments.stages.montezuma.classifier import read_cells, setting

    groups: dict[str, list[dict[str, Any]]] = {}
    for cell in read_cells(root, fmt_name):
        groups.setdefault(json.dumps(cell["settings"], sort_keys=True), []).append(cell)
    if not groups:
        return None
    group = max(groups.values(), key=len)
    others = [g for g in groups.values() if g is not group]
    joined = {}
    for method in sorted({c["method"] for g in others for c in g} - {c["method"] for c in group}):
        holding = [[c for c in g if c["method"] == method] for g in others]
        holding = [h for h in holding if h]
        if len(holding) == 1:
            group = group + holding[0]
            classifier = holding[0][0]["settings"].get("classifier")
            if classifier:
                joined[method] = setting(method, classifier)["setting"][len(method) + 2:] or "its own settings"
    cells: dict[tuple, dict[str, Any]] = {}
    for cell in group:
        cells.setdefault((cell["method"], cell["seed"], cell["n_rooms"], cell.get("ladder")), cell)
    return {"cells": list(cells.values()), "settings": group[0]["settings"], "joined": joined,
            "folders": sorted({str(Path(c["folder"]).parent) for c in group})}


def sweep_records(root: Path) -> list[dict[str, Any]]:
    records = []
    for path in sorted(root.rglob(".sweep/*.json")):
        try:
            record = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        if isinstance(record, dict) and "spec" in record:
            record["_path"] = path
            records.append(record)
    return records


# -- claims ---------------------------------------------------------------------------------------

def _per_seed(cells: list[dict[str, Any]], method: str, n_rooms: int, key: str) -> list[float]:
    return [c[key] for c in sorted(cells, key=lambda c: c["seed"])
            if c["method"] == method and c["n_rooms"] == n_rooms]


def figure2_rows(results: dict[str, Any] | None) -> list[Row]:
    paper1 = ("Figure 2: with one training room the single CNN is near chance, and the best "
              "member of the ensembles is clearly above it.")
    paper2 = "Figure 2: as rooms are added, all methods converge."
    crit1 = (f"cnn best-member balanced accuracy within {CHANCE_BAND} of 0.5; better ensemble "
             f"(standard or divdis) at least {CLEAR_GAP} above cnn")
    crit2 = f"method means within {CONVERGED} of each other at the largest room count"
    if results is None:
        return [Row("Figure 2, one room", paper1, "-", "not run", crit1),
                Row("Figure 2, more rooms", paper2, "-", "not run", crit2)]
    cells, key = results["cells"], "best_balanced_accuracy"
    cls = results.get("settings", {}).get("classifier", {})
    setting = "".join(f", {name} weight {cls[field]:g}" for name, field in
                      (("diversity", "diversity_weight"), ("marginal", "marginal_weight")) if field in cls)
    one = {m: _per_seed(cells, m, 1, key) for m in ("cnn", "standard", "divdis")}
    rows = []
    ens = [m for m in ("standard", "divdis") if one[m]]
    if one["cnn"] and ens:
        cnn = mean_se(one["cnn"])[0]
        best = max(ens, key=lambda m: mean_se(one[m])[0])
        ok = abs(cnn - 0.5) <= CHANCE_BAND and mean_se(one[best])[0] - cnn >= CLEAR_GAP
        text = "; ".join(f"{m} {fmt(v)}" for m, v in one.items() if v)
        rows.append(Row("Figure 2, one room", paper1,
                        f"{text} (best-member balanced accuracy, {len(one['cnn'])} seeds{setting})",
                        verdict(ok), crit1))
    else:
        rows.append(Row("Figure 2, one room", paper1, "no cnn or ensemble cell at one room",
                        "not run", crit1))
    last = max(c["n_rooms"] for c in cells)
    at_last = {m: _per_seed(cells, m, last, key) for m in ("cnn", "standard", "divdis")}
    at_last = {m: v for m, v in at_last.items() if v}
    if last > 1 and len(at_last) > 1:
        means = [mean_se(v)[0] for v in at_last.values()]
        spread = max(means) - min(means)
        text = "; ".join(f"{m} {fmt(v)}" for m, v in at_last.items())
        rows.append(Row("Figure 2, more rooms", paper2,
                        f"at {last} rooms: {text}; spread {spread:.3f} "
                        f"({len(next(iter(at_last.values())))} seeds)", verdict(spread <= CONVERGED),
                        crit2))
    else:
        rows.append(Row("Figure 2, more rooms", paper2, "only one room count was run", "not run",
                        crit2))
    return rows


def diversity_row(root: Path) -> tuple[Row, Path] | None:
    """The diversity study's verdict at one room step, when a study lies under `root`."""
    from hypcli.experiments.stages.montezuma.diversity import FORMAT

    for path, record in find_records(root, "diversity.json", FORMAT):
        paper = ("Figure 2 (diversity study): some diversity setting gives the ensemble's best "
                 "member a clear edge over the CNN at one room.")
        crit = (f"the best ensemble setting's best member at least {CLEAR_GAP} above cnn at one "
                f"room step (mean over seeds of the per-seed difference), on the evaluation set "
                f"and again on the fresh set")
        best = record.get("best_one_room")
        settings = sorted({r["setting"] for r in record["rows"] if r["method"] != "cnn"})
        if best is None:
            return Row("Diversity study, one room", paper, "no cnn cells to compare with",
                       "not run", crit), path
        fresh = best.get("confirmed_advantage_mean", float("nan"))
        text = (f"best of {len(settings)} ensemble settings: {best['setting']}, "
                f"{best['mean']:.3f} ± {best['se']:.3f}, {best['advantage_mean']:+.3f} ± "
                f"{best['advantage_se']:.3f} over cnn ({best['advantage_seeds']} seeds); on a "
                f"fresh labeled set, {best.get('confirmed_mean', float('nan')):.3f}, {fresh:+.3f} ± "
                f"{best.get('confirmed_advantage_se', float('nan')):.3f} over cnn")
        return Row("Diversity study, one room", paper, text,
                   verdict(best["advantage_mean"] >= CLEAR_GAP and fresh >= CLEAR_GAP), crit), path
    return None


def _terminations(cells: list[dict[str, Any]], method: str) -> tuple[int, int]:
    """How many of a method's one-room executions ended by the member firing, and of how many."""
    runs = [e for c in cells if c["method"] == method and c["n_rooms"] == 1 for e in c["executions"]]
    return sum(bool(e["fired"]) for e in runs), len(runs)


def figure3_row(results: dict[str, Any] | None, method: str = "divdis") -> Row:
    """Figure 3's claim for DivDis, or (`method` dbat) the same test of D-BAT, the diversity
    study's winner, which the paper does not run."""
    name = "Figure 3, one room" + (", D-BAT" if method == "dbat" else "")
    paper = ("Figure 3: with one training room, DivDis roughly halves the CNN's termination distance."
             if method == "divdis" else "(not in the paper; the diversity study's winner) D-BAT halves "
             "the CNN's termination distance at one room, as the paper says of DivDis.")
    crit = f"{method} mean distance at most {HALVED} x cnn's at one room (ratio per seed, then mean)"
    if results is None:
        return Row(name, paper, "-", "not run", crit)
    from hypcli.experiments.stages.montezuma.policy import seed_distance

    cells = results["cells"]
    seeds = sorted({c["seed"] for c in cells if c["n_rooms"] == 1 and c["method"] == "cnn"}
                   & {c["seed"] for c in cells if c["n_rooms"] == 1 and c["method"] == method})
    pairs = [(seed_distance(cells, method, s, 1), seed_distance(cells, "cnn", s, 1)) for s in seeds]
    pairs = [(d, c) for d, c in pairs if np.isfinite(d) and np.isfinite(c) and c > 0]
    rates = "; ".join(f"{m} options terminated in {fired}/{n} executions"
                      for m in ("cnn", method) for fired, n in [_terminations(cells, m)])
    if not pairs:
        return Row(name, paper, f"no seed with both cnn and {method} terminations at "
                   f"one room ({rates})", "not run", crit)
    ratios = [d / c for d, c in pairs]
    ladders = sorted({c["ladder"] for c in cells if c["n_rooms"] == 1})
    text = (f"{method} {fmt([d for d, _ in pairs])}, cnn {fmt([c for _, c in pairs])} (distance "
            f"over own terminations); ratio {fmt(ratios)} ({len(pairs)} seeds, {len(ladders)} "
            f"ladders); {rates}")
    return Row(name, paper, text, verdict(mean_se(ratios)[0] <= HALVED), crit)


def figure5_rows(runs: list[dict[str, Any]]) -> list[Row]:
    from hypcli.experiments.reporting.labels import run_label

    finals: dict[str, list[float]] = {}
    where: dict[str, set[tuple[int, int]]] = {}
    for r in runs:
        finals.setdefault(run_label(r), []).append(float(r["summary"]["final_mean_reward"]))
        where.setdefault(run_label(r), set()).add((int(r["seed"]), int(r["task_seed"])))

    def measured(methods: tuple[str, ...]) -> str:
        parts = []
        for m in methods:
            if m in finals:
                seeds = sorted({s for s, _ in where[m]})
                tasks = sorted({t for _, t in where[m]})
                steps = sorted({int(r["summary"]["steps"]) for r in runs if run_label(r) == m})
                parts.append(f"{m} {fmt(finals[m])} ({len(seeds)} seed{'s' * (len(seeds) > 1)}, tasks "
                             f"{','.join(map(str, tasks))}; {'/'.join(f'{s:,}' for s in steps)} "
                             f"env steps)")
        return "; ".join(parts)

    def row(name: str, paper: str, methods: tuple[str, ...], crit: str,
            check: Callable[[dict[str, float]], bool]) -> Row:
        if any(m not in finals for m in methods):
            missing = ", ".join(m for m in methods if m not in finals)
            return Row(name, paper, f"no runs of {missing}", "not run", crit)
        means = {m: mean_se(finals[m])[0] for m in methods}
        return Row(name, paper, measured(methods) + " (final mean reward)",
                   verdict(check(means)), crit)

    return [
        row("Figure 5, ensembles", "Figure 5: DivDis and the standard ensemble perform near the "
            "agent with perfect terminations.", ("perfect", "divdis", "standard"),
            f"perfect at least {SOLVED}; divdis and standard each within {NEAR} of perfect",
            lambda m: m["perfect"] >= SOLVED and all(abs(m[k] - m["perfect"]) <= NEAR
                                                     for k in ("divdis", "standard"))),
        row("Figure 5, single CNN", "Figure 5: the single CNN's agent does worse than the ensembles.",
            ("cnn", "divdis", "standard"), f"cnn at least {BELOW} below the lower of divdis and standard",
            lambda m: m["cnn"] <= min(m["divdis"], m["standard"]) - BELOW),
        row("Figure 5, flat baselines", "Figure 5: flat DQN and flat PPO fail to solve the task.",
            ("flat-dqn", "flat-ppo"), f"flat-dqn and flat-ppo each at most {FAIL}",
            lambda m: m["flat-dqn"] <= FAIL and m["flat-ppo"] <= FAIL),
    ]


def final_rewards(runs: list[dict[str, Any]], select: Callable[[dict[str, Any]], bool]
                  ) -> dict[tuple[int, int], float]:
    """The final mean reward of each selected run, by (task, seed)."""
    return {(int(r["task_seed"]), int(r["seed"])): float(r["summary"]["final_mean_reward"])
            for r in runs if select(r)}


def redundancy_row(runs: list[dict[str, Any]]) -> list[Row]:
    """The redundancy control, when perfect ran with more than one policy per termination."""
    from hypcli.experiments.reporting.labels import setting

    def finals(select: Callable[[dict[str, Any]], bool]) -> dict[tuple[int, int], float]:
        return final_rewards([r for r in runs if setting(r) == ""], select)

    def perfect_with(p: int) -> Callable[[dict[str, Any]], bool]:
        return lambda r: r["method"] == "perfect" and int(r["config"].get("policies", 1)) == p

    counts = sorted({int(r["config"].get("policies", 1)) for r in runs if r["method"] == "perfect"} - {1})
    if not counts:
        return []
    p = counts[-1]
    many, one = finals(perfect_with(p)), finals(perfect_with(1))
    common = sorted(set(many) & set(one))
    paper = ("(not in the paper; a control) several policies per true termination: what an ensemble "
             "whose members agree adds over perfect without a better hypothesis.")
    crit = (f"perfect x{p} policies within {PLANTED_NEAR} of perfect on the same tasks and seeds "
            f"(\"no gain\"), or above or below it")
    if not common:
        return [Row("Redundancy control", paper, f"no perfect x{p} and perfect runs on the same tasks and seeds",
                    "not run", crit)]
    a, b = [many[c] for c in common], [one[c] for c in common]
    text = f"perfect x{p} policies {fmt(a)}, perfect {fmt(b)} over {len(common)} (task, seed) pairs"
    for method in ("standard", "divdis"):
        theirs = finals(lambda r, m=method: r["method"] == m and not classifier_setting(r))
        shared = [c for c in common if c in theirs]
        if shared:
            text += (f"; {method} {fmt([theirs[c] for c in shared])} against x{p} "
                     f"{fmt([many[c] for c in shared])} on {len(shared)} of them")
    gap = float(np.mean(a) - np.mean(b))
    word = "no gain" if abs(gap) <= PLANTED_NEAR else (f"x{p} above perfect" if gap > 0 else f"x{p} below perfect")
    return [Row("Redundancy control", paper, text + " (final mean reward)", word, crit)]


def hypothesis_truth(run: dict[str, Any], subgoal: str) -> tuple[float | None, float | None]:
    """Fraction of its terminations (executions it ended by firing, not by the option timeout)
    that came where `subgoal` truly holds, for the most and the least chosen hypothesis of
    `subgoal` in one agent run (None: it never fired)."""
    from hypcli.experiments.reporting.plots import most_and_least_chosen, own_terminations

    skills, choices = run["records"]["skills"], np.array(run["records"]["choices"])
    idx = [i for i, name in enumerate(skills) if name.startswith(subgoal + "/")]
    if len(idx) < 2:
        return None, None
    term = np.load(Path(run["folder"]) / "terminations.npz")
    rates = []
    for i in most_and_least_chosen(idx, choices):
        mask = own_terminations(term, i)
        rates.append(float(term["truth"][mask].mean()) if mask.any() else None)
    return rates[0], rates[1]


def figure6_row(runs: list[dict[str, Any]]) -> Row:
    paper = ("Figure 6: the hypothesis the agent chooses most terminates at the true subgoal; "
             "the one it chooses least does not.")
    crit = (f"divdis runs, {FIGURE6_SUBGOAL}: most chosen fires where the subgoal holds at least "
            f"{MOST_TRUE} of the time, least chosen at most {LEAST_TRUE}")
    divdis = [r for r in runs if r["method"] == "divdis" and not classifier_setting(r)]
    pairs = [hypothesis_truth(r, FIGURE6_SUBGOAL) for r in divdis]
    most = [m for m, _ in pairs if m is not None]
    least = [v for _, v in pairs if v is not None]
    if not most or not least:
        return Row("Figure 6", paper, "no divdis run with executions of its hypotheses", "not run",
                   crit)
    tasks = sorted({int(r["task_seed"]) for r in divdis})
    text = (f"most chosen {fmt(most)} ({len(most)} runs), least chosen {fmt(least)} "
            f"({len(least)} runs; tasks {','.join(map(str, tasks))})")
    ok = mean_se(most)[0] >= MOST_TRUE and mean_se(least)[0] <= LEAST_TRUE
    return Row("Figure 6", paper, text, verdict(ok), crit)


# -- selection ------------------------------------------------------------------------------------

def _ensemble(entry: dict[str, Any]) -> str:
    """A selection entry's method with its classifiers' DivDis weights, when not the preset's."""
    return entry["method"] + entry.get("classifier", "")


def _label(entry: dict[str, Any]) -> str:
    k = f" K={entry['k']}" if entry["method"] == "planted" else ""
    return f"{_ensemble(entry)}{k} ({entry['selection']}{entry.get('setting', '')})"


def selection_per_run(table: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The page's per-run selection table: for each needed subgoal, the most chosen member (its
    planted kind, or its name), whether it is right, the subgoal's late use and whether reward
    separates its members."""
    from hypcli.experiments.reporting.selection import NEEDED, chosen_and_best

    def most(entry: dict[str, Any]) -> str | None:
        member = next((m for m in entry["members"] if m["name"] == entry["most_chosen"]), None)
        return None if member is None else member["kind"] or member["name"]

    def pair(entry: dict[str, Any], learned: bool) -> dict[str, Any]:
        out = {"most_chosen": most(entry), "right": entry["most_chosen_is_right"],
               "tied": entry.get("most_chosen_tied", False), "late_use": entry.get("late_use"),
               "separates": entry.get("reward_separates")}
        scored = chosen_and_best(entry) if learned else None
        if scored is not None:  # a learned member is right by its accuracy: the page shows both
            out["accuracy"], out["best_accuracy"] = scored
        return out

    return [{"run": _label(e), "task": e["task_seed"], "seed": e["seed"],
             "subgoals": {s: pair(e["subgoals"][s], e["method"] != "planted")
                          for s in NEEDED if s in e["subgoals"]}}
            for e in sorted(table, key=lambda e: (_label(e), e["task_seed"], e["seed"]))]


def selection_rows(runs: list[dict[str, Any]], table: list[dict[str, Any]]) -> list[Row]:
    """The selection claim, planted K=3 against perfect, the cost of hypotheses and the explorer
    alone: one row each under the default agent settings, and one more per other `setting` that
    the page's runs have (the plain explorer, epsilon from step 1), since those change what an
    option whose termination never fires does."""
    from hypcli.experiments.reporting.labels import setting

    settings = sorted({setting(r) for r in runs} | {""})
    return [row for name in settings for row in _selection_rows([r for r in runs if setting(r) == name],
                                                                 [e for e in table if e.get("setting", "") == name],
                                                                 name)]


def _selection_text(planted: list[str], learned: list[str]) -> str:
    """The selection row's measurement: planted runs, which the verdict reads, then learned
    ensembles, whose every member ties the best where members agree (scored where they differ
    by the "Selection, learned ensembles" row)."""
    if not planted and not learned:
        return "no run with several members per subgoal"
    text = "; ".join(planted) or "no planted run"
    if learned:
        text += ("; learned ensembles, the most accurate member counting as right and pairs whose "
                 "members agree included (the verdict reads planted runs only; \"Selection, learned "
                 "ensembles\" scores the pairs where members differ): " + "; ".join(learned))
    return text


def _selection_rows(runs: list[dict[str, Any]], table: list[dict[str, Any]], name: str) -> list[Row]:
    """`selection_rows` for the runs of one setting (`name`: its label suffix, "" for the defaults)."""
    from hypcli.experiments.reporting.labels import explorer_alone, selection_rule
    from hypcli.experiments.reporting.selection import NEEDED, right_pairs, steps_to

    rows = []
    paper = ("Section 6.4: task reward alone leads the controller to the member that fits the "
             "task (the most chosen member of each needed subgoal is the right one).")
    crit = (f"planted runs, PPO's choice: most chosen member of {', '.join(NEEDED)} is the true "
            f"one in at least {MOST_RIGHT} of (run, subgoal) pairs")
    groups: dict[str, list[dict[str, Any]]] = {}
    for entry in table:
        groups.setdefault(_label(entry), []).append(entry)

    def parts(kind: Callable[[str], bool]) -> list[str]:
        return [f"{label}: {fmt([float(v) for v in right_pairs(g)])} of {len(right_pairs(g))} pairs"
                for label, g in sorted(groups.items()) if kind(g[0]["method"]) and right_pairs(g)]

    by_ppo = [e for e in table if e["method"] == "planted" and e["selection"] == "ppo"]
    planted = [float(v) for v in right_pairs(by_ppo)]
    if name and not planted:
        return _explorer_row(runs, name)
    rows.append(Row("Selection" + name, paper, _selection_text(parts(lambda m: m == "planted"),
                                                               parts(lambda m: m != "planted")),
                    verdict(mean_se(planted)[0] >= MOST_RIGHT) if planted else "not run", crit))
    rows.append(_separates_row(by_ppo, name))
    rows.append(_used_row(by_ppo, name))
    rows.extend(_learned_row(table, name))

    def planted_at(k: int, selection: str = "ppo") -> Callable[[dict[str, Any]], bool]:
        return lambda r: (r["method"] == "planted" and int(r["config"].get("planted_k", 3)) == k
                          and selection_rule(r["config"]) == selection)

    perfect = final_rewards(runs, lambda r: r["method"] == "perfect" and int(r["config"].get("policies", 1)) == 1)
    k3 = final_rewards(runs, planted_at(3))
    common = sorted(set(k3) & set(perfect))
    crit = f"planted K=3 (decoys of every kind, PPO's choice) within {PLANTED_NEAR} of perfect, same tasks and seeds"
    if common:
        a, b = [k3[c] for c in common], [perfect[c] for c in common]
        rules = sorted({selection_rule(r["config"]) for r in runs if r["method"] == "planted"} - {"ppo"})
        extra = "".join(f"; with the {rule} {fmt([b[c] for c in common if c in b])}"
                        for rule in rules for b in [final_rewards(runs, planted_at(3, rule))] if any(c in b for c in common))
        gap = float(np.mean(a) - np.mean(b))
        # far above perfect is no sign of selection: it names where perfect failed and planted did not
        above = [f"task {t} seed {s}" for t, s in common if perfect[(t, s)] < 0.5 <= k3[(t, s)]]
        why = f"; perfect fails where planted does not: {', '.join(above)}" if above else ""
        rows.append(Row("Planted K=3 against perfect" + name, "Figure 5: ensembles perform near perfect "
                        "terminations (here with members whose rightness we control).",
                        f"planted K=3 {fmt(a)}, perfect {fmt(b)} over {len(common)} (task, seed) pairs"
                        f"{extra} (final mean reward){why if gap > PLANTED_NEAR else ''}",
                        "planted above perfect" if gap > PLANTED_NEAR else verdict(abs(gap) <= PLANTED_NEAR),
                        crit))
    else:
        rows.append(Row("Planted K=3 against perfect" + name, "Figure 5: ensembles perform near perfect "
                        "terminations.", "no planted K=3 and perfect runs on the same tasks and seeds",
                        "not run", crit))
    to_level: dict[int, list[int | None]] = {}
    for r in runs:
        if r["method"] == "planted" and r["config"].get("selection", "ppo") == "ppo":
            to_level.setdefault(int(r["config"].get("planted_k", 3)), []).append(
                steps_to(r["records"]["episodes"]))
    base = [steps_to(r["records"]["episodes"]) for r in runs
            if r["method"] == "perfect" and int(r["config"].get("policies", 1)) == 1]

    def describe(values: list[int | None]) -> str:
        hit = [v for v in values if v is not None]
        return (f"{np.mean(hit):,.0f}" if hit else "-") + f" ({len(hit)} of {len(values)} reached)"

    crit = f"planted K=10 reaches 0.8 in at most {K_COST} x perfect's mean env steps, every run reaching it"
    text = "; ".join([f"perfect {describe(base)}"] * bool(base)
                     + [f"K={k} {describe(v)}" for k, v in sorted(to_level.items())])
    hard = to_level.get(10)
    base_hit = [v for v in base if v is not None]
    ok = (hard is not None and base_hit and all(v is not None for v in hard)
          and np.mean(hard) <= K_COST * np.mean(base_hit))
    rows.append(Row("The cost of hypotheses" + name, "(not in the paper) more hypotheses cost env steps, "
                    "but not many.", (text + " (env steps to 0.8: 20 consecutive episodes)") if text
                    else "no planted runs", verdict(ok) if hard is not None and base_hit else "not run", crit))
    has_control = not name or any(explorer_alone(r) for r in runs)
    return rows + (_explorer_row(runs, name) if has_control else [])


def _separates_row(planted: list[dict[str, Any]], name: str) -> Row:
    """Selection where task reward can tell the members apart: a decoy whose episodes earn as
    much as the true member's (another option makes up for it) leaves the controller nothing
    to select by, and is scored apart."""
    from hypcli.experiments.reporting.selection import MIN_EPISODES, SEPARATES, right_pairs

    split = {sep: [float(v) for v in right_pairs(planted, separates=sep)] for sep in (True, False, None)}
    words = {True: "reward separates", False: "does not (a decoy's episodes earn within "
             f"{SEPARATES} of the true member's)", None: "too few late episodes to tell"}
    text = "; ".join(f"{words[sep]}: {fmt(v)} of {len(v)} pairs" for sep, v in split.items() if v)
    which = (f"where the true member's episodes in the run's second half earn at least {SEPARATES} more "
             f"than every decoy's that ran in {MIN_EPISODES} or more")
    paper = ("Section 6.4, where it can act: task reward leads the controller to the right member "
             "when choosing a wrong one costs reward.")
    return _pairs_row("Selection where reward separates" + name, paper, text, split[True], which)


def _used_row(planted: list[dict[str, Any]], name: str) -> Row:
    """Selection among the subgoals the controller still uses: an option's policy can do the work
    of the subgoals before its own (GoToGoal's fetches the key and opens the door), and the most
    chosen member of a subgoal nobody runs any more decides nothing."""
    from hypcli.experiments.reporting.selection import USED, right_pairs

    used = [float(v) for v in right_pairs(planted, used=True)]
    unused = right_pairs(planted, used=False)
    text = (f"{fmt(used)} of {len(used)} pairs; {len(unused)} pairs whose subgoal is no longer used left out"
            if used or unused else "")
    which = f"whose members ran in at least {USED} of the episodes of the run's second half"
    paper = ("Section 6.4, where it matters: among the subgoals the controller still runs, task reward "
             "leads it to the right member.")
    return _pairs_row("Selection where the subgoal is used" + name, paper, text, used, which)


def _learned_row(table: list[dict[str, Any]], name: str) -> list[Row]:
    """Selection in learned ensembles, where no member is planted right: over the (run, needed
    subgoal) pairs whose members' accuracies differ, whether the most chosen is the most accurate
    (per method, and pooled for the verdict); none when the page has no learned ensemble."""
    from hypcli.experiments.reporting.selection import NEEDED, USED

    methods = sorted({_ensemble(e) for e in table if e["method"] in ("divdis", "standard")})
    if not methods:
        return []
    supported, why = selection_support(table, tuple(methods))
    text = "; ".join(f"{m}: {selection_support(table, (m,))[1]}" for m in methods)
    pairs = differing_pairs([e for e in table if e["method"] in ("divdis", "standard")])
    where = {"reward separates the members": [p for p in pairs if p.get("reward_separates")],
             f"the subgoal is still used (in {USED} of late episodes)": [
                 p for p in pairs if (p.get("late_use") or 0.0) >= USED]}
    if pairs:  # the planted rows' splits, here to say where a wrong choice came from
        text += "; pooled, " + "; ".join(f"where {what}: {sum(p['most_chosen_is_right'] for p in split)} of "
                                         f"{len(split)}" for what, split in where.items())
    crit = (f"{' and '.join(methods)} runs, PPO's choice, the (run, subgoal) pairs of "
            f"{', '.join(NEEDED)} whose members' balanced accuracies on the visited states differ "
            f"by more than {DIFFER}: the most chosen member is the most accurate in at least "
            f"{MOST_RIGHT} of them, pooled")
    paper = ("Section 6.4, with learned members: where the hypotheses disagree, the controller "
             "chooses the one that fits the task.")
    return [Row("Selection, learned ensembles" + name, paper, text,
                "members agree" if supported is None else verdict(supported), crit)]


def _pairs_row(claim: str, paper: str, text: str, scored: list[float], which: str) -> Row:
    """A selection row over a subset of the (run, subgoal) pairs of PPO's planted runs (`which`
    says which): it holds when the most chosen member is the true one in MOST_RIGHT of them."""
    crit = (f"planted runs, PPO's choice, the (run, subgoal) pairs {which}: the most chosen member is the "
            f"true one in at least {MOST_RIGHT} of them")
    return Row(claim, paper, text or "no planted run",
               verdict(mean_se(scored)[0] >= MOST_RIGHT) if scored else "not run", crit)


def _explorer_row(runs: list[dict[str, Any]], name: str) -> list[Row]:
    """The control: the frontier explorer alone must not solve the tasks, or what an agent solves
    may be the explorer's and not its options' or controller's."""
    from hypcli.experiments.reporting.labels import explorer_alone

    alone = [float(r["summary"]["final_mean_reward"]) for r in runs if explorer_alone(r)]
    crit = f"the frontier explorer alone (a flat DQN at epsilon 1, no update) at most {FAIL}"
    return [Row("Explorer alone" + name, "(not in the paper; a control) exploration alone does not solve the "
                "tasks, so what the agent solves, its options and controller learned.",
                f"{fmt(alone)} over {len(alone)} runs (final mean reward)" if alone else "no run of the explorer alone",
                verdict(float(np.mean(alone)) <= FAIL) if alone else "not run", crit)]


def differing_pairs(entries: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The needed subgoals' entries (`run_selection`'s) whose members' balanced accuracies on
    the visited states span more than DIFFER: the pairs where a learned ensemble has a choice."""
    from hypcli.experiments.reporting.selection import NEEDED

    pairs = []
    for e in entries:
        for s in NEEDED:
            accs = [m["balanced_accuracy"] for m in e["subgoals"].get(s, {}).get("members", [])]
            if len(accs) > 1 and None not in accs and max(accs) - min(accs) > DIFFER:
                pairs.append(e["subgoals"][s])
    return pairs


def selection_support(table: list[dict[str, Any]], methods: tuple[str, ...] = ("divdis", "standard")
                      ) -> tuple[bool | None, str]:
    """Whether the ensembles' runs chose their most accurate members where the members differ
    (None when no pair of theirs differs, or no run is scored), and what the selection measure
    says either way."""
    from hypcli.experiments.reporting.selection import chosen_and_best

    entries = [e for e in table if _ensemble(e) in methods]
    if not entries:
        return None, ("the selection measure has no ensemble run to score (runs recorded before "
                       "visited.npz carry no member accuracies)")
    pairs = differing_pairs(entries)
    differ = [pair["most_chosen_is_right"] for pair in pairs]
    shortfall = [best - chosen for chosen, best in filter(None, map(chosen_and_best, pairs))]
    if not differ:
        return None, (f"the ensembles' members agree on the visited states (balanced accuracies "
                       f"within {DIFFER} on every needed subgoal of {len(entries)} runs): nothing "
                       f"was selected")
    share = float(np.mean(differ))
    return share >= MOST_RIGHT, (f"the most chosen member is the most accurate in {share:.2f} of the "
                                 f"{len(differ)} (run, subgoal) pairs where members differ"
                                 + (f", its balanced accuracy below the best by {fmt(shortfall)} (at most "
                                    f"{max(shortfall):.3f})" if shortfall else ""))


def gap_sources(runs: list[dict[str, Any]], table: list[dict[str, Any]] = ()) -> tuple[str, bool]:
    """The (task, seed) pairs where cnn falls at least BELOW under the ensembles, with the
    ensembles' selection on that pair where their members differ, and whether cnn equals perfect
    run for run (then the gap is the ensembles' extra policies, the second value)."""
    from hypcli.experiments.reporting.labels import run_label

    right: dict[tuple[int, int], list[bool]] = {}
    for e in table:
        if e["method"] in ("divdis", "standard") and not e.get("classifier"):
            right.setdefault((e["task_seed"], e["seed"]), []).extend(
                p["most_chosen_is_right"] for p in differing_pairs([e]))

    def selected(t: int, s: int) -> str:
        if (t, s) not in right:
            return ""
        hits = right[(t, s)]
        return (f"; most accurate member chosen in {sum(hits)} of the {len(hits)} pairs where members "
                f"differ" if hits else "; members agree")

    final = {(run_label(r), int(r["task_seed"]), int(r["seed"])): float(r["summary"]["final_mean_reward"])
             for r in runs}
    pairs = sorted({(t, s) for m, t, s in final if m == "cnn"})
    gaps = []
    for t, s in pairs:
        ens = [final[(m, t, s)] for m in ("divdis", "standard") if (m, t, s) in final]
        if ens and min(ens) - final[("cnn", t, s)] >= BELOW:
            perfect = f", perfect {final[('perfect', t, s)]:.3f}" if ("perfect", t, s) in final else ""
            gaps.append(f"task {t} seed {s} (cnn {final[('cnn', t, s)]:.3f}, ensembles {min(ens):.3f}{perfect}"
                        f"{selected(t, s)})")
    same = [final[("cnn", t, s)] == final[("perfect", t, s)] for t, s in pairs if ("perfect", t, s) in final]
    text = "the gap comes from " + ("; ".join(gaps) if gaps else "no single run")
    redundancy = bool(same) and all(same)
    if redundancy:
        text += ("; cnn equals perfect run for run, so the ensembles gain by their extra policies "
                 "per subgoal, not by a better hypothesis")
    return text, redundancy


def check_cnn_by_selection(rows: list[Row], runs: list[dict[str, Any]], table: list[dict[str, Any]]) -> None:
    """A "holds" on the single-CNN claim stands only when the selection measure supports it;
    otherwise the row says what produced the gap: "gap not from selection" when the members agree
    or cnn equals perfect, "not supported by selection" when members differ and the most chosen
    are too seldom the most accurate."""
    for row in rows:
        if row.claim == "Figure 5, single CNN" and row.verdict == "holds":
            supported, why = selection_support(table)
            if not supported:
                sources, redundancy = gap_sources(runs, table)
                row.verdict = ("gap not from selection" if supported is None or redundancy
                               else "not supported by selection")
                row.measurement += f"; {why}; {sources}"
            else:
                row.measurement += f"; {why}"
            row.criterion += "; and the selection measure supports it (see Selection)"


# -- figures and the document -------------------------------------------------------------------------

def _figures(root: Path, out: Path, runs: list[dict[str, Any]], classifier: dict[str, Any] | None,
             policy: dict[str, Any] | None) -> list[tuple[str, str]]:
    """Draw (or copy) the figures into `out`; returns (caption, file name) pairs."""
    from hypcli.experiments.stages.montezuma.policy import figure4_ladder
    from hypcli.experiments.reporting.plots import make_figures
    from hypcli.experiments.reporting.plots_montezuma import figure2, figure3, figure4
    from hypcli.experiments.reporting.selection import WINDOW

    shown = []
    if classifier is not None:
        figure2(classifier["cells"], out / "figure2.png")
        shown.append(("Figure 2: best-member accuracy against training rooms", "figure2.png"))
    if policy is not None:
        figure3(policy["cells"], out / "figure3.png")
        shown.append(("Figure 3: termination distance against training rooms", "figure3.png"))
        ladder = figure4_ladder(policy["cells"])
        figure4(policy["cells"], out / "figure4.png", ladder)
        shown.append((f"Figure 4: termination positions (ladder {ladder})", "figure4.png"))
    if runs:
        paths, _ = make_figures(root, out)
        labels = {"figure5.png": "Figure 5: reward over training",
                  "figure6.png": "Figure 6: where the most and least chosen hypotheses terminated",
                  "figure6_selection.png": "Figure 6, selection: choice share against balanced accuracy",
                  "k_steps.png": "The cost of hypotheses: env steps to 0.8 against K",
                  "choices.png": f"The controller's choices: their perplexity per {WINDOW:,} env steps"}
        shown += [(labels[path.name], path.name) for path in paths]
    return shown


def write_report(root: Path, out: Path) -> Path:
    """Read every record under `root`, check each claim, and write the results page: its
    figures, `out`/report.json, and `out`/report.md rendered from that JSON (pages.py)."""
    root, out = Path(root), Path(out)
    if not root.is_dir():
        raise HypError(f"{root}: no such runs folder")
    out.mkdir(parents=True, exist_ok=True)
    runs = agent_runs(root)
    classifier = pooled_results(root, CLASSIFIER_FORMAT)
    policy = pooled_results(root, POLICY_FORMAT)
    from hypcli.experiments.reporting.selection import selection_table

    selection = selection_table(runs)
    has_dbat = policy is not None and any(c["method"] == "dbat" for c in policy["cells"])
    rows = [*figure2_rows(classifier), figure3_row(policy), *[figure3_row(policy, "dbat")] * has_dbat,
            *figure5_rows(runs), *redundancy_row(runs), figure6_row(runs),
            *selection_rows(runs, selection)]
    check_cnn_by_selection(rows, runs, selection)
    figures = _figures(root, out, runs, classifier, policy)
    study = diversity_row(root)
    if study is not None:
        rows.insert(2, study[0])
        if (study[1].parent / "diversity.png").is_file():
            shutil.copyfile(study[1].parent / "diversity.png", out / "diversity.png")
            figures.append(("Diversity study: best member against the diversity weight", "diversity.png"))
    diversity = json.loads(study[1].read_text())["rows"] if study is not None else None
    sweeps = sweep_records(root)
    return write_page(out, page_data(root, rows, figures, runs, sweeps, classifier, policy, diversity,
                                     selection_per_run(selection)), sweeps)
