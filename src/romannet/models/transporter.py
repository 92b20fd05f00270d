"""Transporter Networks (Zeng et al., CoRL 2020): an attention FCN for the pick and a transport for the place, the
field's standard demonstration learner, here in the same frames as PAC-RoManNet (``romannet.models.pac_romannet``).

* **Attention**: one fully convolutional ResNet over the unrotated map, one logit per cell (a suction pick's yaw is
  not learned: its rotation is 0), or one per cell and rotation for a network that learns a push (``push``: its
  rotation is the direction it slides).
* **Transport** (``romannet.models.transport``): the query FCN on a window of the map around the pick cell, turned
  R ways, cross-correlated with the key FCN's features of the whole map: the (R, H, W) place logits, rotation index
  r the place's yaw relative to the pick's.

Choices the paper leaves open, made here:

* Input: colour scaled to [0, 1] and normalised with the ImageNet mean and std, height (metres) as
  ``(h - 0.01) / 0.03``, as PAC-RoManNet's networks take them; 4 channels. The reference repeats the height
  three times (6 channels), which a first convolution's weights can do as well.
* The FCN (``ResNetFCN``): a ResNet43_8s-like encoder-decoder without batch norm, as the reference's: a 3x3 stem,
  residual blocks (two 3x3 convolutions, a 1x1 projection where the width or stride changes) down to 1/8 of the
  size at 8x the width, back up by bilinear x2 upsampling to the input's size, and a residual head to the output
  channels (no activation: logits). ``channels`` is the stem's width (the reference: 64). Any H and W: each
  upsampling lands on the size of the matching encoder stage.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from romannet.devices import to_device
from romannet.models.pac_romannet import (
    HEIGHT_OFFSET,
    HEIGHT_SCALE,
    IMAGENET_MEAN,
    IMAGENET_STD,
    PRECISIONS,
    arithmetic,
)
from romannet.models.transport import transport

__all__ = ["TRANSPORTER_PRIMITIVES", "ResNetFCN", "Transporter"]

#: The networks a Transporter may hold: the pick's attention, the place's transport, a push's attention.
TRANSPORTER_PRIMITIVES = ("pick", "place", "push")


class _Block(nn.Module):
    """conv3x3 (stride s) -> ReLU -> conv3x3, plus the input (through a 1x1 projection where the shape changes),
    then ReLU unless ``last``."""

    def __init__(self, c_in: int, c_out: int, stride: int = 1, last: bool = False) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(c_in, c_out, 3, stride, 1)
        self.conv2 = nn.Conv2d(c_out, c_out, 3, 1, 1)
        self.skip = nn.Conv2d(c_in, c_out, 1, stride) if (c_in != c_out or stride != 1) else nn.Identity()
        self.last = last

    def forward(self, x: Tensor) -> Tensor:
        y = self.conv2(F.relu(self.conv1(x))) + self.skip(x)
        return y if self.last else F.relu(y)


class ResNetFCN(nn.Module):
    """A ResNet43_8s-like fully convolutional network: (N, in, H, W) -> (N, out, H, W) logits.

    Widths c, c, 2c, 4c, 8c down to H/8 x W/8, then 4c, 2c, c on the way up, each upsampling to the size of the
    matching encoder stage.
    """

    def __init__(self, in_channels: int, out_channels: int, channels: int = 64) -> None:
        super().__init__()
        c = channels
        self.stem = nn.Sequential(nn.Conv2d(in_channels, c, 3, 1, 1), nn.ReLU(), _Block(c, c))
        self.down = nn.ModuleList([nn.Sequential(_Block(a, b, 2), _Block(b, b))
                                   for a, b in ((c, 2 * c), (2 * c, 4 * c), (4 * c, 8 * c))])
        self.up = nn.ModuleList([_Block(a, b) for a, b in ((8 * c, 4 * c), (4 * c, 2 * c), (2 * c, c))])
        self.head = _Block(c, out_channels, last=True)

    def forward(self, x: Tensor) -> Tensor:
        x = self.stem(x)
        sizes = []
        for stage in self.down:
            sizes.append(x.shape[-2:])
            x = stage(x)
        for block, size in zip(self.up, reversed(sizes), strict=True):
            x = F.interpolate(block(x), size=tuple(size), mode="bilinear", align_corners=False)
        return self.head(x)


class Transporter(nn.Module):
    """The attention and transport networks of the requested primitives.

    Args:
        rotations: R, the environment's yaws (``theta_r = r * 2 pi / R``): the transport's turns of the query and a
            push's rotations.
        channels: the FCNs' stem width (the reference: 64).
        crop: the query window's side in cells, odd (the reference: 64 cells of 3.125 mm, 0.2 m).
        features: channels of the key and query features (the reference: 3).
        primitives: a subset of ``("pick", "place", "push")``: "pick" builds the attention FCN (1 output), "place"
            the key and query FCNs, "push" an attention FCN with R outputs.
        precision: the FCNs' and the correlation's arithmetic, ``"float32"``, ``"bfloat16"`` or ``"float16"``
            (autocast, as ``PACRoManNet``'s ``precision``; float16 is meant for CUDA, whose learners scale the
            loss); the weights and the returned logits stay float32.

    Attributes:
        nets: ``nn.ModuleDict``: "pick", "key" and "query", "push", as built.
    """

    def __init__(self, rotations: int, channels: int = 64, crop: int = 33, features: int = 3,
                 primitives: tuple[str, ...] = ("pick", "place"), precision: str = "float32") -> None:
        super().__init__()
        if crop < 1 or crop % 2 == 0:
            raise ValueError(f"crop must be an odd number of cells, got {crop}")
        if not primitives or any(p not in TRANSPORTER_PRIMITIVES for p in primitives):
            raise ValueError(f"primitives must be names from {TRANSPORTER_PRIMITIVES}, got {primitives}")
        self.rotations, self.crop, self.primitives = rotations, crop, tuple(primitives)
        if precision not in PRECISIONS:
            raise ValueError(f"precision must be one of {', '.join(PRECISIONS)}, got {precision!r}")
        self.precision = precision  # the learners' grad scaler reads it too
        self.nets = nn.ModuleDict()
        if "pick" in primitives:
            self.nets["pick"] = ResNetFCN(4, 1, channels)
        if "place" in primitives:
            self.nets["key"] = ResNetFCN(4, features, channels)
            self.nets["query"] = ResNetFCN(4, features, channels)
        if "push" in primitives:
            self.nets["push"] = ResNetFCN(4, rotations, channels)
        self.register_buffer("_mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("_std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1), persistent=False)

    @property
    def device(self) -> torch.device:
        """Where the networks run (their parameters' device)."""
        return self._mean.device

    def _raw(self, color: Tensor, height: Tensor) -> Tensor:
        """(B, H, W, 3) colour (uint8 0-255 or float 0-1) and (B, H, W) height [m] -> (B, 4, H, W), colour in
        [0, 1], height in metres, on the networks' device."""
        color, height = to_device(color, self.device), to_device(height, self.device)
        rgb = color.float() / 255.0 if color.dtype == torch.uint8 else color.float()
        return torch.cat([rgb.permute(0, 3, 1, 2), height.float().unsqueeze(1)], dim=1)

    def _normalise(self, raw: Tensor) -> Tensor:
        return torch.cat([(raw[:, :3] - self._mean) / self._std, (raw[:, 3:] - HEIGHT_OFFSET) / HEIGHT_SCALE], 1)

    def attention(self, color: Tensor, height: Tensor, primitive: str = "pick") -> Tensor:
        """The pick's logits (B, 1, H, W), or a push's (B, R, H, W), over the unrotated map; float32 whatever the
        ``precision``."""
        with arithmetic(self.precision, self.device):
            logits = self.nets[primitive](self._normalise(self._raw(color, height)))
        return logits.float()

    def transport(self, color: Tensor, height: Tensor, pick: Tensor) -> Tensor:
        """The place logits (B, R, H, W) given the pick cells ``pick`` (B, 2) (row, column): [b, r, i, j] scores
        placing at cell [i, j] with yaw theta_r relative to the pick's; float32 whatever the ``precision``."""
        with arithmetic(self.precision, self.device):
            logits = transport(self.nets["key"], self.nets["query"], self._normalise, self._raw(color, height),
                               pick, self.crop, self.rotations)
        return logits.float()
