"""The typed update records log every field under its key once, SB3's key names where SB3 has one."""

from __future__ import annotations

import pytest
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.logger import Logger

from sb3_core import CORE, TRPOU, PPOCVaR
from sb3_core.common.base import CriticFit
from sb3_core.common.update_logs import CriticLosses, RiskStats, SurrogateEpochs


class KeyRecorder:
    def __init__(self) -> None:
        self.values: dict[str, float] = {}

    def record(self, key: str, value: float, exclude: object = None) -> None:
        self.values[key] = value


class KeysSeen(Logger):
    """SB3's logger, remembering every key recorded across dumps."""

    def __init__(self) -> None:
        super().__init__(folder=None, output_formats=[])
        self.seen: set[str] = set()

    def record(self, key: str, value: object, exclude: object = None) -> None:
        self.seen.add(key)
        super().record(key, value, exclude)


def test_records_write_prefix_plus_field_name_and_skip_none() -> None:
    logger = KeyRecorder()
    SurrogateEpochs(
        policy_gradient_loss=-0.5,
        uncertainty_penalty=0.25,
        entropy_loss=-1.0,
        clip_fraction=0.1,
        approx_kl=0.01,
        std=None,
    ).record(logger)
    assert logger.values == {
        "train/policy_gradient_loss": -0.5,
        "train/uncertainty_penalty": 0.25,
        "train/entropy_loss": -1.0,
        "train/clip_fraction": 0.1,
        "train/approx_kl": 0.01,
    }


def test_critic_fit_records_risk_and_losses_as_floats() -> None:
    logger = KeyRecorder()
    risk = RiskStats(segments=3, var_alpha=-2.0, cvar_alpha=-3.0, mean_return=-1.0, cvar_term_ratio=0.5)
    CriticFit(u_rollout=0.2, risk=risk, losses=CriticLosses(1.5, 0.75, 0.9)).record(logger)
    assert logger.values == {
        "risk/segments": 3.0,
        "risk/var_alpha": -2.0,
        "risk/cvar_alpha": -3.0,
        "risk/mean_return": -1.0,
        "risk/cvar_term_ratio": 0.5,
        "train/value_loss": 1.5,
        "train/ensemble_loss": 0.75,
        "train/explained_variance": 0.9,
    }
    assert isinstance(logger.values["risk/segments"], float)


@pytest.mark.parametrize(
    ("algo", "keys"),
    [
        (CORE, {"train/approx_kl", "train/std", "train/kl_trust_region", "risk/cvar_alpha", "train/value_loss"}),
        (PPOCVaR, {"train/approx_kl", "train/std", "train/clip_fraction", "risk/cvar_alpha", "train/value_loss"}),
        (TRPOU, {"train/is_line_search_success", "train/kl_divergence_loss", "risk/cvar_alpha", "train/value_loss"}),
    ],
)
def test_one_update_logs_its_keys(algo, keys) -> None:
    env = make_vec_env("Pendulum-v1", n_envs=2, seed=0)
    model = algo("MlpLstmPolicy", env, n_steps=32, batch_size=64, seed=0, device="cpu")
    logger = KeysSeen()
    model.set_logger(logger)
    model.learn(64)
    assert keys <= logger.seen, keys - logger.seen
