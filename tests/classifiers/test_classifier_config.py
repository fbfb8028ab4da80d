"""Presets reproduce the paper's tables; the command line overrides them."""

from __future__ import annotations

from pathlib import Path

import pytest

from hypcli.classifiers.config import load_preset, preset_names, resolve_config
from hypcli.errors import HypError


def test_paper_presets() -> None:
    mg = resolve_config("minigrid", method="divdis")
    assert (mg.lr, mg.diversity_weight, mg.members, mg.l2, mg.batch_size, mg.arch, mg.epochs) == \
        (2e-4, 1e-4, 3, 1e-4, 32, "minigrid", 200)
    mz = resolve_config("montezuma", method="divdis")
    assert (mz.lr, mz.diversity_weight, mz.members, mz.l2, mz.batch_size, mz.arch) == \
        (5e-4, 3e-4, 6, 5e-4, 64, "nature")
    assert {"minigrid", "minigrid-demo", "montezuma"} <= set(preset_names())
    assert mg.marginal_weight == mz.marginal_weight == 0.0  # the paper has no marginal regulariser
    assert mg.patch_lookup and not mz.patch_lookup  # DoorMultiKey frames repeat their patches


def test_command_line_overrides_preset(tmp_path: Path) -> None:
    config = resolve_config("minigrid", method="standard", lr=1e-3, members=5, epochs=None)
    assert (config.lr, config.members, config.epochs) == (1e-3, 5, load_preset("minigrid").epochs)
    mine = tmp_path / "mine.yaml"
    mine.write_text("lr: 0.01\narch: small\n")
    config = resolve_config("minigrid", str(mine), method="cnn", arch="nature")
    assert (config.lr, config.arch, config.k, config.preset) == (0.01, "nature", 1, str(mine))


@pytest.mark.parametrize("text,words", [("lr: [1]\n", "lr"), ("learning_rate: 1\n", "unknown keys"),
                                        ("members: 1\n", "at least 2"), ("- a\n", "mapping"),
                                        ("lr: : :\n", "not valid YAML"),
                                        ("domain: montezuma\n", "montezuma"),
                                        ("marginal_weight: -1\n", "marginal_weight")])
def test_bad_presets(tmp_path: Path, text: str, words: str) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    with pytest.raises(HypError, match=words):
        resolve_config("minigrid", str(bad), method="divdis")
    with pytest.raises(HypError, match="unknown preset"):
        resolve_config("minigrid", "minigird", method="divdis")
