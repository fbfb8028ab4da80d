"""Loss terms: class-weighted cross-entropy, DivDis's mutual information and regulariser, D-BAT's term."""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

EPS = 1e-12


def balanced_class_weights(labels: np.ndarray) -> np.ndarray:
    """(S, 2) weights per subgoal that make negatives and positives weigh the same in total:
    w_c = n_known / (2 n_c) over the known (non -1) labels of `labels` (N, S)."""
    labels = np.asarray(labels)
    weights = np.ones((labels.shape[1], 2), dtype=np.float32)
    for s in range(labels.shape[1]):
        known = labels[:, s][labels[:, s] >= 0]
        for c in (0, 1):
            count = int((known == c).sum())
            if count:
                weights[s, c] = len(known) / (2.0 * count)
    return weights


def weighted_cross_entropy(logits: torch.Tensor, labels: torch.Tensor,
                           class_weights: torch.Tensor) -> torch.Tensor:
    """Per-member weighted mean cross-entropy on logits.

    logits (B, M, 2); labels (B, M) with -1 where unknown (ignored); class_weights (M, 2).
    Returns (M,): like `F.cross_entropy(weight=...)`, the sum of w[y] * ce over the known
    samples divided by the sum of their weights (0 for a member with no known label).
    """
    b, m, c = logits.shape
    known = labels >= 0
    target = labels.clamp(min=0)
    ce = F.cross_entropy(logits.reshape(b * m, c), target.reshape(-1), reduction="none").view(b, m)
    w = class_weights.gather(1, target.T).T * known                    # (B, M)
    return (w * ce).sum(0) / w.sum(0).clamp_min(EPS)


def divdis_mutual_information(probs: torch.Tensor) -> torch.Tensor:
    """The DivDis diversity term of one ensemble on one unlabeled batch.

    probs (B, K, D): each member's class distribution on each sample. For members h and g,
    joint(h, g)[a, b] = mean_x p_h(a|x) p_g(b|x) and marginal(h)[a] = mean_x p_h(a|x); the term
    is the mean over pairs h < g of KL(joint(h, g) || marginal(h) x marginal(g)).
    Returns a scalar (0 for a single member). Batched over leading axes: probs (..., B, K, D)
    gives (...).
    """
    k = probs.shape[-2]
    if k < 2:
        return probs.new_zeros(probs.shape[:-3])
    n = probs.shape[-3]
    marginal = probs.mean(-3)                                              # (..., K, D)
    joint = torch.einsum("...bhc,...bgd->...hgcd", probs, probs) / n       # (..., K, K, D, D)
    product = marginal[..., :, None, :, None] * marginal[..., None, :, None, :]
    kl = (joint * (joint.clamp_min(EPS).log() - product.clamp_min(EPS).log())).sum((-1, -2))
    h, g = torch.triu_indices(k, k, offset=1, device=probs.device)
    return kl[..., h, g].mean(-1)


def divdis_marginal_kl(probs: torch.Tensor, prior: torch.Tensor) -> torch.Tensor:
    """DivDis's regulariser (Lee et al. 2022): the mean over members of KL(marginal(h) || prior).

    probs (..., B, K, D) as for `divdis_mutual_information`; prior (..., D), the class
    frequencies of the labeled data. The mutual information alone does not penalise a member
    that answers one class on every unlabeled sample; this term does. Returns (...).
    """
    marginal = probs.mean(-3)                                              # (..., K, D)
    prior = prior[..., None, :]
    kl = (marginal * (marginal.clamp_min(EPS).log() - prior.clamp_min(EPS).log())).sum(-1)
    return kl.mean(-1)


def dbat_disagreement(p_new: torch.Tensor, p_old: torch.Tensor) -> torch.Tensor:
    """D-BAT's binary agreement penalty (Pagliardini et al. 2022, eq. 3), per member.

    p_new (B, M): the new member's probability of class 1; p_old (B, M, J): the earlier members'
    probabilities (J earlier members per new member). Returns (M,): the mean over samples and
    earlier members of -log(p_new(0) p_old(1) + p_new(1) p_old(0)), which is small when the
    new member disagrees with the earlier ones on the unlabeled batch.
    """
    p = p_new.unsqueeze(-1)
    disagree = (1 - p) * p_old + p * (1 - p_old)
    return -disagree.clamp_min(EPS).log().mean((0, 2))
