"""The paper's Figure 1: on an ambiguous subgoal, DivDis ends with a member per feature."""

from __future__ import annotations

from pathlib import Path

from synthetic_ambiguous import train_ambiguous


def test_divdis_covers_both_features(tmp_path: Path) -> None:
    followed, run = train_ambiguous("divdis", 0, tmp_path / "divdis")
    assert {"A", "B"} <= set(followed), followed
    assert run.k == 2


def test_dbat_covers_both_features(tmp_path: Path) -> None:
    followed, _ = train_ambiguous("dbat", 0, tmp_path / "dbat")
    assert {"A", "B"} <= set(followed), followed


# How often a standard ensemble (diverse only by initialisation) also covers both features is a
# measurement, not a property: `python tests/classifiers/synthetic_ambiguous.py --seeds 10`.
