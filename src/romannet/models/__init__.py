"""The networks: GR-ConvNet and PAC-RoManNet (three GR-ConvNets over rotated heightmaps)."""

from romannet.models.grconvnet import GRConvNet, ResidualBlock, grconvnet_parameter_count
from romannet.models.pac_romannet import (
    IMAGENET_MEAN,
    IMAGENET_STD,
    PRIMITIVES,
    PACRoManNet,
    ScoredAction,
    greedy_action,
    rotate_maps,
    rotation_angles,
    rotation_padding,
    top_k_actions,
    unrotate_maps,
)

__all__ = [
    "IMAGENET_MEAN",
    "IMAGENET_STD",
    "PRIMITIVES",
    "GRConvNet",
    "PACRoManNet",
    "ResidualBlock",
    "ScoredAction",
    "grconvnet_parameter_count",
    "greedy_action",
    "rotate_maps",
    "rotation_angles",
    "rotation_padding",
    "top_k_actions",
    "unrotate_maps",
]
