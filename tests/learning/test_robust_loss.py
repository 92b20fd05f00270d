import math

import pytest
import torch

from romannet.learning.robust_loss import general_robust_loss, masked_mean_robust_loss

X = torch.linspace(-20.0, 20.0, 401, dtype=torch.float64)


def _closed_forms(alpha: float, z: torch.Tensor) -> torch.Tensor:
    z2 = z**2
    return {
        2.0: 0.5 * z2,
        1.0: torch.sqrt(z2 + 1.0) - 1.0,
        0.0: torch.log(0.5 * z2 + 1.0),
        -2.0: 2.0 * z2 / (z2 + 4.0),
        -math.inf: 1.0 - torch.exp(-0.5 * z2),
        math.inf: torch.exp(0.5 * z2) - 1.0,
    }[alpha]


@pytest.mark.parametrize("alpha", [2.0, 1.0, 0.0, -2.0, -math.inf])
@pytest.mark.parametrize("scale", [1.0, 0.3, 4.0])
def test_matches_the_closed_forms(alpha, scale):
    value = general_robust_loss(X, alpha, scale)
    torch.testing.assert_close(value, _closed_forms(alpha, X / scale), rtol=1e-10, atol=1e-12)


def test_matches_the_exponential_limit_at_plus_infinity():
    x = torch.linspace(-5.0, 5.0, 101, dtype=torch.float64)
    torch.testing.assert_close(general_robust_loss(x, math.inf, 1.0), _closed_forms(math.inf, x))


@pytest.mark.parametrize(
    ("near", "limit", "tol"),
    [(1e-6, 0.0, 1e-5), (-1e-6, 0.0, 1e-5), (2.0 - 1e-6, 2.0, 1e-4), (2.0 + 1e-6, 2.0, 1e-4)],
)
def test_is_continuous_at_the_removable_singularities(near, limit, tol):
    x = torch.linspace(-10.0, 10.0, 201, dtype=torch.float64)
    reference = general_robust_loss(x, limit, 1.0)
    torch.testing.assert_close(general_robust_loss(x, near, 1.0), reference, rtol=tol, atol=tol)


@pytest.mark.parametrize(("near", "limit"), [(-1e7, -math.inf), (1e7, math.inf)])
def test_tends_to_the_infinite_limits(near, limit):
    x = torch.linspace(-3.0, 3.0, 61, dtype=torch.float64)
    torch.testing.assert_close(
        general_robust_loss(x, near, 1.0), general_robust_loss(x, limit, 1.0), rtol=1e-5, atol=1e-6
    )


def test_is_accurate_near_the_singularities_in_float32():
    x = torch.linspace(-10.0, 10.0, 201, dtype=torch.float32)
    for near, limit in [(1e-6, 0.0), (2.0 - 1e-6, 2.0)]:
        value = general_robust_loss(x, near, 1.0)
        assert torch.isfinite(value).all()
        torch.testing.assert_close(value, general_robust_loss(x, limit, 1.0), rtol=1e-4, atol=1e-5)


@pytest.mark.parametrize("alpha", [2.0, 1.0, 0.0, -2.0, -math.inf, math.inf, 1e-6, 2.0 - 1e-6, 4.0, -7.5])
def test_gradient_is_finite_and_zero_at_zero(alpha):
    x = torch.zeros(3, dtype=torch.float64, requires_grad=True)
    general_robust_loss(x, alpha, 0.5).sum().backward()
    assert x.grad is not None
    assert torch.isfinite(x.grad).all()
    assert (x.grad == 0).all()


@pytest.mark.parametrize("alpha", [2.0, 1.0, 0.0, -2.0, -math.inf])
def test_gradient_matches_autograd_of_the_closed_forms(alpha):
    scale = 0.7
    x = torch.linspace(-6.0, 6.0, 121, dtype=torch.float64, requires_grad=True)
    (grad,) = torch.autograd.grad(general_robust_loss(x, alpha, scale).sum(), x)
    x_ref = x.detach().clone().requires_grad_(True)
    (grad_ref,) = torch.autograd.grad(_closed_forms(alpha, x_ref / scale).sum(), x_ref)
    torch.testing.assert_close(grad, grad_ref, rtol=1e-9, atol=1e-12)


def test_gradcheck_on_the_general_path():
    x = torch.linspace(-3.0, 3.0, 13, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda t: general_robust_loss(t, 0.5, 1.3), (x,))


def test_keeps_shape_and_dtype():
    x = torch.randn(2, 3, 5, generator=torch.Generator().manual_seed(0))
    out = general_robust_loss(x, 1.0, 1.0)
    assert out.shape == x.shape
    assert out.dtype == x.dtype


@pytest.mark.parametrize(("alpha", "scale"), [(math.nan, 1.0), (1.0, 0.0), (1.0, -1.0)])
def test_rejects_bad_parameters(alpha, scale):
    with pytest.raises(ValueError):
        general_robust_loss(X, alpha, scale)


def test_masked_mean_averages_over_the_labelled_cells_only():
    gen = torch.Generator().manual_seed(1)
    pred = torch.randn(2, 8, 8, generator=gen, dtype=torch.float64, requires_grad=True)
    label = torch.randn(2, 8, 8, generator=gen, dtype=torch.float64)
    mask = torch.zeros(2, 8, 8, dtype=torch.bool)
    mask[0, 3, 4] = True
    mask[1, :2, :] = True
    loss = masked_mean_robust_loss(pred, label, mask, 1.0, 0.5)
    expected = _closed_forms(1.0, (pred - label)[mask] / 0.5).mean()
    torch.testing.assert_close(loss, expected)
    loss.backward()
    assert pred.grad is not None
    assert (pred.grad[~mask] == 0).all()
    assert (pred.grad[mask] != 0).any()


def test_masked_mean_rejects_an_empty_mask_and_mismatched_shapes():
    pred, label = torch.zeros(4, 4), torch.ones(4, 4)
    with pytest.raises(ValueError):
        masked_mean_robust_loss(pred, label, torch.zeros(4, 4, dtype=torch.bool), 1.0, 1.0)
    with pytest.raises(ValueError):
        masked_mean_robust_loss(pred, label, torch.ones(4, 5, dtype=torch.bool), 1.0, 1.0)
    with pytest.raises(ValueError):
        masked_mean_robust_loss(pred, label, torch.ones(4, 4), 1.0, 1.0)
