"""How far each demonstration learner's fully convolutional networks see: the input cells that move one output cell.

    python -m benchmarks.diagnostics.receptive_field [--preset ravens-cpu]

For PAC-RoManNet's GR-ConvNet (``model.channels`` of the preset) and the Transporter's ResNet FCN
(``transporter.channels``), each freshly initialised with seed 0 in evaluation mode on a square map as wide as the
preset's longer side: the gradient of the centre cell's output with respect to every input cell, summed in absolute
value over the input channels. ``extent_cells`` is the farthest cell (Euclidean, in cells) with a non-zero gradient,
the network's theoretical reach; ``mass_radius_cells`` the radii that hold 50, 90, 95 and 99% of the gradient's
mass, its effective reach. PAC-RoManNet's PlaceNet sees the pick only as an input channel (its previous-action Q
map, or the pick cell's mark), so a place farther from the pick than its reach cannot depend on it; the Transporter
cuts the pick's surroundings out as its query instead. Writes benchmarks/results/receptive-field-PRESET.json.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any

import numpy as np
import torch

from benchmarks.common import write
from romannet.config import load_config
from romannet.models.grconvnet import GRConvNet
from romannet.models.transporter import ResNetFCN
from romannet.sim.heightmap import MapGrid

MASS_SHARES = (0.5, 0.9, 0.95, 0.99)


def reach(build: Callable[[], torch.nn.Module], in_channels: int, size: int) -> dict[str, Any]:
    """The theoretical and effective reach (cells) of the centre output cell of the network ``build`` makes (its
    weights drawn with seed 0) on a (size, size) map."""
    torch.manual_seed(0)
    net = build().eval()
    x = torch.randn(1, in_channels, size, size, requires_grad=True)
    net(x)[0, 0, size // 2, size // 2].backward()
    gradient = x.grad.abs().sum(1)[0].double().numpy()
    rows, cols = np.indices(gradient.shape)
    distance = np.hypot(rows - size // 2, cols - size // 2)
    order = np.argsort(distance, axis=None)
    cumulative = np.cumsum(gradient.flat[order]) / gradient.sum()
    radii = {f"{round(100 * share)}%": float(distance.flat[order][np.searchsorted(cumulative, share)])
             for share in MASS_SHARES}
    return {"extent_cells": float(distance[gradient > 0].max()), "mass_radius_cells": radii}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--preset", default="ravens-cpu", help="the preset whose map and widths to use")
    args = parser.parse_args()
    config = load_config(args.preset)
    grid = MapGrid(config.sim.heightmap.resolution, config.sim.workspace)
    size = max(grid.shape) // 4 * 4  # GR-ConvNet halves the map twice
    reaches = {"pac-romannet GR-ConvNet": reach(lambda: GRConvNet(5, config.model.channels, 1, 0.0), 5, size),
               "transporter ResNet FCN": reach(lambda: ResNetFCN(4, 1, config.transporter.channels), 4, size)}
    for name, found in reaches.items():
        print(name, found)
    results = {"preset": args.preset, "map_cells": list(grid.shape), "cell_m": grid.resolution, "square_cells": size,
               **reaches}
    print(f"written to {write(f'receptive-field-{args.preset}', results)}")


if __name__ == "__main__":
    main()
