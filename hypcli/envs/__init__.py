"""Environments: DoorMultiKey (MiniGrid) and its ground-truth subgoal predicates.

DoorMultiKey is registered with gymnasium by `import hypcli` (see hypcli/__init__.py). The env
and its layouts are imported on first use, so that the CLI's configs do not import minigrid.
"""

from hypcli import DOORMULTIKEY_ID
from hypcli.lazy import lazy_attributes

__all__ = ["DOORMULTIKEY_ID", "DoorMultiKeyEnv", "Layout", "make_layout"]
__getattr__ = lazy_attributes(__name__, {"DoorMultiKeyEnv": "doormultikey", "Layout": "layout",
                                         "make_layout": "layout"})
