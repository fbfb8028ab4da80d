"""The dry run's classifier costs: each network is priced at its own measured rate."""

from __future__ import annotations

from pathlib import Path

import pytest

from hypcli.classifiers.model import ARCHS
from hypcli.errors import HypError
from hypcli.experiments.stages.table import RATES, STAGE_TYPES, classifier_rate, unlabeled_factor
from hypcli.provenance import jsonable


def test_every_network_has_a_measured_rate() -> None:
    for arch in ARCHS:
        assert classifier_rate(arch) > 0
    assert classifier_rate("minigrid-max") == classifier_rate("minigrid")
    assert unlabeled_factor("minigrid-max") == unlabeled_factor("minigrid") != unlabeled_factor("small")
    with pytest.raises(HypError, match="no measured training rate for classifier network 'vit'"):
        classifier_rate("vit")


def test_a_classifier_cell_costs_epochs_times_member_samples_at_its_networks_rate(tmp_path: Path) -> None:
    labeled, unlabeled = str(tmp_path / "labeled.h5"), str(tmp_path / "unlabeled.h5")
    collect = STAGE_TYPES["collect-minigrid"]
    inputs = {labeled: ("collect-minigrid", jsonable(collect.build({"seeds": [0]}, tmp_path))),
              unlabeled: ("collect-minigrid", jsonable(collect.build({"seeds": [1, 2], "unlabeled": True},
                                                                     tmp_path)))}
    states = 964  # task 0: its systematic states and 500 random placements
    stage = STAGE_TYPES["train-classifiers"]

    def cost(preset: str, method: str, **more: object) -> float:
        config = stage.build({"labeled": labeled, "unlabeled": unlabeled, "preset": preset,
                              "method": method, **more}, tmp_path)
        return stage.estimate(config, inputs)

    # the authors' network at the minigrid preset's 200 epochs, one CNN per subgoal, trained
    # by the patch lookup (the preset's), or by the convolutions
    assert cost("minigrid", "cnn") == pytest.approx(200 * states * 5 / RATES[
        "classifier_member_samples_per_s_minigrid_patches"])
    assert cost("minigrid", "cnn", patch_lookup=False) == pytest.approx(200 * states * 5 / RATES[
        "classifier_member_samples_per_s_minigrid"])
    assert cost("minigrid-cells", "cnn") == pytest.approx(15 * states * 5 / RATES[
        "classifier_member_samples_per_s_cells-max"])
    # 3 members, and the unlabeled batches at the network's own factor
    assert cost("minigrid", "divdis") == pytest.approx(
        3 * RATES["classifier_unlabeled_factor_minigrid_patches"] * cost("minigrid", "cnn"))
    assert cost("minigrid", "divdis", patch_lookup=False) == pytest.approx(
        3 * RATES["classifier_unlabeled_factor_minigrid"] * cost("minigrid", "cnn", patch_lookup=False))
    assert cost("minigrid-demo", "dbat") == pytest.approx(
        3 * RATES["classifier_unlabeled_factor"] * cost("minigrid-demo", "cnn"))
    # the same preset with another network is priced at that network's rate
    assert cost("minigrid", "cnn", arch="small", patch_lookup=False) == pytest.approx(
        cost("minigrid", "cnn", patch_lookup=False) * classifier_rate("minigrid") / classifier_rate("small"))


def test_an_agent_cell_costs_its_steps_at_the_agent_rate_the_tile_torso_and_a_flat_dqn_that_never_updates_less(
        tmp_path: Path) -> None:
    stage = STAGE_TYPES["run-agent"]

    def cost(**params: object) -> float:
        return stage.estimate(jsonable(stage.build({"task_seed": 3, "steps": 50_000, **params}, tmp_path)), {})

    assert cost(method="perfect") == pytest.approx(50_000 / RATES["agent_env_steps_per_s"])
    assert cost(method="flat-dqn") == cost(method="perfect")
    alone = cost(method="flat-dqn", dqn={"epsilon_start": 1.0, "epsilon_end": 1.0, "replay_start_size": 50_000})
    assert alone == pytest.approx(50_000 / RATES["agent_env_steps_per_s_no_updates"])
    tiles = cost(method="perfect", dqn={"torso": "tiles"})
    assert tiles == pytest.approx(50_000 / RATES["agent_env_steps_per_s_tiles"]) and tiles < cost(method="perfect")
