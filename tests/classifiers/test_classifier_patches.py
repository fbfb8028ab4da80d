"""The patch lookup computes the convolution path's network: same outputs, gradients and
batch-norm statistics, float rounding aside; and a run trained with it learns the same."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch

from hypcli.classifiers.config import ClassifierConfig
from hypcli.classifiers.model import ARCHS, EnsembleCNN
from hypcli.classifiers.patches import PatchIndex
from hypcli.classifiers.train import Trainer, TrainingData
from hypcli.errors import HypError
from hypcli.data.collect_minigrid import random_states
from hypcli.envs import make_layout
from hypcli.envs.render import LayoutRenderer


def doormultikey_frames(count: int, seed: int) -> np.ndarray:
    layout = make_layout(seed)
    return LayoutRenderer(layout).render(random_states(layout, count, np.random.default_rng(seed)))


@pytest.fixture(scope="module")
def frames() -> np.ndarray:
    return np.concatenate([doormultikey_frames(40, 0), doormultikey_frames(40, 1)])


def windows(frames: np.ndarray, kernel: int, stride: int, side: int) -> np.ndarray:
    """(N, side, side, C, kernel, kernel): every window a convolution sees."""
    span = stride * (side - 1) + 1
    return np.stack([np.stack([frames[:, :, dy:dy + span:stride, dx:dx + span:stride]
                               for dx in range(kernel)], -1) for dy in range(kernel)], -2
                    ).transpose(0, 2, 3, 1, 4, 5)


def test_the_index_names_every_window_exactly(frames: np.ndarray) -> None:
    index = PatchIndex.build([frames[:50], frames[50:]], ARCHS["minigrid"])
    assert len(index.patches) < 0.05 * len(frames) * 40 * 40  # DoorMultiKey repeats itself
    patches = index.patches.numpy().reshape(-1, 3, 5, 5)
    for part, ids in zip((frames[:50], frames[50:]), index.patch_ids):
        assert ids.shape == (len(part), 40, 40)
        np.testing.assert_array_equal(patches[ids.numpy()], windows(part, 5, 2, 40))
    assert len(np.unique(index.patches.numpy(), axis=0)) == len(index.patches)
    # window (p, q) holds the patches at positions 2p..2p+2 x 2q..2q+2, row by row
    ids, wids = index.patch_ids[1].numpy(), index.window_ids[1].numpy()
    rows = index.windows.numpy()[wids[:, 4, 7]]
    np.testing.assert_array_equal(rows, ids[:, 8:11, 14:17].reshape(-1, 9))
    # and the second convolution's window (k, l) the pool windows at 2k..2k+2 x 2l..2l+2
    assert index.conv_windows is not None and index.conv_ids is not None
    rows = index.conv_windows.numpy()[index.conv_ids[1].numpy()[:, 2, 3]]
    np.testing.assert_array_equal(rows, wids[:, 4:7, 6:9].reshape(-1, 9))


def compare(arch: str, frames: np.ndarray, dtype: torch.dtype, train: bool
            ) -> tuple[EnsembleCNN, EnsembleCNN, torch.Tensor, torch.Tensor]:
    """Two copies of one ensemble, one run on frames and one on patches; after a backward
    pass of the same loss through each."""
    index = PatchIndex.build([frames[:50], frames[50:]], ARCHS[arch])
    plain = EnsembleCNN(arch, (3, 84, 84), 3, seeds=[4, 5, 6]).to(dtype).train(train)
    if plain.arch.batchnorm:  # a negative scale takes the min-pool branch
        with torch.no_grad():
            plain.bn_weights[0][1, :7] *= -1.5
            plain.bn_biases[0][0] += 0.2
    lookup = copy.deepcopy(plain)
    picks = [torch.tensor([3, 0, 7, 3, 20]), torch.tensor([1, 29, 4])]
    batch = torch.from_numpy(np.concatenate([frames[:50][picks[0]], frames[50:][picks[1]]]))
    for model in (plain, lookup):
        model.dropout_generator = torch.Generator().manual_seed(3)
    out_plain = plain.forward_float(batch.to(dtype) / 255)
    out_lookup = lookup.forward_patches(index.patches.to(dtype) / 255, index.batch(picks))
    weights = torch.linspace(-1, 2, out_plain.numel(), dtype=dtype).view(out_plain.shape)
    for out, model in ((out_plain, plain), (out_lookup, lookup)):
        if train:
            (out * weights).sum().backward()
    return plain, lookup, out_plain.detach(), out_lookup.detach()


@pytest.mark.parametrize("arch", ["minigrid", "cells-max"])
@pytest.mark.parametrize("train", [True, False])
def test_the_lookup_is_the_same_function_in_float64(frames: np.ndarray, arch: str, train: bool) -> None:
    plain, lookup, out_plain, out_lookup = compare(arch, frames, torch.float64, train)
    torch.testing.assert_close(out_lookup, out_plain, rtol=1e-10, atol=1e-10)
    for (name, a), b in zip(plain.named_parameters(), lookup.parameters()):
        if train and not name.startswith("conv_biases"):  # batch norm cancels those: ~0 either way
            torch.testing.assert_close(b.grad, a.grad, rtol=1e-8, atol=1e-9, msg=name)
    for (name, a), b in zip(plain.named_buffers(), lookup.buffers()):
        torch.testing.assert_close(b, a, rtol=1e-10, atol=1e-12, msg=name)
    if train and plain.arch.batchnorm:
        assert not torch.equal(plain.bn_mean_0, torch.zeros_like(plain.bn_mean_0))


def test_float32_agrees_within_rounding(frames: np.ndarray) -> None:
    plain, lookup, out_plain, out_lookup = compare("minigrid", frames, torch.float32, True)
    torch.testing.assert_close(out_lookup, out_plain, rtol=1e-3, atol=1e-4)
    for (name, a), b in zip(plain.named_parameters(), lookup.parameters()):
        if not name.startswith("conv_biases"):
            scale = float(a.grad.abs().max())
            torch.testing.assert_close(b.grad, a.grad, rtol=0, atol=3e-2 * scale, msg=name)


def test_a_run_with_the_lookup_trains_like_the_convolution_path(frames: np.ndarray) -> None:
    labels = np.stack([(frames[:, 0, 40, 40] > 100), np.arange(len(frames)) % 2 == 0], 1)[:60]
    data = TrainingData(frames[:60], labels.astype(np.int8), ("OpenRedDoor", "GoToGoal"),
                        unlabeled=frames[60:])
    rows = {}
    for lookup in (False, True):
        config = ClassifierConfig(domain="minigrid", method="divdis", arch="minigrid", members=2,
                                  batch_size=16, unlabeled_batch_size=8, epochs=2, seed=3,
                                  patch_lookup=lookup)
        config.subgoals = data.subgoals
        trainer = Trainer(config, data)
        assert (trainer.patches is not None) == lookup
        rows[lookup] = [trainer.run_epoch(lambda info: None) for _ in range(2)]
    for plain, fast in zip(rows[False], rows[True]):
        for key in ("loss", "ce/OpenRedDoor", "ce/GoToGoal", "div/GoToGoal"):
            assert fast[key] == pytest.approx(plain[key], rel=1e-3, abs=1e-6), key


def test_frames_that_do_not_repeat_are_refused() -> None:
    noise = np.random.default_rng(0).integers(0, 256, (6, 3, 84, 84), dtype=np.uint8)
    data = TrainingData(noise, np.array([[0], [1]] * 3, np.int8), ("OpenRedDoor",))
    config = ClassifierConfig(domain="minigrid", method="cnn", arch="minigrid", patch_lookup=True)
    with pytest.raises(HypError, match="patch_lookup: the frames repeat too little .* distinct patches"):
        Trainer(config, data)
