"""PAC-RoManNet: three GR-ConvNets (push, pick, place) scoring every pixel and every gripper rotation.

Frames and units (shared with the simulator in ``romannet.sim``):

* A map cell ``[i, j]`` (row ``i``, column ``j``) covers the workspace point
  ``x = -0.224 + (j + 0.5) * res``, ``y = -0.224 + (i + 0.5) * res`` (metres): columns run along +x, rows
  along +y.
* Rotation index ``r`` of ``R`` is the gripper yaw ``theta_r = r * 2 pi / R`` radians, counter-clockwise from
  +x towards +y. The gripper's x axis (the direction the jaws close along; the push direction) is
  ``(cos theta, sin theta)`` in ``(x, y)``, i.e. ``(d_col, d_row) = (cos theta, sin theta)`` in a map.
* For rotation ``r`` the input maps are rotated so that direction ``theta_r`` lands on +column (the
  "canonical view", in which the gripper always acts along +x), the network runs on that view, and its output
  is rotated back to the map frame. A Q map ``q[r, i, j]`` therefore scores the action at cell ``[i, j]`` with
  yaw ``theta_r``.

Inputs of every network (per observation): the colour map (3 channels), the height map (1 channel) and, unless
``use_prev_q=False`` (the RoManNet ablation), the previous action's Q map (1 channel).

Choices the paper leaves open, made here:

* Input normalisation: colour ``uint8`` is divided by 255 (a float colour map is taken to be in [0, 1]
  already), then normalised with the ImageNet mean (0.485, 0.456, 0.406) and std (0.229, 0.224, 0.225);
  height (metres) as ``(h - 0.01) / 0.03`` (RoManNet's depth normalisation). The previous Q map enters
  unscaled and detached (no gradient flows into the previous step). The three are stacked as channels
  ``[R, G, B, height, prev_q]``.
* Padding: the raw maps (colour 0 = black, height 0 m = table level, previous Q 0) are zero-padded to a
  square of side ``S = rotation_padding(H, W)``, the map's diagonal rounded up to a multiple of 4
  (224 x 224 -> 320, as in RoManNet), so no rotation cuts a corner; the outputs are cropped back to H x W.
  Normalisation is applied after padding and rotating, so the padded and rotated-in regions read as an empty
  black table everywhere.
* Interpolation: ``torch.nn.functional.affine_grid`` / ``grid_sample`` with ``align_corners=False``, bilinear
  for the inputs and bilinear for the outputs (so gradients reach all four neighbouring canonical pixels),
  zeros outside. Rotations by multiples of 90 degrees are exact; others blur by one bilinear pass each way,
  and the map's outermost ring of cells blends with the padding.
* Batching: all R rotations (times the B observations) go through a network as one batch; the rotated input
  stack is computed once and shared by the networks that run. Only the requested networks run.
* Dropout sits on the head input of each GR-ConvNet (p = ``dropout``), active in training mode only.
* Batch norm follows the module's mode, which the caller sets: the learners' decisions
  (``romannet.learning.agent.decision_mode``) normalise with the statistics of the observation at hand by
  default (``decision_norm = "batch"``) or with the running statistics (``"running"``, ``model.eval()``); the
  learning step trains ``forward_rotation`` in training mode.
* Memory format: ``channels_last=True`` (default) runs the convolutions in NHWC order, which was the faster
  on 2 CPU threads at both presets, for decisions and for the learning step (``benchmarks/timings/learner.py``
  times both as they run; ``benchmarks/timings/gpu.py`` times either order on a GPU). The parameters stay
  contiguous (safetensors-friendly) and the outputs equal the NCHW path within float round-off (~1e-6).
* Device: the module runs where its parameters are (``.to(device)``); inputs may be NumPy arrays or tensors
  anywhere, and move to that device (``romannet.devices.to_device``). ``rank_actions`` brings a decision's
  actions back to the host in one transfer.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Mapping, Sequence
from typing import Literal, NamedTuple

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from romannet.devices import fetch, to_device
from romannet.models.grconvnet import GRConvNet
from romannet.models.rotations import rotate_maps, rotation_angles, rotation_padding, unrotate_maps
from romannet.models.transport import transport
from romannet.sim import PRIMITIVES
from romannet.sim.actions import PixelAction

__all__ = [
    "IMAGENET_MEAN",
    "IMAGENET_STD",
    "PRECISIONS",
    "PRIMITIVES",
    "PACRoManNet",
    "Ranking",
    "ScoredAction",
    "greedy_action",
    "rank_actions",
    "rotate_maps",
    "rotation_angles",
    "rotation_padding",
    "unrotate_maps",
]

IMAGENET_MEAN: tuple[float, float, float] = (0.485, 0.456, 0.406)
IMAGENET_STD: tuple[float, float, float] = (0.229, 0.224, 0.225)
HEIGHT_OFFSET = 0.01  # metres
HEIGHT_SCALE = 0.03  # metres
#: The networks' arithmetic (``model.precision``) and the autocast type of each (None: no autocast).
PRECISIONS: dict[str, torch.dtype | None] = {"float32": None, "bfloat16": torch.bfloat16, "float16": torch.float16}


def arithmetic(precision: str, device: torch.device) -> torch.autocast:
    """The autocast context of a ``PRECISIONS`` name on ``device`` (a disabled one for float32)."""
    dtype = PRECISIONS[precision]
    return torch.autocast(device.type, dtype=dtype or torch.bfloat16, enabled=dtype is not None)


class ScoredAction(NamedTuple):
    """A pixel action and its Q value (the network's output at its cell of its primitive's map)."""

    action: PixelAction
    q: float


class PACRoManNet(nn.Module):
    """The push / pick / place Q networks with rotation handling.

    Args:
        channels: GR-ConvNet width ``ch`` (32 in the paper).
        rotations: number of gripper yaws R (18 in the paper: 0, 20, ..., 340 degrees).
        use_prev_q: feed the previous action's Q map as a 5th input channel (PAC-RoManNet); ``False`` gives
            RoManNet's 4-channel input and ignores ``prev_q``.
        primitives: which networks to build, a subset of ``("push", "pick", "place")`` in any order.
        dropout: dropout probability on the GR-ConvNet heads.
        channels_last: NHWC convolutions (faster on CPU, same results within round-off).
        place_crop: 0 (default, the paper's PlaceNet): the place network is a GR-ConvNet on the rotated views, as
            every other, conditioned on the pick only through its previous-action input. An odd number of cells:
            PlaceNet is a transport (``romannet.models.transport``, ``transport``) of two GR-ConvNets of
            ``place_features`` heads each, "place" over the whole map and "place_query" over a ``place_crop``
            cells window around the pick, turned R ways; their cross-correlation is its (R, H, W) logits, rotation
            r the place's yaw relative to the pick's, divided by sqrt(place_crop^2 * place_features), the number of
            products each logit sums (as scaled dot-product attention): the GR-ConvNets' batch-normalised features
            start near unit scale, and unscaled logits started tens of nats apart, so that the first place losses
            were over a hundred nats and fell slowly. Both take colour and height alone (4 channels): the window is
            their view of the pick. Ours, not the paper's (``ImitationConfig.place_condition = "pick-crop"``).
        place_features: the transport's feature channels (``place_crop`` > 0 only).
        half_turn: the primitives whose R rotations span half a turn, ``theta_r = r * pi / R`` (a parallel-jaw
            pick at theta and at theta + pi is the same grasp: twice the angular resolution for the same cost);
            the others span the whole turn.
        head_init: each GR-ConvNet's head convolution at the start: ``"xavier"`` as every layer, or ``"zero"``
            (weights 0 and bias ``initial_q``: every Q map starts at ``initial_q``; the earlier layers are drawn
            as with ``"xavier"``).
        initial_q: with ``head_init="zero"``, the value every Q map starts at (reward units): 0 lies below every
            label; a value above the failures' labels is optimistic, so an untried primitive keeps looking better
            than one that has been tried and failed until it is tried too. Must be 0 with ``"xavier"``.
        precision: the GR-ConvNets' arithmetic: ``"float32"``, ``"bfloat16"`` or ``"float16"`` (autocast; the
            weights, the rotations and the returned maps stay float32; float16 is meant for CUDA, and its
            learners scale the loss, see ``romannet.learning.step.make_grad_scaler``). On a Xeon with AMX,
            bfloat16 makes a train-demos step faster; CPUs without bfloat16 units run it slower. The speed-up and
            how far the maps lie from float32's: benchmarks/results/precision.json (``python -m
            benchmarks.timings.precision``); on a GPU, ``python -m benchmarks.timings.gpu`` measures each.

    Attributes:
        nets: ``nn.ModuleDict`` primitive -> ``GRConvNet(in_channels, channels, heads=1)``; with ``place_crop``,
            "place" and "place_query" -> ``GRConvNet(4, channels, heads=place_features)``.
        in_channels: 5 or 4.
    """

    def __init__(
        self,
        channels: int = 32,
        rotations: int = 18,
        use_prev_q: bool = True,
        primitives: tuple[str, ...] = PRIMITIVES,
        dropout: float = 0.1,
        *,
        channels_last: bool = True,
        precision: Literal["float32", "bfloat16", "float16"] = "float32",
        head_init: Literal["xavier", "zero"] = "xavier",
        initial_q: float = 0.0,
        half_turn: tuple[str, ...] = (),
        place_crop: int = 0,
        place_features: int = 3,
    ) -> None:
        super().__init__()
        if head_init not in ("xavier", "zero"):
            raise ValueError(f"head_init must be 'xavier' or 'zero', got {head_init!r}")
        if initial_q != 0.0 and head_init != "zero":
            raise ValueError(f"initial_q needs head_init 'zero', got initial_q {initial_q} with {head_init!r}")
        if precision not in PRECISIONS:
            raise ValueError(f"precision must be one of {', '.join(PRECISIONS)}, got {precision!r}")
        self.precision = precision
        primitives = tuple(primitives)
        unknown = [p for p in primitives if p not in PRIMITIVES]
        if unknown or not primitives or len(set(primitives)) != len(primitives):
            raise ValueError(f"primitives must be distinct names from {PRIMITIVES}, got {primitives}")
        if rotations < 1:
            raise ValueError(f"rotations must be >= 1, got {rotations}")
        if place_crop < 0 or (place_crop and place_crop % 2 == 0) or place_features < 1:
            raise ValueError(f"place_crop must be 0 or an odd number of cells and place_features >= 1, got "
                             f"{place_crop} and {place_features}")
        if place_crop and head_init == "zero":  # zero keys and queries: a correlation with no gradient
            raise ValueError("a transport PlaceNet (place_crop > 0) needs head_init 'xavier'")
        self.channels = channels
        self.rotations = rotations
        self.use_prev_q = use_prev_q
        self.primitives = primitives
        self.in_channels = 5 if use_prev_q else 4
        self.half_turn = tuple(half_turn)
        self.place_crop = place_crop if "place" in primitives else 0
        self.nets = nn.ModuleDict()
        for p in primitives:
            if p == "place" and self.place_crop:
                for name in ("place", "place_query"):
                    self.nets[name] = GRConvNet(4, channels, place_features, dropout, channels_last=channels_last)
                continue
            self.nets[p] = GRConvNet(self.in_channels, channels, 1, dropout, channels_last=channels_last)
            if head_init == "zero":
                for head in self.nets[p].head_conv:
                    nn.init.zeros_(head.weight)
                    nn.init.constant_(head.bias, initial_q)
        self.register_buffer("_mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("_std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1), persistent=False)

    # ----------------------------------------------------------------------------------------------------
    @property
    def angles(self) -> Tensor:
        """(R,) float64 radians, ``theta_r = r * 2 pi / R``."""
        return rotation_angles(self.rotations)

    def angles_of(self, primitive: str) -> Tensor:
        """(R,) float64 radians of ``primitive``'s rotations: ``r * pi / R`` for a half-turn one, else ``angles``."""
        if primitive in self.half_turn:
            return torch.arange(self.rotations, dtype=torch.float64) * (math.pi / self.rotations)
        return self.angles

    @property
    def device(self) -> torch.device:
        """Where the networks run (their parameters' device)."""
        return self._mean.device

    def _device_dtype(self) -> tuple[torch.device, torch.dtype]:
        # the normalisation buffer follows .to(device / dtype) like the parameters
        return self._mean.device, self._mean.dtype

    def _raw_stack(self, color: Tensor, height: Tensor, prev_q: Tensor | None) -> Tensor:
        """(B, H, W, 3) colour, (B, H, W) height [m], (B, H, W) previous Q -> (B, C, H, W) raw float stack.

        Colour is scaled to [0, 1] (uint8 / 255); nothing else is normalised yet (that happens after padding
        and rotating, see ``_normalise``).
        """
        device, dtype = self._device_dtype()
        color = to_device(color, device)
        height = to_device(height, device)
        if color.dim() != 4 or color.shape[-1] != 3:
            raise ValueError(f"color must be (B, H, W, 3), got {tuple(color.shape)}")
        b, h, w, _ = color.shape
        if tuple(height.shape) != (b, h, w):
            raise ValueError(f"height must be (B, H, W) = {(b, h, w)}, got {tuple(height.shape)}")
        rgb = color.to(dtype) / 255.0 if color.dtype == torch.uint8 else color.to(dtype)
        channels = [rgb.permute(0, 3, 1, 2), height.to(dtype).unsqueeze(1)]
        if self.use_prev_q:
            if prev_q is None:
                q = torch.zeros(b, 1, h, w, device=device, dtype=dtype)
            else:
                q = to_device(prev_q, device).detach().to(dtype)
                if tuple(q.shape) != (b, h, w):
                    raise ValueError(f"prev_q must be (B, H, W) = {(b, h, w)}, got {tuple(q.shape)}")
                q = q.unsqueeze(1)
            channels.append(q)
        return torch.cat(channels, dim=1)

    def _normalise(self, x: Tensor) -> Tensor:
        """Raw stack (N, C, S, S) -> network input: ImageNet colour, (h - 0.01) / 0.03 height, Q unchanged."""
        rgb = (x[:, :3] - self._mean) / self._std
        hgt = (x[:, 3:4] - HEIGHT_OFFSET) / HEIGHT_SCALE
        return torch.cat([rgb, hgt, x[:, 4:]], dim=1)

    def _canonical_inputs(self, raw: Tensor, angles: Tensor) -> tuple[Tensor, tuple[int, int]]:
        """Pad (B, C, H, W) to S x S, rotate each observation by every angle -> (B * A, C, S, S) normalised.

        Batch order is observation-major: index ``b * A + a``. Also returns the (top, left) padding offsets.
        """
        b, c, h, w = raw.shape
        s = rotation_padding(h, w)
        top, left = (s - h) // 2, (s - w) // 2
        padded = F.pad(raw, (left, s - w - left, top, s - h - top))
        a = angles.numel()
        rep = padded.unsqueeze(1).expand(b, a, c, s, s).reshape(b * a, c, s, s)
        rotated = rotate_maps(rep, angles.repeat(b), mode="bilinear")
        return self._normalise(rotated), (top, left)

    def _run(
        self,
        primitive: str,
        x: Tensor,
        angles: Tensor,
        offsets: tuple[int, int],
        hw: tuple[int, int],
        batch: int,
    ) -> Tensor:
        """Net on the canonical stack, rotate back, crop: -> (B, A, H, W)."""
        with arithmetic(self.precision, x.device):
            out = self.nets[primitive](x)  # (B * A, 1, S, S)
        out = out.to(x.dtype)
        back = unrotate_maps(out, angles.repeat(batch), mode="bilinear")
        top, left = offsets
        h, w = hw
        return back[:, 0, top : top + h, left : left + w].reshape(batch, angles.numel(), h, w)

    def _check_primitive(self, primitive: str) -> None:
        if primitive not in self.primitives:
            raise ValueError(f"no {primitive!r} network in this model (built: {self.primitives})")
        if primitive == "place" and self.place_crop:
            raise ValueError("this PlaceNet is a transport (place_crop > 0): score its places with transport()")

    # ----------------------------------------------------------------------------------------------------
    def forward(
        self,
        color: Tensor,
        height: Tensor,
        prev_q: Tensor | None = None,
        primitives: Sequence[str] | None = None,
    ) -> dict[str, Tensor]:
        """Q maps of every rotation for the requested primitives.

        Args:
            color: (B, H, W, 3) uint8 (0-255) or float (0-1) colour map.
            height: (B, H, W) float height above the table, metres.
            prev_q: (B, H, W) float map-frame Q map of the previously executed action (e.g. ``q[prim][r]`` of
                the last step), or None for zeros (start of a trial). Ignored when ``use_prev_q=False``.
            primitives: which networks to run (default: all built ones), in the order of the returned dict.

        Returns:
            ``{primitive: (B, R, H, W) float}``; ``[b, r, i, j]`` scores acting at cell ``[i, j]`` with yaw
            ``theta_r``. Gradients flow unless called under ``torch.no_grad()``.
        """
        names = self.primitives if primitives is None else tuple(primitives)
        if isinstance(primitives, str):
            names = (primitives,)
        for p in names:
            self._check_primitive(p)
        raw = self._raw_stack(color, height, prev_q)
        b, _, h, w = raw.shape
        views: dict[bool, tuple[Tensor, Tensor, tuple[int, int]]] = {}  # the rotated inputs, once per span
        q_maps = {}
        for p in names:
            span = p in self.half_turn
            if span not in views:
                angles = self.angles_of(p)
                views[span] = (angles, *self._canonical_inputs(raw, angles))
            angles, x, offsets = views[span]
            q_maps[p] = self._run(p, x, angles, offsets, (h, w), b)
        return q_maps

    def forward_rotation(
        self,
        color: Tensor,
        height: Tensor,
        prev_q: Tensor | None,
        primitive: str,
        rotation: int,
    ) -> Tensor:
        """Q map of one rotation of one network, with gradients (the learning step trains on that one only).

        Same inputs as ``forward``; ``rotation`` is the index r in [0, R). Returns (B, H, W) float, equal to
        ``forward(...)[primitive][:, rotation]`` (in eval mode, up to float round-off).
        """
        return self.forward_rotations(color, height, prev_q, primitive, (rotation,))[:, 0]

    def forward_rotations(
        self,
        color: Tensor,
        height: Tensor,
        prev_q: Tensor | None,
        primitive: str,
        rotations: Sequence[int],
    ) -> Tensor:
        """Q maps of some rotations of one network, batched, with gradients (a learner that scores a subset of
        the rotations pays for those only).

        Same inputs as ``forward``; ``rotations`` are K indices in [0, R). Returns (B, K, H, W) float, whose
        [:, k] equals ``forward(...)[primitive][:, rotations[k]]`` (in eval mode, up to float round-off).
        """
        self._check_primitive(primitive)
        indices = [int(r) for r in rotations]
        if not indices or not all(0 <= r < self.rotations for r in indices):
            raise ValueError(f"rotations must be indices in [0, {self.rotations}), got {list(rotations)}")
        raw = self._raw_stack(color, height, prev_q)
        b, _, h, w = raw.shape
        angles = self.angles_of(primitive)[indices]
        x, offsets = self._canonical_inputs(raw, angles)
        return self._run(primitive, x, angles, offsets, (h, w), b)


    def transport(self, color: Tensor, height: Tensor, pick: Tensor) -> Tensor:
        """A transport PlaceNet's logits (B, R, H, W) (``place_crop`` > 0) for the pick cells ``pick`` (B, 2) (row,
        column): [b, r, i, j] scores placing at cell [i, j] with yaw theta_r relative to the pick's. Same colour and
        height as ``forward``; no previous-action input. Gradients flow unless called under ``torch.no_grad()``."""
        if not self.place_crop:
            raise ValueError("this model's PlaceNet scores rotated views (place_crop = 0): call forward()")
        raw = self._raw_stack(color, height, None)[:, :4]
        with arithmetic(self.precision, raw.device):
            logits = transport(self.nets["place"], self.nets["place_query"], self._normalise, raw, pick,
                               self.place_crop, self.rotations, multiple=4)
        return logits.to(raw.dtype) / math.sqrt(self.place_crop**2 * self.nets["place"].heads)


# --------------------------------------------------------------------------------------------------------
class Ranking(NamedTuple):
    """A decision's candidates: the best action over all Q maps, and each map's k best, best first."""

    greedy: ScoredAction
    top: dict[str, list[ScoredAction]]


def _flatten_maps(q_maps: Mapping[str, Tensor]) -> tuple[list[str], list[tuple[int, int, int]], list[int], Tensor]:
    if not q_maps:
        raise ValueError("q_maps is empty")
    names, shapes, offsets, flats = [], [], [], []
    total = 0
    for name, q in q_maps.items():
        q = torch.as_tensor(q)
        if q.dim() != 3:
            raise ValueError(f"Q maps must be (R, H, W); {name!r} is {tuple(q.shape)}")
        names.append(name)
        shapes.append(tuple(q.shape))
        offsets.append(total)
        total += q.numel()
        flats.append(q.detach().reshape(-1))
    device = flats[0].device
    flat = torch.cat([f.to(device) for f in flats])  # promotes to the widest dtype given
    return names, shapes, offsets, flat


def _top_indices(flat: Tensor, k: int) -> Tensor:
    """The flat indices of the ``min(k, N)`` largest of ``flat`` (N,), best first, equal values by lower index;
    exact at the k-th value too. Computed where ``flat`` is, without waiting for its device."""
    k = min(k, flat.numel())
    kth = torch.topk(flat, k, sorted=True).values[-1]
    above = flat > kth  # fewer than k
    equal = flat == kth
    chosen = above | (equal & (torch.cumsum(equal, 0) <= k - above.sum()))  # k cells: the first equal ones
    # their indices in ascending order: the k largest of N - index over the chosen cells (0 elsewhere)
    n = flat.numel()
    index = n - torch.topk(torch.where(chosen, n - torch.arange(n, device=flat.device), 0), k, sorted=True).values
    return index[torch.sort(flat[index], descending=True, stable=True).indices]


def _decode(names, shapes, offsets, index: int, value: float) -> ScoredAction:
    k = bisect.bisect_right(offsets, index) - 1
    local = index - offsets[k]
    _, h, w = shapes[k]
    r, rest = divmod(local, h * w)
    i, j = divmod(rest, w)
    return ScoredAction(PixelAction(names[k], r, i, j), float(value))


def rank_actions(q_maps: Mapping[str, Tensor], k: int = 0) -> Ranking:
    """The greedy action over all given Q maps and the ``k`` best of each map, brought to the host in one transfer.

    Args:
        q_maps: ``{primitive: (R, H, W)}`` (e.g. ``{p: q[p][0] for p in q}`` from ``PACRoManNet.forward``), on any
            one device.
        k: candidates per map (0: none; above a map's cells, all of them).

    Returns:
        ``Ranking(greedy, top)``: the pixel action (primitive, rotation index r, row i, column j) and Q value of the
        best action, ties going to the primitive that comes first in ``q_maps``' order, then to the lowest flat
        index ``r * H * W + i * W + j``; and ``{primitive: its k best, best first}``, in the same tie order, exact
        at the k-th value too (empty lists for k = 0).
    """
    if k < 0:
        raise ValueError(f"k must be >= 0, got {k}")
    names, shapes, offsets, flat = _flatten_maps(q_maps)
    picks = [torch.argmax(flat).reshape(1)]  # torch.argmax returns the first maximal index
    if k:
        ends = [*offsets[1:], flat.numel()]
        picks += [start + _top_indices(flat[start:end], k) for start, end in zip(offsets, ends, strict=True)]
    index = torch.cat(picks)
    has_nan, index, values = fetch(torch.isnan(flat).any(), index, flat[index])
    if has_nan:
        raise ValueError("Q maps contain NaN")
    actions = [_decode(names, shapes, offsets, i, v) for i, v in zip(index.tolist(), values.tolist(), strict=True)]
    top, at = {}, 1
    for name, shape in zip(names, shapes, strict=True):
        count = min(k, math.prod(shape))
        top[name], at = actions[at : at + count], at + count
    return Ranking(actions[0], top)


def greedy_action(q_maps: Mapping[str, Tensor]) -> ScoredAction:
    """The best action over all given Q maps (``rank_actions(q_maps).greedy``)."""
    return rank_actions(q_maps).greedy
