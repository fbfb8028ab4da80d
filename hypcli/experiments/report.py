"""`hyp report RUNS --out DIR`: report.md, one row per claim of the paper, with the figures.

Every record under RUNS is read: `hyp run-agent` folders (run.json, records.json,
terminations.npz), the results.json of `hyp montezuma-classifier` and `hyp montezuma-policy`
(pooled over folders with the same settings, e.g. one folder per seed), and the sweep records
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
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hypcli.atomic import write_json, write_text
from hypcli.errors import HypError
from hypcli.provenance import find_records, provenance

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

CLASSIFIER_FORMAT = "hypcli.experiments.montezuma_classifier"
POLICY_FORMAT = "hypcli.experiments.montezuma_policy"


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
    from hypcli.experiments.plots import find_agent_runs

    try:
        return find_agent_runs(root)
    except HypError:
        return []


def pooled_results(root: Path, fmt_name: str) -> dict[str, Any] | None:
    """The results.json records of one experiment under `root`, pooled over folders with the
    same settings (the group with the most cells); None when there is none."""
    groups: dict[str, list[tuple[Path, dict[str, Any]]]] = {}
    for path, record in find_records(root, "results.json", fmt_name):
        settings = dict(record.get("settings", {}))
        settings.pop("seeds", None)
        settings.pop("classifiers", None)  # the policy's classifier folder differs per seed
        groups.setdefault(json.dumps(settings, sort_keys=True), []).append((path, record))
    if not groups:
        return None
    group = max(groups.values(), key=lambda g: sum(len(r["cells"]) for _, r in g))
    cells: dict[tuple, dict[str, Any]] = {}
    for _, record in group:
        for cell in record["cells"]:
            cells.setdefault((cell["method"], cell["seed"], cell["n_rooms"], cell.get("ladder")), cell)
    merged = dict(group[0][1])
    merged["cells"] = list(cells.values())
    merged["seeds"] = sorted({c["seed"] for c in merged["cells"]})
    merged["folders"] = [str(p.parent) for p, _ in group]
    return merged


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
    from hypcli.experiments.montezuma_diversity import FORMAT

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


def figure3_row(results: dict[str, Any] | None) -> Row:
    paper = "Figure 3: with one training room, DivDis roughly halves the CNN's termination distance."
    crit = f"divdis mean distance at most {HALVED} x cnn's at one room (ratio per seed, then mean)"
    if results is None:
        return Row("Figure 3, one room", paper, "-", "not run", crit)
    from hypcli.experiments.montezuma_policy import seed_distance

    cells = results["cells"]
    seeds = sorted({c["seed"] for c in cells if c["n_rooms"] == 1 and c["method"] == "cnn"}
                   & {c["seed"] for c in cells if c["n_rooms"] == 1 and c["method"] == "divdis"})
    pairs = [(seed_distance(cells, "divdis", s, 1), seed_distance(cells, "cnn", s, 1)) for s in seeds]
    pairs = [(d, c) for d, c in pairs if np.isfinite(d) and np.isfinite(c) and c > 0]
    rates = "; ".join(f"{m} options terminated in {fired}/{n} executions"
                      for m in ("cnn", "divdis") for fired, n in [_terminations(cells, m)])
    if not pairs:
        return Row("Figure 3, one room", paper, f"no seed with both cnn and divdis terminations at "
                   f"one room ({rates})", "not run", crit)
    ratios = [d / c for d, c in pairs]
    ladders = sorted({c["ladder"] for c in cells if c["n_rooms"] == 1})
    text = (f"divdis {fmt([d for d, _ in pairs])}, cnn {fmt([c for _, c in pairs])} (distance "
            f"over own terminations); ratio {fmt(ratios)} ({len(pairs)} seeds, {len(ladders)} "
            f"ladders); {rates}")
    return Row("Figure 3, one room", paper, text, verdict(mean_se(ratios)[0] <= HALVED), crit)


def figure5_rows(runs: list[dict[str, Any]]) -> list[Row]:
    finals: dict[str, list[float]] = {}
    where: dict[str, set[tuple[int, int]]] = {}
    for r in runs:
        finals.setdefault(r["method"], []).append(float(r["summary"]["final_mean_reward"]))
        where.setdefault(r["method"], set()).add((int(r["seed"]), int(r["task_seed"])))

    def measured(methods: tuple[str, ...]) -> str:
        parts = []
        for m in methods:
            if m in finals:
                seeds = sorted({s for s, _ in where[m]})
                tasks = sorted({t for _, t in where[m]})
                steps = sorted({int(r["summary"]["steps"]) for r in runs if r["method"] == m})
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


def hypothesis_truth(run: dict[str, Any], subgoal: str) -> tuple[float | None, float | None]:
    """Fraction of its terminations (executions it ended by firing, not by the option timeout)
    that came where `subgoal` truly holds, for the most and the least chosen hypothesis of
    `subgoal` in one agent run (None: it never fired)."""
    from hypcli.experiments.plots import most_and_least_chosen, own_terminations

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
    divdis = [r for r in runs if r["method"] == "divdis"]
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


# -- figures and the document -------------------------------------------------------------------------

def _figures(root: Path, out: Path, runs: list[dict[str, Any]], classifier: dict[str, Any] | None,
             policy: dict[str, Any] | None) -> list[tuple[str, str]]:
    """Draw (or copy) the figures into `out`; returns (caption, file name) pairs."""
    from hypcli.experiments.montezuma_classifier import summarize as summarize_classifier
    from hypcli.experiments.montezuma_policy import summarize as summarize_policy
    from hypcli.experiments.plots import make_figures
    from hypcli.experiments.plots_montezuma import figure2, figure3

    shown = []
    if classifier is not None:
        merged = {**classifier, "summary": summarize_classifier(classifier["cells"])}
        write_json(out / "montezuma-classifier-results.json", merged)
        figure2(out / "montezuma-classifier-results.json", out / "figure2.png")
        shown.append(("Figure 2: best-member accuracy against training rooms", "figure2.png"))
    if policy is not None:
        merged = {**policy, "summary": summarize_policy(policy["cells"])}
        write_json(out / "montezuma-policy-results.json", merged)
        figure3(out / "montezuma-policy-results.json", out / "figure3.png")
        shown.append(("Figure 3: termination distance against training rooms", "figure3.png"))
        fig4 = [Path(f) / "figure4.png" for f in policy["folders"] if (Path(f) / "figure4.png").is_file()]
        if fig4:
            shutil.copyfile(fig4[0], out / "figure4.png")
            shown.append((f"Figure 4: termination positions ({fig4[0].parent.name})", "figure4.png"))
    if runs:
        paths, _ = make_figures(root, out)
        for path in paths:
            label = "Figure 5: reward over training" if path.name == "figure5.png" else \
                "Figure 6: where the most and least chosen hypotheses terminated"
            shown.append((label, path.name))
    return shown


def _header(root: Path, sweeps: list[dict[str, Any]], out: Path) -> list[str]:
    lines = [f"- runs: `{root}`"]
    if not sweeps:
        prov = provenance()
        lines.append(f"- no sweep records under the runs folder; report written on "
                     f"{prov['host']} at git commit `{prov['git_commit']}`")
        return lines
    (out / "specs").mkdir(parents=True, exist_ok=True)
    for record in sweeps:
        m, ray_info = record["machine"], record.get("ray", {})
        work = [c for c in record["cells"] if c.get("type") != "report"]  # a report cell may be this one
        done = sum(c["status"] in ("done", "skipped") for c in work)
        failed = [c for c in record["cells"] if c["status"] in ("failed", "blocked")]
        spec_copy = Path(record["_path"]).with_suffix(".yaml")
        if spec_copy.is_file():
            shutil.copyfile(spec_copy, out / "specs" / spec_copy.name)
        state = ("finished" if record.get("finished") or (done == len(work) and not failed)
                 else "unfinished (killed or running)")
        lines.append(
            f"- spec [`{record['spec']}`](specs/{spec_copy.name}) ({record['source']}), vars "
            f"`{json.dumps(record.get('vars', {}))}`: {state}; {done} of {len(work)} "
            f"cells done (reports aside), {len(failed)} failed; budget: estimated {record['estimated_cpu_hours']} "
            f"CPU-h, measured {record['cpu_seconds'] / 3600:.2f} CPU-h this invocation, wall "
            f"{record['wall_seconds'] / 60:.1f} min")
        lines.append(
            f"  - machine: {m['host']}, {m['platform']}, {m['cpus']} CPUs; Ray {ray_info.get('version')}"
            f" ({ray_info.get('nodes')} node(s), {ray_info.get('cluster_cpus')} CPUs, start-up "
            f"{ray_info.get('start_seconds')} s); git commit `{record['provenance']['git_commit']}`; "
            f"started {record['started']}")
        for cell in failed:
            lines.append(f"  - {cell['status']}: `{cell['id']}`: {cell['error']}")
    return lines


def write_report(root: Path, out: Path) -> Path:
    """Read every record under `root`, check each claim, write `out`/report.md and its figures."""
    root, out = Path(root), Path(out)
    if not root.is_dir():
        raise HypError(f"{root}: no such runs folder")
    out.mkdir(parents=True, exist_ok=True)
    runs = agent_runs(root)
    classifier = pooled_results(root, CLASSIFIER_FORMAT)
    policy = pooled_results(root, POLICY_FORMAT)
    rows = [*figure2_rows(classifier), figure3_row(policy), *figure5_rows(runs), figure6_row(runs)]
    figures = _figures(root, out, runs, classifier, policy)
    study = diversity_row(root)
    if study is not None:
        rows.insert(2, study[0])
        if (study[1].parent / "diversity.png").is_file():
            shutil.copyfile(study[1].parent / "diversity.png", out / "diversity.png")
            figures.append(("Diversity study: best member against the diversity weight", "diversity.png"))
    lines = ["# hypcli report: the paper's claims, checked", "",
             *_header(root, sweep_records(root), out), "",
             "| claim | the paper | our measurement (mean ± standard error) | verdict |",
             "|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r.claim} | {r.paper} | {r.measurement} | **{r.verdict}** |")
    lines += ["", "Criteria (`hypcli/experiments/report.py`):", ""]
    lines += [f"- {r.claim}: {r.criterion}" for r in rows]
    lines += ["", "Figure 5's measure is the final mean reward (last 10% of episodes) of each run; "
              "Figure 6's is the fraction of a hypothesis's terminations (executions it ended "
              "by firing; option timeouts left out) that came where its subgoal truly holds. Montezuma numbers pool the cells of every results.json with "
              "the same settings (seeds as separate folders).", ""]
    for caption, name in figures:
        lines += [f"### {caption}", "", f"![{caption}]({name})", ""]
    path = out / "report.md"
    write_text(path, "\n".join(lines))
    write_json(out / "report.json", {"rows": [r.__dict__ for r in rows], "provenance": provenance()})
    return path
