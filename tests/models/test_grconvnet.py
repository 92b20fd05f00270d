"""GR-ConvNet: parameter count (closed form, the 1,900,900 anchor), shapes, init, dropout, memory format."""

import math

import pytest
import torch
from torch import nn

from romannet.models.grconvnet import GRConvNet, grconvnet_parameter_count


def _numel(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())


def test_parameter_count_matches_original_four_head_grconvnet():
    assert grconvnet_parameter_count(4, 32, 4) == 1_900_900
    assert _numel(GRConvNet(4, 32, heads=4)) == 1_900_900


@pytest.mark.parametrize(
    ("in_channels", "channels", "heads"),
    [(5, 32, 1), (4, 32, 1), (5, 16, 1), (3, 8, 2), (1, 4, 3), (7, 12, 1)],
)
def test_parameter_count_closed_form_equals_module(in_channels, channels, heads):
    net = GRConvNet(in_channels, channels, heads)
    assert grconvnet_parameter_count(in_channels, channels, heads) == _numel(net)


def test_parameter_count_grows_by_the_input_filters():
    # one more input channel adds one 9x9 filter slice per first-layer output channel
    assert grconvnet_parameter_count(5, 32, 1) - grconvnet_parameter_count(4, 32, 1) == 81 * 32


@pytest.mark.parametrize(("h", "w", "heads"), [(32, 32, 1), (16, 40, 3), (64, 48, 2)])
def test_output_keeps_height_and_width(h, w, heads):
    net = GRConvNet(5, 8, heads).eval()
    with torch.no_grad():
        out = net(torch.randn(2, 5, h, w))
    assert out.shape == (2, heads, h, w)
    assert out.is_contiguous()
    assert torch.isfinite(out).all()


@pytest.mark.parametrize("size", [(30, 32), (32, 34), (6, 8)])
def test_sizes_not_divisible_by_four_are_refused(size):
    net = GRConvNet(2, 4)
    with pytest.raises(ValueError, match="divisible by 4"):
        net(torch.zeros(1, 2, *size))


def test_wrong_channel_count_is_refused():
    with pytest.raises(ValueError, match="expected"):
        GRConvNet(5, 4)(torch.zeros(1, 4, 16, 16))


def test_conv_weights_are_xavier_uniform():
    torch.manual_seed(0)
    net = GRConvNet(5, 16)
    convs = [m for m in net.modules() if isinstance(m, nn.Conv2d | nn.ConvTranspose2d)]
    assert len(convs) == 3 + 10 + 3 + 1
    for m in convs:
        w = m.weight.detach()
        receptive = w[0, 0].numel()
        bound = math.sqrt(6.0 / ((w.shape[0] + w.shape[1]) * receptive))
        assert float(w.abs().max()) <= bound + 1e-7
        if w.numel() > 10_000:  # the uniform distribution fills its range: variance bound^2 / 3
            assert float(w.var()) == pytest.approx(bound**2 / 3, rel=0.05)
            assert float(w.abs().max()) > 0.98 * bound


def test_dropout_is_active_only_in_training():
    torch.manual_seed(0)
    net = GRConvNet(3, 8, dropout=0.5)
    x = torch.randn(1, 3, 16, 16)
    net.eval()
    with torch.no_grad():
        assert torch.equal(net(x), net(x))
    net.train()
    with torch.no_grad():
        assert not torch.allclose(net(x), net(x))


def test_every_parameter_receives_a_gradient():
    torch.manual_seed(0)
    net = GRConvNet(5, 4, heads=2)
    net(torch.randn(2, 5, 16, 16)).square().mean().backward()
    for name, p in net.named_parameters():
        assert p.grad is not None and float(p.grad.abs().sum()) > 0, name


def test_output_pixel_depends_on_a_local_window_only():
    # fully convolutional: an output pixel sees a window of about 59 pixels' radius (10 residual 3x3 convs
    # at stride 4 make most of it), never the far side of the map
    torch.manual_seed(0)
    net = GRConvNet(1, 4).eval()
    x = torch.zeros(1, 1, 128, 128, requires_grad=True)
    net(x)[0, 0, 5, 5].backward()
    g = x.grad[0, 0].abs()
    assert float(g[5, 5]) > 0 and float(g[40, 40]) > 0
    assert float(g[72:, :].sum()) == 0 and float(g[:, 72:].sum()) == 0


def test_channels_last_gives_the_same_result():
    torch.manual_seed(0)
    ref = GRConvNet(5, 8).eval()
    fast = GRConvNet(5, 8, channels_last=True).eval()
    fast.load_state_dict(ref.state_dict())
    x = torch.randn(3, 5, 32, 32)
    with torch.no_grad():
        a, b = ref(x), fast(x)
    assert b.is_contiguous()
    torch.testing.assert_close(a, b, atol=1e-5, rtol=1e-5)
    # parameters stay in the default layout (safetensors needs contiguous tensors)
    assert all(t.is_contiguous() for t in fast.state_dict().values())
