"""Environments: DoorMultiKey (MiniGrid) and its ground-truth subgoal predicates.

DoorMultiKey is registered with gymnasium by `import hypcli` (see hypcli/__init__.py).
"""

from hypcli import DOORMULTIKEY_ID
from hypcli.envs.doormultikey import DoorMultiKeyEnv
from hypcli.envs.layout import Layout, make_layout

__all__ = ["DOORMULTIKEY_ID", "DoorMultiKeyEnv", "Layout", "make_layout"]
