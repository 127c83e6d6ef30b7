"""The eps-loss weighting: "eps" is the paper's plain MSE (Eq. 3); "min_snr" caps the x-error weight at gamma;
"x" weights the x-error alike at every timestep."""
from __future__ import annotations

import pytest
import torch

from fardp.diffusion import NoiseSchedule
from fardp.diffusion.loss import weighted_eps_loss
from fardp.config import ConfigError
from fardp.experiment import load_experiment


def _noised(schedule, k):
    g = torch.Generator().manual_seed(0)
    x0, eps = torch.randn(len(k), 16, 9, generator=g), torch.randn(len(k), 16, 9, generator=g)
    x0_hat = x0 + 0.1 * torch.randn(x0.shape, generator=g)  # an imperfect x-prediction
    a_k = schedule.add_noise(x0, eps, k)
    return x0, x0_hat, schedule.eps_from_x(a_k, x0_hat, k), eps


def test_eps_weighting_is_the_plain_mse():
    s = NoiseSchedule(100)
    k = torch.arange(0, 100, 7)
    _, _, eps_hat, eps = _noised(s, k)
    assert torch.allclose(weighted_eps_loss(eps_hat, eps, k, s, "eps"), torch.nn.functional.mse_loss(eps_hat, eps))


@pytest.mark.parametrize("k, x_weight", [(0, 5.0), (5, 5.0), (90, None)])
def test_min_snr_caps_the_x_error_weight(k, x_weight):
    s = NoiseSchedule(100)
    kk = torch.full((4,), k)
    x0, x0_hat, eps_hat, eps = _noised(s, kk)
    x_mse = (x0_hat - x0).pow(2).mean()
    got = weighted_eps_loss(eps_hat, eps, kk, s, "min_snr", gamma=5.0)
    plain = weighted_eps_loss(eps_hat, eps, kk, s, "eps")
    if x_weight is None:  # SNR < gamma at high noise: the weight is 1, the loss is Eq. 3's
        assert s.snr(kk)[0] < 5.0 and torch.allclose(got, plain)
    else:  # low noise: the eps-loss equals SNR * x-MSE, capped here at gamma * x-MSE
        assert torch.allclose(plain, s.snr(kk)[0] * x_mse, rtol=1e-3)
        assert torch.allclose(got, x_weight * x_mse, rtol=1e-3) and got < plain / 10


@pytest.mark.parametrize("k", [0, 50, 99])
def test_x_weighting_is_the_plain_x_error_at_every_timestep(k):
    s = NoiseSchedule(100)
    kk = torch.full((4,), k)
    x0, x0_hat, eps_hat, eps = _noised(s, kk)
    assert torch.allclose(weighted_eps_loss(eps_hat, eps, kk, s, "x"), (x0_hat - x0).pow(2).mean(), rtol=1e-3)


def test_the_weighting_is_a_config_choice_with_clear_errors():
    cfg = load_experiment("tiny", ["model.diffusion.loss_weighting=min_snr", "model.diffusion.min_snr_gamma=2"])
    assert cfg.model.diffusion.loss_weighting == "min_snr" and cfg.model.diffusion.min_snr_gamma == 2
    assert load_experiment("tiny").model.diffusion.loss_weighting == "eps"  # the paper's loss by default
    with pytest.raises(ConfigError, match="loss_weighting"):
        load_experiment("tiny", ["model.diffusion.loss_weighting=snr"])
    with pytest.raises(ConfigError, match="min_snr_gamma"):
        load_experiment("tiny", ["model.diffusion.min_snr_gamma=0"])
