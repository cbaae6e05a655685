"""Bootstrap ensemble of action-conditioned critic heads Q^(m)(h_t, a_t) (Eq. 2), batched in one tensor op."""

from __future__ import annotations

import math

import torch as th
from torch import nn


class EnsembleQ(nn.Module):
    """M independent MLP heads evaluated with batched matrix products (no Python loop over heads).

    Each layer holds a weight tensor of shape (M, in, out); a forward pass is ``baddbmm`` over the head axis.
    Targets are standardised with running statistics (kept as buffers, so they are saved with the policy),
    which keeps the ensemble variance on a return-scale-free axis where the paper's clamp [0, 5] is meaningful.

    :param input_dim: dimension of the (history latent, action) input
    :param n_heads: number of heads M (>= 2 for a variance)
    :param net_arch: hidden layer sizes of each head
    :param activation_fn: activation between layers
    """

    def __init__(
        self,
        input_dim: int,
        n_heads: int = 5,
        net_arch: tuple[int, ...] | list[int] = (64, 64),
        activation_fn: type[nn.Module] = nn.Tanh,
    ) -> None:
        super().__init__()
        if n_heads < 2:
            raise ValueError(f"n_ensemble must be >= 2 to estimate a variance across heads, got {n_heads}")
        self.n_heads = n_heads
        sizes = [input_dim, *net_arch, 1]
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for fan_in, fan_out in zip(sizes[:-1], sizes[1:], strict=True):
            bound = 1.0 / math.sqrt(fan_in)
            # Independent draws per head: the heads differ by initialisation and by their bootstrap masks
            self.weights.append(nn.Parameter(th.empty(n_heads, fan_in, fan_out).uniform_(-bound, bound)))
            self.biases.append(nn.Parameter(th.empty(n_heads, 1, fan_out).uniform_(-bound, bound)))
        self.activation = activation_fn()
        self.target_mean: th.Tensor
        self.target_var: th.Tensor
        self.target_count: th.Tensor
        self.register_buffer("target_mean", th.zeros(()))
        self.register_buffer("target_var", th.ones(()))
        self.register_buffer("target_count", th.zeros(()))

    def forward(self, x: th.Tensor) -> th.Tensor:
        """:param x: (N, input_dim) :return: standardised predictions (M, N)"""
        h = x.unsqueeze(0).expand(self.n_heads, -1, -1)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            h = th.baddbmm(b, h, w)
            if i < last:
                h = self.activation(h)
        return h.squeeze(-1)

    @th.no_grad()
    def update_target_statistics(self, targets: th.Tensor) -> None:
        """Fold a batch of return targets into the running mean and variance (parallel-moments update)."""
        batch_mean = targets.mean()
        batch_var = targets.var(unbiased=False)
        batch_count = th.tensor(float(targets.numel()), device=targets.device)
        total = self.target_count + batch_count
        delta = batch_mean - self.target_mean
        new_mean = self.target_mean + delta * batch_count / total
        m2 = self.target_var * self.target_count + batch_var * batch_count
        m2 = m2 + delta.pow(2) * self.target_count * batch_count / total
        self.target_mean.copy_(new_mean)
        self.target_var.copy_(th.clamp(m2 / total, min=1e-8))
        self.target_count.copy_(total)

    def standardise(self, targets: th.Tensor) -> th.Tensor:
        return (targets - self.target_mean) / th.sqrt(self.target_var)
