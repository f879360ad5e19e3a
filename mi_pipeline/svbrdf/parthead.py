"""A one-hidden-layer perceptron over statistics of a view's parts: the form of the part heads.

The part metal head (svbrdf/partmetal.py) and the part roughness head
(svbrdf/partroughness.py) both map a part's (F,) inputs (statistics of its pixels in a view
and its category, one-hot) to one number in (0, 1): the mean over M perceptrons (:data:`MEMBERS`
for a fit of :func:`fit_mlp`, fitted alike from different starting weights) of
sigmoid(w2 . silu(W1^T z + b1) + b2) of the standardised inputs z. One perceptron's answer on
rooms unlike the training rooms depends on its starting weights by several dB of a room's PSNR
where the held-out split's moves by 0.1 dB (model card); the mean keeps what the fits share.
They differ in what they are fitted to (a metal / not-metal label, a mean roughness) and in
what the number does.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

from mi_pipeline.materials.vocab import PART_CATEGORIES

if TYPE_CHECKING:
    import torch

MEMBERS = 5  # perceptrons averaged per head


def category_onehot(ids: np.ndarray, categories: tuple[str, ...]) -> np.ndarray:
    """(K, len(PART_CATEGORIES)) float32 one-hot category of each part of (K,) ``ids``, from the
    category of each part id (``categories[id - 1]``, one of PART_CATEGORIES)."""
    names = [categories[int(pid) - 1] for pid in ids]
    return (np.asarray(names)[:, None] == np.asarray(PART_CATEGORIES)[None]).astype(np.float32).reshape(len(ids), -1)


@dataclass(frozen=True, eq=False)
class PartMLP:
    """The parameters of M perceptrons of N hidden units over F inputs.

    Attributes:
        mean, std: (F,) feature standardisation; w1: (M, F, N); b1: (M, N); w2: (M, N); b2: (M,).
    """

    mean: np.ndarray
    std: np.ndarray
    w1: np.ndarray
    b1: np.ndarray
    w2: np.ndarray
    b2: np.ndarray

    def output(self, features: np.ndarray) -> np.ndarray:
        """(K,) float32 outputs in (0, 1) of (K, F) part features: the mean of the perceptrons' outputs."""
        z = (np.asarray(features, np.float64) - self.mean) / self.std
        h = np.einsum("kf,mfn->mkn", z, self.w1) + self.b1[:, None]
        h = h / (1.0 + np.exp(-h))
        logit = np.einsum("mkn,mn->mk", h, self.w2) + self.b2[:, None]
        return (1.0 / (1.0 + np.exp(-logit))).mean(axis=0).astype(np.float32)

    def params(self) -> dict:
        """The parameters as JSON-able lists (the keys of the weights-metadata documents)."""
        return {"mean": self.mean.tolist(), "std": self.std.tolist(), "w1": self.w1.tolist(), "b1": self.b1.tolist(),
                "w2": self.w2.tolist(), "b2": self.b2.tolist()}

    @staticmethod
    def params_from(raw: dict) -> tuple:
        """(mean, std, w1, b1, w2, b2) of a :meth:`params` document (a document of one perceptron, w1 (F, N), is a mean
        of one)."""
        mean, std, w1, b1, w2, b2 = (np.asarray(raw[k], np.float64) for k in ("mean", "std", "w1", "b1", "w2", "b2"))
        if w1.ndim == 2:
            w1, b1, w2, b2 = w1[None], b1[None], w2[None], b2.reshape(1)
        return mean, std, w1, b1, w2, b2


def fit_mlp(features: np.ndarray, targets: np.ndarray, counts: np.ndarray, loss: Literal["bce", "charbonnier"],
            hidden: int = 32, l2: float = 1e-3, seed: int = 0, eps: float = 0.01, members: int = MEMBERS) -> PartMLP:
    """``members`` perceptrons, each fitted by L-BFGS to (K, F) part ``features`` and (K,) ``targets``
    in [0, 1] from its own starting weights.

    ``loss``: "bce", the cross-entropy of labels (0 / 1), or "charbonnier", sqrt(d^2 + eps^2) of
    the output's difference from the target (a smooth L1: the part's median-like value, not
    pulled by the rare parts unlike it). Each part weighs the square root of its (K,) pixel
    ``counts`` (large parts matter more to a view's error, without letting walls drown
    everything else), plus ``l2`` times the squared weights. Deterministic for a ``seed``.
    """
    import torch

    x = np.asarray(features, np.float64)
    mean, std = x.mean(axis=0), x.std(axis=0) + 1e-6
    z = torch.tensor((x - mean) / std, dtype=torch.float32)
    y = torch.tensor(np.asarray(targets, np.float32))
    w = torch.tensor(np.sqrt(counts) / np.sqrt(counts).mean(), dtype=torch.float32)
    nets = [_fit_one(z, y, w, loss, hidden, l2, seed + k, eps) for k in range(members)]
    return PartMLP(mean, std, *(np.stack(p) for p in zip(*nets)))


def _fit_one(z: torch.Tensor, y: torch.Tensor, w: torch.Tensor, loss: str, hidden: int, l2: float, seed: int,
             eps: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """One perceptron of :func:`fit_mlp` from the starting weights of ``seed``: its (w1, b1, w2, b2)."""
    import torch

    torch.manual_seed(seed)
    net = torch.nn.Sequential(torch.nn.Linear(z.shape[1], hidden), torch.nn.SiLU(), torch.nn.Linear(hidden, 1))
    opt = torch.optim.LBFGS(net.parameters(), max_iter=500, line_search_fn="strong_wolfe")

    def closure() -> torch.Tensor:
        opt.zero_grad()
        logit = net(z)[:, 0]
        if loss == "bce":
            per_part = torch.nn.functional.binary_cross_entropy_with_logits(logit, y, reduction="none")
        else:
            d = torch.sigmoid(logit) - y
            per_part = torch.sqrt(d * d + eps * eps)
        total = (per_part * w).mean() + l2 * sum((p**2).sum() for p in net.parameters())
        total.backward()
        return total

    opt.step(closure)
    first, last = net[0], net[2]
    return (first.weight.detach().double().numpy().T, first.bias.detach().double().numpy(),
            last.weight.detach().double().numpy()[0], float(last.bias.detach()[0]))
