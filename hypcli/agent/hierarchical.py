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
member of a classifier run: 5, or 3 x 5 = 15), `planted` (K members per subgoal, one true and
the others decoys: `hypcli.options.planted`), `flat-ppo` (PPO over primitive actions) and
`flat-dqn` (DQN over primitive actions, the options' DQN settings). With `selection="bandit"`
the controller picks a subgoal and a Thompson-sampling bandit its member
(`hypcli.agent.bandit`); with `policies` > 1 every termination gets that many options.
"""

from __future__ import annotations

import contextlib
import json
import warnings
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch

from hypcli.agent.bandit import MemberBandit
from hypcli.agent.config import AgentConfig, PPOConfig
from hypcli.agent.visits import VisitCountingEnv, save_visited
from hypcli.atomic import atomic_path, deferred_sigint
from hypcli.envs.doormultikey import DoorMultiKeyEnv
from hypcli.envs.predicates import predicate_table
from hypcli.envs.render import LayoutRenderer
from hypcli.errors import HypError
from hypcli.options.checkpoint import (byte_keys_state, dqn_state, frontier_state, generator_state,
                                       load_byte_keys, load_dqn_state, load_frontier_state,
                                       load_generator_state, load_ppo_state, load_rng_state, ppo_state,
                                       read_archive, rng_state, write_archive)
from hypcli.options.doormultikey import N_ACTIONS, load_terminations, make_options
from hypcli.options.dqn import act_exploring, frontier_exploration, make_dqn, reward_explorer
from hypcli.options.frames import GridFrames
from hypcli.options.networks import MaskedPolicyValue, grid_of
from hypcli.options.option import Execution, Option
from hypcli.options.planted import copies, placement, planted_terminations
from hypcli.options.pfrl_util import FrameNormalizer, RenderMaskedStates, identity, import_pfrl
from hypcli.progress import progress_bar
from hypcli.provenance import jsonable
from hypcli.runfolder import RunFolder, loading
from hypcli.settings import build

ACTION_NAMES = ("left", "right", "forward", "pickup", "drop", "toggle", "done")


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
        standardize_advantages=config.standardize_advantages, max_grad_norm=config.max_grad_norm,
        batch_states=RenderMaskedStates(renderer), phi=identity)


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
        self.config, self.env = config, env
        renderer = env.renderer
        self.options = None
        self.planted = None  # planted: where the true members sit
        self.bandit = None
        self.step = 0
        if config.method.startswith("flat-"):
            self.skills: list[Skill] = [PrimitiveSkill(a) for a in range(N_ACTIONS)]
        else:
            if config.method == "perfect":
                terms, _ = load_terminations(None, renderer)
            elif config.method == "planted":
                self.planted = placement(config.planted_k, config.decoys, config.seed)
                terms = planted_terminations(renderer.layout, self.planted)
            else:
                terms, found = load_terminations(config.classifiers, renderer)
                if found != config.method:
                    raise HypError(f"{config.classifiers} is a '{found}' classifier run, "
                                   f"not '{config.method}'")
            terms = copies(terms, config.policies)
            self.options = make_options(terms, config.dqn, renderer, config.timeout, config.learning)
            if config.options_dir is not None:
                self.step = self.options.load(Path(config.options_dir))
                if self.step >= config.steps:
                    raise HypError(f"the options in {config.options_dir} took {self.step} env steps to "
                                   f"train, the whole budget of {config.steps}")
            self.skills = list(self.options.options)
            if config.selection == "bandit":
                self.bandit = MemberBandit([s.name for s in self.skills], config.seed,
                                           config.bandit_discount)
        self.pretrain_steps = self.step
        obs_shape = env.observation_space.shape
        self.exploration = None  # the flat DQN's directed random branch; options have their own
        if config.method == "flat-dqn":
            self.controller = make_dqn(config.dqn, N_ACTIONS, GridFrames(renderer))
            self.exploration = frontier_exploration(config.dqn, N_ACTIONS)
        else:
            choices = len(self.bandit.groups) if self.bandit is not None else len(self.skills)
            self.controller = make_ppo(config.ppo, choices, renderer, obs_shape)
        self.records = Records([s.name for s in self.skills])
        self.state: np.ndarray | None = None  # None between episodes

    def observation(self, state: np.ndarray):
        """What the controller sees: the state, and for PPO the mask of choosable skills."""
        if self.config.method == "flat-dqn":
            return state
        if self.bandit is not None:
            self.fires = self.options.fires(state) if self.config.mask else None
            return state, self.bandit.allowed(self.fires)
        if self.options is not None and self.config.mask:
            return state, ~self.options.fires(state)
        return state, np.ones(len(self.skills), dtype=bool)

    def begin_episode(self) -> None:
        self.env.reset()
        self.state, self.episode = self.env.get_state(), [0.0, 0, 0]  # reward, length, decisions
        self.obs = self.observation(self.state)

    def decide(self, total_steps: int) -> bool:
        """One controller decision and the skill it runs; True when it ended the episode."""
        env, rec = self.env, self.records
        if self.exploration is None:
            idx = int(self.controller.act(self.obs))
        else:
            idx = act_exploring(self.controller, self.obs, self.exploration.random_action(self.state))
        if self.bandit is not None:
            idx = self.bandit.choose(idx, self.fires)
        skill = self.skills[idx]
        ex = skill.execute(env, self.state, learn=True, max_steps=total_steps - self.step)
        if self.exploration is not None:
            self.exploration.observe(self.state, idx, ex.state, ex.task_terminated)
        self.step += ex.steps
        self.episode[0] += ex.task_reward
        self.episode[1] += ex.steps
        self.episode[2] += 1
        rec.choices[idx] += 1
        if self.bandit is not None:
            self.bandit.executed(idx, ex.fired, self.step)
        if isinstance(skill, Option):
            truth = predicate_table(ex.state[None], env.layout)[skill.termination.subgoal][0]
            rec.terminations.append((idx, int(ex.state[0]), int(ex.state[1]), int(ex.fired),
                                     int(truth), ex.steps, self.step))
        self.obs = self.observation(ex.state)  # what the controller sees at the next decision too
        self.controller.observe(self.obs, ex.task_reward, ex.task_terminated,
                                ex.task_truncated or self.step >= total_steps)
        if ex.task_reward > 0 and self.config.method == "flat-dqn":
            reward_explorer(self.controller.explorer, self.controller.t)
        self.state = ex.state
        if not (ex.task_terminated or ex.task_truncated):
            return False
        reward, length, decisions = self.episode
        rec.episodes.append((self.step, reward, length, decisions))
        if self.bandit is not None:
            self.bandit.episode_end(reward > 0, self.step)
        self.state = None
        return True

    def train(self, total_steps: int, show_progress: bool = True,
              checkpoint: Callable[[HierarchicalAgent], None] | None = None, every: int = 10_000) -> None:
        """Run the task until `total_steps` env steps have been taken in all.

        `checkpoint(agent)` is called at the first episode end after every `every` env steps
        and, between two decisions, when Ctrl-C arrives (then KeyboardInterrupt is raised).
        """
        due = self.step + every
        held = deferred_sigint() if checkpoint is not None else contextlib.nullcontext([False])
        with progress_bar(show_progress) as bar, held as interrupted:
            task = bar.add_task(f"{self.config.method} t{self.config.task_seed}", total=total_steps,
                                completed=self.step)
            while self.step < total_steps:
                if self.state is None:
                    self.begin_episode()
                ended = self.decide(total_steps)
                if ended:
                    recent = [e[1] for e in self.records.episodes[-20:]]
                    bar.update(task, info=f"ep {len(self.records.episodes)} mean20 {np.mean(recent):.3f}")
                bar.update(task, completed=self.step)
                if checkpoint is not None and (interrupted[0] or (ended and self.step >= due)):
                    checkpoint(self)
                    due = self.step + every
                    if interrupted[0]:
                        raise KeyboardInterrupt

    def save_records(self, folder: Path) -> None:
        """records.json, terminations.npz and, with a visit-counting env, visited.npz."""
        self.records.save(folder)
        if self.options is not None and isinstance(self.env, VisitCountingEnv):
            save_visited(folder, self.env.visits, self.options.terminations)


CHECKPOINT, CHECKPOINT_KIND = "agent.zip", "run-agent"
"""The agent as plain data (`hypcli.options.checkpoint`): its config, controller, options and
their replay, env, records and the RNG states; and what the archive says it holds."""
OLD_CHECKPOINT = "agent.pkl"
"""Where checkpoints were pickled whole before; this hypcli does not read them."""


def agent_state(agent: HierarchicalAgent) -> dict[str, Any]:
    """Everything a resumed run needs that its config does not rebuild, between two decisions."""
    env, rec, bandit = agent.env, agent.records, agent.bandit
    if agent.config.method == "flat-dqn":
        controller = dqn_state(agent.controller)
    else:
        controller = ppo_state(agent.controller)
    return {
        "config": jsonable(agent.config), "step": agent.step, "pretrain_steps": agent.pretrain_steps,
        "state": agent.state, "episode": list(agent.episode) if agent.state is not None else None,
        "records": {"episodes": [list(e) for e in rec.episodes], "choices": rec.choices,
                    "terminations": np.array(rec.terminations, dtype=np.int64).reshape(-1, len(TERMINATION_FIELDS))},
        "env": {"np_random": generator_state(env.np_random), "step_count": int(env.step_count),
                "visits": byte_keys_state(env.visits) if isinstance(env, VisitCountingEnv) else None},
        "controller": controller,
        "exploration": frontier_state(agent.exploration.explorer) if agent.exploration is not None else None,
        "options": agent.options.state() if agent.options is not None else None,
        "bandit": None if bandit is None else {
            "successes": bandit.successes, "failures": bandit.failures, "rng": generator_state(bandit.rng),
            "pending": [list(p) for p in bandit.pending]},
        "rng": rng_state()}


def load_agent_state(agent: HierarchicalAgent, saved: dict[str, Any]) -> None:
    """Put `agent_state` back into an agent freshly built from the same config, the global RNGs
    included."""
    env, rec = agent.env, agent.records
    agent.step, agent.pretrain_steps = saved["step"], saved["pretrain_steps"]
    rec.episodes = [tuple(e) for e in saved["records"]["episodes"]]
    rec.choices = saved["records"]["choices"].copy()
    rec.terminations = [tuple(row) for row in saved["records"]["terminations"].tolist()]
    if saved["state"] is not None:  # checkpointed mid-episode (Ctrl-C): put the task where it was
        env.set_state(saved["state"])
    env.step_count = saved["env"]["step_count"]
    load_generator_state(env.np_random, saved["env"]["np_random"])
    if saved["env"]["visits"] is not None:
        env.visits = load_byte_keys(saved["env"]["visits"])
    if agent.config.method == "flat-dqn":
        load_dqn_state(agent.controller, saved["controller"])
    else:
        load_ppo_state(agent.controller, saved["controller"])
    if agent.exploration is not None:
        load_frontier_state(agent.exploration.explorer, saved["exploration"])
    if agent.options is not None:
        agent.options.load_state(saved["options"])
    if agent.bandit is not None:
        bandit, b = agent.bandit, saved["bandit"]
        bandit.successes, bandit.failures = b["successes"].copy(), b["failures"].copy()
        load_generator_state(bandit.rng, b["rng"])
        bandit.pending = [(int(member), bool(fired), int(end)) for member, fired, end in b["pending"]]
    agent.state = saved["state"]
    if agent.state is not None:
        agent.episode = list(saved["episode"])
        agent.obs = agent.observation(agent.state)
    load_rng_state(saved["rng"])


def make_env(config: AgentConfig) -> VisitCountingEnv:
    """The task of an agent run, reset to its seed."""
    env = VisitCountingEnv(task_seed=config.task_seed, size=config.grid_size,
                           max_steps=config.max_episode_steps, random_start=config.random_start)
    env.reset(seed=config.task_seed)
    return env


def save_checkpoint(agent: HierarchicalAgent, folder: Path) -> None:
    """Write the agent's state (`agent_state`) to `checkpoint/agent.zip` atomically, and its records."""
    (folder / "checkpoint").mkdir(parents=True, exist_ok=True)
    write_archive(folder / "checkpoint" / CHECKPOINT, CHECKPOINT_KIND, agent_state(agent))
    agent.save_records(folder)


def load_checkpoint(folder: Path) -> HierarchicalAgent:
    """The agent of `save_checkpoint`, built afresh from its config, with the RNGs put back where
    they were. Its classifier run (if any) must still be where the run was started from; its
    pretrained options (--options) need not be, their state is in the checkpoint."""
    saved = read_archive(folder / "checkpoint" / CHECKPOINT, CHECKPOINT_KIND)
    config = build(AgentConfig, saved["config"], f"{folder / 'checkpoint' / CHECKPOINT}: config")
    agent = HierarchicalAgent(replace(config, options_dir=None), make_env(config))
    agent.config = config
    load_agent_state(agent, saved)
    return agent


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


FORMAT, VERSION = "hypcli.agent.run", 1
WHAT = "`hyp run-agent` output"


def run_fields(config: AgentConfig, agent: HierarchicalAgent) -> dict[str, Any]:
    """What run.json says of an agent run beside its config."""
    fields = {"stage": "run-agent", "method": config.method, "task_seed": config.task_seed,
              "seed": config.seed, "pretrain_steps": agent.pretrain_steps,
              "summary": summarize(agent.records, agent.step)}
    if agent.planted is not None:
        fields["planted"] = agent.planted
    if agent.bandit is not None:  # the posterior each member's draws came from
        fields["bandit"] = {"successes": agent.bandit.successes.tolist(),
                            "failures": agent.bandit.failures.tolist()}
    return fields


RESUMABLE_CHANGES = ("out", "steps", "resume", "force")
"""What a resumed run may be given otherwise than it was started with."""


def check_same_settings(started: dict[str, Any], given: dict[str, Any], out: Path) -> None:
    """Refuse to resume the run in `out` with any setting other than it was started with."""
    def flat(record: dict[str, Any], prefix: str = "") -> dict[str, Any]:
        return {k: v for key, value in record.items()
                for k, v in (flat(value, f"{prefix}{key}.").items() if isinstance(value, dict)
                             else [(f"{prefix}{key}", value)])}

    before, now = flat(started), flat(given)
    for key in sorted(set(before) | set(now)):
        if key not in RESUMABLE_CHANGES and before.get(key) != now.get(key):
            raise HypError(f"cannot resume: {out} was started with {key} {before.get(key)!r}, "
                           f"not {now.get(key)!r}; give the same settings or start a new run")


def run_agent(config: AgentConfig, show_progress: bool = True) -> Path:
    """Train one agent on task `task_seed` for `steps` env steps; write records and checkpoints.

    `run.json` says "training" until the run is complete. With `force`, an existing run in
    `out` is replaced only once the new one is complete; `resume` continues it in place, with
    the settings it was started with, from its last checkpoint (a run killed before its first
    checkpoint starts over).
    """
    if config.resume:
        run = RunFolder.resume(config.out, FORMAT, VERSION, WHAT)
        out = run.out
        with loading(out, "a `hyp run-agent` output"):
            check_same_settings(run.record["config"], jsonable(config), out)
        if (out / "checkpoint" / OLD_CHECKPOINT).is_file() and not (out / "checkpoint" / CHECKPOINT).is_file():
            raise HypError(f"cannot resume: {out} holds a checkpoint of an older hypcli ({OLD_CHECKPOINT}), "
                           "which this one does not read; start the run again with --force")
        if (out / "checkpoint" / CHECKPOINT).is_file():
            with loading(out, "a `hyp run-agent` checkpoint"):
                agent = load_checkpoint(out)
            if config.steps <= agent.step:
                raise HypError(f"cannot resume: the run in {out} has taken {agent.step} steps "
                               f"already; pass --steps above {agent.step} to continue it")
            agent.config = replace(agent.config, steps=config.steps)
            run.write(config=jsonable(agent.config))
            _train(agent, run, show_progress)
            return out
        if run.record.get("status") != "training":
            raise HypError(f"cannot resume: {out} has no checkpoint")
        config = replace(config, resume=False, force=True)  # killed before its first checkpoint
    RunFolder(config.out, FORMAT, VERSION, WHAT).check_new(config.force, resumable=True)
    pfrl = import_pfrl()
    pfrl.utils.set_random_seed(config.seed)
    env = make_env(config)
    with loading(config.options_dir, "a `hyp train-options` output") \
            if config.options_dir is not None else contextlib.nullcontext():
        agent = HierarchicalAgent(config, env)
    with RunFolder.new(config.out, FORMAT, VERSION, WHAT, jsonable(config), force=config.force,
                       resumable=True) as run:
        _train(agent, run, show_progress)
    return Path(config.out)


def _train(agent: HierarchicalAgent, run: RunFolder, show_progress: bool) -> None:
    """Train the agent to its step budget in the run folder, checkpointing, then mark it complete."""
    config, folder = agent.config, run.path
    run.write(**run_fields(config, agent))
    agent.train(config.steps, show_progress=show_progress,
                checkpoint=(lambda a: save_checkpoint(a, folder)) if config.checkpoint else None,
                every=config.checkpoint_every)
    if config.checkpoint:
        save_checkpoint(agent, folder)
    else:
        agent.save_records(folder)
    run.complete(**run_fields(config, agent))
