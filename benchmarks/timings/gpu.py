"""One GPU's record: decisions, learning steps and training iterations at the paper and CPU presets, in float32 and
bfloat16 (float16 too where it is cheap), and compute.py's comparison with the anchor's way, on the GPU.

    python -m benchmarks.timings.gpu                                  # on a CUDA machine: benchmarks/results/gpu.json
    python -m benchmarks.timings.gpu --tiny --device cpu --out DIR    # the script's own check, in seconds, on a CPU

(The issue that asked for it named it ``benchmarks/gpu.py``; the benchmarks have since become a package, and
timings live in ``benchmarks/timings/``.)

At each preset, block stacking to 4 (its three networks), the networks on ``--device``:

* ``decision``: one decision as the agent makes it (``romannet.learning.agent.decide`` on an observation of the
  task, then ``rank_actions``' one transfer to the host): the push, pick and place networks, every rotation in one
  batch, no gradients; for each precision (``model.precision``) and memory order (``model.channels_last``), the
  median seconds, and how far each precision's maps lie from float32's (largest difference over their spread);
* ``learning_step``: one SGD step of ``LearningStep.learn`` (one rotation's map, forward and backward, the loss
  and prediction back on the host), the same grid;
* ``iterations``: ``--iterations`` consecutive training iterations of a fresh ``Trainer`` (after ``--warmup``
  untimed ones), in float32 and bfloat16, channels-last: iterations per second and the shares of the wall time
  spent in physics (the environment's ``reset`` and ``step``: simulation and rendering), in the networks (the
  agent's decisions and learning steps, replay included) and elsewhere;
* ``anchor``: compute.py's comparison, on the device: our decision (push and pick, every rotation in one batch)
  against the anchor's per-rotation loop on the same weights, their convolution GFLOPs and GFLOP/s, the fraction of
  a 4096 x 4096 ``torch.mm`` on the device (float32, and bfloat16 for ours in bfloat16), and the largest difference
  of the maps.

Every timed call ends with the device synchronised. The training iterations share what is left of ``--budget-s``
once the rest is done (each run stops early when its share is spent, and says so), so that the whole script ends
within 8 minutes on one GPU. Writes ``--out``/gpu.json (default benchmarks/results).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import torch

from benchmarks.common import RESULTS, write
from benchmarks.timings.compute import ALL, MATMUL_N, anchor, counting, max_difference, ours
from benchmarks.timings.precision import median_seconds
from romannet.config import RunConfig, load_config
from romannet.devices import describe, resolve_device, synchronize
from romannet.envs.manipulation import ManipulationEnv
from romannet.errors import RomannetError
from romannet.evaluation.factory import make_env
from romannet.learning.agent import build_model, decide
from romannet.learning.step import LearningStep
from romannet.learning.trainer import Trainer
from romannet.models import PACRoManNet, rank_actions
from romannet.sim.actions import PixelAction

PRECISIONS = ("float32", "bfloat16", "float16")
ITERATION_PRECISIONS = ("float32", "bfloat16")
LAYOUTS = {"channels_last": True, "contiguous": False}
TASK = ["task.name='block-stacking'", "task.goal_height=4"]
#: The full record and the test suite's check of the script.
SIZES: dict[str, dict[str, Any]] = {
    "full": {"presets": ("paper", "cpu"), "overrides": [], "iterations": 200, "warmup": 3, "repeats": 5,
             "matmul": MATMUL_N},
    "tiny": {"presets": ("cpu",), "iterations": 3, "warmup": 1, "repeats": 1, "matmul": 64,
             "overrides": ["model.channels=4", "env.rotations=2", "sim.heightmap.resolution=0.014"]},
}
BUDGET_S = 450.0


def timed(device: torch.device, run: Callable[[], object], repeats: int) -> float:
    """Median seconds of ``run`` over ``repeats`` calls after one warm-up, each ending with the device synchronised."""
    def synchronised() -> None:
        run()
        synchronize(device)

    return median_seconds(synchronised, repeats)


def spread_difference(exact: dict[str, torch.Tensor], other: dict[str, torch.Tensor]) -> float:
    """The largest difference between two decisions' maps over the spread of the exact ones."""
    spread = max(float(q.max() - q.min()) for q in exact.values())
    return max_difference(exact, other) / spread


def model_for(config: RunConfig, env: ManipulationEnv, device: torch.device, precision: str,
              channels_last: bool) -> PACRoManNet:
    """The task's networks in one precision and memory order, on the device; the same weights for every variant.
    The heads are drawn as every layer (a preset's zero heads would make every map flat, and the precisions'
    differences meaningless); the arithmetic is the same."""
    torch.manual_seed(0)
    return build_model(replace(config.model, precision=precision, channels_last=channels_last, head_init="xavier",
                               initial_q=0.0), env, device)


def networks(config: RunConfig, env: ManipulationEnv, device: torch.device, repeats: int) -> dict[str, Any]:
    """The decision and learning step of every precision and memory order (see the module's docstring)."""
    observation, _ = env.reset(seed=0)
    height = observation["height"]
    prev_q = height * 0
    action = PixelAction("pick", 0, height.shape[0] // 2, height.shape[1] // 2)
    decision: dict[str, dict[str, float]] = {}
    learning: dict[str, dict[str, float]] = {}
    maps: dict[str, dict[str, torch.Tensor]] = {}
    for precision in PRECISIONS:
        decision[precision], learning[precision] = {}, {}
        for layout, channels_last in LAYOUTS.items():
            model = model_for(config, env, device, precision, channels_last)

            def decide_once(model: PACRoManNet = model) -> dict[str, torch.Tensor]:
                q_maps = decide(model, observation, prev_q, ALL)
                rank_actions(q_maps, config.learning.top_k)
                return q_maps

            decision[precision][f"{layout}_s"] = timed(device, decide_once, repeats)
            if channels_last:
                maps[precision] = decide_once()
            step = LearningStep(model, config.learning, env.action_grid)
            learning[precision][f"{layout}_s"] = timed(
                device, lambda step=step: step.learn(observation["color"], height, prev_q, action, 0.5), repeats)
        decision[precision]["max_difference_over_spread"] = spread_difference(maps["float32"], maps[precision])
    return {"decision": decision, "learning_step": learning}


def iterations(config: RunConfig, env: ManipulationEnv, device: torch.device, precision: str, count: int,
               warmup: int, budget_s: float) -> dict[str, Any]:
    """``count`` consecutive training iterations (at most ``budget_s`` seconds of them) of a fresh Trainer, with
    the seconds spent in physics and in the networks."""
    spent = {"physics": 0.0, "networks": 0.0}

    def clocked(part: str, call: Callable[..., Any]) -> Callable[..., Any]:
        def run(*args: Any, **kwargs: Any) -> Any:
            start = time.perf_counter()
            try:
                return call(*args, **kwargs)
            finally:
                spent[part] += time.perf_counter() - start
        return run

    learning = config.learning
    with tempfile.TemporaryDirectory() as run_dir:
        trainer = Trainer(env, replace(config.model, precision=precision), learning, Path(run_dir), device)
        trainer.prepare()
        for _ in range(warmup):
            trainer.step()
        env.reset, env.step = clocked("physics", env.reset), clocked("physics", env.step)
        agent = trainer.agent
        agent.act, agent.end_trial = clocked("networks", agent.act), clocked("networks", agent.end_trial)
        done, start = 0, time.perf_counter()
        while done < count and time.perf_counter() - start < budget_s:
            trainer.step()
            done += 1
        wall = time.perf_counter() - start
        del env.reset, env.step  # the class's own methods again
    return {
        "iterations": done,
        "stopped_by_budget": done < count,
        "wall_s": wall,
        "per_s": done / wall,
        "physics_share": spent["physics"] / wall,
        "networks_share": spent["networks"] / wall,
        "other_share": 1 - (spent["physics"] + spent["networks"]) / wall,
    }


def against_anchor(config: RunConfig, env: ManipulationEnv, device: torch.device, repeats: int,
                   matmul: int) -> dict[str, Any]:
    """compute.py's comparison of our decision with the anchor's, on ``device`` (see the module's docstring). The
    anchor turns one view for every network, so both decide with every network's rotations over the full turn
    (``env.pick_span = "full"``, whatever the preset's)."""
    observation, _ = env.reset(seed=0)
    color = torch.as_tensor(observation["color"])[None].to(device)
    height = torch.as_tensor(observation["height"])[None].to(device)
    inputs = (color, height, torch.zeros_like(height))
    full_turn = make_env(config.task, config.sim, replace(config.env, pick_span="full"))
    model = model_for(config, full_turn, device, "float32", True).eval()
    eager = model_for(config, full_turn, device, "float32", False).eval()
    fast = model_for(config, full_turn, device, "bfloat16", True).eval()
    full_turn.close()
    with torch.no_grad():
        with counting(model) as our_count:
            ours(model, *inputs)
        with counting(eager) as anchor_count:
            anchored = anchor(eager, *inputs)
        reference = model(*inputs, ALL)
        seconds = {name: timed(device, run, repeats) for name, run in {
            "ours": lambda: ours(model, *inputs), "anchor": lambda: anchor(eager, *inputs),
            "ours_bfloat16": lambda: ours(fast, *inputs)}.items()}
    our_gflop, anchor_gflop = our_count["flops"] / 1e9, anchor_count["flops"] / 1e9
    roofline = {}
    for dtype in (torch.float32, torch.bfloat16):
        a, b = (torch.randn(matmul, matmul, device=device, dtype=dtype) for _ in range(2))
        roofline[dtype] = 2 * matmul**3 / timed(device, lambda a=a, b=b: torch.mm(a, b), repeats) / 1e9
    return {
        "ours_s": seconds["ours"], "anchor_s": seconds["anchor"], "ratio": seconds["anchor"] / seconds["ours"],
        "ours_gflop": our_gflop, "anchor_gflop": anchor_gflop,
        "ours_gflop_per_s": our_gflop / seconds["ours"], "anchor_gflop_per_s": anchor_gflop / seconds["anchor"],
        "matmul_gflop_per_s": roofline[torch.float32],
        "ours_roofline_fraction": our_gflop / seconds["ours"] / roofline[torch.float32],
        "anchor_roofline_fraction": anchor_gflop / seconds["anchor"] / roofline[torch.float32],
        "max_abs_difference": max_difference(reference, anchored),
        "bfloat16": {"s": seconds["ours_bfloat16"], "ratio": seconds["anchor"] / seconds["ours_bfloat16"],
                     "matmul_gflop_per_s": roofline[torch.bfloat16],
                     "roofline_fraction": our_gflop / seconds["ours_bfloat16"] / roofline[torch.bfloat16]},
    }


def measure(device: torch.device, size: str, budget_s: float) -> dict[str, Any]:
    """The whole record (see the module's docstring)."""
    plan = SIZES[size]
    started = time.perf_counter()
    results: dict[str, Any] = {
        "device": describe(device), "size": size, "torch": torch.__version__, "cuda": torch.version.cuda,
        "cudnn_tf32": torch.backends.cudnn.allow_tf32, "matmul_tf32": torch.backends.cuda.matmul.allow_tf32,
        "budget_s": budget_s,
    }
    setups = {}
    for preset in plan["presets"]:
        config = load_config(preset, [*TASK, *plan["overrides"]])
        env = make_env(config.task, config.sim, config.env)
        setups[preset] = config, env
        results[preset] = {"map": "{} x {}".format(*env.action_grid.shape), "rotations": env.action_grid.rotations,
                           "channels": config.model.channels,
                           **networks(config, env, device, plan["repeats"]),
                           "anchor": against_anchor(config, env, device, plan["repeats"], plan["matmul"]),
                           "iterations": {}}
        print(preset, "networks and anchor done", flush=True)
    runs = [(preset, precision) for preset in plan["presets"] for precision in ITERATION_PRECISIONS]
    for k, (preset, precision) in enumerate(runs):
        config, env = setups[preset]
        share = (budget_s - (time.perf_counter() - started)) / (len(runs) - k)
        results[preset]["iterations"][precision] = iterations(config, env, device, precision, plan["iterations"],
                                                             plan["warmup"], share)
        print(preset, precision, results[preset]["iterations"][precision], flush=True)
    for _, env in setups.values():
        env.close()
    results["wall_s"] = time.perf_counter() - started
    return results


def main(argv: list[str] | None = None) -> Path:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--device", default="cuda", help="where the networks run (default cuda)")
    parser.add_argument("--tiny", action="store_true", help="a few seconds' check of the script (the CPU preset at "
                        "a 32 x 32 map, 4 channels, 2 rotations, 3 iterations)")
    parser.add_argument("--budget-s", type=float, default=BUDGET_S,
                        help=f"seconds the whole script may take before the training iterations stop (default "
                        f"{BUDGET_S:.0f})")
    parser.add_argument("--out", type=Path, default=RESULTS, help="the folder gpu.json is written to")
    args = parser.parse_args(argv)
    try:
        device = resolve_device(args.device)
    except RomannetError as exc:
        raise SystemExit(f"gpu: error: {exc}") from None
    results = measure(device, "tiny" if args.tiny else "full", args.budget_s)
    path = write("gpu", results, args.out)
    print("written", path)
    return path


if __name__ == "__main__":
    main()
