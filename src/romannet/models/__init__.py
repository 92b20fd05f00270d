"""The networks: GR-ConvNet, PAC-RoManNet (three GR-ConvNets over rotated heightmaps) and the Transporter Networks
baseline."""

from romannet.models.grconvnet import GRConvNet, ResidualBlock, grconvnet_parameter_count
from romannet.models.pac_romannet import (
    IMAGENET_MEAN,
    IMAGENET_STD,
    PRECISIONS,
    PRIMITIVES,
    PACRoManNet,
    Ranking,
    ScoredAction,
    greedy_action,
    rank_actions,
    rotate_maps,
    rotation_angles,
    rotation_padding,
    unrotate_maps,
)
from romannet.models.transporter import Transporter

__all__ = [
    "IMAGENET_MEAN",
    "IMAGENET_STD",
    "PRECISIONS",
    "PRIMITIVES",
    "GRConvNet",
    "PACRoManNet",
    "Ranking",
    "ResidualBlock",
    "ScoredAction",
    "Transporter",
    "grconvnet_parameter_count",
    "greedy_action",
    "rank_actions",
    "rotate_maps",
    "rotation_angles",
    "rotation_padding",
    "unrotate_maps",
]
