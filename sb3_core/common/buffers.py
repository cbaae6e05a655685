"""Rollout buffers that hand out sequences of at most ``chunk_len`` steps (truncated BPTT), cut at chunk
boundaries and at episode starts, with the recurrent states stored at chunk boundaries during the rollout, plus
the per-step quantities the risk-aware update needs."""

from __future__ import annotations

from collections.abc import Callable, Generator
from typing import Any, NamedTuple

import numpy as np
import torch as th
from gymnasium import spaces
from sb3_contrib.common.recurrent.type_aliases import RNNStates
from stable_baselines3.common.buffers import DictRolloutBuffer, RolloutBuffer
from stable_baselines3.common.type_aliases import TensorDict


class ChunkSamples(NamedTuple):
    """A minibatch of sequences. Per-step tensors hold the real steps only, sequence after sequence (each
    sequence's steps in time order), so that a plain ``.mean()`` over them is a mean over steps."""

    observations: th.Tensor | TensorDict  # (n_valid, ...)
    actions: th.Tensor
    old_values: th.Tensor
    old_log_prob: th.Tensor  # log-probability under the policy that acted (the behaviour policy)
    proximal_log_prob: th.Tensor  # log-probability under the policy the update starts from (see base)
    advantages: th.Tensor  # risk-adjusted advantages (Eq. 1)
    returns: th.Tensor
    uncertainty: th.Tensor  # clamped ensemble variance per step (Eq. 2)
    actor_weight: th.Tensor  # 1, or 0 where the step does not train the actor (see CORE's train_on_incumbent)
    bootstrap_weights: th.Tensor  # (M, n_valid)
    rnn_states: RNNStates  # state before the first step of each sequence, (n_layers, n_sequences, hidden)
    sequence_mask: th.Tensor  # (n_sequences, chunk_len) bool, True on real steps (a prefix of each row)
    flat_index: th.Tensor  # (n_valid,) index into the (n_steps * n_envs) flattening (time-major)


class SequenceLayout(NamedTuple):
    """How a rollout is cut into sequences of at most ``chunk_len`` steps (see :func:`sequence_layout`)."""

    rows: np.ndarray  # (n_sequences, chunk_len) time-major flat index t * n_envs + e of each step, -1 = padding
    env: np.ndarray  # (n_sequences,) environment of each sequence
    chunk: np.ndarray  # (n_sequences,) index t // chunk_len of the chunk holding the sequence
    starts_episode: np.ndarray  # (n_sequences,) bool: the sequence's first step starts an episode
    lengths: np.ndarray  # (n_sequences,)


def sequence_layout(episode_starts: np.ndarray, chunk_len: int) -> SequenceLayout:
    """Cut each environment's rollout at every ``chunk_len``-th step and at every episode start.

    Every sequence then starts either at a chunk boundary (from the recurrent state stored there) or at an
    episode start (from the zero state), and no episode starts inside a sequence: a batch of sequences,
    padded to ``chunk_len``, goes through the RNN in one call.

    :param episode_starts: (n_steps, n_envs), 1 where step t is the first step of an episode
    :param chunk_len: the longest sequence (the truncated-BPTT length); must divide n_steps
    :return: the layout, sequences ordered by environment, then time
    """
    n_steps, n_envs = episode_starts.shape
    is_start = np.asarray(episode_starts, dtype=bool).T.copy()  # (n_envs, n_steps)
    is_start[:, ::chunk_len] = True  # chunk boundaries start sequences too
    env, time = np.nonzero(is_start)
    ends = np.append(time[1:], n_steps)
    ends[np.append(env[1:] != env[:-1], True)] = n_steps  # the last sequence of an env runs to the rollout's end
    lengths = ends - time
    offsets = np.arange(chunk_len)
    steps = time[:, None] + offsets[None, :]
    rows = np.where(offsets[None, :] < lengths[:, None], steps * n_envs + env[:, None], -1)
    episode_start = np.asarray(episode_starts, dtype=bool)[time, env]
    return SequenceLayout(rows, env, time // chunk_len, episode_start, lengths)


class _ChunkStorageMixin:
    """Recurrent states at chunk boundaries and the per-step extras; sequence minibatches over them."""

    buffer_size: int
    n_envs: int
    device: th.device
    actions: np.ndarray
    values: np.ndarray
    log_probs: np.ndarray
    returns: np.ndarray
    episode_starts: np.ndarray
    # provided by the concrete buffers below
    _flat_observations: Callable[[], np.ndarray | dict[str, np.ndarray]]

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        state_shape: tuple[int, int, int],
        n_state_tensors: int,
        n_heads: int,
        chunk_len: int,
        device: th.device | str = "auto",
        gae_lambda: float = 1,
        gamma: float = 0.99,
        n_envs: int = 1,
    ) -> None:
        # state_shape: (n_layers, n_envs, hidden); (0, n_envs, 0) for a feed-forward policy
        if buffer_size % chunk_len:
            raise ValueError(f"the rollout length ({buffer_size}) must be a multiple of chunk_len ({chunk_len})")
        self.state_shape = state_shape
        self.n_state_tensors = n_state_tensors
        self.n_heads = n_heads
        self.chunk_len = chunk_len
        super().__init__(buffer_size, observation_space, action_space, device, gae_lambda, gamma, n_envs)  # type: ignore[call-arg]

    def reset(self) -> None:
        super().reset()  # type: ignore[misc]
        n_layers, n_envs, hidden = self.state_shape
        # Sequences start from a stored state only at chunk boundaries: nothing else is stored
        shape = (self.buffer_size // self.chunk_len, self.n_state_tensors, n_layers, n_envs, hidden)
        self.pi_states = np.zeros(shape, dtype=np.float32)
        self.vf_states = np.zeros(shape, dtype=np.float32)
        self.risk_advantages = np.zeros((self.buffer_size, self.n_envs), dtype=np.float32)
        self.uncertainty = np.zeros((self.buffer_size, self.n_envs), dtype=np.float32)
        # The update's proximal policy; the behaviour policy's log-probabilities until the update says otherwise
        self.proximal_log_probs = np.zeros((self.buffer_size, self.n_envs), dtype=np.float32)
        self.bootstrap_weights = np.ones((self.n_heads, self.buffer_size, self.n_envs), dtype=np.float32)
        self.actor_weights = np.ones((self.buffer_size, self.n_envs), dtype=np.float32)
        self._static: dict[str, Any] | None = None

    def compute_returns_and_advantage(self, last_values: th.Tensor, dones: np.ndarray) -> None:
        super().compute_returns_and_advantage(last_values, dones)  # type: ignore[misc]
        self.proximal_log_probs[:] = self.log_probs
        self._static = None  # the returns changed

    def add_states(self, pos: int, rnn_states: RNNStates) -> None:
        """Store the recurrent states before step ``pos`` when ``pos`` starts a chunk."""
        if self.n_state_tensors == 0 or pos % self.chunk_len:
            return
        self.pi_states[pos // self.chunk_len] = np.stack([s.cpu().numpy() for s in rnn_states.pi])
        self.vf_states[pos // self.chunk_len] = np.stack([s.cpu().numpy() for s in rnn_states.vf])

    @property
    def layout(self) -> SequenceLayout:
        return self._static_arrays()["layout"]

    def get_sequences(
        self, batch_size: int | None = None, shuffle: bool = True, subsample: int = 1
    ) -> Generator[ChunkSamples, None, None]:
        """Yield minibatches of whole sequences holding about ``batch_size`` steps each (SB3's meaning of
        ``batch_size``); ``batch_size=None``: the whole rollout as one batch.

        :param subsample: keep one sequence in ``subsample`` (sequences ``0, k, 2k, ...`` in layout order)
        """
        static = self._static_arrays()
        layout: SequenceLayout = static["layout"]
        n_sequences = len(layout.lengths)
        # The global generator, as SB3's buffers: seeded by set_random_seed, so runs are reproducible
        order = np.random.permutation(n_sequences) if shuffle else np.arange(n_sequences)  # noqa: NPY002
        order = order[::subsample] if subsample > 1 else order
        if batch_size is None:
            bounds = [0, len(order)]
        else:
            # Cut where the running number of steps passes a multiple of batch_size
            steps = np.cumsum(layout.lengths[order])
            cuts = np.searchsorted(steps, np.arange(batch_size, int(steps[-1]), batch_size), side="left") + 1
            bounds = [0, *sorted(set(int(c) for c in cuts if 0 < c < len(order))), len(order)]
        # What the update writes between passes (risk advantages, uncertainty, bootstrap masks) is read fresh
        fresh = {
            "advantages": self.risk_advantages.reshape(-1),
            "uncertainty": self.uncertainty.reshape(-1),
            "proximal_log_prob": self.proximal_log_probs.reshape(-1),
            "actor_weight": self.actor_weights.reshape(-1),
        }
        boot = self.bootstrap_weights.reshape(self.n_heads, -1)
        for begin, end in zip(bounds[:-1], bounds[1:], strict=True):
            yield self._sequence_samples(order[begin:end], static, fresh, boot)

    def _static_arrays(self) -> dict[str, Any]:
        """The flat views and the layout of what the rollout recorded, built once per rollout: the update asks for
        sequences many times (every epoch of actor and critic, every KL check)."""
        if self._static is not None:
            return self._static
        n = self.buffer_size * self.n_envs
        self._static = {
            "layout": sequence_layout(self.episode_starts, self.chunk_len),
            "obs": self._flat_observations(),
            "actions": self.actions.reshape(n, *self.actions.shape[2:]),
            "old_values": self.values.reshape(n),
            "old_log_prob": self.log_probs.reshape(n),
            "returns": self.returns.reshape(n),
        }
        return self._static

    def _sequence_samples(
        self, idx: np.ndarray, static: dict[str, Any], fresh: dict[str, np.ndarray], boot: np.ndarray
    ) -> ChunkSamples:
        layout: SequenceLayout = static["layout"]
        padded = layout.rows[idx]
        mask = padded >= 0
        rows = padded[mask]  # sequence after sequence, time order inside each

        def take(a: np.ndarray) -> th.Tensor:
            return th.as_tensor(a[rows], device=self.device)

        obs = static["obs"]
        obs_t: th.Tensor | TensorDict = {k: take(v) for k, v in obs.items()} if isinstance(obs, dict) else take(obs)
        keep = (~layout.starts_episode[idx]).astype(np.float32)[None, :, None]  # zero state at episode starts

        def states(stored: np.ndarray) -> tuple[th.Tensor, ...]:
            if self.n_state_tensors == 0:
                return ()
            # stored: (n_chunks, n_state, n_layers, n_envs, hidden) -> per tensor (n_layers, B, hidden)
            sel = stored[layout.chunk[idx], :, :, layout.env[idx]]  # (B, n_state, n_layers, hidden)
            return tuple(
                th.as_tensor(np.ascontiguousarray(sel[:, i].transpose(1, 0, 2)) * keep, device=self.device)
                for i in range(self.n_state_tensors)
            )

        return ChunkSamples(
            observations=obs_t,
            actions=take(static["actions"]),
            old_values=take(static["old_values"]),
            old_log_prob=take(static["old_log_prob"]),
            proximal_log_prob=take(fresh["proximal_log_prob"]),
            advantages=take(fresh["advantages"]),
            returns=take(static["returns"]),
            uncertainty=take(fresh["uncertainty"]),
            actor_weight=take(fresh["actor_weight"]),
            bootstrap_weights=th.as_tensor(boot[:, rows], device=self.device),
            rnn_states=RNNStates(states(self.pi_states), states(self.vf_states)),
            sequence_mask=th.as_tensor(mask, device=self.device),
            flat_index=th.as_tensor(rows, device=self.device),
        )


class ChunkedRolloutBuffer(_ChunkStorageMixin, RolloutBuffer):
    """SB3's ``RolloutBuffer`` (GAE as in PPO) with recurrent states and chunked minibatches.

    :param state_shape: (n_layers, n_envs, hidden) of one recurrent state tensor, or (0, n_envs, 0)
    :param n_state_tensors: 2 for an LSTM, 1 for a GRU, 0 for a feed-forward policy
    :param n_heads: number of ensemble heads (for the bootstrap weights)
    :param chunk_len: the longest training sequence; recurrent states are stored every ``chunk_len`` steps
    """

    def _flat_observations(self) -> np.ndarray:
        return self.observations.reshape(self.buffer_size * self.n_envs, *self.observations.shape[2:])


class ChunkedDictRolloutBuffer(_ChunkStorageMixin, DictRolloutBuffer):
    """Dict-observation twin of :class:`ChunkedRolloutBuffer`."""

    def _flat_observations(self) -> dict[str, np.ndarray]:
        n = self.buffer_size * self.n_envs
        return {k: v.reshape(n, *v.shape[2:]) for k, v in self.observations.items()}  # type: ignore[union-attr]
