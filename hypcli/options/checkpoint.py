"""Checkpoints as plain data: state dicts, arrays, RNG states and JSON, under a format version.

A checkpoint holds no pickled object of ours (as Stable-Baselines3's `save_util`): it is loaded
into freshly built objects, so a renamed or moved class does not break it. An archive is one
zip file, written atomically: `data.json` (the format, its version and a tree of plain data),
`arrays.npz` (the tree's numpy arrays) and `torch.pt` (its torch state dicts, read back with
`weights_only`). An archive of an unknown format version is refused with one line.

pfrl's `save`/`save_snapshot` cover a DQN's networks, optimizer and step counts and pickle its
replay; they leave out the explorers, the replay's sampling exponent beta and a PPO's
unfinished rollout. The functions here write each of these as plain data: `dqn_state`,
`ppo_state`, `replay_state` (transitions as columns, the sum and min trees leaf for leaf),
`explorer_state`, `frontier_state`, `rng_state` (numpy's, torch's and Python's global
generators), and `load_*` puts each back into an object built with the same settings.
"""

from __future__ import annotations

import io
import json
import random
import zipfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from hypcli.atomic import atomic_path
from hypcli.errors import HypError
from hypcli.options.dqn import RewardHeldEpsilonGreedy
from hypcli.options.exploration import FrontierExplorer
from hypcli.options.priority_tree import PriorityBuffer, _Queue, _Trees

FORMAT, VERSION = "hypcli.checkpoint", 1
"""What `data.json` names itself; the version goes up whenever a state's layout changes."""

ARRAY, TENSORS = "__array__", "__torch__"


class TorchState(dict):
    """A torch state dict (module or optimizer) in a state tree: stored by torch.save, whole,
    since its keys need not be strings."""


# -- the archive ------------------------------------------------------------------------------

def write_archive(path: Path, kind: str, tree: dict[str, Any]) -> None:
    """Write `tree` (str-keyed dicts, lists, JSON scalars, numpy arrays, `TorchState`s) to
    the zip at `path`, atomically; `kind` says what it holds (checked on reading)."""
    arrays: dict[str, np.ndarray] = {}
    tensors: dict[str, dict] = {}

    def plain(value: Any, where: str) -> Any:
        if isinstance(value, TorchState):
            tensors[where] = dict(value)
            return {TENSORS: where}
        if isinstance(value, np.ndarray):
            arrays[where] = value
            return {ARRAY: where}
        if isinstance(value, dict):
            if not all(isinstance(k, str) for k in value):
                raise TypeError(f"checkpoint key at {where} is not a string")
            return {k: plain(v, f"{where}/{k}") for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [plain(v, f"{where}/{i}") for i, v in enumerate(value)]
        if value is None or isinstance(value, (bool, int, float, str)):
            return value
        raise TypeError(f"checkpoint value at {where} is a {type(value).__name__}, not plain data")

    data = {"format": FORMAT, "version": VERSION, "kind": kind, "state": plain(tree, "")}
    npz, pt = io.BytesIO(), io.BytesIO()
    np.savez(npz, **arrays)
    torch.save(tensors, pt)
    with atomic_path(Path(path)) as tmp, zipfile.ZipFile(tmp, "w") as z:
        z.writestr("data.json", json.dumps(data))
        z.writestr("arrays.npz", npz.getvalue())
        z.writestr("torch.pt", pt.getvalue())


def read_archive(path: Path, kind: str) -> dict[str, Any]:
    """The tree of `write_archive`. An archive of another format, version or kind is refused
    with one HypError line."""
    with zipfile.ZipFile(path) as z:
        data = json.loads(z.read("data.json"))
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise HypError(f"{path}: not a hypcli checkpoint")
        if data.get("version") != VERSION:
            raise HypError(f"{path}: checkpoint format version {data.get('version')!r} is not the "
                           f"version {VERSION} this hypcli reads; start the run again")
        if data.get("kind") != kind:
            raise HypError(f"{path}: a {data.get('kind')} checkpoint, not a {kind} checkpoint")
        with np.load(io.BytesIO(z.read("arrays.npz"))) as npz:
            arrays = {k: npz[k] for k in npz.files}
        tensors = torch.load(io.BytesIO(z.read("torch.pt")), map_location="cpu", weights_only=True)

    def live(value: Any) -> Any:
        if isinstance(value, dict):
            if set(value) == {ARRAY}:
                return arrays[value[ARRAY]]
            if set(value) == {TENSORS}:
                return tensors[value[TENSORS]]
            return {k: live(v) for k, v in value.items()}
        if isinstance(value, list):
            return [live(v) for v in value]
        return value

    return live(data["state"])


# -- plain-data pieces ------------------------------------------------------------------------

def rng_state() -> dict[str, Any]:
    """numpy's, torch's and Python's global generators (pfrl seeds and draws from all three)."""
    kind, keys, pos, has_gauss, gauss = np.random.get_state()
    version, internal, gauss_next = random.getstate()
    return {"numpy": {"kind": kind, "keys": keys, "pos": int(pos), "has_gauss": int(has_gauss),
                      "gauss": float(gauss)},
            "torch": torch.get_rng_state().numpy(),
            "python": {"version": version, "internal": np.array(internal, dtype=np.uint64),
                       "gauss_next": gauss_next}}


def load_rng_state(state: dict[str, Any]) -> None:
    n, p = state["numpy"], state["python"]
    np.random.set_state((n["kind"], n["keys"], n["pos"], n["has_gauss"], n["gauss"]))
    torch.set_rng_state(torch.from_numpy(np.array(state["torch"], dtype=np.uint8)))
    random.setstate((p["version"], tuple(int(v) for v in p["internal"]), p["gauss_next"]))


def generator_state(rng: np.random.Generator) -> dict[str, Any]:
    """A numpy Generator's bit-generator state (plain ints and strings)."""
    return rng.bit_generator.state


def load_generator_state(rng: np.random.Generator, state: dict[str, Any]) -> None:
    rng.bit_generator.state = state


def byte_keys_state(table: dict[bytes, Any]) -> dict[str, np.ndarray]:
    """A dict keyed by equal-length byte strings (counted states), in its order, as arrays."""
    width = len(next(iter(table))) if table else 0
    keys = np.frombuffer(b"".join(table), dtype=np.uint8).reshape(len(table), width)
    return {"keys": keys, "values": np.array(list(table.values()), dtype=np.int64)}


def load_byte_keys(state: dict[str, np.ndarray]) -> dict[bytes, int]:
    return {bytes(k): int(v) for k, v in zip(state["keys"], state["values"].tolist())}


# The number types that priorities, tree sums and actions take, and the code each is stored as.
_NUMBER_TYPES = (int, float, np.float32, np.float64, bool, np.bool_, np.int32, np.int64)
_CODES = {kind: code for code, kind in enumerate(_NUMBER_TYPES)}


def numbers_state(values: Iterable[Any]) -> dict[str, np.ndarray]:
    """Numbers of mixed types (Python's and numpy's), exactly: their values as float64 and a
    type code each, so that arithmetic on them goes on in the same types."""
    values = list(values)
    codes = np.array([_CODES[type(v)] for v in values], dtype=np.uint8)
    floats = np.array(values, dtype=np.float64)
    integral = np.isin(codes, [_CODES[int], _CODES[np.int32], _CODES[np.int64]])
    if np.any(np.abs(floats[integral]) > 2 ** 53):
        raise ValueError("an integer beyond 2**53 has no exact float64 form")
    return {"values": floats, "types": codes}


def load_numbers(state: dict[str, np.ndarray]) -> list[Any]:
    kinds = [_NUMBER_TYPES[t] for t in state["types"].tolist()]
    return [kind(v) for kind, v in zip(kinds, state["values"].tolist())]


def columns_state(rows: list[dict[str, Any]], leave_out: tuple[str, ...] = ()) -> dict[str, Any]:
    """Dicts with the same keys (transitions), but for any of `leave_out`, as one column per
    key: numpy values stacked, Python scalars as an array read back as Python scalars, tuples
    as a column per element, all-None columns by name."""
    keys = [k for k in rows[0] if k not in leave_out] if rows else []
    if any(len(r) != len(keys) + sum(k in r for k in leave_out) for r in rows):
        raise ValueError("rows with different keys cannot be stored as columns")
    return {"count": len(rows), "columns": {k: _column([r[k] for r in rows]) for k in keys}}


def _column(values: list[Any]) -> dict[str, Any]:
    first = values[0]
    kind = type(first)
    if all(type(v) is kind for v in values):
        if first is None:
            return {"kind": "none"}
        if kind is tuple:
            return {"kind": "tuple", "items": [_column([v[i] for v in values]) for i in range(len(first))]}
        if kind is np.ndarray or issubclass(kind, np.generic):
            return {"kind": "numpy", "data": np.stack(values)}
        if kind in (bool, int, float):
            return {"kind": "python", "data": np.array(values)}
    if all(type(v) in _CODES for v in values):  # say greedy numpy actions among random ints
        return {"kind": "numbers", **numbers_state(values)}
    raise ValueError(f"a column of {kind.__name__} values mixes kinds")


def load_columns(state: dict[str, Any]) -> list[dict[str, Any]]:
    count = state["count"]
    columns = {k: _values(c, count) for k, c in state["columns"].items()}
    return [dict(zip(columns, row)) for row in zip(*columns.values())] if columns else \
        [{} for _ in range(count)]


def _values(column: dict[str, Any], count: int) -> list[Any]:
    kind = column["kind"]
    if kind == "none":
        return [None] * count
    if kind == "tuple":
        return list(zip(*(_values(c, count) for c in column["items"]))) if column["items"] else [()] * count
    if kind == "numpy":
        return list(column["data"])
    if kind == "numbers":
        return load_numbers(column)
    return column["data"].tolist()


# -- replay, explorers, agents ----------------------------------------------------------------

def replay_state(replay: Any) -> dict[str, Any]:
    """A pfrl `PrioritizedReplayBuffer` on a `PriorityBuffer` memory (and a `FrameReplayBuffer`'s
    frame store): its transitions, both priority trees leaf for leaf, the highest priority and
    beta. Taken between updates: no sampled batch is waiting for its priorities."""
    memory = replay.memory
    if not isinstance(memory, PriorityBuffer):
        raise TypeError(f"a replay on a {type(memory).__name__} memory has no checkpoint form")
    if replay.num_steps != 1:
        raise ValueError("only one-step replays are checkpointed")
    if memory.flag_wait_priority:
        raise ValueError("a replay waiting for the priorities of a sampled batch cannot be checkpointed")
    trees = memory.trees
    # a sampled transition carries the importance weight of its last draw, rewritten at every draw
    state = {"transitions": columns_state([entry[0] for entry in memory.data], leave_out=("weight",)),
             "tree": {"length": trees.length, "size": trees.size, "lead": trees.lead,
                      "sums": numbers_state(trees.sums), "mins": numbers_state(trees.mins)},
             "max_priority": numbers_state([memory.max_priority]), "beta": float(replay.beta)}
    frames = getattr(replay, "frames", None)
    if frames is not None:
        state["frames"] = {"frames": frames.frames, "next_id": frames.next_id}
    return state


def load_replay_state(replay: Any, state: dict[str, Any]) -> None:
    """Put `replay_state` back into a replay built with the same settings, in place."""
    memory = replay.memory
    queue = _Queue()
    queue.items = [[t] for t in load_columns(state["transitions"])]
    tree, trees = state["tree"], _Trees()
    trees.length, trees.size, trees.lead = tree["length"], tree["size"], tree["lead"]
    trees.sums, trees.mins = load_numbers(tree["sums"]), load_numbers(tree["mins"])
    if len(queue) != trees.length:
        raise ValueError(f"{len(queue)} transitions under a tree of {trees.length}")
    memory.data, memory.trees = queue, trees
    memory.max_priority = load_numbers(state["max_priority"])[0]
    memory.flag_wait_priority, memory.sampled_indices = False, []
    replay.beta = state["beta"]
    replay.last_n_transitions.clear()
    if "frames" in state:
        store, saved = replay.frames, state["frames"]
        if store.frames.shape != saved["frames"].shape:
            raise HypError(f"a saved frame store of shape {saved['frames'].shape} does not fit one "
                           f"of {store.frames.shape}")
        store.frames[...] = saved["frames"]  # in place: the env may share the store
        store.next_id = int(saved["next_id"])


def explorer_state(explorer: Any) -> dict[str, Any]:
    """An epsilon-greedy explorer's epsilon and, decaying from a reward, its reward count and the
    step the decay started at."""
    state = {"epsilon": float(explorer.epsilon)}
    if isinstance(explorer, RewardHeldEpsilonGreedy):
        state.update(rewards=explorer.rewards, rewarded_at=explorer.rewarded_at)
    return state


def load_explorer_state(explorer: Any, state: dict[str, Any]) -> None:
    explorer.epsilon = state["epsilon"]
    if isinstance(explorer, RewardHeldEpsilonGreedy):
        explorer.rewards, explorer.rewarded_at = state["rewards"], state["rewarded_at"]


def frontier_state(explorer: FrontierExplorer) -> dict[str, Any]:
    """A `FrontierExplorer`'s counted states (in row order), value table, successors and step count."""
    return {"index": byte_keys_state(explorer.index), "values": explorer.values,
            "successor": explorer.successor, "steps": explorer.steps}


def load_frontier_state(explorer: FrontierExplorer, state: dict[str, Any]) -> None:
    explorer.index = load_byte_keys(state["index"])
    explorer.values, explorer.successor = state["values"].copy(), state["successor"].copy()
    explorer.steps = state["steps"]


def _last(obs: list | None, action: list | None) -> dict[str, Any] | None:
    """An agent's per-env last observation and action, as columns."""
    if obs is None:
        return None
    return columns_state([{"obs": o, "action": a} for o, a in zip(obs, action)])


def _load_last(state: dict[str, Any] | None) -> tuple[list | None, list | None]:
    if state is None:
        return None, None
    rows = load_columns(state)
    return [r.get("obs") for r in rows], [r.get("action") for r in rows]


def dqn_state(agent: Any) -> dict[str, Any]:
    """A pfrl DQN: what its `save_snapshot` writes (networks, optimizer, step counts) and what it
    leaves out: the explorer, the replay's sampling state and the last observation and action."""
    return {"model": TorchState(agent.model.state_dict()), "target": TorchState(agent.target_model.state_dict()),
            "optimizer": TorchState(agent.optimizer.state_dict()), "t": agent.t, "optim_t": agent.optim_t,
            "cumulative_steps": agent._cumulative_steps, "training": agent.training,
            "last": _last(getattr(agent, "batch_last_obs", None), getattr(agent, "batch_last_action", None)),
            "explorer": explorer_state(agent.explorer), "replay": replay_state(agent.replay_buffer)}


def load_dqn_state(agent: Any, state: dict[str, Any]) -> None:
    agent.model.load_state_dict(state["model"])
    agent.target_model.load_state_dict(state["target"])
    agent.optimizer.load_state_dict(state["optimizer"])
    agent.t, agent.optim_t, agent._cumulative_steps = state["t"], state["optim_t"], state["cumulative_steps"]
    agent.training = state["training"]
    if state["last"] is not None:
        agent.batch_last_obs, agent.batch_last_action = _load_last(state["last"])
    load_explorer_state(agent.explorer, state["explorer"])
    load_replay_state(agent.replay_buffer, state["replay"])


def ppo_state(agent: Any) -> dict[str, Any]:
    """A pfrl PPO between two decisions: its `saved_attributes` (model, optimizer, observation
    normalizer), the rollout gathered since its last update, and its update count."""
    if agent.recurrent or agent.last_episode:
        raise ValueError("only a non-recurrent PPO acting through batch_act is checkpointed")
    if agent.batch_last_state is not None and any(s is not None for s in agent.batch_last_state):
        raise ValueError("a PPO between act and observe cannot be checkpointed")
    episodes = agent.batch_last_episode
    return {"model": TorchState(agent.model.state_dict()), "optimizer": TorchState(agent.optimizer.state_dict()),
            "obs_normalizer": TorchState(agent.obs_normalizer.state_dict()) if agent.obs_normalizer else None,
            "memory": [columns_state(e) for e in agent.memory],
            "open_episodes": None if episodes is None else [columns_state(e) for e in episodes],
            "n_updates": agent.n_updates}


def load_ppo_state(agent: Any, state: dict[str, Any]) -> None:
    agent.model.load_state_dict(state["model"])
    agent.optimizer.load_state_dict(state["optimizer"])
    if state["obs_normalizer"] is not None:
        agent.obs_normalizer.load_state_dict(state["obs_normalizer"])
        for module in agent.obs_normalizer.modules():  # pfrl's normalizer caches 1/std
            if hasattr(module, "_cached_std_inverse"):
                module._cached_std_inverse = None
    agent.memory = [load_columns(e) for e in state["memory"]]
    if state["open_episodes"] is None:
        agent.batch_last_episode = agent.batch_last_state = agent.batch_last_action = None
    else:
        agent.batch_last_episode = [load_columns(e) for e in state["open_episodes"]]
        n = len(agent.batch_last_episode)
        agent.batch_last_state, agent.batch_last_action = [None] * n, [None] * n
    agent.n_updates = state["n_updates"]
