"""What an agent run is called on a page: its method and the settings that make it a line of its own."""

from __future__ import annotations

from typing import Any


def seeks_goal(run: dict[str, Any]) -> bool:
    """Whether a run's frontier explorer seeks the goal (hypcli.options.exploration; the default)."""
    return bool(run["config"].get("dqn", {}).get("explorer_seeks_goal", True))


def explorer_alone(run: dict[str, Any]) -> bool:
    """A flat DQN held at epsilon 1: every action is the frontier explorer's (the control)."""
    return run["method"] == "flat-dqn" and float(run["config"].get("dqn", {}).get("epsilon_end", 0.0)) >= 1.0


def epsilon_from_reward(run: dict[str, Any]) -> bool:
    """Whether a run's options hold epsilon at 1 until first rewarded (the default)."""
    return bool(run["config"].get("dqn", {}).get("epsilon_from_reward", True))


def setting(run: dict[str, Any]) -> str:
    """The agent settings, other than the defaults, that change what an option that never fires
    does (the plain explorer, epsilon decay from an option's first step), what an option learns
    from (separate learning: its own executions only) or how the controller weighs its choices
    (standardised advantages, the default before raw ones; every run since the setting existed
    records it); "" for the defaults."""
    config = run["config"]
    learning = config.get("learning", "intra")
    standardised = run["method"] != "flat-dqn" and config.get("ppo", {}).get("standardize_advantages", False)
    return ("" if seeks_goal(run) else ", plain explorer") + \
        ("" if epsilon_from_reward(run) else ", epsilon from step 1") + \
        ("" if learning == "intra" else f", {learning} learning") + \
        (", standardised advantages" if standardised else "")


def selection_rule(config: dict[str, Any]) -> str:
    """Who picked the members: "ppo", "bandit", or "bandit, discount D" when the bandit's credit
    was discounted (`AgentConfig.bandit_discount`)."""
    rule, discount = config.get("selection", "ppo"), float(config.get("bandit_discount", 1.0))
    return f"{rule}, discount {discount:g}" if rule == "bandit" and discount != 1 else rule


DIVDIS_WEIGHTS = (("diversity", "diversity_weight"), ("marginal", "marginal_weight"))
"""The classifier settings that make a divdis agent another line: (name on the page, field)."""


def classifier_setting(run: dict[str, Any]) -> str:
    """The DivDis weights of a run's classifiers where they differ from their preset's (as
    `find_agent_runs` reads them into "classifier_changes"), e.g. ", diversity 1, marginal 1";
    "" for the preset's own. Such a run is another line, and not the paper's divdis."""
    changes = run.get("classifier_changes") or {}
    return "".join(f", {name} {changes[field]:g}" for name, field in DIVDIS_WEIGHTS if field in changes)


def run_label(run: dict[str, Any]) -> str:
    """A run's method, with the settings that make it another line: its classifiers' DivDis
    weights other than the preset's, a planted run's K, a selection rule other than PPO's, more
    than one policy per termination, the explorer alone (a flat DQN at epsilon 1), and `setting`."""
    config, label = run["config"], run["method"] + classifier_setting(run)
    if explorer_alone(run):
        label = "explorer alone"
    if label == "planted":
        label += f" K={config.get('planted_k', 3)}"
    if config.get("selection", "ppo") != "ppo":
        label += f" {selection_rule(config)}"
    if int(config.get("policies", 1)) > 1:
        label += f" x{config['policies']} policies"
    return label + setting(run)
