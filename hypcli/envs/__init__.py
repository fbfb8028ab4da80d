"""Environments: DoorMultiKey (MiniGrid) and its ground-truth subgoal predicates."""

import gymnasium as gym

from hypcli.envs.doormultikey import DoorMultiKeyEnv, Layout, make_layout

DOORMULTIKEY_ID = "hypcli/DoorMultiKey-v0"

if DOORMULTIKEY_ID not in gym.registry:
    gym.register(id=DOORMULTIKEY_ID, entry_point="hypcli.envs.doormultikey:DoorMultiKeyEnv")

__all__ = ["DOORMULTIKEY_ID", "DoorMultiKeyEnv", "Layout", "make_layout"]
