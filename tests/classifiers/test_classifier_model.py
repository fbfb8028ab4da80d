"""The batched ensemble computes what k separate networks compute."""

from __future__ import annotations

import pytest
import torch

from hypcli.classifiers.model import ARCHS, EnsembleCNN, member_seed


@pytest.mark.parametrize("arch,shape", [("nature", (3, 84, 84)), ("nature", (4, 84, 84)),
                                        ("small", (3, 84, 84)), ("small", (3, 32, 32))])
def test_batched_members_equal_separate_networks(arch: str, shape: tuple[int, ...]) -> None:
    model = EnsembleCNN(arch, shape, 3, seeds=[1, 2, 3])
    frames = torch.randint(0, 256, (5, *shape), dtype=torch.uint8)
    logits = model(frames)
    assert logits.shape == (5, 3, 2)
    for j in range(3):
        alone = model.member_module(j)(frames.float() / 255)
        torch.testing.assert_close(logits[:, j], alone, rtol=1e-4, atol=1e-5)


def test_per_member_inputs_give_each_member_its_own_frame() -> None:
    model = EnsembleCNN("small", (3, 84, 84), 2, seeds=[5, 6])
    x = torch.rand(4, 2, 3, 84, 84)
    out = model.forward_float(x)
    for j in range(2):
        torch.testing.assert_close(out[:, j], model.member_module(j)(x[:, j]), rtol=1e-4, atol=1e-5)


def test_members_are_independent_and_seeded() -> None:
    a = EnsembleCNN("small", (3, 84, 84), 3, seeds=[7, 8, 9])
    b = EnsembleCNN("small", (3, 84, 84), 2, seeds=[9, 7])
    for pa, pb in zip(a.parameters(), b.parameters()):
        assert torch.equal(pa[2], pb[0]) and torch.equal(pa[0], pb[1])
        assert not torch.equal(pa[0], pa[1])
    assert member_seed(0, "CollectRedKey", 1) == member_seed(0, "CollectRedKey", 1)
    assert len({member_seed(s, g, j) for s in (0, 1) for g in ("A", "B") for j in (0, 1)}) == 8


def test_select_and_assign() -> None:
    model = EnsembleCNN("small", (3, 84, 84), 4, seeds=range(4))
    frames = torch.randint(0, 256, (3, 3, 84, 84), dtype=torch.uint8)
    sub = model.select([3, 1])
    torch.testing.assert_close(sub(frames), model(frames)[:, [3, 1]])
    fresh = EnsembleCNN("small", (3, 84, 84), 2, seeds=[40, 41])
    model.assign([0, 2], fresh)
    torch.testing.assert_close(model(frames)[:, [0, 2]], fresh(frames))


def test_archs_and_errors() -> None:
    assert ARCHS["nature"].convs == ((32, 8, 4), (64, 4, 2), (64, 3, 1))
    assert ARCHS["nature"].hidden == 512
    nature = EnsembleCNN("nature", (3, 84, 84), 1)
    assert nature.flat == 64 * 7 * 7
    assert EnsembleCNN("small", (3, 84, 84), 1).parameters_per_member() * 4 < \
        nature.parameters_per_member()
    with pytest.raises(ValueError):
        EnsembleCNN("nature", (3, 16, 16), 1)
