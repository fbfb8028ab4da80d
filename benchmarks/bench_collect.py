"""Collection states/s: hypcli's batched renderer against RGBImgObsWrapper + a PIL resize.

Both paths render the same states of `hyp collect minigrid` (seed 0) to 84x84 frames; the
stock path puts each state into the env and asks the wrapper for its observation, as a
collector built on minigrid's wrappers would. The end-to-end row includes state generation,
labelling and the compressed HDF5 write.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from minigrid.minigrid_env import MiniGridEnv
from minigrid.wrappers import RGBImgObsWrapper
from PIL import Image

sys.path.insert(0, str(Path(__file__).parent))
from common import machine_line  # noqa: E402

from hypcli.data.collect_minigrid import (MiniGridCollectConfig, collect_minigrid,  # noqa: E402
                                          random_states, systematic_states)
from hypcli.envs import DOORMULTIKEY_ID, DoorMultiKeyEnv  # noqa: E402
from hypcli.envs.render import LayoutRenderer  # noqa: E402


class StockObservationEnv(DoorMultiKeyEnv):
    """The same task with minigrid's own dict observation, as RGBImgObsWrapper expects."""

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.observation_space = gym.spaces.Dict({
            "image": gym.spaces.Box(0, 255, (7, 7, 3), np.uint8),
            "direction": gym.spaces.Discrete(4), "mission": self.observation_space})

    gen_obs = MiniGridEnv.gen_obs


def stock_rate(states: np.ndarray) -> float:
    wrapped = RGBImgObsWrapper(StockObservationEnv(task_seed=0), tile_size=10)
    wrapped.reset()
    env = wrapped.unwrapped
    start = time.perf_counter()
    for state in states:
        env.set_state(state)
        frame = wrapped.observation(env.gen_obs())["image"]
        np.asarray(Image.fromarray(frame).resize((84, 84), Image.BILINEAR)).transpose(2, 0, 1)
    return len(states) / (time.perf_counter() - start)


def hypcli_rate(states: np.ndarray, renderer: LayoutRenderer, batch: int = 512) -> float:
    start = time.perf_counter()
    for lo in range(0, len(states), batch):
        renderer.render(states[lo:lo + batch])
    return len(states) / (time.perf_counter() - start)


def main() -> None:
    torch.set_num_threads(1)
    env = gym.make(DOORMULTIKEY_ID, task_seed=0).unwrapped
    layout = env.layout
    states = np.concatenate([systematic_states(layout),
                             random_states(layout, 4000, np.random.default_rng(0))])
    renderer = LayoutRenderer(layout)
    renderer.render(states[:8])  # warm caches on both sides
    stock_rate(states[:8])
    ours = hypcli_rate(states, renderer)
    stock = stock_rate(states)
    with tempfile.TemporaryDirectory() as tmp:
        config = MiniGridCollectConfig(seeds=[0], out=Path(tmp) / "b.h5", random_placements=4000)
        start = time.perf_counter()
        collect_minigrid(config, show_progress=False)
        end_to_end = len(states) / (time.perf_counter() - start)
    print("collection: DoorMultiKey states rendered to 3x84x84 uint8 (seed 0, "
          f"{len(states)} states)")
    print(machine_line())
    print(f"  baseline  RGBImgObsWrapper(tile 10) + PIL resize : {stock:10,.0f} states/s")
    print(f"  hypcli    batched LayoutRenderer                 : {ours:10,.0f} states/s"
          f"   ratio {ours / stock:5.1f}x")
    print(f"  hypcli    hyp collect end to end (incl. gzip HDF5): {end_to_end:10,.0f} states/s"
          f"   ratio {end_to_end / stock:5.1f}x")


if __name__ == "__main__":
    main()
