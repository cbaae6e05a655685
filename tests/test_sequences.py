"""Training sequences: the layout (hand-computed), one fused RNN call equal to stepping, minibatches by steps."""

from __future__ import annotations

import numpy as np
import pytest
import torch as th

from sb3_core import CORE
from sb3_core.common.buffers import sequence_layout
from sb3_core.common.recurrent import RecurrentEncoder


def test_layout_cuts_at_chunk_boundaries_and_episode_starts() -> None:
    # 8 steps, 2 envs, chunk_len 4; env 0 starts episodes at t = 0 and 3, env 1 at t = 5
    starts = np.zeros((8, 2))
    starts[0, 0] = starts[3, 0] = starts[5, 1] = 1
    layout = sequence_layout(starts, 4)
    # time-major flat index t * 2 + env; -1 pads
    np.testing.assert_array_equal(
        layout.rows,
        [[0, 2, 4, -1], [6, -1, -1, -1], [8, 10, 12, 14], [1, 3, 5, 7], [9, -1, -1, -1], [11, 13, 15, -1]],
    )
    np.testing.assert_array_equal(layout.env, [0, 0, 0, 1, 1, 1])
    np.testing.assert_array_equal(layout.chunk, [0, 0, 1, 0, 1, 1])
    np.testing.assert_array_equal(layout.starts_episode, [True, True, False, False, False, True])
    np.testing.assert_array_equal(layout.lengths, [3, 1, 4, 4, 1, 3])


@pytest.mark.parametrize("rnn_type", ["lstm", "gru"])
def test_one_call_over_padded_sequences_equals_stepping(rnn_type: str) -> None:
    th.manual_seed(0)
    encoder = RecurrentEncoder(3, 5, n_layers=2, rnn_type=rnn_type)
    lengths = [4, 1, 3]
    mask = th.tensor([[i < n for i in range(4)] for n in lengths])
    features = th.randn(sum(lengths), 3)
    state = tuple(th.randn(2, 3, 5) for _ in range(encoder.n_state_tensors))
    out = encoder.forward_sequences(features, state, mask)
    expected, offset = [], 0
    for s, n in enumerate(lengths):
        h = tuple(x[:, s : s + 1] for x in state)
        for t in range(n):
            y, h = encoder.step(features[offset + t : offset + t + 1], h, th.zeros(1))
            expected.append(y)
        offset += n
    th.testing.assert_close(out, th.cat(expected), rtol=1e-5, atol=1e-6)


def test_minibatches_hold_whole_sequences_of_about_batch_size_steps() -> None:
    model = CORE("MlpLstmPolicy", "CartPole-v1", n_steps=64, batch_size=40, chunk_len=16, gate=False, seed=0)
    model.learn(64)
    buffer = model.rollout_buffer
    batches = list(buffer.get_sequences(40))
    sizes = [int(b.sequence_mask.sum()) for b in batches]
    assert sum(sizes) == 64
    assert all(40 <= n < 40 + 16 for n in sizes[:-1])
    seen = np.sort(np.concatenate([b.flat_index.numpy() for b in batches]))
    np.testing.assert_array_equal(seen, np.arange(64))
    # every sequence's first stored state is zero where it starts an episode
    (whole,) = buffer.get_sequences(None, shuffle=False)
    zero = ~th.as_tensor(buffer.layout.starts_episode)
    assert th.all(whole.rnn_states.pi[0][:, ~zero] == 0)


def test_proximal_policy_is_the_behaviour_policy_without_a_gate() -> None:
    # Without other acting policies the update's importance weight is exactly 1 (PPO's clipped surrogate)
    model = CORE("MlpLstmPolicy", "Pendulum-v1", n_steps=64, batch_size=64, gate=False, seed=0)
    model.learn(64)
    np.testing.assert_array_equal(model.rollout_buffer.proximal_log_probs, model.rollout_buffer.log_probs)


def test_new_learner_defaults() -> None:
    model = CORE("MlpLstmPolicy", "Pendulum-v1", seed=0)
    assert model.chunk_len == 32 and model.target_kl == 0.05 and model.cvar_estimator == "tail_advantage"
    assert model.gate_mode == "paired"
