"""Hand-computed checks of the Eq. 2 ensemble math (sb3_core.common.ensemble_math)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from sb3_core.common.ensemble_math import (
    bootstrap_masks,
    ensemble_variance,
    ensemble_variance_np,
    masked_mse,
    mean_per_trajectory_uncertainty,
    per_trajectory_uncertainty,
    trajectory_mean_uncertainty,
)


def _gen(seed: int) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


def test_poisson_masks() -> None:
    m = bootstrap_masks(5, 20_000, _gen(0))
    assert m.shape == (5, 20_000) and m.dtype == torch.float32
    assert torch.all(m >= 0) and torch.equal(m, m.round())  # non-negative integer counts
    assert float(m.mean()) == pytest.approx(1.0, abs=0.02)  # Poisson(1) mean
    assert float(m.var()) == pytest.approx(1.0, abs=0.05)  # Poisson(1) variance


def test_bernoulli_masks() -> None:
    m = bootstrap_masks(3, 10_000, _gen(1), kind="bernoulli", p=0.3)
    assert m.shape == (3, 10_000) and m.dtype == torch.float32
    assert set(torch.unique(m).tolist()) <= {0.0, 1.0}
    assert float(m.mean()) == pytest.approx(0.3, abs=0.02)
    assert torch.all(bootstrap_masks(2, 50, _gen(1), kind="bernoulli", p=1.0) == 1.0)


@pytest.mark.parametrize("kind", ["poisson", "bernoulli"])
def test_masks_deterministic_under_seed(kind: str) -> None:
    a = bootstrap_masks(4, 100, _gen(7), kind=kind)  # type: ignore[arg-type]
    b = bootstrap_masks(4, 100, _gen(7), kind=kind)  # type: ignore[arg-type]
    c = bootstrap_masks(4, 100, _gen(8), kind=kind)  # type: ignore[arg-type]
    assert torch.equal(a, b)
    assert not torch.equal(a, c)
    assert not torch.equal(a[0], a[1])  # heads get different resamples


def test_masks_empty_and_device() -> None:
    assert bootstrap_masks(2, 0, _gen(0)).shape == (2, 0)
    assert bootstrap_masks(2, 3, _gen(0), device="cpu").device.type == "cpu"


@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        ({"n_heads": 1}, ValueError, "n_heads must be an integer >= 2"),
        ({"n_samples": -1}, ValueError, "n_samples"),
        ({"kind": "multinomial"}, ValueError, "kind must be"),
        ({"kind": "bernoulli", "p": 0.0}, ValueError, r"p must be in \(0, 1\]"),
        ({"kind": "bernoulli", "p": 1.5}, ValueError, r"p must be in \(0, 1\]"),
        ({"generator": np.random.default_rng(0)}, TypeError, "torch.Generator"),
    ],
)
def test_masks_errors(kwargs: dict, exc: type, match: str) -> None:
    args: dict = {"n_heads": 3, "n_samples": 4, "generator": _gen(0)}
    args.update(kwargs)
    with pytest.raises(exc, match=match):
        bootstrap_masks(**args)


def test_ensemble_variance_hand_values() -> None:
    # M = 3 heads, 2 points. column 0: (1, 3, 5), mean 3, squared deviations 4 + 0 + 4 = 8, / (M-1) = 4
    # column 1: (2, 2, 8), mean 4, squared deviations 4 + 4 + 16 = 24, / 2 = 12 -> clamped to 5
    q = torch.tensor([[1.0, 2.0], [3.0, 2.0], [5.0, 8.0]])
    torch.testing.assert_close(ensemble_variance(q), torch.tensor([4.0, 5.0]))
    torch.testing.assert_close(ensemble_variance(q, clamp_max=100.0), torch.tensor([4.0, 12.0]))
    np.testing.assert_allclose(ensemble_variance_np(q.numpy()), [4.0, 5.0])
    np.testing.assert_allclose(ensemble_variance_np(q.numpy(), clamp_max=100.0), [4.0, 12.0])
    # identical heads -> 0; trailing dims are kept
    assert torch.equal(ensemble_variance(torch.ones(5, 2, 3)), torch.zeros(2, 3))


def test_ensemble_variance_gradient_flows() -> None:
    q = torch.tensor([[0.0], [2.0]], requires_grad=True)
    ensemble_variance(q).sum().backward()  # var = ((0-1)^2 + (2-1)^2) / 1 = 2; d/dq = 2 (q - mean) / 1 = [-2, 2]
    assert q.grad is not None
    torch.testing.assert_close(q.grad, torch.tensor([[-2.0], [2.0]]))


def test_ensemble_variance_errors() -> None:
    with pytest.raises(ValueError, match="n_heads >= 2"):
        ensemble_variance(torch.zeros(1, 4))
    with pytest.raises(ValueError, match="clamp_max"):
        ensemble_variance(torch.zeros(2, 4), clamp_max=-1.0)
    with pytest.raises(ValueError, match="n_heads >= 2"):
        ensemble_variance_np(np.zeros((1, 4)))


def test_masked_mse_hand_values() -> None:
    # head 0: squared errors (0, 1, 4), masks (1, 0, 2): (0 + 0 + 8) / 3 = 8/3
    # head 1: mask all zero -> 0 / max(0, 1) = 0
    pred = torch.tensor([[1.0, 2.0, 3.0], [0.0, 0.0, 0.0]], requires_grad=True)
    target = torch.tensor([1.0, 1.0, 1.0])
    masks = torch.tensor([[1.0, 0.0, 2.0], [0.0, 0.0, 0.0]])
    torch.testing.assert_close(masked_mse(pred, target, masks, reduction="none"), torch.tensor([8 / 3, 0.0]))
    torch.testing.assert_close(masked_mse(pred, target, masks, reduction="mean"), torch.tensor(4 / 3))
    loss = masked_mse(pred, target, masks)
    torch.testing.assert_close(loss, torch.tensor(8 / 3))
    loss.backward()
    # d L_0 / d pred[0, j] = 2 mask_j (pred - target) / 3 = (0, 0, 8/3); head 1 gets no gradient from head 0
    assert pred.grad is not None
    torch.testing.assert_close(pred.grad, torch.tensor([[0.0, 0.0, 8 / 3], [0.0, 0.0, 0.0]]))


def test_masked_mse_errors() -> None:
    p, t, m = torch.zeros(2, 3), torch.zeros(3), torch.ones(2, 3)
    with pytest.raises(ValueError, match="pred must have shape"):
        masked_mse(torch.zeros(3), t, m)
    with pytest.raises(ValueError, match="target must have shape"):
        masked_mse(p, torch.zeros(2), m)
    with pytest.raises(ValueError, match="masks must have the shape"):
        masked_mse(p, t, torch.ones(2, 2))
    with pytest.raises(ValueError, match="reduction"):
        masked_mse(p, t, m, reduction="max")  # type: ignore[arg-type]


def test_trajectory_uncertainty_hand_values() -> None:
    # trajectories (1, 2, 3) and (10,): per-trajectory means 2 and 10 -> U = (2 + 10) / 2 = 6
    # (a mean over all steps would give 16 / 4 = 4: every trajectory weighs the same in Eq. 2)
    trajs = [np.array([1.0, 2.0, 3.0]), np.array([10.0])]
    np.testing.assert_allclose(per_trajectory_uncertainty(trajs), [2.0, 10.0])
    assert mean_per_trajectory_uncertainty(trajs) == pytest.approx(6.0)
    assert mean_per_trajectory_uncertainty([torch.tensor([1.0, 2.0, 3.0]), torch.tensor([10.0])]) == 6.0
    flat = np.array([1.0, 2.0, 3.0, 10.0])
    assert trajectory_mean_uncertainty(flat, lengths=[3, 1]) == pytest.approx(6.0)
    assert trajectory_mean_uncertainty(flat, episode_ids=[7, 7, 7, 2]) == pytest.approx(6.0)
    # non-contiguous ids: trajectory 0 = (1, 2, 3), trajectory 1 = (10,)
    assert trajectory_mean_uncertainty([1.0, 10.0, 2.0, 3.0], episode_ids=[0, 1, 0, 0]) == pytest.approx(6.0)


def test_trajectory_uncertainty_errors() -> None:
    with pytest.raises(ValueError, match="non-empty sequence"):
        mean_per_trajectory_uncertainty([])
    with pytest.raises(ValueError, match="no steps"):
        mean_per_trajectory_uncertainty([np.array([1.0]), np.array([])])
    with pytest.raises(ValueError, match="exactly one"):
        trajectory_mean_uncertainty([1.0])
    with pytest.raises(ValueError, match="exactly one"):
        trajectory_mean_uncertainty([1.0], episode_ids=[0], lengths=[1])
    with pytest.raises(ValueError, match="one id per step"):
        trajectory_mean_uncertainty([1.0, 2.0], episode_ids=[0])
    with pytest.raises(ValueError, match="must sum"):
        trajectory_mean_uncertainty([1.0, 2.0], lengths=[1])
    with pytest.raises(ValueError, match="lengths"):
        trajectory_mean_uncertainty([1.0, 2.0], lengths=[2, 0])
