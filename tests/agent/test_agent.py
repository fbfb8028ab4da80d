"""The hierarchical agent: PPO over options learns, records are right, runs save/resume/repeat."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hypcli.agent import AgentConfig, HierarchicalAgent, Records, run_agent
from hypcli.agent.hierarchical import CHECKPOINT, TERMINATION_FIELDS, PPOConfig, make_ppo
from hypcli.envs.doormultikey import DoorMultiKeyEnv
from hypcli.envs.predicates import MINIGRID_SUBGOALS
from hypcli.errors import HypError
from hypcli.experiments.reporting.selection import choice_perplexity
from hypcli.options import DQNConfig
from hypcli.options.train import TrainOptionsConfig, run_train_options
from hypcli.options.pfrl_util import import_pfrl

sys.path.insert(0, str(Path(__file__).parent))
from oracle import PlannerSkill  # noqa: E402

TINY_DQN = DQNConfig(replay_start_size=100, epsilon_decay_steps=500)


def tiny(method: str, out: Path, steps: int = 400, seed: int = 0, **kw) -> AgentConfig:
    return AgentConfig(method=method, out=out, task_seed=3, grid_size=6, steps=steps, seed=seed,
                       timeout=10, max_episode_steps=50, dqn=TINY_DQN, **kw)


def test_ppo_over_options_learns_the_sequence() -> None:
    """With competent skills, PPO learns to call CollectRedKey -> OpenRedDoor -> GoToGoal. With
    raw advantages (the default) seeds 0-2 reach 0.94 over the last 20 episodes by 2,500 steps
    and hold it (0.23-0.64 at 1,500; AMD EPYC), so 3,000 leaves a CPU room to learn later."""
    import_pfrl().utils.set_random_seed(0)
    env = DoorMultiKeyEnv(task_seed=3, size=6, max_steps=100)
    env.reset()
    agent = HierarchicalAgent(AgentConfig(method="perfect", out=Path("unused"), grid_size=6), env)
    agent.skills = [PlannerSkill(s, env) for s in MINIGRID_SUBGOALS]
    agent.records = Records([s.name for s in agent.skills])
    agent.train(3000, show_progress=False)
    episodes = agent.records.episodes
    first, last = episodes[:20], episodes[-20:]
    assert np.mean([e[3] for e in last]) < np.mean([e[3] for e in first]) / 2  # fewer decisions
    assert np.mean([e[1] for e in last]) > 0.85  # reaches the goal quickly (optimum ~0.95)


def choice_perplexity_without_reward(standardize: bool, decisions: int = 2000, choices: int = 12) -> float:
    """The perplexity of the controller's last 500 choices after `decisions` unrewarded ones in
    one state, all `choices` allowed (uniform: about `choices`)."""
    import_pfrl().utils.set_random_seed(0)
    env = DoorMultiKeyEnv(task_seed=3, size=6)
    env.reset()
    ppo = make_ppo(PPOConfig(standardize_advantages=standardize), choices, env.renderer,
                   env.observation_space.shape)
    obs, picks = (env.get_state(), np.ones(choices, dtype=bool)), []
    for i in range(decisions):
        picks.append(int(ppo.act(obs)))
        ppo.observe(obs, 0.0, False, i % 20 == 19)
    return choice_perplexity(np.array(picks[-500:]), np.arange(1, 501), choices, total=500, window=500)[0]


def test_standardised_advantages_drift_the_choice_before_any_reward_and_raw_ones_do_not() -> None:
    """With no reward the advantages are the value net's noise: standardised, PPO follows it and
    its choice narrows (7.8-8.8 of 12 over seeds 0-2 on an AMD EPYC); raw, the entropy bonus
    keeps it even (11.8-11.9, where 500 uniform draws give about 11.9)."""
    assert choice_perplexity_without_reward(standardize=True) < 10.0
    assert choice_perplexity_without_reward(standardize=False) > 11.5


def test_perfect_agent_with_learned_options_solves_a_small_task(tmp_path: Path) -> None:
    """End to end: `train-options` learns ground-truth DQN options, then PPO over them solves
    a 6x6 task (optimum ~0.95: the goal ~15 steps away, reward 1 - 0.9 * steps / 100). The
    10,000 pretraining steps count against the agent's budget of 18,000. On the tile-id torso
    that the Figure 5 specs use (a third less CPU than frames here): 0.946 for seeds 0 and 1 on
    an AMD EPYC, seed 0 the same under ONEDNN_MAX_CPU_ISA=SSE41 and on frames."""
    dqn = DQNConfig(epsilon_decay_steps=1500, torso="tiles")
    options = run_train_options(TrainOptionsConfig(out=tmp_path / "opts", task_seed=3, grid_size=6, steps=2000,
                                                   timeout=20, eval_episodes=10, dqn=dqn), show_progress=False)
    run = run_agent(AgentConfig(method="perfect", out=tmp_path / "agent", task_seed=3, grid_size=6, steps=18000,
                                timeout=20, max_episode_steps=100, options_dir=options / "options",
                                checkpoint=False, dqn=dqn), show_progress=False)
    episodes = json.loads((run / "records.json").read_text())["episodes"]
    assert episodes[0][0] > 10000  # the x axis counts the pretraining
    final = json.loads((run / "run.json").read_text())["summary"]["final_mean_reward"]
    assert final > 0.85
    assert final > np.mean([e[1] for e in episodes[:20]]) + 0.15  # the controller learned


@pytest.mark.parametrize("seed, torso", [(0, "frames"), (1, "frames"), (0, "tiles")])
def test_perfect_agent_solves_a_task_with_options_learned_inside_it(tmp_path: Path, seed: int, torso: str) -> None:
    """The defaults end to end: ground-truth options learn inside the agent from nothing
    (intra-option learning, frontier exploration) and PPO over them reaches the goal in most
    of the last 10% of episodes within 6,000 env steps on a 6x6 task, for two seeds. On an
    AMD EPYC, with raw advantages (the default), both seeds are at 0.0 after 2,000 steps and at
    0.82-0.98 from 4,000 on: at 6,000, 0.953 and 0.977 (seed 2: 0.964), and with
    ONEDNN_MAX_CPU_ISA=SSE41 0.982 and 0.895. Raw advantages leave the controller a little
    random, so a late episode can miss; the bar of 0.8 sits below every value measured from
    4,000 steps on and far above the 0.0 of a controller that has not learned. The 8x8 task 4 took 35,000 steps and sat at 0.845 there, too
    close to its bar of 0.85 for a test. On the tile-id torso (`torso="tiles"`, which the
    Figure 5 specs use): 0.983, 0.902 and 0.979 for seeds 0-2, the same under SSE41; one seed
    here, since the learned-options test above runs on tiles too."""
    run = run_agent(AgentConfig(method="perfect", out=tmp_path / "agent", task_seed=3, grid_size=6, steps=6000,
                                seed=seed, checkpoint=False, dqn=DQNConfig(torso=torso)), show_progress=False)
    summary = json.loads((run / "run.json").read_text())["summary"]
    assert summary["steps"] == 6000
    assert summary["final_mean_reward"] > 0.8


@pytest.fixture(scope="module")
def perfect_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return run_agent(tiny("perfect", tmp_path_factory.mktemp("agent") / "perfect", steps=400),
                     show_progress=False)


def test_perfect_agent_records(perfect_run: Path) -> None:
    run = json.loads((perfect_run / "run.json").read_text())
    records = json.loads((perfect_run / "records.json").read_text())
    term = np.load(perfect_run / "terminations.npz")
    assert run["seed"] == 0 and run["config"]["method"] == "perfect" and "versions" in run["provenance"]
    assert records["skills"] == [f"{s}/perfect" for s in MINIGRID_SUBGOALS]
    assert sum(records["choices"]) == len(term["skill"])  # every option run is recorded
    assert np.bincount(term["skill"], minlength=5).tolist() == records["choices"]
    assert (term["truth"][term["fired"] == 1] == 1).all()  # a perfect hypothesis fires on the truth
    assert (term["steps"] <= 10).all() and term["env_step"][-1] == 400
    assert all(e[2] <= 50 for e in records["episodes"])
    summary = run["summary"]
    assert summary["most_chosen"] == records["skills"][int(np.argmax(records["choices"]))]
    assert summary["steps"] == 400


def test_most_chosen_logged_correctly() -> None:
    records = Records(["A/m0", "A/m1", "A/m2", "B/m0"])
    records.choices[:] = [2, 9, 1, 4]
    from hypcli.agent.hierarchical import summarize

    summary = summarize(records, 10)
    assert summary["most_chosen"] == "A/m1"
    assert summary["per_subgoal"]["A"] == {"most": "A/m1", "least": "A/m2"}


@pytest.mark.parametrize("method, torso", [("flat-dqn", "frames"), ("flat-dqn", "tiles"), ("flat-ppo", "frames")])
def test_flat_baselines(tmp_path: Path, method: str, torso: str) -> None:
    config = tiny(method, tmp_path / method, steps=300)
    out = run_agent(replace(config, dqn=replace(config.dqn, torso=torso)), show_progress=False)
    records = json.loads((out / "records.json").read_text())
    assert records["skills"][:3] == ["left", "right", "forward"] and sum(records["choices"]) == 300
    assert len(np.load(out / "terminations.npz")["skill"]) == 0


def test_deterministic(tmp_path: Path, perfect_run: Path) -> None:
    again = run_agent(tiny("perfect", tmp_path / "again", steps=400), show_progress=False)
    assert (again / "records.json").read_text() == (perfect_run / "records.json").read_text()
    other = run_agent(tiny("perfect", tmp_path / "other", steps=400, seed=1), show_progress=False)
    assert (other / "records.json").read_text() != (perfect_run / "records.json").read_text()


def test_resume_continues_a_finished_run(tmp_path: Path) -> None:
    out = run_agent(tiny("perfect", tmp_path / "r", steps=400), show_progress=False)
    first = json.loads((out / "records.json").read_text())
    assert json.loads((out / "run.json").read_text())["status"] == "complete"
    with pytest.raises(HypError, match="exists"):
        run_agent(tiny("perfect", out, steps=800), show_progress=False)
    resumed = run_agent(tiny("perfect", out, steps=800, resume=True), show_progress=False)
    second = json.loads((resumed / "records.json").read_text())
    assert second["episodes"][:len(first["episodes"])] == first["episodes"]
    assert sum(second["choices"]) > sum(first["choices"])
    assert json.loads((resumed / "run.json").read_text())["summary"]["steps"] == 800
    with pytest.raises(HypError, match="cannot resume"):
        run_agent(tiny("flat-ppo", out, steps=900, resume=True), show_progress=False)
    with pytest.raises(HypError, match="taken 800 steps already"):
        run_agent(tiny("perfect", out, steps=800, resume=True), show_progress=False)


KILLABLE = """
import sys
from pathlib import Path
import torch
torch.set_num_threads(1)  # as in the test's own process
from hypcli.agent import AgentConfig, run_agent
from hypcli.options import DQNConfig
run_agent(AgentConfig(method="perfect", out=Path(sys.argv[1]), task_seed=3, grid_size=6, steps=1200, timeout=10,
                      max_episode_steps=50, checkpoint_every=400,
                      dqn=DQNConfig(replay_start_size=100, epsilon_decay_steps=500)), show_progress=False)
"""


def test_killed_run_resumes_to_the_uninterrupted_records(tmp_path: Path) -> None:
    """SIGKILL after the first periodic checkpoint, then resume: the same records, choices
    and terminations as a run that was never interrupted. Only the killed run needs a process
    of its own; the uninterrupted run and the resume run here."""
    def config(out: Path, resume: bool = False) -> AgentConfig:
        return tiny("perfect", out, steps=1200, checkpoint_every=400, resume=resume)

    whole, killed = tmp_path / "whole", tmp_path / "killed"
    run_agent(config(whole), show_progress=False)
    proc = subprocess.Popen([sys.executable, "-c", KILLABLE, str(killed)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    while not (killed / "checkpoint" / CHECKPOINT).exists() and proc.poll() is None:
        time.sleep(0.01)
    proc.kill()
    _, stderr = proc.communicate()
    assert proc.returncode == -9, stderr  # killed while training, not finished or failed
    assert json.loads((killed / "run.json").read_text())["status"] == "training"
    run_agent(config(killed, resume=True), show_progress=False)
    assert (killed / "records.json").read_text() == (whole / "records.json").read_text()
    a, b = np.load(killed / "terminations.npz"), np.load(whole / "terminations.npz")
    assert all(np.array_equal(a[k], b[k]) for k in TERMINATION_FIELDS)


def test_bad_input_one_line_error(tmp_path: Path, monkeypatch, capsys) -> None:
    from cli_in_process import hyp

    cases = [
        (["run-agent", "--method", "options-galore", "--out", str(tmp_path / "a")], "unknown method"),
        (["run-agent", "--method", "divdis", "--out", str(tmp_path / "b")], "needs --classifiers"),
        (["run-agent", "--method", "divdis", "--classifiers", str(tmp_path / "nowhere"),
          "--out", str(tmp_path / "c")], "nowhere"),
        (["train-options", "--subgoals", "Fly", "--out", str(tmp_path / "d")], "unknown subgoal"),
        (["plot", str(tmp_path)], "no `hyp run-agent` outputs"),
    ]
    for args, words in cases:
        code, _, stderr = hyp(monkeypatch, capsys, *args)
        assert code == 2, (args, stderr)
        lines = stderr.strip().splitlines()
        assert len(lines) == 1 and words in lines[0], (args, stderr)
