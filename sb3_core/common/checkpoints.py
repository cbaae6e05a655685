"""Run checkpoints that survive a crash, and resuming from the newest one that loads.

A run checkpoint is a folder ``checkpoint_<num_timesteps>`` written at an iteration boundary (between an
update and the next rollout). It holds everything continuation needs:

- ``model.zip``: the model (``model.save``): parameters and optimiser states (actor, critic and ensemble), counters,
  CORE's gate window, pivot, committed policy, matched seeds and ``gate_rng``, ``_last_obs``,
  ``_last_episode_starts``, ``ep_info_buffer``;
- ``run_state.pkl``: the random states (torch, numpy's global generator, python's ``random``, the action and
  observation spaces' generators), gSDE's exploration matrices, the recurrent states of the rollout in progress
  (with CORE's paired gate, the incumbent's and a frozen candidate's as well) and, where it can be pickled, the
  training environment itself
  (the sub-environments of a ``DummyVecEnv``, mid-episode, and the state of every ``VecEnvWrapper`` around it);
- ``vecnormalize.pkl``: the ``VecNormalize`` statistics, when the model has one (SB3's own format);
- ``manifest.json``: the size and SHA-256 of each file, so a damaged checkpoint is recognised before loading.

The folder is written under a temporary name and renamed when complete, so a kill leaves either the whole
checkpoint or none. Any on-policy algorithm of SB3 can be checkpointed: CORE, PPO-CVaR and TRPO-U, SB3's PPO and
A2C, sb3-contrib's RecurrentPPO (whose ``load`` would reset its LSTM states to zeros, and whose rollouts, as
SB3's, draw their gSDE noise before the checkpoint is written: the resumed rollout reuses that draw).

Continuing from a checkpoint equals the uninterrupted run, on CPU with the same seed, when
the environment state was saved; MuJoCo-backed environments (MetaWorld) and ``SubprocVecEnv`` workers are not
pickled: their episodes restart at the resume (seeded from the run's seed and the step count).
"""

from __future__ import annotations

import hashlib
import json
import os
import pathlib
import pickle
import random
import re
import shutil
import warnings
from collections.abc import Callable
from typing import Any, TypeVar

import cloudpickle
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
from stable_baselines3.common.type_aliases import GymEnv
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecEnvWrapper

from sb3_core.common.base import CheckpointError, RiskAwareOnPolicyAlgorithm

__all__ = [
    "CheckpointWarning",
    "RunCheckpointCallback",
    "latest_good_checkpoint",
    "list_checkpoints",
    "load_checkpoint",
    "resume",
    "save_checkpoint",
]

SelfModel = TypeVar("SelfModel", bound=OnPolicyAlgorithm)

MODEL_FILE = "model.zip"
RUN_STATE_FILE = "run_state.pkl"
VEC_NORMALIZE_FILE = "vecnormalize.pkl"
MANIFEST_FILE = "manifest.json"
_FORMAT = 1
_CHECKPOINT_NAME = re.compile(r"^checkpoint_(\d+)$")
_TEMPORARY_NAME = re.compile(r"^\.checkpoint_\d+\..*\.tmp$")


class CheckpointWarning(UserWarning):
    """A damaged checkpoint was skipped, or a resume cannot restore the environment mid-episode."""


# ---------------------------------------------------------------------------------------------------------------------
# What is saved beside the model
# ---------------------------------------------------------------------------------------------------------------------


def _space_rng_state(space: spaces.Space | None) -> dict[str, Any] | None:
    generator = getattr(space, "_np_random", None)
    return None if generator is None else generator.bit_generator.state


def _set_space_rng_state(space: spaces.Space | None, state: dict[str, Any] | None) -> None:
    if space is None or state is None:
        return
    space.np_random.bit_generator.state = state


def _env_chain(env: VecEnv) -> tuple[list[VecEnvWrapper], VecEnv]:
    """The VecEnv wrappers from the outside in, and the VecEnv they wrap."""
    layers = []
    while isinstance(env, VecEnvWrapper):
        layers.append(env)
        env = env.venv
    return layers, env


def _is_mujoco(env: Any) -> bool:
    unwrapped = getattr(env, "unwrapped", env)
    module = type(unwrapped).__module__
    model = getattr(unwrapped, "model", None)
    return module.startswith(("gymnasium.envs.mujoco", "metaworld")) or type(model).__module__.startswith("mujoco")


def _snapshot_env(env: VecEnv | None) -> tuple[dict[str, Any] | None, str]:
    """The pickled state of the training env, or None and why it cannot be saved."""
    if env is None:
        return None, "the model has no environment"
    layers, base = _env_chain(env)
    if not isinstance(base, DummyVecEnv):
        return None, f"{type(base).__name__} workers cannot be pickled (only DummyVecEnv's envs can)"
    if any(_is_mujoco(sub_env) for sub_env in base.envs):
        # MjModel / MjData state is not pickled reliably, and the physics wrapper edits the model in place
        return None, "MuJoCo-backed environments are not pickled"
    try:
        wrappers = [
            (type(layer).__name__, cloudpickle.dumps({k: v for k, v in vars(layer).items() if k not in _LAYER_SKIP}))
            for layer in layers
        ]
        envs = cloudpickle.dumps(base.envs)
    except Exception as error:  # whatever a user's env holds (files, sockets, renderers)
        return None, f"the environment cannot be pickled ({type(error).__name__}: {error})"
    return {"wrappers": wrappers, "base": type(base).__name__, "num_envs": base.num_envs, "envs": envs}, ""


# Attributes of a VecEnvWrapper that link it to its env (restored from the env given to resume)
_LAYER_SKIP = ("venv", "class_attributes")


def _restore_env(env: VecEnv, snapshot: dict[str, Any]) -> None:
    layers, base = _env_chain(env)
    saved_chain = [name for name, _ in snapshot["wrappers"]] + [snapshot["base"]]
    given_chain = [type(layer).__name__ for layer in layers] + [type(base).__name__]
    if saved_chain != given_chain:
        raise ValueError(
            f"the checkpoint's environment was {' -> '.join(saved_chain)}, the env given is {' -> '.join(given_chain)}:"
            " pass an env built the same way (same VecEnv class and wrappers, e.g. VecNormalize)"
        )
    if base.num_envs != snapshot["num_envs"]:
        raise ValueError(f"the checkpoint has {snapshot['num_envs']} envs, the env given has {base.num_envs}")
    assert isinstance(base, DummyVecEnv)
    for layer, (_, blob) in zip(layers, snapshot["wrappers"], strict=True):
        layer.__dict__.update(cloudpickle.loads(blob))
    restored = cloudpickle.loads(snapshot["envs"])
    for old in base.envs:
        old.close()
    base.envs[:] = restored


def _recurrent_states_name(model: OnPolicyAlgorithm) -> str | None:
    """The attribute holding the recurrent states of the rollout in progress: sb3_core's ``_last_rnn_states``,
    sb3-contrib RecurrentPPO's ``_last_lstm_states``, or None for a feed-forward policy."""
    for name in ("_last_rnn_states", "_last_lstm_states"):
        if hasattr(model, name):
            return name
    return None


def _map_states(states: Any, fn: Callable[[th.Tensor], th.Tensor]) -> Any:
    """``fn`` applied to every tensor of recurrent states (sb3_core's or sb3-contrib's ``RNNStates``: a named tuple
    of per-network tuples), keeping their type."""
    return type(states)(*(tuple(fn(s) for s in part) for part in states))


_SDE_NOISE = ("exploration_mat", "exploration_matrices")


def _drawn_sde_noise(model: OnPolicyAlgorithm) -> dict[str, th.Tensor] | None:
    """gSDE's exploration matrices the rollout about to start has already drawn: with SB3's and sb3-contrib's
    ``collect_rollouts`` (see :func:`_reuse_noise_once`); None without gSDE and for sb3_core's algorithms."""
    if not getattr(model, "use_sde", False) or isinstance(model, RiskAwareOnPolicyAlgorithm):
        return None
    dist = model.policy.action_dist
    return {name: getattr(dist, name).cpu().clone() for name in _SDE_NOISE if hasattr(dist, name)}


def _reuse_noise_once(model: OnPolicyAlgorithm, noise: dict[str, th.Tensor]) -> None:
    """Make the policy's next ``reset_noise`` put back the saved matrices instead of drawing new ones.

    SB3's and sb3-contrib's ``collect_rollouts`` draw the rollout's gSDE noise before ``on_rollout_start``, where
    the checkpoint is written: the random state saved is the one after that draw, so the resumed rollout must
    reuse the draw, not make it again. (sb3_core's algorithms call ``on_rollout_start`` first.)
    """
    policy = model.policy

    def reset_noise(n_envs: int = 1) -> None:
        del policy.reset_noise  # the class's own from the next call on
        for name, value in noise.items():
            setattr(policy.action_dist, name, value.to(model.device))

    policy.reset_noise = reset_noise  # type: ignore[method-assign]


def capture_run_state(model: OnPolicyAlgorithm) -> dict[str, Any]:
    """What ``model.save`` does not hold and continuation needs (see the module docstring)."""
    env_snapshot, env_reason = _snapshot_env(model.env)
    rnn_name = _recurrent_states_name(model)
    rnn = None if rnn_name is None else getattr(model, rnn_name)
    acting = getattr(model, "_acting_pi_states", None)
    vec_normalize = model.get_vec_normalize_env()
    return {
        "format": _FORMAT,
        "num_timesteps": int(model.num_timesteps),
        "torch_rng": th.get_rng_state(),
        "cuda_rng": th.cuda.get_rng_state_all() if th.cuda.is_available() else None,
        "numpy_rng": np.random.get_state(),  # noqa: NPY002  (SB3 seeds the legacy global generator)
        "python_rng": random.getstate(),
        "model_action_space_rng": _space_rng_state(model.action_space),
        "model_observation_space_rng": _space_rng_state(model.observation_space),
        "env_action_space_rng": _space_rng_state(model.env.action_space if model.env is not None else None),
        "env_observation_space_rng": _space_rng_state(model.env.observation_space if model.env is not None else None),
        "rnn_states": None if rnn is None else _map_states(rnn, lambda s: s.cpu().clone()),
        # CORE's paired gate: the actor states of the envs the incumbent or a frozen candidate acts in
        "acting_pi_states": None if acting is None else tuple(s.cpu().clone() for s in acting),
        "env": env_snapshot,
        "env_reason": env_reason,
        # VecNormalize's running discounted returns are not in its pickle (SB3 drops them)
        "vec_normalize_returns": None if vec_normalize is None else np.copy(vec_normalize.returns),
        "sde_noise": _drawn_sde_noise(model),
    }


def restore_run_state(model: OnPolicyAlgorithm, state: dict[str, Any], source: str = "") -> None:
    """Put a :func:`capture_run_state` back on a model loaded from the same checkpoint, with its env set."""
    if state.get("format") != _FORMAT:
        raise CheckpointError(f"{source}: unknown run-state format {state.get('format')!r}")
    exact = state["env"] is not None and model.env is not None
    rnn_name = _recurrent_states_name(model)
    if exact:
        assert model.env is not None
        _restore_env(model.env, state["env"])
        if state["rnn_states"] is not None and rnn_name is not None:
            setattr(model, rnn_name, _map_states(state["rnn_states"], lambda s: s.to(model.device)))
        if state.get("acting_pi_states") is not None:  # absent from checkpoints written before it existed
            model._acting_pi_states = tuple(s.to(model.device) for s in state["acting_pi_states"])  # type: ignore[attr-defined]
    else:
        warnings.warn(
            f"{source}: the environment was not saved ({state['env_reason']}); its episodes restart at the resume, "
            "so the continued run is not bit-identical to an uninterrupted one",
            CheckpointWarning,
            stacklevel=3,
        )
        # SB3's _setup_learn resets the env when _last_obs is None; the recurrent states restart with it
        model._last_obs = None  # type: ignore[assignment]
        if rnn_name == "_last_rnn_states":
            model._last_rnn_states = None  # type: ignore[attr-defined]
        elif rnn_name is not None:
            # RecurrentPPO has no "none yet": zeros, as its episode starts would make them
            setattr(model, rnn_name, _map_states(getattr(model, rnn_name), th.zeros_like))
        if hasattr(model, "_acting_pi_states"):
            model._acting_pi_states = None  # type: ignore[attr-defined]
        if model.env is not None and model.seed is not None:
            # Fresh, reproducible episodes: not the run's first ones again
            model.env.seed(int(model.seed) + int(model.num_timesteps))
    if state.get("sde_noise"):
        _reuse_noise_once(model, state["sde_noise"])
    vec_normalize = model.get_vec_normalize_env()
    if vec_normalize is not None and state["vec_normalize_returns"] is not None and exact:
        vec_normalize.returns = np.copy(state["vec_normalize_returns"])
    # Last: loading rebuilt the networks and re-seeded every generator
    th.set_rng_state(state["torch_rng"])
    if state["cuda_rng"] is not None and th.cuda.is_available():
        th.cuda.set_rng_state_all(state["cuda_rng"])
    np.random.set_state(state["numpy_rng"])  # noqa: NPY002
    random.setstate(state["python_rng"])
    _set_space_rng_state(model.action_space, state["model_action_space_rng"])
    _set_space_rng_state(model.observation_space, state["model_observation_space_rng"])
    if model.env is not None:
        _set_space_rng_state(model.env.action_space, state["env_action_space_rng"])
        _set_space_rng_state(model.env.observation_space, state["env_observation_space_rng"])


# ---------------------------------------------------------------------------------------------------------------------
# Writing and finding checkpoints
# ---------------------------------------------------------------------------------------------------------------------


def _fsync_path(path: pathlib.Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _sha256(path: pathlib.Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def checkpoint_name(num_timesteps: int) -> str:
    return f"checkpoint_{int(num_timesteps):012d}"


def checkpoint_timesteps(path: str | os.PathLike[str]) -> int | None:
    """The ``num_timesteps`` of a checkpoint folder's name (``checkpoint_<num_timesteps>``); None for another name."""
    match = _CHECKPOINT_NAME.match(pathlib.Path(path).name)
    return int(match.group(1)) if match else None


def save_checkpoint(model: OnPolicyAlgorithm, folder: str | os.PathLike[str]) -> pathlib.Path:
    """Write a run checkpoint of ``model`` at its current step into ``folder``, atomically.

    Call it at an iteration boundary (as :class:`RunCheckpointCallback` does). A good checkpoint of the same
    step is kept as it is (the same state); a damaged one is replaced.

    :param model: the model, with its training env
    :param folder: the run's checkpoint folder (created)
    :return: the checkpoint's folder
    """
    root = pathlib.Path(folder)
    root.mkdir(parents=True, exist_ok=True)
    final = root / checkpoint_name(model.num_timesteps)
    if final.exists():
        if verify_checkpoint(final) is None:
            return final
        shutil.rmtree(final)
    tmp = root / f".{final.name}.{os.getpid()}.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    try:
        model.save(tmp / MODEL_FILE)
        vec_normalize = model.get_vec_normalize_env()
        if vec_normalize is not None:
            vec_normalize.save(os.fspath(tmp / VEC_NORMALIZE_FILE))
        with open(tmp / RUN_STATE_FILE, "wb") as fh:
            cloudpickle.dump(capture_run_state(model), fh)
        files = sorted(p.name for p in tmp.iterdir())
        manifest = {
            "format": _FORMAT,
            "algorithm": type(model).__name__,
            "num_timesteps": int(model.num_timesteps),
            "files": {name: {"size": (tmp / name).stat().st_size, "sha256": _sha256(tmp / name)} for name in files},
        }
        with open(tmp / MANIFEST_FILE, "w", encoding="utf-8") as fh:
            json.dump(manifest, fh, indent=1)
        for name in [*files, MANIFEST_FILE]:
            _fsync_path(tmp / name)
        _fsync_path(tmp)
        os.replace(tmp, final)
        _fsync_path(root)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return final


def list_checkpoints(folder: str | os.PathLike[str]) -> list[pathlib.Path]:
    """The run checkpoints in ``folder``, newest (largest step count) first."""
    root = pathlib.Path(folder)
    if not root.is_dir():
        return []
    found = [(steps, p) for p in root.iterdir() if p.is_dir() and (steps := checkpoint_timesteps(p)) is not None]
    return [p for _, p in sorted(found, reverse=True)]


def verify_checkpoint(path: str | os.PathLike[str]) -> str | None:
    """None if every file of the checkpoint is there with its recorded size and SHA-256, else what is wrong."""
    path = pathlib.Path(path)
    try:
        with open(path / MANIFEST_FILE, encoding="utf-8") as fh:
            manifest = json.load(fh)
        files = manifest["files"]
    except (OSError, ValueError, KeyError, TypeError) as error:
        return f"{path / MANIFEST_FILE}: missing or unreadable ({type(error).__name__}: {error})"
    for name in (MODEL_FILE, RUN_STATE_FILE):
        if name not in files:
            return f"{path / MANIFEST_FILE}: does not list {name}"
    for name, expected in files.items():
        file = path / name
        if not file.is_file():
            return f"{file}: missing"
        if file.stat().st_size != expected["size"] or _sha256(file) != expected["sha256"]:
            return f"{file}: truncated or corrupted (size or SHA-256 differs from the manifest)"
    return None


def latest_good_checkpoint(folder: str | os.PathLike[str]) -> pathlib.Path | None:
    """The newest checkpoint in ``folder`` whose files are intact; a warning names each damaged one skipped.

    :return: its path, or None when there is none
    """
    for path in list_checkpoints(folder):
        problem = verify_checkpoint(path)
        if problem is None:
            return path
        warnings.warn(f"skipping damaged checkpoint {path}: {problem}", CheckpointWarning, stacklevel=2)
    return None


def load_checkpoint(
    cls: type[SelfModel],
    path: str | os.PathLike[str],
    env: GymEnv,
    device: th.device | str = "auto",
    **load_kwargs: Any,
) -> SelfModel:
    """Load one run checkpoint onto ``env``, ready to continue with ``learn(..., reset_num_timesteps=False)``.

    :param cls: the algorithm class (an SB3 on-policy algorithm: CORE, PPOCVaR, TRPOU, PPO, RecurrentPPO, ...)
    :param path: the checkpoint's folder
    :param env: the training environment, built as for the original run (same VecEnv class and wrappers); its
        state is replaced by the saved one where that was saved
    :param device: torch device
    :param load_kwargs: passed to ``cls.load``
    :raise CheckpointError: the checkpoint is damaged (the message names the file)
    """
    path = pathlib.Path(path)
    problem = verify_checkpoint(path)
    if problem is not None:
        raise CheckpointError(f"cannot load checkpoint {path}: {problem}")
    try:
        with open(path / RUN_STATE_FILE, "rb") as fh:
            state = pickle.load(fh)
    except Exception as error:  # a file that passed the checksum but does not unpickle (another version)
        raise CheckpointError(f"cannot read {path / RUN_STATE_FILE}: {type(error).__name__}: {error}") from error
    model = cls.load(path / MODEL_FILE, env=env, device=device, force_reset=False, **load_kwargs)
    if model.env is not None and model.env.num_envs != len(np.asarray(model._last_episode_starts)):
        raise ValueError(
            f"{path} was saved with {len(np.asarray(model._last_episode_starts))} envs, the env given has "
            f"{model.env.num_envs}: resume with the same number of envs"
        )
    vec_normalize = model.get_vec_normalize_env()
    if (path / VEC_NORMALIZE_FILE).exists() and vec_normalize is None:
        raise ValueError(
            f"{path} was saved with VecNormalize statistics: wrap the env in VecNormalize as in the original run"
        )
    if vec_normalize is not None and (path / VEC_NORMALIZE_FILE).exists() and state["env"] is None:
        # Without an env snapshot the statistics come from SB3's own file
        with open(path / VEC_NORMALIZE_FILE, "rb") as fh:
            saved = pickle.load(fh)
        for name in ("obs_rms", "ret_rms", "clip_obs", "clip_reward", "gamma", "epsilon", "norm_obs", "norm_reward"):
            setattr(vec_normalize, name, getattr(saved, name))
    restore_run_state(model, state, source=os.fspath(path))
    return model


def resume(
    cls: type[SelfModel],
    folder: str | os.PathLike[str],
    env: GymEnv,
    device: th.device | str = "auto",
    **load_kwargs: Any,
) -> SelfModel:
    """Load the newest run checkpoint of ``folder`` that loads, falling back past damaged ones (a warning names
    each file skipped). Continue with::

        model = resume(CORE, "runs/ckpt", env)
        model.learn(total_timesteps - model.num_timesteps, callback=..., reset_num_timesteps=False)

    :param cls: the algorithm class (an SB3 on-policy algorithm: CORE, PPOCVaR, TRPOU, PPO, RecurrentPPO, ...)
    :param folder: the folder of :class:`RunCheckpointCallback`, or one checkpoint's folder
    :param env: the training environment, built as for the original run
    :param device: torch device
    :param load_kwargs: passed to ``cls.load``
    :raise CheckpointError: no checkpoint in the folder loads
    """
    folder = pathlib.Path(folder)
    candidates = [folder] if _CHECKPOINT_NAME.match(folder.name) else list_checkpoints(folder)
    skipped = []
    for path in candidates:
        try:
            model = load_checkpoint(cls, path, env, device=device, **load_kwargs)
        except CheckpointError as error:
            skipped.append(str(error))
            warnings.warn(f"skipping damaged checkpoint: {error}", CheckpointWarning, stacklevel=2)
            continue
        if skipped:
            warnings.warn(f"resuming from the older checkpoint {path}", CheckpointWarning, stacklevel=2)
        return model
    detail = "".join(f"\n  {s}" for s in skipped) if skipped else " (none found)"
    raise CheckpointError(f"no loadable checkpoint in {folder}{detail}")


# ---------------------------------------------------------------------------------------------------------------------
# The callback
# ---------------------------------------------------------------------------------------------------------------------


class RunCheckpointCallback(BaseCallback):
    """Save a run checkpoint (:func:`save_checkpoint`) every ``save_freq`` iterations and when training ends.

    Checkpoints are taken at iteration boundaries: after an update, before the next rollout starts, the only
    point where the state is small (no half-collected rollout). Resume with :func:`resume`.

    :param folder: the run's checkpoint folder
    :param save_freq: save every ``save_freq`` iterations (rollout + update)
    :param keep: keep the newest ``keep`` checkpoints (None: all); older ones are deleted after each save
    :param verbose: 1 prints the path of each checkpoint
    """

    def __init__(
        self, folder: str | os.PathLike[str], save_freq: int = 1, keep: int | None = None, verbose: int = 0
    ) -> None:
        super().__init__(verbose)
        if save_freq < 1:
            raise ValueError(f"save_freq must be >= 1, got {save_freq}")
        if keep is not None and keep < 1:
            raise ValueError(f"keep must be >= 1 or None, got {keep}")
        self.folder = pathlib.Path(folder)
        self.save_freq = save_freq
        self.keep = keep
        self._iterations = 0
        self._unsaved = False
        self._in_rollout = False

    def _on_training_start(self) -> None:
        self._in_rollout = False
        self.folder.mkdir(parents=True, exist_ok=True)
        # Half-written checkpoints of a killed run
        for path in self.folder.iterdir():
            if _TEMPORARY_NAME.match(path.name):
                shutil.rmtree(path, ignore_errors=True)

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        self._iterations += 1
        self._unsaved = True
        self._in_rollout = False

    def _on_rollout_start(self) -> None:
        # The previous iteration's update is done and the next rollout has not started
        if self._unsaved and self._iterations % self.save_freq == 0:
            self._save()
        self._in_rollout = True

    def _on_training_end(self) -> None:
        # Not after a stop half-way through a rollout: that state (env moved on, recurrent states not) is no
        # iteration boundary
        if self._unsaved and not self._in_rollout:
            self._save()

    def _save(self) -> None:
        assert isinstance(self.model, OnPolicyAlgorithm)
        path = save_checkpoint(self.model, self.folder)
        self._unsaved = False
        if self.verbose >= 1:
            print(f"Saved checkpoint {path}")
        if self.keep is not None:
            for old in list_checkpoints(self.folder)[self.keep :]:
                shutil.rmtree(old, ignore_errors=True)
