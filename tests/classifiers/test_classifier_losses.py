"""The loss terms against direct computations on hand-built tables."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from hypcli.classifiers.losses import (balanced_class_weights, dbat_disagreement, divdis_marginal_kl,
                                       divdis_mutual_information, weighted_cross_entropy)
from hypcli.classifiers.model import EnsembleCNN


def mi_by_formula(probs: np.ndarray) -> float:
    """The issue's formula, written out with loops: mean over pairs h < g of
    KL(joint(h, g) || marginal(h) x marginal(g)), joint and marginals averaged over the batch."""
    n, k, d = probs.shape
    values = []
    for h, g in itertools.combinations(range(k), 2):
        marg_h = [sum(probs[x, h, a] for x in range(n)) / n for a in range(d)]
        marg_g = [sum(probs[x, g, b] for x in range(n)) / n for b in range(d)]
        kl = 0.0
        for a in range(d):
            for b in range(d):
                joint = sum(probs[x, h, a] * probs[x, g, b] for x in range(n)) / n
                if joint > 0:
                    kl += joint * math.log(joint / (marg_h[a] * marg_g[b]))
        values.append(kl)
    return float(np.mean(values))


def table(rows: list[list[float]]) -> np.ndarray:
    """(N, K) probabilities of class 1 -> (N, K, 2) class distributions."""
    p1 = np.asarray(rows, dtype=np.float64)
    return np.stack([1 - p1, p1], axis=-1)


HAND_TABLES = {
    "mixed": table([[0.9, 0.2, 0.5], [0.1, 0.7, 0.4], [0.8, 0.9, 0.1], [0.3, 0.4, 0.6]]),
    "two members": table([[0.99, 0.6], [0.05, 0.3], [0.5, 0.5]]),
    "soft identical": table([[0.7, 0.7], [0.2, 0.2], [0.6, 0.6], [0.1, 0.1]]),
}


@pytest.mark.parametrize("name", sorted(HAND_TABLES))
def test_mi_equals_formula_on_hand_tables(name: str) -> None:
    probs = HAND_TABLES[name]
    got = float(divdis_mutual_information(torch.tensor(probs)))
    assert got == pytest.approx(mi_by_formula(probs), abs=1e-9)


def test_mi_three_classes_matches_formula() -> None:
    rng = np.random.default_rng(0)
    logits = rng.normal(size=(7, 3, 3))
    probs = np.exp(logits) / np.exp(logits).sum(-1, keepdims=True)
    assert float(divdis_mutual_information(torch.tensor(probs))) == \
        pytest.approx(mi_by_formula(probs), abs=1e-9)


def test_independent_heads_give_zero() -> None:
    # member 0 follows feature a, member 1 feature b; all four (a, b) combinations once
    probs = table([[1, 1], [1, 0], [0, 1], [0, 0]])
    assert float(divdis_mutual_information(torch.tensor(probs))) == pytest.approx(0.0, abs=1e-9)
    # constant (soft) heads are independent of anything
    probs = table([[0.3, 0.8], [0.3, 0.1], [0.3, 0.5]])
    assert float(divdis_mutual_information(torch.tensor(probs))) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("positives", [1, 2, 3])
def test_identical_deterministic_heads_give_label_entropy(positives: int) -> None:
    labels = [1.0] * positives + [0.0] * (4 - positives)
    probs = table([[y, y] for y in labels])
    q = positives / 4
    entropy = -(q * math.log(q) + (1 - q) * math.log(1 - q))
    assert float(divdis_mutual_information(torch.tensor(probs))) == pytest.approx(entropy, abs=1e-9)


def test_mi_is_a_mean_over_pairs_and_batches_over_subgoals() -> None:
    probs = torch.tensor(HAND_TABLES["mixed"])
    pairs = [divdis_mutual_information(probs[:, [h, g]]) for h, g in ((0, 1), (0, 2), (1, 2))]
    assert float(divdis_mutual_information(probs)) == pytest.approx(float(sum(pairs) / 3), abs=1e-12)
    stacked = torch.stack([probs, probs.flip(1)])          # two subgoals at once: (S, B, K, D)
    both = divdis_mutual_information(stacked)
    assert both.shape == (2,) and torch.allclose(both, divdis_mutual_information(probs).expand(2))
    assert float(divdis_mutual_information(probs[:, :1])) == 0.0


def test_gradients_flow_to_every_member() -> None:
    torch.manual_seed(0)
    k = 3
    model = EnsembleCNN("small", (3, 84, 84), k, seeds=[11, 12, 13])
    frames = torch.randint(0, 256, (16, 3, 84, 84), dtype=torch.uint8)
    probs = model(frames).softmax(-1)                      # (B, k, 2)
    divdis_mutual_information(probs).backward()
    for name, param in model.named_parameters():
        assert param.grad is not None, name
        per_member = param.grad.reshape(k, -1).abs().sum(1)
        assert (per_member > 0).all(), f"{name}: a member gets no gradient"


def test_weighted_cross_entropy_matches_torch_and_ignores_unknown() -> None:
    torch.manual_seed(0)
    logits = torch.randn(10, 2, 2)
    labels = torch.tensor([[1, 0], [0, 1], [1, -1], [0, 0], [1, 1], [0, -1], [1, 0], [0, 1],
                           [-1, 1], [1, 0]])
    weights = torch.tensor([[0.7, 1.9], [1.2, 0.8]])
    got = weighted_cross_entropy(logits, labels, weights)
    for m in range(2):
        known = labels[:, m] >= 0
        want = F.cross_entropy(logits[known, m], labels[known, m], weight=weights[m])
        assert float(got[m]) == pytest.approx(float(want), rel=1e-6)


def test_balanced_class_weights() -> None:
    labels = np.array([[1, 0], [0, 0], [0, 1], [0, -1]], dtype=np.int8)
    w = balanced_class_weights(labels)
    assert w[0].tolist() == pytest.approx([4 / 6, 4 / 2])     # 3 negatives, 1 positive
    assert w[1].tolist() == pytest.approx([3 / 4, 3 / 2])     # unknown label left out
    assert (w * [[3, 1], [2, 1]]).sum(1) == pytest.approx([4, 3])


def test_dbat_term() -> None:
    p_new = torch.tensor([[0.9], [0.1]])
    p_old = torch.tensor([[[0.1]], [[0.9]]])                # disagreeing: small penalty
    agree = torch.tensor([[[0.9]], [[0.1]]])                # agreeing: large penalty
    d = dbat_disagreement(p_new, p_old)
    want = -math.log(0.1 * 0.1 + 0.9 * 0.9)
    assert float(d[0]) == pytest.approx(want, rel=1e-6)
    assert float(dbat_disagreement(p_new, agree)[0]) > 3 * float(d[0])


def test_marginal_kl_equals_formula_and_penalises_constant_members() -> None:
    probs = table([[0.9, 0.0, 0.3], [0.1, 0.0, 0.3], [0.8, 0.0, 0.3], [0.2, 0.0, 0.3]])
    prior = np.array([0.7, 0.3])
    expected = []
    for member in range(3):
        marginal = probs[:, member].mean(0)
        expected.append(sum(m * math.log(max(m, 1e-12) / p) for m, p in zip(marginal, prior) if m > 0))
    got = divdis_marginal_kl(torch.tensor(probs), torch.tensor(prior))
    assert math.isclose(float(got), float(np.mean(expected)), rel_tol=1e-6)
    per_member = [divdis_marginal_kl(torch.tensor(probs[:, [j]]), torch.tensor(prior)) for j in range(3)]
    assert float(per_member[2]) == pytest.approx(0.0, abs=1e-9)   # its mean matches the prior
    assert float(per_member[1]) > float(per_member[0]) > 0        # "never" costs most
    # the mutual information does not see the constant member: it is zero for that pair
    assert float(divdis_mutual_information(torch.tensor(probs[:, [0, 1]]))) == pytest.approx(0.0, abs=1e-9)
