"""`hyp report`: "not run" without runs, "does not hold" on made-up runs that contradict the
paper, "holds" on made-up runs that agree with it."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from hypcli.agent.hierarchical import TERMINATION_FIELDS
from hypcli.envs.layout import make_layout
from hypcli.experiments.reporting.report import write_report

SUBGOALS = ("CollectRedKey", "CollectGreenKey")


def _agent_run(folder: Path, method: str, seed: int, final: float, most_true: float,
               least_true: float, timeouts: int = 0, k: int | None = None, dqn: dict | None = None) -> None:
    """A run-agent folder: episodes ending at `final` reward, and for divdis/standard (or
    planted, `k` members) two hypotheses per subgoal whose executions end at the subgoal
    `most_true` / `least_true` of the time (member 0 chosen most), and each hypothesis's
    `timeouts` executions cut by the option timeout, off the subgoal. The visited states say
    member 0 is the accurate one when `most_true` > `least_true`, else member 1, and so is a
    planted run's true member. 40 episodes of 50 steps: in the second half the accurate
    member runs in the even episodes, which earn `final`, and the others in the odd ones, which
    earn 0.5 less, so that reward separates the members."""
    folder.mkdir(parents=True)
    task = 3 + seed % 7
    episodes = [[(i + 1) * 50, final if i < 20 or i % 2 == 0 else max(0.0, final - 0.5), 50, 5]
                for i in range(40)]
    if method.startswith("flat-"):
        skills, choices, term = ["left", "right"], [10, 10], []
    else:
        k = k or (2 if method in ("divdis", "standard") else 1)
        accurate = 0 if most_true > least_true else 1
        skills = [f"{s}/{j}" for s in SUBGOALS for j in range(k)]
        choices = [30 if j == 0 else 12 for s in SUBGOALS for j in range(k)]
        term = []
        for i, name in enumerate(skills):
            rate = most_true if name.endswith("/0") else least_true
            n = choices[i]
            late = [(20 + 2 * (e % 10) + (not name.endswith(f"/{accurate}")) + 1) * 50 - 1 for e in range(n)]
            term += [(i, 1, 1, 1, int(e < round(rate * n)), 4, late[e]) for e in range(n)]
            term += [(i, 2, 2, 0, 0, 10, 10 * e) for e in range(timeouts)]  # ended by the timeout
        start = make_layout(task).start_state()
        carrying = start.copy()
        carrying[3], carrying[5:7] = 0, -1
        truth = np.array([False, True])  # CollectRedKey on (start, carrying red)
        fires = np.stack([truth if name.endswith(f"/{accurate}") else ~truth for name in skills], axis=1)
        np.savez(folder / "visited.npz", states=np.stack([start, carrying]), count=np.array([1, 1]),
                 fires=fires)
    arr = np.array(term, dtype=np.int64).reshape(-1, len(TERMINATION_FIELDS))
    np.savez(folder / "terminations.npz", **{k: arr[:, i] for i, k in enumerate(TERMINATION_FIELDS)})
    (folder / "records.json").write_text(json.dumps({"skills": skills, "choices": choices,
                                                     "episodes": episodes}))
    record = {"stage": "run-agent", "status": "complete", "method": method, "task_seed": task, "seed": seed,
              "config": {"grid_size": 8, "dqn": dqn or {}}, "summary": {"steps": 2000, "final_mean_reward": final}}
    if method == "planted":
        record["config"].update(planted_k=k, selection="ppo", policies=1)
        record["planted"] = {s: {"true": accurate, "members": [
            {"kind": "true" if j == accurate else "never", "variant": 0} for j in range(k)]} for s in SUBGOALS}
    (folder / "run.json").write_text(json.dumps(record))


def _agents(root: Path, finals: dict[str, float], most: float, least: float, timeouts: int = 0) -> None:
    """Runs of each method at its final reward; "planted-K" names planted runs with K members,
    "explorer" the explorer alone (a flat DQN at epsilon 1)."""
    for method, final in finals.items():
        name, _, k = method.partition("-")
        planted = name == "planted"
        kind = "flat-dqn" if method == "explorer" else name if planted else method
        for seed in (0, 1):
            _agent_run(root / "agent" / f"{method}-s{seed}", kind, seed, final + 0.01 * seed, most, least,
                       timeouts, k=int(k) if planted else None,
                       dqn={"epsilon_end": 1.0} if method == "explorer" else None)


def _cell(folder: Path, fmt: str, result: dict) -> None:
    folder.mkdir(parents=True)
    (folder / "run.json").write_text(json.dumps({"format": fmt, "schema_version": 1,
                                                 "status": "complete", "result": result}))


def _montezuma(root: Path, accuracy: dict[str, tuple[float, float]], distance: dict[str, float]) -> None:
    """The cells of the two Montezuma experiments: best-member balanced accuracy (at 1 room, at
    2 rooms) and termination distance at one room, for seeds 0-2."""
    settings = {"scale": "demo", "rooms": [[1], [0]], "eval_rooms": [1, 0],
                "classifier": {"diversity_weight": 3e-4, "marginal_weight": 0.0}}
    for seed in (0, 1, 2):
        for m, acc in accuracy.items():
            for n in (1, 2):
                _cell(root / "classifiers" / f"n{n}-{m}-s{seed}", "hypcli.experiments.montezuma_classifier.cell",
                      {"key": f"n{n}-{m}-s{seed}", "method": m, "seed": seed, "n_rooms": n,
                       "added_rooms": [[1], [0]][n - 1], "best_balanced_accuracy": acc[n - 1] + 0.005 * seed,
                       "best_accuracy": acc[n - 1], "unseen_best_balanced_accuracy": acc[n - 1],
                       "eval_states": 10, "eval_positives": 2, "settings": settings})
        for m, d in distance.items():
            _cell(root / "policy" / f"n1-{m}-s{seed}-L0", "hypcli.experiments.montezuma_policy.cell",
                  {"key": f"n1-{m}-s{seed}-L0", "method": m, "seed": seed, "n_rooms": 1, "ladder": 0,
                   "rooms": [1], "target_seen": True,
                   "executions": [{"distance": d + seed, "fired": True, "in_target_room": True,
                                   "room": 1, "x": 21, "y": 148} for _ in range(4)],
                   "settings": {"scale": "demo", "steps": 10, "executions": 4}})


def _verdicts(path: Path) -> dict[str, str]:
    rows = json.loads((path.parent / "report.json").read_text())["rows"]
    return {r["claim"]: r["verdict"] for r in rows}


def test_every_claim_is_not_run_without_runs(tmp_path: Path) -> None:
    (tmp_path / "runs").mkdir()
    path = write_report(tmp_path / "runs", tmp_path / "out")
    assert set(_verdicts(path).values()) == {"not run"}
    assert "not run" in path.read_text()


def test_made_up_runs_contradicting_the_paper_do_not_hold(tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    _agents(runs, {"perfect": 0.9, "divdis": 0.2, "standard": 0.3, "cnn": 0.8, "flat-dqn": 0.7,
                   "flat-ppo": 0.6, "planted-3": 0.5, "planted-10": 0.1, "explorer": 0.9}, most=0.1, least=0.9)
    _montezuma(runs, {"cnn": (0.9, 0.9), "standard": (0.6, 0.7), "divdis": (0.6, 0.95)},
               {"cnn": 10.0, "divdis": 12.0, "dbat": 11.0})
    path = write_report(runs, tmp_path / "out")
    assert set(_verdicts(path).values()) == {"does not hold"} and "Figure 3, one room, D-BAT" in _verdicts(path)
    text = path.read_text()
    assert "(2 seeds, tasks 3,4; 2,000 env steps)" in text and "(3 seeds" in text
    assert "(best-member balanced accuracy, 3 seeds, diversity weight 0.0003, marginal weight 0)" in text
    for figure in ("figure2.png", "figure3.png", "figure4.png", "figure5.png", "figure6.png"):
        assert (tmp_path / "out" / figure).is_file() and f"]({figure})" in text


def test_made_up_runs_agreeing_with_the_paper_hold(tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    _agents(runs, {"perfect": 0.95, "divdis": 0.9, "standard": 0.88, "cnn": 0.5, "flat-dqn": 0.0,
                   "flat-ppo": 0.05, "planted-3": 0.93, "planted-10": 0.92, "explorer": 0.0},
            most=0.95, least=0.1, timeouts=60)  # Figure 6 counts fires only
    _montezuma(runs, {"cnn": (0.51, 0.9), "standard": (0.6, 0.91), "divdis": (0.7, 0.92)},
               {"cnn": 20.0, "divdis": 9.0, "dbat": 8.0})
    verdicts = _verdicts(write_report(runs, tmp_path / "out"))
    assert set(verdicts.values()) == {"holds"} and "Figure 3, one room, D-BAT" in verdicts, verdicts


def test_missing_methods_are_not_run(tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    _agents(runs, {"perfect": 0.9, "divdis": 0.9}, most=0.9, least=0.1)
    verdicts = _verdicts(write_report(runs, tmp_path / "out"))
    assert verdicts["Figure 5, ensembles"] == "not run"  # no standard runs
    assert verdicts["Figure 5, flat baselines"] == "not run"
    assert verdicts["Figure 6"] == "holds"
    assert verdicts["Figure 2, one room"] == "not run"


def _sweep_record(runs: Path, statuses: dict[str, str], finished: str | None = None) -> None:
    """A sweep's record as `hyp sweep` writes it while its cells run (not finished yet)."""
    cells = [{"id": cid, "type": "report" if cid == "report" else "collect-minigrid", "status": st,
              "error": None} for cid, st in statuses.items()]
    record = {"spec": "tiny", "source": "tiny.yaml", "vars": {}, "cells": cells, "finished": finished,
              "left_out": sum(st == "left out" for st in statuses.values()),
              "estimated_cpu_hours": 0.1, "cpu_seconds": 60.0, "wall_seconds": 60.0,
              "started": "2026-12-16T00:00:00+00:00", "provenance": {"git_commit": "abc"},
              "machine": {"host": "h", "platform": "p", "cpus": 2}, "ray": {}}
    (runs / ".sweep").mkdir(parents=True, exist_ok=True)
    (runs / ".sweep" / "tiny.json").write_text(json.dumps(record))


def test_a_report_cell_counts_its_sweep_finished_once_every_other_cell_is(tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    _sweep_record(runs, {"data": "done", "report": "running"})
    assert "finished; 1 of 1 cells done (reports aside)" in write_report(runs, tmp_path / "a").read_text()
    _sweep_record(runs, {"data": "running", "report": "to run"})
    assert "unfinished (killed or running); 0 of 1" in write_report(runs, tmp_path / "b").read_text()
    _sweep_record(runs, {"data": "done", "more": "left out", "report": "left out"}, finished="2026-12-16T01:00:00+00:00")
    assert "run in part, 2 cells left out (--stage); 1 of 2 cells done" in write_report(runs, tmp_path / "c").read_text()


def _edit_ensembles_fires(runs: Path, edit) -> None:
    """Rewrite the first four members' answers in the divdis and standard runs' visited.npz."""
    for method in ("divdis", "standard"):
        for seed in (0, 1):
            visited = runs / "agent" / f"{method}-s{seed}" / "visited.npz"
            with np.load(visited) as npz:
                arrays = dict(npz)
            arrays["fires"][:, :4] = edit(arrays["fires"][:, :4])
            np.savez(visited, **arrays)


def test_a_cnn_gap_without_selection_says_what_produced_it(tmp_path: Path) -> None:
    """cnn equals perfect run for run and the ensembles' members agree: the ensembles' lead is
    their extra policies, and the single-CNN row must not read "holds"."""
    runs = tmp_path / "runs"
    _agents(runs, {"perfect": 0.5, "cnn": 0.5, "divdis": 0.9, "standard": 0.88}, most=0.95, least=0.1)
    _edit_ensembles_fires(runs, lambda fires: fires[:, [0, 0, 2, 2]])  # the two members agree
    path = write_report(runs, tmp_path / "out")
    rows = {r["claim"]: r for r in json.loads((path.parent / "report.json").read_text())["rows"]}
    cnn = rows["Figure 5, single CNN"]
    assert cnn["verdict"] == "gap not from selection"
    assert "members agree" in cnn["measurement"] and "task 3 seed 0 (cnn 0.500" in cnn["measurement"]
    assert "cnn equals perfect run for run" in cnn["measurement"]
    assert (tmp_path / "out" / "figure6_selection.png").is_file()


def test_a_cnn_gap_where_members_differ_and_the_wrong_one_is_chosen_is_not_supported(tmp_path: Path) -> None:
    """The members differ and each ensemble's most chosen is its least accurate: the ensembles'
    lead over cnn is not credited to selection, and each gap run names its selection."""
    runs = tmp_path / "runs"
    _agents(runs, {"perfect": 0.9, "cnn": 0.5, "divdis": 0.9, "standard": 0.88}, most=0.95, least=0.1)
    _edit_ensembles_fires(runs, lambda fires: fires[:, [1, 0, 3, 2]])  # the chosen is the wrong one
    path = write_report(runs, tmp_path / "out")
    rows = {r["claim"]: r for r in json.loads((path.parent / "report.json").read_text())["rows"]}
    cnn = rows["Figure 5, single CNN"]
    assert cnn["verdict"] == "not supported by selection"
    assert "most accurate member chosen in 0 of the" in cnn["measurement"]
    assert rows["Selection, learned ensembles"]["verdict"] == "does not hold"
    selection = rows["Selection"]  # the planted row: learned numbers beside it, no verdict from them
    assert selection["verdict"] == "not run"
    assert selection["measurement"].startswith("no planted run; learned ensembles")
    assert "divdis (ppo): 0.000 ± 0.000" in selection["measurement"]


def test_runs_with_the_plain_explorer_get_selection_rows_of_their_own(tmp_path: Path) -> None:
    """The goal-seeking explorer lets a decoy that never fires solve a task alone, so runs with the
    plain explorer are judged apart from the defaults' (here: right under the defaults, wrong
    under the plain explorer)."""
    runs = tmp_path / "runs"
    _agents(runs, {"perfect": 0.95, "planted-3": 0.93}, most=0.95, least=0.1)
    for seed in (0, 1):  # with the plain explorer the controller prefers the wrong member
        _agent_run(runs / "agent" / f"planted-plain-s{seed}", "planted", seed, 0.2, 0.1, 0.9, k=3,
                   dqn={"explorer_seeks_goal": False})
        _agent_run(runs / "agent" / f"explorer-plain-s{seed}", "flat-dqn", seed, 0.0, 0.0, 0.0,
                   dqn={"explorer_seeks_goal": False, "epsilon_end": 1.0})
    verdicts = _verdicts(write_report(runs, tmp_path / "out"))
    assert verdicts["Selection"] == "holds" and verdicts["Selection, plain explorer"] == "does not hold"
    assert verdicts["Explorer alone"] == "not run" and verdicts["Explorer alone, plain explorer"] == "holds"
    assert verdicts["Planted K=3 against perfect, plain explorer"] == "not run"  # no perfect run with it
    assert verdicts["Selection where reward separates"] == "holds"
    assert verdicts["Selection where reward separates, plain explorer"] == "does not hold"
    assert verdicts["Selection where the subgoal is used"] == "holds"
    assert verdicts["Selection where the subgoal is used, plain explorer"] == "does not hold"
    page = (tmp_path / "out" / "report.md").read_text()
    table = page.split("## Selection per run")[1].split("##")[0]
    assert "| planted K=3 (ppo, plain explorer) | 4 | 1 | never ✗, used 100%, separates |" in table


def test_a_method_at_one_setting_of_its_own_joins_the_pool_and_one_at_several_does_not(tmp_path: Path) -> None:
    """D-BAT at its own weight beside cnn and divdis joins their pool, named by its weight;
    a method run at two weights (a diversity study) is left out rather than mixed."""
    from hypcli.experiments.reporting.report import CLASSIFIER_FORMAT, pooled_results

    def cells(root: Path, method: str, weight: float, count: int = 2) -> None:
        settings = {"scale": "demo", "classifier": {"diversity_weight": weight, "marginal_weight": 0.0}}
        for seed in range(count):
            _cell(root / f"{method}-w{weight:g}-s{seed}", CLASSIFIER_FORMAT,
                  {"key": f"{method}-{seed}", "method": method, "seed": seed, "n_rooms": 1,
                   "best_balanced_accuracy": 0.6, "settings": settings})

    for method in ("cnn", "divdis"):
        cells(tmp_path / "one", method, 3e-4, count=3)
    cells(tmp_path / "one", "dbat", 1.0)
    pooled = pooled_results(tmp_path / "one", CLASSIFIER_FORMAT)
    assert sorted({c["method"] for c in pooled["cells"]}) == ["cnn", "dbat", "divdis"]
    assert pooled["joined"] == {"dbat": "weight 1"} and pooled["settings"]["classifier"]["diversity_weight"] == 3e-4
    cells(tmp_path / "one", "dbat", 0.1)
    pooled = pooled_results(tmp_path / "one", CLASSIFIER_FORMAT)
    assert sorted({c["method"] for c in pooled["cells"]}) == ["cnn", "divdis"] and pooled["joined"] == {}


def _with_classifiers(run: Path, classifiers: Path, **weights: float) -> None:
    """Point an agent run at a classifier run of the minigrid preset with these DivDis weights."""
    classifiers.mkdir(parents=True)
    config = {"domain": "minigrid", "preset": "minigrid", "diversity_weight": 1e-4, "marginal_weight": 0.0, **weights}
    (classifiers / "run.json").write_text(json.dumps({"config": config}))
    record = json.loads((run / "run.json").read_text())
    record["config"]["classifiers"] = str(classifiers)
    (run / "run.json").write_text(json.dumps(record))


def test_divdis_at_other_weights_than_its_presets_is_a_line_of_its_own(tmp_path: Path) -> None:
    """divdis agents over classifiers trained at diversity 1 + marginal 1 are named so, and stay
    out of the paper's divdis (Figure 5's ensembles, Figure 6), while a run at the preset's own
    weights is plain divdis."""
    runs = tmp_path / "runs"
    _agents(runs, {"perfect": 0.9, "divdis": 0.9, "standard": 0.9, "cnn": 0.5}, most=0.95, least=0.1)
    _with_classifiers(runs / "agent" / "divdis-s0", tmp_path / "cls" / "preset")
    for seed in (0, 1):
        run = runs / "agent-dm" / f"divdis-s{seed}"
        _agent_run(run, "divdis", seed, 0.0, 0.1, 0.95)
        _with_classifiers(run, tmp_path / "cls" / f"d1-m1-s{seed}", diversity_weight=1.0, marginal_weight=1.0)
    path = write_report(runs, tmp_path / "out")
    rows = {r["claim"]: r for r in json.loads((path.parent / "report.json").read_text())["rows"]}
    assert "divdis 0.905 ± 0.005" in rows["Figure 5, ensembles"]["measurement"]
    assert rows["Figure 5, ensembles"]["verdict"] == "holds"
    assert rows["Figure 6"]["measurement"].startswith("most chosen 0.933 ± 0.000 (2 runs)")  # dm's: 0.083
    learned = rows["Selection, learned ensembles"]["measurement"]
    assert learned.startswith("divdis: the most chosen member is the most accurate in 1.00")
    assert "; divdis, diversity 1, marginal 1: the most chosen member is the most accurate in 0.00" in learned
    assert "| divdis, diversity 1, marginal 1 |" in path.read_text()
