"""The hierarchical agent: PPO over options (Algorithm 1) and the flat baselines.

The agent's names are imported on first use, so that its settings (`hypcli.agent.config`)
come without torch."""

from hypcli.agent.config import METHODS, AgentConfig, PPOConfig
from hypcli.lazy import lazy_attributes

__all__ = ["METHODS", "AgentConfig", "HierarchicalAgent", "PPOConfig", "Records", "run_agent"]

__getattr__ = lazy_attributes(__name__, dict.fromkeys(
    ["HierarchicalAgent", "Records", "run_agent"], "hierarchical"))
