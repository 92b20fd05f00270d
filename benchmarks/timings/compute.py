"""How close one decision comes to the machine: our batched decision against the anchor's per-rotation loop,
and both against a large matrix product (the roofline), at the CPU and paper presets.

    python -m benchmarks.timings.compute [--repeats 3] [--paper-repeats 2] [--no-variants]

* Ours: one decision as the trainer makes it in block stacking with an empty gripper: the push and pick networks
  (not place), all R rotations in one batch, ``PACRoManNet.forward(color, height, prev_q, ("push", "pick"))``,
  channels-last convolutions.
* The anchor's way (RoManNet / VPG), on the same weights: every network (push, pick and place) every step, each
  rotation on its own as a batch of 1, the input padded to 320 x 320 at 224 x 224 (the same proportion at other
  sizes), channels-first (NCHW) eager convolutions, built from the model's own pieces.
* The roofline: fp32 ``torch.mm`` of two 4096 x 4096 matrices -> FLOP/s; a decision's FLOPs are counted with
  forward hooks on every convolution (multiply-adds x 2; batch norm, ReLU, padding and rotations count 0).
* Ours, the place decision: the next decision of block stacking once a cube is held, the place network alone
  (``("place",)``); the anchor's way runs the same three networks for it as for any other step.
* The bound: ours at 100% of the roofline (its FLOPs / the matmul's FLOP/s), the largest speed-up over the anchor's
  way that the push and pick decision could reach in float32, and the roofline fraction that the 3x target needs.
* Ours in bfloat16 (``model.precision = "bfloat16"``, the same weights): its time, its speed-up over the anchor's
  way (which runs float32, as RoManNet and VPG do), its largest difference from our float32 maps, and its FLOP/s
  as a fraction of a bfloat16 ``torch.mm`` of the same size (the roofline of bfloat16 arithmetic).
* Variants of ours that must keep its outputs within 1e-5: ``torch.inference_mode``, oneDNN off (CPU preset
  only), batch norm folded into the convolutions, rotations fed 1 or 2 at a time.

Every contender is warmed up once, then timed once per round, round after round (the matmul too), so that a
machine that speeds up or slows down over the run does so for all of them alike; medians over the rounds.
Eval mode, no gradients, 2 threads. Targets (issue: compute): ours at least 3x faster than the anchor's way at
the CPU preset, and at least 40% of the matrix product's FLOP/s. Writes benchmarks/results/compute.json.
"""

from __future__ import annotations

import argparse
import copy
import math
import os
import statistics
import subprocess
import time
import warnings
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torch.nn.utils.fusion import fuse_conv_bn_eval

from benchmarks.common import write
from romannet.config import load_config
from romannet.models.pac_romannet import PACRoManNet, rotate_maps, rotation_padding, unrotate_maps
from romannet.sim.heightmap import MapGrid

ALL = ("push", "pick", "place")  # block stacking's networks
OURS = ("push", "pick")  # the ones a decision with an empty gripper can use
TARGET_RATIO = 3.0
TARGET_FRACTION = 0.40
MATMUL_N = 4096
TOLERANCE = 1e-5
FLOP_COUNT = (
    "2 x multiply-adds of every Conv2d (per output element: in / groups x kh x kw) and ConvTranspose2d (per input "
    "element: out / groups x kh x kw); *_gflop_output_based counts the transposed ones per output element too, which "
    "over-counts the stride-2 ones 4x; batch norm, ReLU, padding and rotations count 0. Roofline fractions are of "
    "the median GFLOP/s of the matmul timed in the same rounds."
)


# -- counting -------------------------------------------------------------------------------------------------
def conv_flops(module: nn.Module, inputs: tuple[Tensor, ...], output: Tensor) -> int:
    """FLOPs (2 per multiply-add) of one call of a convolution or transposed convolution.

    A convolution does ``in / groups * kh * kw`` multiply-adds per output element. A transposed convolution
    scatters every input element into ``out / groups * kh * kw`` outputs, so its multiply-adds are counted per
    input element: at stride 2 that is a quarter of the output-based count (the kernel taps that fall between
    output pixels do no work).
    """
    kh, kw = module.kernel_size
    if isinstance(module, nn.ConvTranspose2d):
        return 2 * inputs[0].numel() * (module.out_channels // module.groups) * kh * kw
    return 2 * output.numel() * (module.in_channels // module.groups) * kh * kw


def output_based_flops(module: nn.Module, output: Tensor) -> int:
    """``2 x output elements x in / groups x kh x kw`` for every layer (over-counts strided transposed ones)."""
    kh, kw = module.kernel_size
    return 2 * output.numel() * (module.in_channels // module.groups) * kh * kw


@contextmanager
def counting(*models: nn.Module) -> Iterator[dict[str, int]]:
    """Sum the convolution FLOPs of every forward call in the ``with`` block into the yielded counts."""
    counts = {"flops": 0, "output_based": 0}

    def hook(module: nn.Module, inputs: tuple[Tensor, ...], output: Tensor) -> None:
        counts["flops"] += conv_flops(module, inputs, output)
        counts["output_based"] += output_based_flops(module, output)

    handles = [
        m.register_forward_hook(hook)
        for model in models
        for m in model.modules()
        if isinstance(m, nn.Conv2d | nn.ConvTranspose2d)
    ]
    try:
        yield counts
    finally:
        for handle in handles:
            handle.remove()


# -- the ways of deciding -------------------------------------------------------------------------------------
def anchor_side(n: int) -> int:
    """The anchor's padded side: 224 -> 320, other sizes in the same proportion, up to a multiple of 4."""
    return 4 * math.ceil(n * 320 / (224 * 4))


def ours(model: PACRoManNet, color: Tensor, height: Tensor, prev_q: Tensor) -> dict[str, Tensor]:
    """Our decision: the push and pick networks, every rotation in one batch."""
    return model(color, height, prev_q, OURS)


def anchor(model: PACRoManNet, color: Tensor, height: Tensor, prev_q: Tensor) -> dict[str, Tensor]:
    """The anchor's decision with the model's own pieces: pad, then per rotation rotate once and run every
    network on that one view (a batch of 1), rotate back and crop."""
    raw = model._raw_stack(color, height, prev_q)
    h, w = raw.shape[-2:]
    s = anchor_side(max(h, w))
    top, left = (s - h) // 2, (s - w) // 2
    padded = F.pad(raw, (left, s - w - left, top, s - h - top))
    angles = model.angles
    maps: dict[str, list[Tensor]] = {p: [] for p in model.primitives}
    for r in range(model.rotations):
        angle = angles[r : r + 1]
        x = model._normalise(rotate_maps(padded, angle))
        for p in model.primitives:
            back = unrotate_maps(model.nets[p](x), angle)
            maps[p].append(back[:, 0, top : top + h, left : left + w])
    return {p: torch.stack(q, dim=1) for p, q in maps.items()}


def ours_in_chunks(model: PACRoManNet, color: Tensor, height: Tensor, prev_q: Tensor, chunk: int) -> dict[str, Tensor]:
    """Our decision with the rotations fed ``chunk`` at a time (the model's own padding, rotation and crop)."""
    raw = model._raw_stack(color, height, prev_q)
    b, _, h, w = raw.shape
    angles = model.angles
    maps: dict[str, list[Tensor]] = {p: [] for p in OURS}
    for start in range(0, model.rotations, chunk):
        part = angles[start : start + chunk]
        x, offsets = model._canonical_inputs(raw, part)
        for p in OURS:
            maps[p].append(model._run(p, x, part, offsets, (h, w), b))
    return {p: torch.cat(q, dim=1) for p, q in maps.items()}


def fold_batch_norm(model: PACRoManNet) -> PACRoManNet:
    """A copy with every eval-mode batch norm folded into the (transposed) convolution before it."""
    folded = copy.deepcopy(model).eval()
    pairs = [("conv1", "bn1", False), ("conv2", "bn2", False), ("conv3", "bn3", False), ("deconv1", "bn4", True),
             ("deconv2", "bn5", True)]
    for net in folded.nets.values():
        layers = [(net, conv, bn, transpose) for conv, bn, transpose in pairs]
        layers += [(block, conv, bn, False) for block in net.res for conv, bn in (("conv1", "bn1"), ("conv2", "bn2"))]
        for owner, conv, bn, transpose in layers:
            setattr(owner, conv, fuse_conv_bn_eval(getattr(owner, conv), getattr(owner, bn), transpose=transpose))
            setattr(owner, bn, nn.Identity())
    return folded


@contextmanager
def no_mkldnn() -> Iterator[None]:
    with torch.no_grad(), torch.backends.mkldnn.flags(enabled=False):
        yield


def max_difference(a: dict[str, Tensor], b: dict[str, Tensor]) -> float:
    return max(float((a[p] - b[p]).abs().max()) for p in a)


# -- one preset -----------------------------------------------------------------------------------------------
Contender = tuple[Callable[[], Any], Callable[[], AbstractContextManager[Any]]]


def measure_preset(preset: str, repeats: int, variants: bool) -> dict[str, Any]:
    config = load_config(preset)
    n, _ = MapGrid(config.sim.heightmap.resolution, config.sim.workspace).shape  # square: the paper's presets
    rotations, channels = config.env.rotations, config.model.channels
    torch.manual_seed(0)
    model = PACRoManNet(channels, rotations, config.model.use_prev_q, ALL, config.model.dropout).eval()
    eager = PACRoManNet(channels, rotations, config.model.use_prev_q, ALL, config.model.dropout, channels_last=False)
    eager.load_state_dict(model.state_dict())
    eager.eval()
    fast = PACRoManNet(channels, rotations, config.model.use_prev_q, ALL, config.model.dropout, precision="bfloat16")
    fast.load_state_dict(model.state_dict())
    fast.eval()
    folded = fold_batch_norm(model)

    rng = np.random.default_rng(0)
    color = torch.from_numpy(rng.integers(0, 256, (1, n, n, 3), dtype=np.uint8))
    height = torch.from_numpy(rng.uniform(0.0, 0.1, (1, n, n)).astype(np.float32))
    prev_q = torch.from_numpy(rng.normal(0.0, 0.1, (1, n, n)).astype(np.float32))
    inputs = (color, height, prev_q)
    gen = torch.Generator().manual_seed(0)
    a, b = torch.randn(MATMUL_N, MATMUL_N, generator=gen), torch.randn(MATMUL_N, MATMUL_N, generator=gen)
    product = torch.empty(MATMUL_N, MATMUL_N)
    a16, b16, product16 = a.bfloat16(), b.bfloat16(), product.bfloat16()

    def matmul() -> None:
        torch.mm(a, b, out=product)

    def matmul_bfloat16() -> None:
        torch.mm(a16, b16, out=product16)

    contenders: dict[str, Contender] = {
        "ours": (lambda: ours(model, *inputs), torch.no_grad),
        "anchor": (lambda: anchor(eager, *inputs), torch.no_grad),
        "matmul": (matmul, torch.no_grad),
        "place": (lambda: model(*inputs, ("place",)), torch.no_grad),
        "bfloat16": (lambda: ours(fast, *inputs), torch.no_grad),
        "matmul_bfloat16": (matmul_bfloat16, torch.no_grad),
    }
    if variants:
        contenders["inference_mode"] = (lambda: ours(model, *inputs), torch.inference_mode)
        if preset == "cpu":  # the slow fallback costs minutes at the paper preset
            contenders["mkldnn_off"] = (lambda: ours(model, *inputs), no_mkldnn)
        contenders["batch_norm_folded"] = (lambda: ours(folded, *inputs), torch.no_grad)
        for chunk in (1, 2):
            contenders[f"rotations_{chunk}_at_a_time"] = (
                lambda chunk=chunk: ours_in_chunks(model, *inputs, chunk), torch.no_grad)
        contenders["batch_norm_folded_rotations_1_at_a_time"] = (
            lambda: ours_in_chunks(folded, *inputs, 1), torch.no_grad)

    # warm-up: one call of each; these calls also count the FLOPs and give the outputs that are compared
    outputs: dict[str, Any] = {}
    with torch.no_grad():
        with counting(model) as our_count:
            outputs["ours"] = contenders["ours"][0]()
        with counting(eager) as anchor_count:
            outputs["anchor"] = contenders["anchor"][0]()
    for name, (fn, context) in contenders.items():
        if name not in outputs:
            with context():
                outputs[name] = fn()
    reference = outputs["ours"]

    times: dict[str, list[float]] = {name: [] for name in contenders}
    for _ in range(repeats):
        for name, (fn, context) in contenders.items():
            with context():
                start = time.perf_counter()
                fn()
                times[name].append(time.perf_counter() - start)
    seconds = {name: statistics.median(t) for name, t in times.items()}

    matmul_gflop_per_s = 2 * MATMUL_N**3 / seconds["matmul"] / 1e9
    matmul_bfloat16_gflop_per_s = 2 * MATMUL_N**3 / seconds["matmul_bfloat16"] / 1e9
    our_gflop, anchor_gflop = our_count["flops"] / 1e9, anchor_count["flops"] / 1e9
    result: dict[str, Any] = {
        "map": f"{n} x {n}",
        "rotations": rotations,
        "channels": channels,
        "padded": {"ours": rotation_padding(n, n), "anchor": anchor_side(n)},
        "ours_s": seconds["ours"],
        "ours_times": times["ours"],
        "anchor_s": seconds["anchor"],
        "anchor_times": times["anchor"],
        "ratio": seconds["anchor"] / seconds["ours"],
        "ratio_per_round": [x / y for x, y in zip(times["anchor"], times["ours"], strict=True)],
        "ours_gflop": our_gflop,
        "anchor_gflop": anchor_gflop,
        "ours_gflop_output_based": our_count["output_based"] / 1e9,
        "anchor_gflop_output_based": anchor_count["output_based"] / 1e9,
        "ours_gflop_per_s": our_gflop / seconds["ours"],
        "anchor_gflop_per_s": anchor_gflop / seconds["anchor"],
        "matmul_gflop_per_s": matmul_gflop_per_s,
        "matmul_times": times["matmul"],
        "ours_roofline_fraction": our_gflop / seconds["ours"] / matmul_gflop_per_s,
        "anchor_roofline_fraction": anchor_gflop / seconds["anchor"] / matmul_gflop_per_s,
        "max_abs_difference": max_difference({**reference, **outputs["place"]}, outputs["anchor"]),
        "place": {
            "s": seconds["place"],
            "times": times["place"],
            "ratio": seconds["anchor"] / seconds["place"],
        },
        "bound": {
            "ours_s_at_roofline": (at_roofline := our_gflop / matmul_gflop_per_s),
            "ratio_at_roofline": seconds["anchor"] / at_roofline,
            "roofline_fraction_for_target_ratio": TARGET_RATIO * at_roofline / seconds["anchor"],
        },
        "bfloat16": {
            "s": seconds["bfloat16"],
            "times": times["bfloat16"],
            "ratio": seconds["anchor"] / seconds["bfloat16"],
            "speed_up_over_float32": seconds["ours"] / seconds["bfloat16"],
            "max_abs_difference": max_difference(outputs["bfloat16"], reference),
            "q_spread": max(float(q.max() - q.min()) for q in reference.values()),
            "gflop_per_s": our_gflop / seconds["bfloat16"],
            "matmul_gflop_per_s": matmul_bfloat16_gflop_per_s,
            "roofline_fraction": our_gflop / seconds["bfloat16"] / matmul_bfloat16_gflop_per_s,
        },
    }
    result["variants"] = {
        name: {
            "s": seconds[name],
            "times": times[name],
            "speed_up": seconds["ours"] / seconds[name],
            "max_abs_difference": (diff := max_difference(outputs[name], reference)),
            "equal_within_1e-5": diff <= TOLERANCE,
        }
        for name in contenders
        if name not in ("ours", "anchor", "matmul", "place", "bfloat16", "matmul_bfloat16")
    }
    return result


# -- what else ran --------------------------------------------------------------------------------------------
def training_jobs() -> str | None:
    """The command lines of other training runs, if any are running."""
    try:
        found = subprocess.run(["pgrep", "-af", "romannet train"], capture_output=True, text=True, check=False)
    except OSError:
        return None
    return "; ".join(found.stdout.splitlines()) or None


def cpu_seconds() -> tuple[float, float] | None:
    """(busy seconds of all CPUs so far, from /proc/stat, steal included; this process's CPU seconds)."""
    try:
        fields = [int(v) for v in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:9]]
    except (OSError, ValueError):
        return None
    user, nice, system, _idle, _iowait, irq, softirq, steal = fields
    mine = os.times()
    return (user + nice + system + irq + softirq + steal) / os.sysconf("SC_CLK_TCK"), mine.user + mine.system


def others_share(before: tuple[float, float] | None, wall: float) -> float | None:
    """Cores' worth of CPU that other processes (or the hypervisor's steal) used since ``before``."""
    after = cpu_seconds()
    if before is None or after is None or wall <= 0:
        return None
    return max(0.0, (after[0] - before[0]) - (after[1] - before[1])) / wall


# -- report ---------------------------------------------------------------------------------------------------
def table(results: dict[str, Any]) -> str:
    rows = [
        "| preset | map | R | ch | ours | anchor | anchor / ours | ours GFLOP | anchor GFLOP | ours GFLOP/s "
        "| anchor GFLOP/s | matmul GFLOP/s | ours / matmul | anchor / matmul | max abs diff | place | anchor / place "
        "| anchor / ours at roofline |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for preset in ("cpu", "paper"):
        r = results[preset]
        rows.append(
            f"| {preset} | {r['map']} | {r['rotations']} | {r['channels']} | {r['ours_s']:.3f} s "
            f"| {r['anchor_s']:.3f} s | {r['ratio']:.2f}x | {r['ours_gflop']:.1f} | {r['anchor_gflop']:.1f} "
            f"| {r['ours_gflop_per_s']:.0f} | {r['anchor_gflop_per_s']:.0f} | {r['matmul_gflop_per_s']:.0f} "
            f"| {r['ours_roofline_fraction']:.0%} | {r['anchor_roofline_fraction']:.0%} "
            f"| {r['max_abs_difference']:.1e} | {r['place']['s']:.3f} s | {r['place']['ratio']:.2f}x "
            f"| {r['bound']['ratio_at_roofline']:.2f}x |"
        )
    variants = [(preset, name, v) for preset in ("cpu", "paper") for name, v in results[preset]["variants"].items()]
    if variants:
        rows += ["", "| preset | variant of ours | seconds | speed-up over ours | max abs diff |"]
        rows.append("|---|---|---|---|---|")
        for preset, name, v in variants:
            diff = v["max_abs_difference"]
            rows.append(f"| {preset} | {name} | {v['s']:.3f} s | {v['speed_up']:.2f}x | {diff:.1e} |")
    rows += ["", "| preset | ours in bfloat16 | anchor / it | over float32 ours | GFLOP/s | bfloat16 matmul GFLOP/s "
             "| fraction | max abs diff / spread |", "|---|---|---|---|---|---|---|---|"]
    for preset in ("cpu", "paper"):
        f = results[preset]["bfloat16"]
        rows.append(f"| {preset} | {f['s']:.3f} s | {f['ratio']:.2f}x | {f['speed_up_over_float32']:.2f}x "
                    f"| {f['gflop_per_s']:.0f} | {f['matmul_gflop_per_s']:.0f} | {f['roofline_fraction']:.0%} "
                    f"| {f['max_abs_difference'] / f['q_spread']:.1%} |")
    m = results["matmul"]
    rows += ["", f"matmul {m['n']} x {m['n']} fp32, median of all rounds: {m['gflop_per_s']:.0f} GFLOP/s"]
    return "\n".join(rows)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="timed rounds at the CPU preset")
    parser.add_argument("--paper-repeats", type=int, default=2, help="timed rounds at the paper preset")
    parser.add_argument("--no-variants", action="store_true", help="skip the variants of our decision")
    args = parser.parse_args()
    torch.set_num_threads(2)
    warnings.filterwarnings("ignore", message="TF32 acceleration")  # printed by mkldnn.flags() on every CPU
    seen: list[str] = []
    others: dict[str, float | None] = {}
    results: dict[str, Any] = {"flop_count": FLOP_COUNT}
    for preset, repeats in (("cpu", args.repeats), ("paper", args.paper_repeats)):
        jobs = training_jobs()
        if jobs:
            seen.append(f"before {preset}: {jobs}")
        mark, start = cpu_seconds(), time.perf_counter()
        results[preset] = measure_preset(preset, repeats, not args.no_variants)
        others[preset] = others_share(mark, time.perf_counter() - start)
        print(preset, {k: v for k, v in results[preset].items() if not k.endswith(("times", "variants"))}, flush=True)
    jobs = training_jobs()
    if jobs:
        seen.append(f"at the end: {jobs}")
    all_matmul = results["cpu"]["matmul_times"] + results["paper"]["matmul_times"]
    results["matmul"] = {"n": MATMUL_N, "seconds": statistics.median(all_matmul),
                         "gflop_per_s": 2 * MATMUL_N**3 / statistics.median(all_matmul) / 1e9}
    results["other_processes_cores"] = others  # CPU used beside this process, in cores (of 2), per preset
    busy = {part: share for part, share in others.items() if share is not None and share > 0.1}
    if busy:
        seen.append("CPU used by other processes, in cores: " + ", ".join(f"{k} {v:.2f}" for k, v in busy.items()))
    cpu, paper = results["cpu"], results["paper"]
    results["targets"] = {
        "ratio_cpu": TARGET_RATIO,
        "ratio_cpu_met": cpu["ratio"] >= TARGET_RATIO,
        "ratio_cpu_bfloat16_met": cpu["bfloat16"]["ratio"] >= TARGET_RATIO,
        "ratio_cpu_place_met": cpu["place"]["ratio"] >= TARGET_RATIO,
        "roofline_fraction": TARGET_FRACTION,
        "roofline_fraction_met_cpu": cpu["ours_roofline_fraction"] >= TARGET_FRACTION,
        "roofline_fraction_met_paper": paper["ours_roofline_fraction"] >= TARGET_FRACTION,
        "same_q_maps_within_1e-5": max(cpu["max_abs_difference"], paper["max_abs_difference"]) <= TOLERANCE,
    }
    if seen:
        results["other_load"] = "other work ran beside this measurement: " + "; ".join(seen)
    results["load_average"] = os.getloadavg()
    print(table(results))
    print("written", write("compute", results))


if __name__ == "__main__":
    main()
