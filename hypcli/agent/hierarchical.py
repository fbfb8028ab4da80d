"""`hyp run-agent`: the paper's Algorithm 1, a pfrl PPO choosing among options, and baselines.

The controller picks a skill from the current state; the skill runs until it ends (an
option: its hypothesis fires, it times out, or the task ends; a primitive action: one step).
Options learn from their pseudo-rewards inside the agent (by default every option from every
step, intra-option learning; see `hypcli.options.learning`), and the controller learns from
the undiscounted task reward the skill collected (an SMDP step, discounted by gamma per
decision). With `mask`, options whose hypothesis already holds in the current state cannot be
chosen (the authors' choice masking).

Budgets are honest: every env step counts, including the steps spent pretraining options
with `hyp train-options` (`--options`), and every method runs under the same episode limit.

Methods: `perfect` (5 ground-truth options), `cnn` / `standard` / `divdis` (one option per
member of a classifier run: 5, or 3 x 5 = 15), `flat-ppo` (PPO over primitive actions) and
`flat-dqn` (DQN over primitive actions, the options' DQN settings).
"""

from __future__ import annotations

import contextlib
import json
import shutil
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch

from hypcli.envs.doormultikey import DoorMultiKeyEnv
from hypcli.envs.predicates import predicate_table
from hypcli.envs.render import LayoutRenderer
from hypcli.errors import HypError
from hypcli.options.learning import LEARNING
from hypcli.options.networks import MaskedPolicyValue, grid_of
from hypcli.options.option import DQNConfig, Execution, Option, make_dqn
from hypcli.options.pfrl_util import FrameNormalizer, RenderMaskedStates, import_pfrl
from hypcli.options.train import N_ACTIONS, _jsonable, load_options, load_terminations, make_options
from hypcli.progress import progress_bar
from hypcli.provenance import atomic_path, provenance
from hypcli.runfolder import loading, read_json, replacing

METHODS = ("perfect", "cnn", "standard", "divdis", "flat-dqn", "flat-ppo")
ACTION_NAMES = ("left", "right", "forward", "pickup", "drop", "toggle", "done")


@dataclass
class PPOConfig:
    """The paper's high-level PPO settings (lr is not given there; 2.5e-4 as for the options)."""

    lr: float = 2.5e-4
    gamma: float = 0.9
    lambd: float = 0.97
    entropy_coef: float = 0.01
    update_interval: int = 100
    batch_size: int = 64
    epochs: int = 10
    clip_eps: float = 0.2
    max_grad_norm: float = 1.0
    obs_clip_threshold: float = 5.0
    hidden: int = 128


def make_ppo(config: PPOConfig, n_choices: int, renderer: LayoutRenderer, obs_shape: tuple[int, ...]):
    """pfrl PPO with a masked categorical head over `n_choices`, normalized frame inputs.
    It observes (compact state, allowed-choices mask) pairs."""
    pfrl = import_pfrl()
    # pfrl 0.4 logs its value loss with float() on a graph tensor; torch 2.13 warns on each run
    warnings.filterwarnings("ignore", message="Converting a tensor with requires_grad=True",
                            category=UserWarning)
    model = MaskedPolicyValue(n_choices, in_channels=obs_shape[0], hidden=config.hidden, grid=grid_of(renderer))
    optimizer = torch.optim.Adam(model.parameters(), lr=config.lr, fused=True)
    normalizer = FrameNormalizer(obs_shape, clip_threshold=config.obs_clip_threshold)
    return pfrl.agents.PPO(
        model, optimizer, obs_normalizer=normalizer, gamma=config.gamma, lambd=config.lambd,
        entropy_coef=config.entropy_coef, update_interval=config.update_interval,
        minibatch_size=config.batch_size, epochs=config.epochs, clip_eps=config.clip_eps,
        standardize_advantages=True, max_grad_norm=config.max_grad_norm,
        batch_states=RenderMaskedStates(renderer))


class Skill(Protocol):
    name: str

    def execute(self, env: DoorMultiKeyEnv, state: np.ndarray, learn: bool,
                max_steps: int | None = None) -> Execution: ...


class PrimitiveSkill:
    """One primitive action, one step: what the flat baselines choose among."""

    def __init__(self, action: int) -> None:
        self.action, self.name = action, ACTION_NAMES[action]

    def execute(self, env: DoorMultiKeyEnv, state: np.ndarray, learn: bool,
                max_steps: int | None = None) -> Execution:
        _, reward, terminated, truncated, _ = env.step(self.action)
        return Execution(1, float(reward), False, bool(terminated), bool(truncated), env.get_state())


@dataclass
class AgentConfig:
    """What `hyp run-agent` needs. `steps` is the budget in env steps (primitive actions), the
    pretraining of `options_dir` included; `learning` is how options learn ('intra' or
    'separate'), `mask` removes options whose hypothesis holds from the controller's choice,
    `random_start` resets keys at random (`DoorMultiKeyEnv`)."""

    method: str
    out: Path
    classifiers: Path | None = None
    task_seed: int = 3
    steps: int = 200_000
    seed: int = 0
    timeout: int = 50
    learning: str = "intra"
    mask: bool = True
    random_start: bool = False
    options_dir: Path | None = None
    grid_size: int = 8
    max_episode_steps: int | None = None
    checkpoint: bool = True
    resume: bool = False
    force: bool = False
    dqn: DQNConfig = field(default_factory=DQNConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)


class Records:
    """Per-episode task reward, skill choice counts and where each option terminated."""

    def __init__(self, skill_names: list[str]) -> None:
        self.skill_names = skill_names
        self.episodes: list[tuple[int, float, int, int]] = []  # (end step, reward, length, decisions)
        self.choices = np.zeros(len(skill_names), dtype=np.int64)
        self.terminations: list[tuple[int, int, int, int, int, int, int]] = []

    def to_json(self) -> dict[str, Any]:
        return {"skills": self.skill_names, "choices": self.choices.tolist(),
                "episodes": [list(e) for e in self.episodes]}

    @classmethod
    def from_files(cls, folder: Path) -> Records:
        data = json.loads((folder / "records.json").read_text())
        rec = cls(data["skills"])
        rec.episodes = [(int(a), float(b), int(c), int(d)) for a, b, c, d in data["episodes"]]
        rec.choices = np.array(data["choices"], dtype=np.int64)
        term = np.load(folder / "terminations.npz")
        rec.terminations = [tuple(int(v) for v in row) for row in
                            np.stack([term[k] for k in TERMINATION_FIELDS], axis=1)]
        return rec

    def save(self, folder: Path) -> None:
        with atomic_path(folder / "records.json") as tmp:
            tmp.write_text(json.dumps(self.to_json()))
        arr = np.array(self.terminations, dtype=np.int64).reshape(-1, len(TERMINATION_FIELDS))
        with atomic_path(folder / "terminations.npz") as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, **{k: arr[:, i] for i, k in enumerate(TERMINATION_FIELDS)})

    def most_chosen(self) -> str:
        return self.skill_names[int(np.argmax(self.choices))]


TERMINATION_FIELDS = ("skill", "x", "y", "fired", "truth", "steps", "env_step")


class HierarchicalAgent:
    """A controller (pfrl PPO, or DQN for flat-dqn) over skills (options or primitive actions)."""

    def __init__(self, config: AgentConfig, env: DoorMultiKeyEnv) -> None:
        if config.method not in METHODS:
            raise HypError(f"unknown method '{config.method}'; choose one of {', '.join(METHODS)}")
        if config.learning not in LEARNING:
            raise HypError(f"unknown option learning '{config.learning}'; choose one of {', '.join(LEARNING)}")
        self.config, self.env = config, env
        renderer = env.renderer
        self.options = None
        self.step = 0
        if config.method.startswith("flat-"):
            if config.classifiers is not None or config.options_dir is not None:
                raise HypError(f"{config.method} uses primitive actions: drop --classifiers/--options")
            self.skills: list[Skill] = [PrimitiveSkill(a) for a in range(N_ACTIONS)]
        else:
            if config.method == "perfect":
                terms, _ = load_terminations(None, renderer)
            else:
                if config.classifiers is None:
                    raise HypError(f"method {config.method} needs --classifiers (a classifier run)")
                terms, found = load_terminations(config.classifiers, renderer)
                if found != config.method:
                    raise HypError(f"{config.classifiers} is a '{found}' classifier run, "
                                   f"not '{config.method}'")
            self.options = make_options(terms, config.dqn, renderer, config.timeout, config.learning)
            if config.options_dir is not None:
                self.step = load_options(self.options, Path(config.options_dir))
                if self.step >= config.steps:
                    raise HypError(f"the options in {config.options_dir} took {self.step} env steps to "
                                   f"train, the whole budget of {config.steps}")
            self.skills = list(self.options.options)
        self.pretrain_steps = self.step
        obs_shape = env.observation_space.shape
        if config.method == "flat-dqn":
            self.controller = make_dqn(config.dqn, N_ACTIONS, renderer)
        else:
            self.controller = make_ppo(config.ppo, len(self.skills), renderer, obs_shape)
        self.records = Records([s.name for s in self.skills])

    def observation(self, state: np.ndarray):
        """What the controller sees: the state, and for PPO the mask of choosable skills."""
        if self.config.method == "flat-dqn":
            return state
        if self.options is not None and self.config.mask:
            return state, ~self.options.fires(state)
        return state, np.ones(len(self.skills), dtype=bool)

    def train(self, total_steps: int, show_progress: bool = True) -> None:
        """Run the task until `total_steps` env steps have been taken in all."""
        env, rec = self.env, self.records
        env.reset()
        state, ep_reward, ep_len, ep_decisions = env.get_state(), 0.0, 0, 0
        with progress_bar(show_progress) as bar:
            task = bar.add_task(f"{self.config.method} t{self.config.task_seed}", total=total_steps,
                                completed=self.step)
            while self.step < total_steps:
                idx = int(self.controller.act(self.observation(state)))
                skill = self.skills[idx]
                ex = skill.execute(env, state, learn=True, max_steps=total_steps - self.step)
                self.step += ex.steps
                ep_reward += ex.task_reward
                ep_len += ex.steps
                ep_decisions += 1
                rec.choices[idx] += 1
                if isinstance(skill, Option):
                    truth = predicate_table(ex.state[None], env.layout)[skill.termination.subgoal][0]
                    rec.terminations.append((idx, int(ex.state[0]), int(ex.state[1]), int(ex.fired),
                                             int(truth), ex.steps, self.step))
                episode_over = ex.task_terminated or ex.task_truncated
                self.controller.observe(self.observation(ex.state), ex.task_reward, ex.task_terminated,
                                        ex.task_truncated or self.step >= total_steps)
                state = ex.state
                if episode_over:
                    rec.episodes.append((self.step, ep_reward, ep_len, ep_decisions))
                    recent = [e[1] for e in rec.episodes[-20:]]
                    bar.update(task, info=f"ep {len(rec.episodes)} mean20 {np.mean(recent):.3f}")
                    env.reset()
                    state, ep_reward, ep_len, ep_decisions = env.get_state(), 0.0, 0, 0
                bar.update(task, completed=self.step)

    def save(self, folder: Path) -> None:
        """A checkpoint to resume from: controller, options (with replay) and the step count."""
        folder.mkdir(parents=True, exist_ok=True)
        snapshot = self.config.method == "flat-dqn"
        (self.controller.save_snapshot if snapshot else self.controller.save)(str(folder / "controller"))
        if self.options is not None:
            self.options.save(folder / "options")
        (folder / "state.json").write_text(json.dumps({"step": self.step, "pretrain_steps": self.pretrain_steps}))

    def load(self, folder: Path) -> None:
        snapshot = self.config.method == "flat-dqn"
        (self.controller.load_snapshot if snapshot else self.controller.load)(str(folder / "controller"))
        if self.options is not None:
            self.options.load(folder / "options")
        saved = json.loads((folder / "state.json").read_text())
        self.step, self.pretrain_steps = int(saved["step"]), int(saved["pretrain_steps"])


def summarize(records: Records, steps: int) -> dict[str, Any]:
    """Final mean reward (last 10% of episodes, at least 1), most/least chosen per subgoal."""
    rewards = [e[1] for e in records.episodes]
    tail = rewards[-max(1, len(rewards) // 10):] if rewards else []
    per_subgoal: dict[str, dict[str, str]] = {}
    for name in records.skill_names:
        if "/" in name:
            sub = name.split("/")[0]
            idx = [i for i, n in enumerate(records.skill_names) if n.startswith(sub + "/")]
            counts = records.choices[idx]
            per_subgoal[sub] = {"most": records.skill_names[idx[int(np.argmax(counts))]],
                                "least": records.skill_names[idx[int(np.argmin(counts))]]}
    return {"steps": steps, "episodes": len(rewards), "final_mean_reward": float(np.mean(tail)) if tail else 0.0,
            "most_chosen": records.most_chosen(), "per_subgoal": per_subgoal}


def run_agent(config: AgentConfig, show_progress: bool = True) -> Path:
    """Train one agent on task `task_seed` for `steps` env steps; write records and a checkpoint.

    With `force`, an existing run in `out` is replaced only once the new one is complete.
    """
    out = Path(config.out)
    if config.resume:
        if not (out / "checkpoint" / "state.json").is_file():
            raise HypError(f"cannot resume: {out} has no checkpoint")
        saved = read_json(out / "run.json", "run record")
        read_json(out / "records.json", "records file")
        with loading(out, "a `hyp run-agent` output"):
            done = int(read_json(out / "checkpoint" / "state.json", "checkpoint")["step"])
            saved_method, saved_task = saved["config"]["method"], saved["config"]["task_seed"]
        if saved_method != config.method or saved_task != config.task_seed:
            raise HypError(f"cannot resume: {out} is a {saved_method} run on task {saved_task}")
        if config.steps <= done:
            raise HypError(f"cannot resume: the run in {out} has taken {done} steps already; "
                           f"pass --steps above {done} to continue it")
    elif out.exists() and not config.force:
        raise HypError(f"{out} exists; pass --force to overwrite it or --resume to continue it")
    elif out.is_dir() and any(out.iterdir()) and not (out / "run.json").is_file() \
            and not (out / "checkpoint").is_dir():
        raise HypError(f"{out} is not a `hyp run-agent` output; --force only replaces those, "
                       f"choose another --out")
    if config.steps < 1 or config.timeout < 1:
        raise HypError("steps and timeout must be positive")
    pfrl = import_pfrl()
    pfrl.utils.set_random_seed(config.seed)
    env = DoorMultiKeyEnv(task_seed=config.task_seed, size=config.grid_size,
                          max_steps=config.max_episode_steps, random_start=config.random_start)
    env.reset(seed=config.task_seed)
    with loading(config.options_dir, "a `hyp train-options` output") \
            if config.options_dir is not None else contextlib.nullcontext():
        agent = HierarchicalAgent(config, env)
    if config.resume:
        with loading(out, "a `hyp run-agent` checkpoint"):
            agent.load(out / "checkpoint")
            agent.records = Records.from_files(out)
        if agent.records.skill_names != [s.name for s in agent.skills]:
            raise HypError(f"cannot resume: the skills in {out} do not match")
    with replacing(out, config.force and not config.resume) as folder:
        folder.mkdir(parents=True, exist_ok=True)
        agent.train(config.steps, show_progress=show_progress)
        agent.records.save(folder)
        if config.checkpoint:
            staging = folder / "checkpoint.tmp"
            shutil.rmtree(staging, ignore_errors=True)
            agent.save(staging)
            shutil.rmtree(folder / "checkpoint", ignore_errors=True)
            staging.rename(folder / "checkpoint")
        record = {"stage": "run-agent", "method": config.method, "task_seed": config.task_seed,
                  "seed": config.seed, "config": _jsonable(asdict(config)),
                  "pretrain_steps": agent.pretrain_steps,
                  "summary": summarize(agent.records, agent.step), "provenance": provenance()}
        with atomic_path(folder / "run.json") as tmp:
            tmp.write_text(json.dumps(record, indent=1))
    return out
