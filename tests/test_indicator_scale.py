"""The indicator's sigma is measured against the calibration split's mean error (stage2.e_reference = "mean"),
so the paper's tau = 3.5 separates ambiguous from clear inputs whatever the absolute error scale is."""
import pytest
import torch

from fardp.policies.fardp.indicator import IndicatorHead, indicator_loss
from fardp.training.stage2 import effective_gamma


def fit_sigma(e_clear: float, e_ambiguous: float, reference: str, steps: int = 400) -> tuple[float, float]:
    torch.manual_seed(0)
    n = 64
    tokens = torch.randn(n, 3, 16) * 0.1
    ambiguous = torch.arange(n) % 2 == 0
    tokens[ambiguous, :, 0] += 1.0  # the condition the head must read
    e = torch.where(ambiguous, torch.tensor(e_ambiguous), torch.tensor(e_clear))
    gamma = effective_gamma(1.0, e, reference)
    head = IndicatorHead(16, d_model=16, n_layers=1, n_heads=2)
    opt = torch.optim.Adam(head.parameters(), lr=3e-2)
    for _ in range(steps):
        loss = indicator_loss(head.logit(tokens), e, gamma, 1.0)
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        sigma = head.sigma(tokens)
    return float(sigma[~ambiguous].median()), float(sigma[ambiguous].median())


@pytest.mark.parametrize("scale", [1e-4, 1.0])
def test_tau_separates_ambiguous_from_clear_at_any_error_scale(scale):
    clear, ambiguous = fit_sigma(1.0 * scale, 100.0 * scale, "mean")
    assert ambiguous < 3.5 < clear, (clear, ambiguous)


def test_without_the_reference_sigma_follows_the_absolute_error():
    clear, ambiguous = fit_sigma(1e-4, 1e-2, "none")
    assert ambiguous > 3.5 and clear > 3.5  # tiny absolute errors: tau = 3.5 would always choose h


def test_unknown_reference_is_a_clear_error():
    with pytest.raises(ValueError, match="e_reference"):
        effective_gamma(1.0, torch.ones(3), "median")
