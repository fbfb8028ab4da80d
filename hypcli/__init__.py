"""hypcli: the `hyp` tool for learning subgoal hypotheses and using them as options.

Importing hypcli registers its gymnasium environment (as `import minigrid` does), so
`gym.make("hypcli/DoorMultiKey-v0")` works after a plain `import hypcli`.
"""

import gymnasium as _gym

__version__ = "0.1.0"

DOORMULTIKEY_ID = "hypcli/DoorMultiKey-v0"

if DOORMULTIKEY_ID not in _gym.registry:  # the entry point is imported only by gym.make
    _gym.register(id=DOORMULTIKEY_ID, entry_point="hypcli.envs.doormultikey:DoorMultiKeyEnv")
