"""Time the networks in float32 and in bfloat16 (``model.precision``), in the same process, on the same weights.

    python -m benchmarks.timings.precision [--repeats 5]

Two cases, each the work that dominates a run:

* ``train-demos step``, the ravens-cpu preset: PickNet at yaw 0 and PlaceNet at every rotation on one 160 x 80
  observation, forward and backward (one iteration of ``romannet train-demos`` without the optimiser);
* ``decision``, the CPU preset: the networks of a pick-and-place task at every rotation of one 64 x 64 observation,
  without gradients (one greedy action).

For each: the median seconds over ``--repeats`` (after one warm-up) in either precision, the speed-up, and how far
the bfloat16 maps are from the float32 ones (largest difference over the float32 maps' spread). Writes
benchmarks/results/precision.json. bfloat16 pays off only where the CPU has bfloat16 units (AMX, AVX512-BF16).
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import torch

from benchmarks.common import write
from romannet.config import RunConfig, load_config
from romannet.models import PACRoManNet
from romannet.sim.heightmap import MapGrid

PRECISIONS = ("float32", "bfloat16")


def median_seconds(run: Callable[[], object], repeats: int) -> float:
    run()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def models(config: RunConfig, primitives: tuple[str, ...]) -> dict[str, PACRoManNet]:
    """One model per precision at the preset's width and rotations, the same weights."""
    torch.manual_seed(0)
    built = {p: PACRoManNet(config.model.channels, config.env.rotations, True, primitives, 0.0, precision=p)
             for p in PRECISIONS}
    built["bfloat16"].load_state_dict(built["float32"].state_dict())
    return built


def map_shape(config: RunConfig) -> tuple[int, int]:
    return MapGrid(config.sim.heightmap.resolution, config.sim.workspace).shape


def observation(h: int, w: int) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(0)
    return (torch.randint(0, 256, (1, h, w, 3), dtype=torch.uint8, generator=g),
            torch.rand(1, h, w, generator=g) * 0.05)


def case(maps: Callable[[PACRoManNet], torch.Tensor], built: dict[str, PACRoManNet], backward: bool,
         repeats: int) -> dict[str, float]:
    def run(model: PACRoManNet) -> Callable[[], torch.Tensor]:
        def once() -> torch.Tensor:
            model.zero_grad(set_to_none=True)
            if backward:
                out = maps(model)
                out.logsumexp((-3, -2, -1)).sum().backward()
                return out
            with torch.no_grad():
                return maps(model)
        return once

    seconds = {p: median_seconds(run(built[p]), repeats) for p in PRECISIONS}
    exact, fast = (run(built[p])().detach() for p in PRECISIONS)
    return {**{f"{p}_s": round(seconds[p], 4) for p in PRECISIONS},
            "speedup": round(seconds["float32"] / seconds["bfloat16"], 2),
            "max_difference_over_spread": round(float((exact - fast).abs().max() / (exact.max() - exact.min())), 4)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    results = {}

    ravens = load_config("ravens-cpu")
    color, height = observation(*map_shape(ravens))
    built = models(ravens, ("pick", "place"))
    for model in built.values():
        model.train()

    def demo_step(model: PACRoManNet) -> torch.Tensor:
        pick = model.forward_rotation(color, height, None, "pick", 0)
        place = model(color, height, torch.exp(pick - pick.max()).detach(), ("place",))["place"]
        return place + pick.logsumexp((-2, -1)).view(1, 1, 1, 1)

    results["train-demos step (ravens-cpu)"] = case(demo_step, built, True, args.repeats)

    cpu = load_config("cpu")
    color, height = observation(*map_shape(cpu))
    built = models(cpu, ("pick", "place"))
    for model in built.values():
        model.eval()
    results["decision (cpu)"] = case(lambda m: m(color, height)["pick"], built, False, args.repeats)

    for name, r in results.items():
        print(f"{name}: float32 {r['float32_s']:.3f} s, bfloat16 {r['bfloat16_s']:.3f} s, {r['speedup']:.2f}x; "
              f"largest difference {100 * r['max_difference_over_spread']:.2f}% of the spread")
    print(f"written {write('precision', results)}")


if __name__ == "__main__":
    main()
