"""GR-ConvNet: the Generative Residual Convolutional Network of Kumra et al. (IROS 2020).

PAC-RoManNet uses one GR-ConvNet per motion primitive, each predicting a dense Q map. The layer list follows
the original network (see ``shared/reference/ANCHORS.md``) with channel width ``ch``:

====  ======================================================  =====================
step  layer                                                   spatial size
====  ======================================================  =====================
1     conv 9x9, in -> ch, stride 1, pad 4, BN, ReLU            H x W
2     conv 4x4, ch -> 2ch, stride 2, pad 1, BN, ReLU           H/2 x W/2
3     conv 4x4, 2ch -> 4ch, stride 2, pad 1, BN, ReLU          H/4 x W/4
4     5 x residual block (conv3x3-BN-ReLU-conv3x3-BN + input)  H/4 x W/4
5     transposed conv 4x4, stride 2, pad 1, 4ch -> 2ch, BN, ReLU  H/2 x W/2
6     transposed conv 4x4, stride 2, pad 1, 2ch -> ch, BN, ReLU   H x W
7     transposed conv 9x9, stride 1, pad 4, ch -> ch               H x W
8     per head: dropout, conv 2x2, ch -> 1                     H x W (see below)
====  ======================================================  =====================

Every convolution has a bias (the original network's 1,900,900 parameters at ``in=4, ch=32, heads=4`` count
them). There is no ReLU after the residual addition and no activation after step 7 or on the heads, so the
Q values are unbounded real numbers.

Choices the original leaves to the implementation, made here:

* Size bookkeeping. The original reaches an odd intermediate size with ``output_padding`` and lets the 2x2
  head shrink it back. Here the transposed convolutions use ``padding=1`` and no ``output_padding`` so they
  exactly double the size, and the head's input is zero-padded by one pixel on the right and bottom before the
  2x2 convolution: output pixel ``[i, j]`` sees feature pixels ``[i:i+2, j:j+2]`` (a fixed half-pixel shift
  towards +row/+column, the same for every rotation). H and W must be divisible by 4.
* Initialisation: Xavier-uniform (gain 1) on the weights of every convolution and transposed convolution;
  biases and batch-norm parameters keep PyTorch's defaults.
* Dropout sits on each head's input (one ``nn.Dropout`` per head), active only in training mode.
* ``channels_last``: an optional flag that runs the convolutions in NHWC memory order (faster on x86 CPUs
  with oneDNN). Only the activations are converted, the parameters stay contiguous (so ``state_dict`` tensors
  can be saved with safetensors); the returned tensor is contiguous NCHW either way and equal to the default
  path within float round-off.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

__all__ = ["GRConvNet", "ResidualBlock", "grconvnet_parameter_count"]


def _conv_params(kernel: int, c_in: int, c_out: int) -> int:
    """Weights plus biases of a (transposed) convolution with a square kernel."""
    return kernel * kernel * c_in * c_out + c_out


def _bn_params(c: int) -> int:
    """Learnable scale and shift of a batch norm (running statistics are buffers, not parameters)."""
    return 2 * c


def grconvnet_parameter_count(in_channels: int, channels: int = 32, heads: int = 1) -> int:
    """Number of trainable parameters of ``GRConvNet(in_channels, channels, heads)``, in closed form.

    Computed layer by layer from the architecture (no module is built). ``(4, 32, 4)`` gives 1,900,900, the
    count of the original four-head GR-ConvNet.
    """
    c = channels
    total = 0
    total += _conv_params(9, in_channels, c) + _bn_params(c)  # 1: conv 9x9
    total += _conv_params(4, c, 2 * c) + _bn_params(2 * c)  # 2: conv 4x4 stride 2
    total += _conv_params(4, 2 * c, 4 * c) + _bn_params(4 * c)  # 3: conv 4x4 stride 2
    total += 5 * 2 * (_conv_params(3, 4 * c, 4 * c) + _bn_params(4 * c))  # 4: 5 residual blocks of 2 convs
    total += _conv_params(4, 4 * c, 2 * c) + _bn_params(2 * c)  # 5: transposed conv 4x4 stride 2
    total += _conv_params(4, 2 * c, c) + _bn_params(c)  # 6: transposed conv 4x4 stride 2
    total += _conv_params(9, c, c)  # 7: transposed conv 9x9
    total += heads * _conv_params(2, c, 1)  # 8: one 2x2 conv per head
    return total


class ResidualBlock(nn.Module):
    """conv 3x3 -> BN -> ReLU -> conv 3x3 -> BN, plus the input; no activation after the sum.

    Shape: (B, C, h, w) -> (B, C, h, w).
    """

    def __init__(self, channels: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(channels, channels, kernel_size=3, stride=1, padding=1)
        self.bn1 = nn.BatchNorm2d(channels)
        self.conv2 = nn.Conv2d(channels, channels, kernel_size=3, stride=1, padding=1)
        self.bn2 = nn.BatchNorm2d(channels)

    def forward(self, x: Tensor) -> Tensor:
        y = F.relu(self.bn1(self.conv1(x)))
        y = self.bn2(self.conv2(y))
        return y + x


class GRConvNet(nn.Module):
    """Generative Residual Convolutional Network producing ``heads`` dense maps.

    Args:
        in_channels: channels of the input image stack (5 for PAC-RoManNet: RGB, height, previous Q).
        channels: base width ``ch``; the bottleneck has ``4 * ch`` channels.
        heads: number of output maps (1 for a Q network; the original grasp network had 4).
        dropout: dropout probability on each head's input (training mode only).
        channels_last: run the convolutions in NHWC memory order (see the module docstring).

    ``forward``: (B, in_channels, H, W) float -> (B, heads, H, W) float, H and W divisible by 4.
    """

    def __init__(
        self,
        in_channels: int,
        channels: int = 32,
        heads: int = 1,
        dropout: float = 0.1,
        *,
        channels_last: bool = False,
    ) -> None:
        super().__init__()
        if in_channels < 1 or channels < 1 or heads < 1:
            raise ValueError(f"in_channels, channels, heads must be >= 1: {in_channels}, {channels}, {heads}")
        c = channels
        self.in_channels = in_channels
        self.channels = channels
        self.heads = heads
        self.channels_last = channels_last

        self.conv1 = nn.Conv2d(in_channels, c, kernel_size=9, stride=1, padding=4)
        self.bn1 = nn.BatchNorm2d(c)
        self.conv2 = nn.Conv2d(c, 2 * c, kernel_size=4, stride=2, padding=1)
        self.bn2 = nn.BatchNorm2d(2 * c)
        self.conv3 = nn.Conv2d(2 * c, 4 * c, kernel_size=4, stride=2, padding=1)
        self.bn3 = nn.BatchNorm2d(4 * c)
        self.res = nn.Sequential(*(ResidualBlock(4 * c) for _ in range(5)))
        self.deconv1 = nn.ConvTranspose2d(4 * c, 2 * c, kernel_size=4, stride=2, padding=1)
        self.bn4 = nn.BatchNorm2d(2 * c)
        self.deconv2 = nn.ConvTranspose2d(2 * c, c, kernel_size=4, stride=2, padding=1)
        self.bn5 = nn.BatchNorm2d(c)
        self.deconv3 = nn.ConvTranspose2d(c, c, kernel_size=9, stride=1, padding=4)
        self.head_dropout = nn.ModuleList(nn.Dropout(p=dropout) for _ in range(heads))
        self.head_conv = nn.ModuleList(nn.Conv2d(c, 1, kernel_size=2) for _ in range(heads))

        for m in self.modules():
            if isinstance(m, nn.Conv2d | nn.ConvTranspose2d):
                nn.init.xavier_uniform_(m.weight, gain=1.0)

    def forward(self, x: Tensor) -> Tensor:
        if x.dim() != 4 or x.shape[1] != self.in_channels:
            raise ValueError(f"expected (B, {self.in_channels}, H, W), got {tuple(x.shape)}")
        h, w = x.shape[-2:]
        if h % 4 or w % 4:
            raise ValueError(f"GRConvNet needs H and W divisible by 4, got {h} x {w}")
        if self.channels_last:
            x = x.contiguous(memory_format=torch.channels_last)
        x = F.relu(self.bn1(self.conv1(x)))
        x = F.relu(self.bn2(self.conv2(x)))
        x = F.relu(self.bn3(self.conv3(x)))
        x = self.res(x)
        x = F.relu(self.bn4(self.deconv1(x)))
        x = F.relu(self.bn5(self.deconv2(x)))
        x = self.deconv3(x)
        # one pixel of zeros on the right and bottom keeps the 2x2 heads at H x W
        x = F.pad(x, (0, 1, 0, 1))
        heads = [conv(drop(x)) for drop, conv in zip(self.head_dropout, self.head_conv, strict=True)]
        out = torch.cat(heads, dim=1)
        return out.contiguous()
