"""The hierarchical agent: PPO over options (Algorithm 1) and the flat baselines."""

from hypcli.agent.hierarchical import (METHODS, AgentConfig, HierarchicalAgent, PPOConfig, Records,
                                       run_agent)

__all__ = ["METHODS", "AgentConfig", "HierarchicalAgent", "PPOConfig", "Records", "run_agent"]
