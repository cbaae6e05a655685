"""What stands between the algorithms and the training VecEnv: dead SubprocVecEnv workers become one clear
error instead of a hang, and NaN or infinite env output is found and named (env index, what was non-finite)."""

from __future__ import annotations

import multiprocessing.connection
import time
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import SubprocVecEnv, VecEnv, VecEnvWrapper


class NonFiniteEnvError(ValueError):
    """The environment returned a NaN or infinite observation or reward (``nonfinite_env="raise"``)."""


class EnvironmentSubprocessError(RuntimeError):
    """A ``SubprocVecEnv`` worker died (its env raised, or the process exited) during a rollout."""


#: What collect_rollouts does with a NaN or infinite observation or reward from the environment
NONFINITE_ENV_MODES = ("raise", "skip_update")


def base_vec_env(env: VecEnv) -> VecEnv:
    """The innermost VecEnv under any VecEnv wrappers (VecNormalize, VecMonitor, ...)."""
    while isinstance(env, VecEnvWrapper):
        env = env.venv
    return env


def wait_for_workers(env: SubprocVecEnv, poll_s: float = 0.1) -> None:
    """Wait until every worker has answered, or raise EOFError as soon as one has died.

    A blocking ``recv`` can wait forever for a dead worker: with the ``fork`` start method its siblings hold
    copies of its end of the pipe, so no EOF arrives.
    """
    pending = list(env.remotes)
    while pending:
        ready = set(multiprocessing.connection.wait(pending, timeout=poll_s))
        pending = [remote for remote in pending if remote not in ready]
        if pending and any(not process.is_alive() for process in env.processes):
            raise EOFError("a SubprocVecEnv worker exited without answering")


def shut_down_subprocess_env(env: SubprocVecEnv) -> list[tuple[int, int | None]]:
    """After a worker died: stop every worker (the env cannot step in lockstep any more) and mark the env
    closed, so that nothing is left running and a later ``close()`` does not block on a dead pipe.

    :return: ``(index, exit code)`` of the workers that had died on their own
    """
    # EOF on the pipe can arrive a moment before the worker's exit status does
    deadline = time.monotonic() + 2.0
    while all(p.is_alive() for p in env.processes) and time.monotonic() < deadline:
        time.sleep(0.01)
    dead = [(i, p.exitcode) for i, p in enumerate(env.processes) if not p.is_alive()]
    for process in env.processes:
        if process.is_alive():
            process.terminate()
    for process in env.processes:
        process.join(timeout=5.0)
        if process.is_alive():
            process.kill()
            process.join()
    for remote in env.remotes:
        remote.close()
    env.waiting = False
    env.closed = True
    return dead


def step_env(env: VecEnv, actions: np.ndarray, timestep: int) -> Any:
    """``env.step``; a ``SubprocVecEnv`` worker that died becomes one :class:`EnvironmentSubprocessError`
    naming it (the other workers are stopped)."""
    base = base_vec_env(env)
    try:
        if not isinstance(base, SubprocVecEnv):
            return env.step(actions)
        env.step_async(actions)
        wait_for_workers(base)
        return env.step_wait()
    except (EOFError, BrokenPipeError, ConnectionResetError) as error:
        if not isinstance(base, SubprocVecEnv):
            raise
        dead = shut_down_subprocess_env(base)
        which = ", ".join(f"{i} (exit code {code})" for i, code in dead) or "unknown"
        raise EnvironmentSubprocessError(
            f"environment subprocess died during step at timestep {timestep}: env index {which}. If "
            "its env raised, the worker printed the original exception (type, message, traceback) on stderr "
            "above. The remaining workers were stopped and the env is closed; the policy is the one before "
            f"this rollout ({type(error).__name__}: {error})"
        ) from error


def nonfinite_problems(new_obs: Any, rewards: np.ndarray, infos: list[dict[str, Any]]) -> list[str]:
    """What is NaN or infinite in one step's output, per env index (empty when everything is finite)."""
    parts = list(new_obs.values()) if isinstance(new_obs, dict) else [new_obs]
    terminals = [info["terminal_observation"] for info in infos if info.get("terminal_observation") is not None]
    # The common case in one vectorised check per array; the per-env loop only runs to name the culprits
    if (
        np.isfinite(rewards).all()
        and all(np.isfinite(part).all() for part in parts)
        and not any(
            not np.isfinite(part).all()
            for terminal in terminals
            for part in (terminal.values() if isinstance(terminal, dict) else [terminal])
        )
    ):
        return []
    problems = []
    for idx in range(len(rewards)):
        what = []
        if any(not np.isfinite(np.asarray(part[idx], dtype=np.float64)).all() for part in parts):
            what.append("observation")
        terminal = infos[idx].get("terminal_observation")
        if terminal is not None:
            terminal_parts = list(terminal.values()) if isinstance(terminal, dict) else [terminal]
            if any(not np.isfinite(np.asarray(part, dtype=np.float64)).all() for part in terminal_parts):
                what.append("terminal observation")
        if not np.isfinite(rewards[idx]):
            what.append(f"reward ({rewards[idx]})")
        if what:
            problems.append(f"env index {idx}: non-finite {' and '.join(what)}")
    return problems
