"""Recurrent history encoders trained on padded sequences (truncated backpropagation through time).

The rollout buffer cuts each environment's rollout into sequences of at most ``chunk_len`` steps, at chunk
boundaries and at episode starts. A sequence starts from the hidden state stored at its chunk boundary, or from
zero at an episode start, and no episode starts inside it, so a batch of sequences goes through the RNN in one
call of the fused kernel, with no per-step Python loop.
"""

from __future__ import annotations

from typing import Any

import torch as th
from torch import nn

RNN_TYPES = ("lstm", "gru")
#: The keyword arguments of ``nn.LSTM`` / ``nn.GRU`` that ``rnn_kwargs`` (``lstm_kwargs``) may set
RNN_KWARGS = ("dropout", "bias")
# Why the others cannot be set there
_FIXED_RNN_KWARGS = {
    "input_size": "it is the features extractor's output size",
    "hidden_size": "set it with rnn_hidden_size (or lstm_hidden_size)",
    "num_layers": "set it with n_rnn_layers (or n_lstm_layers)",
    "batch_first": "the encoder sets it",
    "bidirectional": "a history encoder acts one step at a time and cannot read future steps",
    "proj_size": "the one-step path (lstm_cell) has no projection",
    "device": "the policy moves its modules to its device",
    "dtype": "the policy computes in float32",
}

RNNState = tuple[th.Tensor, ...]


def check_rnn_kwargs(rnn_kwargs: dict[str, Any]) -> None:
    """Raise a ValueError naming each keyword of ``rnn_kwargs`` (sb3-contrib's ``lstm_kwargs``) the encoder cannot
    take, and why."""
    for name in rnn_kwargs:
        if name in _FIXED_RNN_KWARGS:
            raise ValueError(f"lstm_kwargs / rnn_kwargs cannot set {name!r}: {_FIXED_RNN_KWARGS[name]}")
        if name not in RNN_KWARGS:
            raise ValueError(f"lstm_kwargs / rnn_kwargs: unknown keyword {name!r}; supported: {list(RNN_KWARGS)}")


def reset_state(state: RNNState, episode_starts: th.Tensor) -> RNNState:
    """Zero the hidden state of the batch rows where an episode starts.

    :param state: tensors of shape (n_layers, batch, hidden)
    :param episode_starts: (batch,) float tensor, 1.0 where the episode starts at this step
    """
    keep = (1.0 - episode_starts).view(1, -1, 1)
    return tuple(keep * s for s in state)


class RecurrentEncoder(nn.Module):
    """A stacked LSTM or GRU over a history of features.

    :param input_dim: dimension of the input features
    :param hidden_size: hidden units per layer
    :param n_layers: number of stacked layers
    :param rnn_type: ``"lstm"`` or ``"gru"``
    :param rnn_kwargs: extra keyword arguments of ``nn.LSTM`` / ``nn.GRU`` (sb3-contrib's ``lstm_kwargs``), among
        :data:`RNN_KWARGS`: ``dropout`` (between stacked layers, in training mode) and ``bias``
    """

    def __init__(
        self,
        input_dim: int,
        hidden_size: int,
        n_layers: int = 1,
        rnn_type: str = "lstm",
        rnn_kwargs: dict[str, Any] | None = None,
    ) -> None:
        super().__init__()
        if rnn_type not in RNN_TYPES:
            raise ValueError(f"rnn_type must be one of {RNN_TYPES}, got {rnn_type!r}")
        if hidden_size < 1:
            raise ValueError(f"rnn_hidden_size must be >= 1, got {hidden_size}")
        if n_layers < 1:
            raise ValueError(f"n_rnn_layers must be >= 1, got {n_layers}")
        rnn_kwargs = dict(rnn_kwargs or {})
        check_rnn_kwargs(rnn_kwargs)
        self.rnn_type = rnn_type
        self.hidden_size = hidden_size
        self.n_layers = n_layers
        rnn_cls = nn.LSTM if rnn_type == "lstm" else nn.GRU
        self.rnn = rnn_cls(input_dim, hidden_size, num_layers=n_layers, batch_first=True, **rnn_kwargs)

    @property
    def n_state_tensors(self) -> int:
        """2 for an LSTM (hidden and cell state), 1 for a GRU."""
        return 2 if self.rnn_type == "lstm" else 1

    def initial_state(self, batch_size: int, device: th.device | str = "cpu") -> RNNState:
        shape = (self.n_layers, batch_size, self.hidden_size)
        return tuple(th.zeros(shape, device=device) for _ in range(self.n_state_tensors))

    def _call(self, x: th.Tensor, state: RNNState) -> tuple[th.Tensor, RNNState]:
        if self.rnn_type == "lstm":
            out, (h, c) = self.rnn(x, (state[0].contiguous(), state[1].contiguous()))
            return out, (h, c)
        out, h = self.rnn(x, state[0].contiguous())
        return out, (h,)

    def step(self, features: th.Tensor, state: RNNState, episode_starts: th.Tensor) -> tuple[th.Tensor, RNNState]:
        """One time step for a batch of environments.

        Uses the fused cell functions on the RNN's own weights: for a single step they cost about a third of a
        full ``nn.LSTM`` call, which matters in rollouts and gate episodes (one call per environment step).

        :param features: (batch, input_dim)
        :param state: previous state, tensors (n_layers, batch, hidden)
        :param episode_starts: (batch,) 1.0 where a new episode starts (the state is reset first)
        :return: output (batch, hidden) and the new state
        """
        if bool(episode_starts.any()):
            # Most steps start no episode: the reset (a product with 1) would return the same state
            state = reset_state(state, episode_starts)
        x = features
        hs, cs = [], []
        for layer in range(self.n_layers):
            weights = (
                getattr(self.rnn, f"weight_ih_l{layer}"),
                getattr(self.rnn, f"weight_hh_l{layer}"),
                # None with bias=False: the cell functions then add no bias
                getattr(self.rnn, f"bias_ih_l{layer}", None),
                getattr(self.rnn, f"bias_hh_l{layer}", None),
            )
            if self.rnn_type == "lstm":
                h, c = th.lstm_cell(x, (state[0][layer], state[1][layer]), *weights)
                cs.append(c)
            else:
                h = th.gru_cell(x, state[0][layer], *weights)
            hs.append(h)
            x = h
            if layer < self.n_layers - 1 and self.training and self.rnn.dropout > 0:
                # As nn.LSTM / nn.GRU: dropout on the input of the next layer, not on the stored state
                x = nn.functional.dropout(h, self.rnn.dropout, training=True)
        new_state = (th.stack(hs), th.stack(cs)) if self.rnn_type == "lstm" else (th.stack(hs),)
        return x, new_state

    def forward_sequences(self, features: th.Tensor, state: RNNState, sequence_mask: th.Tensor) -> th.Tensor:
        """Process a batch of sequences in one RNN call.

        No episode starts inside a sequence (the buffer cuts them there), so the whole batch is one call of
        the fused kernel; padding follows each sequence's real steps and cannot change their outputs.

        :param features: (n_valid, input_dim), the real steps sequence after sequence
        :param state: state before the first step of each sequence, tensors (n_layers, n_sequences, hidden)
        :param sequence_mask: (n_sequences, max_len) bool, True on real steps (a prefix of each row)
        :return: outputs (n_valid, hidden), in the order of ``features``
        """
        n_sequences, max_len = sequence_mask.shape
        x = features.new_zeros(n_sequences, max_len, features.shape[-1])
        x[sequence_mask] = features
        out, _ = self._call(x, state)
        return out[sequence_mask]
