"""Rollout buffers that hand out fixed-length chunks of time (truncated BPTT) with the recurrent states
stored during the rollout, plus the per-step quantities the risk-aware update needs."""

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
    observations: th.Tensor | TensorDict  # (n_chunks * chunk_len, ...)
    actions: th.Tensor
    old_values: th.Tensor
    old_log_prob: th.Tensor
    advantages: th.Tensor  # risk-adjusted advantages (Eq. 1)
    returns: th.Tensor
    uncertainty: th.Tensor  # clamped ensemble variance per step (Eq. 2)
    bootstrap_weights: th.Tensor  # (M, n_chunks * chunk_len)
    rnn_states: RNNStates  # state before the first step of each chunk, (n_layers, n_chunks, hidden)
    episode_starts: th.Tensor  # (n_chunks, chunk_len)
    flat_index: th.Tensor  # (n_chunks * chunk_len,) index into the (n_steps * n_envs) flattening (time-major)


def to_chunks(array: np.ndarray, chunk_len: int) -> np.ndarray:
    """(n_steps, n_envs, ...) -> (n_envs * n_steps / chunk_len, chunk_len, ...), env-major then time."""
    n_steps, n_envs = array.shape[:2]
    out = array.reshape(n_steps // chunk_len, chunk_len, n_envs, *array.shape[2:])
    out = np.moveaxis(out, 2, 0)  # (n_envs, n_chunks_per_env, chunk_len, ...)
    return out.reshape(n_envs * (n_steps // chunk_len), chunk_len, *array.shape[2:])


class _ChunkStorageMixin:
    """Recurrent states per step and the per-step extras; chunk generation over them."""

    buffer_size: int
    n_envs: int
    device: th.device
    actions: np.ndarray
    values: np.ndarray
    log_probs: np.ndarray
    returns: np.ndarray
    episode_starts: np.ndarray
    # provided by the concrete buffers below
    _chunked_observations: Callable[[int], np.ndarray | dict[str, np.ndarray]]

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        state_shape: tuple[int, int, int],
        n_state_tensors: int,
        n_heads: int,
        device: th.device | str = "auto",
        gae_lambda: float = 1,
        gamma: float = 0.99,
        n_envs: int = 1,
    ) -> None:
        # state_shape: (n_layers, n_envs, hidden); (0, n_envs, 0) for a feed-forward policy
        self.state_shape = state_shape
        self.n_state_tensors = n_state_tensors
        self.n_heads = n_heads
        super().__init__(buffer_size, observation_space, action_space, device, gae_lambda, gamma, n_envs)  # type: ignore[call-arg]

    def reset(self) -> None:
        super().reset()  # type: ignore[misc]
        n_layers, n_envs, hidden = self.state_shape
        shape = (self.buffer_size, self.n_state_tensors, n_layers, n_envs, hidden)
        self.pi_states = np.zeros(shape, dtype=np.float32)
        self.vf_states = np.zeros(shape, dtype=np.float32)
        self.risk_advantages = np.zeros((self.buffer_size, self.n_envs), dtype=np.float32)
        self.uncertainty = np.zeros((self.buffer_size, self.n_envs), dtype=np.float32)
        self.bootstrap_weights = np.ones((self.n_heads, self.buffer_size, self.n_envs), dtype=np.float32)
        self._static_chunks: tuple[int, dict[str, Any]] | None = None

    def compute_returns_and_advantage(self, last_values: th.Tensor, dones: np.ndarray) -> None:
        super().compute_returns_and_advantage(last_values, dones)  # type: ignore[misc]
        self._static_chunks = None  # the returns changed

    def add_states(self, pos: int, rnn_states: RNNStates) -> None:
        if self.n_state_tensors == 0:
            return
        self.pi_states[pos] = np.stack([s.cpu().numpy() for s in rnn_states.pi])
        self.vf_states[pos] = np.stack([s.cpu().numpy() for s in rnn_states.vf])

    def chunk_count(self, chunk_len: int) -> int:
        return self.n_envs * (self.buffer_size // chunk_len)

    def get_chunks(
        self, chunk_len: int, batch_size: int | None = None, shuffle: bool = True
    ) -> Generator[ChunkSamples, None, None]:
        """Yield minibatches of ``batch_size`` steps (``batch_size // chunk_len`` whole chunks).

        With ``batch_size=None`` the whole rollout comes as one batch.
        """
        n_chunks = self.chunk_count(chunk_len)
        per_batch = n_chunks if batch_size is None else max(1, batch_size // chunk_len)
        # The global generator, as SB3's buffers: seeded by set_random_seed, so runs are reproducible
        order = np.random.permutation(n_chunks) if shuffle else np.arange(n_chunks)  # noqa: NPY002
        static = self._chunked_rollout(chunk_len)
        # What the update writes between passes (risk advantages, uncertainty, bootstrap masks) is re-chunked
        arrays = {
            **static["arrays"],
            "advantages": to_chunks(self.risk_advantages, chunk_len),
            "uncertainty": to_chunks(self.uncertainty, chunk_len),
        }
        boot = np.stack([to_chunks(w, chunk_len) for w in self.bootstrap_weights])  # (M, n_chunks, L)
        for start in range(0, n_chunks, per_batch):
            idx = order[start : start + per_batch]
            yield self._chunk_samples(idx, static["obs"], arrays, boot, static["pi0"], static["vf0"])

    def _chunked_rollout(self, chunk_len: int) -> dict[str, Any]:
        """The chunked layout of what the rollout recorded, built once per rollout (per ``chunk_len``): the update
        asks for chunks many times (every epoch of actor and critic, every KL check)."""
        if self._static_chunks is not None and self._static_chunks[0] == chunk_len:
            return self._static_chunks[1]
        flat_index = np.arange(self.buffer_size * self.n_envs).reshape(self.buffer_size, self.n_envs)
        static: dict[str, Any] = {
            "obs": self._chunked_observations(chunk_len),
            "arrays": {
                "actions": to_chunks(self.actions, chunk_len),
                "old_values": to_chunks(self.values, chunk_len),
                "old_log_prob": to_chunks(self.log_probs, chunk_len),
                "returns": to_chunks(self.returns, chunk_len),
                "episode_starts": to_chunks(self.episode_starts, chunk_len),
                "flat_index": to_chunks(flat_index, chunk_len),
            },
            "pi0": None,
            "vf0": None,
        }
        if self.n_state_tensors:
            # States at the first step of each chunk: (n_chunks, n_state_tensors, n_layers, hidden)
            static["pi0"] = to_chunks(np.moveaxis(self.pi_states, 3, 1), chunk_len)[:, 0]
            static["vf0"] = to_chunks(np.moveaxis(self.vf_states, 3, 1), chunk_len)[:, 0]
        self._static_chunks = (chunk_len, static)
        return static

    def _chunk_samples(
        self,
        idx: np.ndarray,
        obs: np.ndarray | dict[str, np.ndarray],
        arrays: dict[str, np.ndarray],
        boot: np.ndarray,
        pi0: np.ndarray | None,
        vf0: np.ndarray | None,
    ) -> ChunkSamples:
        def flat(a: np.ndarray) -> th.Tensor:
            sel = a[idx]
            return th.as_tensor(sel.reshape(sel.shape[0] * sel.shape[1], *sel.shape[2:]), device=self.device)

        if isinstance(obs, dict):
            obs_t: th.Tensor | TensorDict = {k: flat(v) for k, v in obs.items()}
        else:
            obs_t = flat(obs)

        def states(arr: np.ndarray | None) -> tuple[th.Tensor, ...]:
            if arr is None:
                return ()
            sel = th.as_tensor(arr[idx], device=self.device)  # (B, n_state, n_layers, hidden)
            return tuple(sel[:, i].transpose(0, 1).contiguous() for i in range(sel.shape[1]))

        b = boot[:, idx]
        return ChunkSamples(
            observations=obs_t,
            actions=flat(arrays["actions"]),
            old_values=flat(arrays["old_values"]),
            old_log_prob=flat(arrays["old_log_prob"]),
            advantages=flat(arrays["advantages"]),
            returns=flat(arrays["returns"]),
            uncertainty=flat(arrays["uncertainty"]),
            bootstrap_weights=th.as_tensor(b.reshape(b.shape[0], -1), device=self.device),
            rnn_states=RNNStates(states(pi0), states(vf0)),
            episode_starts=th.as_tensor(arrays["episode_starts"][idx], device=self.device),
            flat_index=flat(arrays["flat_index"]),
        )


class ChunkedRolloutBuffer(_ChunkStorageMixin, RolloutBuffer):
    """SB3's ``RolloutBuffer`` (GAE as in PPO) with recurrent states and chunked minibatches.

    :param state_shape: (n_layers, n_envs, hidden) of one recurrent state tensor, or (0, n_envs, 0)
    :param n_state_tensors: 2 for an LSTM, 1 for a GRU, 0 for a feed-forward policy
    :param n_heads: number of ensemble heads (for the bootstrap weights)
    """

    def _chunked_observations(self, chunk_len: int) -> np.ndarray:
        return to_chunks(self.observations, chunk_len)


class ChunkedDictRolloutBuffer(_ChunkStorageMixin, DictRolloutBuffer):
    """Dict-observation twin of :class:`ChunkedRolloutBuffer`."""

    def _chunked_observations(self, chunk_len: int) -> dict[str, np.ndarray]:
        return {k: to_chunks(v, chunk_len) for k, v in self.observations.items()}  # type: ignore[union-attr]
