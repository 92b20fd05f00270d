"""Where the networks run: ``--device auto|cpu|cuda|cuda:N|mps``, a property of the command and of the machine.

A device is never part of a run's configuration: a run trained on a GPU is evaluated on a CPU-only machine with the
default ``auto``, and the other way round. What a command asked for and what it used are recorded in its provenance
record in ``config.json`` (``romannet.provenance``), with the devices of its Ray workers where it has any.

The networks and every tensor they touch live on the device; observations, the replay and the demonstrations stay
in host memory as NumPy arrays and move to the device when a step uses them (``to_device``: through pinned memory
and an asynchronous copy on CUDA). What a step needs back on the host (a decision's actions, a learning step's loss)
comes back with one wait for the device (``fetch``), not one per value.
"""

from __future__ import annotations

import math
import re

import numpy as np
import torch
from torch import Tensor

from romannet.errors import RomannetError

#: What ``--device`` takes, as its help and its error messages say it.
DEVICE_CHOICES = "auto (CUDA if available, else the CPU), cpu, cuda, cuda:N or mps"
_DEVICE = re.compile(r"auto|cpu|cuda(:\d+)?|mps")


def resolve_device(asked: str | torch.device = "auto", flag: str = "--device") -> torch.device:
    """The device ``asked`` names on this machine: ``auto`` is the current CUDA device if CUDA is available, else
    the CPU; ``cuda`` is the current CUDA device. A device that is not here, or no device at all, is refused in one
    line naming ``flag``."""
    text = _checked(asked, flag)
    if text == "auto":
        return _current_cuda() if torch.cuda.is_available() else torch.device("cpu")
    device = torch.device(text)
    if device.type == "cuda":
        if not torch.cuda.is_available():
            raise RomannetError(f"{flag} {text}: CUDA is not available on this machine ({_why_no_cuda()})")
        count = torch.cuda.device_count()
        if device.index is None:
            return _current_cuda()
        if device.index >= count:
            raise RomannetError(f"{flag} {text}: this machine has {count} CUDA device(s), cuda:0 to cuda:{count - 1}")
    if device.type == "mps" and not torch.backends.mps.is_available():
        raise RomannetError(f"{flag} {text}: MPS (the GPU of Apple silicon) is not available on this machine")
    return device


def _checked(asked: str | torch.device, flag: str) -> str:
    """``asked`` as text, refused in one line unless it names a device."""
    text = str(asked)
    if not _DEVICE.fullmatch(text):
        raise RomannetError(f"{flag} must be {DEVICE_CHOICES}, got {text!r}")
    return text


def _current_cuda() -> torch.device:
    return torch.device("cuda", torch.cuda.current_device())


def _why_no_cuda() -> str:
    if torch.version.cuda is None:
        return f"this PyTorch, {torch.__version__}, is built without CUDA"
    return "PyTorch is built with CUDA but sees no GPU (driver, CUDA_VISIBLE_DEVICES)"


def describe(device: torch.device) -> str:
    """The device as records name it: ``cpu``, ``mps``, or ``cuda:N (the GPU's name)``."""
    if device.type == "cuda":
        return f"{device} ({torch.cuda.get_device_name(device)})"
    return str(device)


def device_record(asked: str | torch.device, used: torch.device) -> dict[str, str]:
    """What a command asked for and what it used, for its provenance record."""
    return {"asked": str(asked), "used": describe(used)}


def worker_device(asked: str, cluster_gpus: float, count: int, flag: str = "--device") -> tuple[str, float]:
    """What each of ``count`` Ray workers (or actors) is handed to resolve in its own process, and its share of a
    GPU (Ray's ``num_gpus``), in a cluster of ``cluster_gpus`` GPUs.

    Ray hides the GPUs from a process that asks for none, and gives one that asks for a share the GPU it assigns
    (as its ``cuda:0``), so a CUDA device is asked for as Ray's share, ``min(1, cluster_gpus / count)`` each
    (workers beyond the GPUs share them: with one GPU, all of them). ``auto`` stays ``auto`` (each worker takes
    CUDA if its process sees it), ``cpu`` and ``mps`` are asked for as they are; an explicit CUDA device in a
    cluster without GPUs is refused in one line.
    """
    name = _checked(asked, flag)
    if name in ("cpu", "mps"):
        return name, 0.0
    if cluster_gpus <= 0:
        if name == "auto":
            return "cpu", 0.0
        raise RomannetError(f"{flag} {name}: the Ray cluster has no GPU for the workers")
    share = math.floor(min(1.0, cluster_gpus / count) * 10_000) / 10_000  # Ray keeps 4 decimals of a share
    return ("auto" if name == "auto" else "cuda"), share


def to_device(data: np.ndarray | Tensor, device: torch.device) -> Tensor:
    """Host data (a NumPy array or a tensor) on ``device``. On the CPU a NumPy array is shared, not copied; to a CUDA
    device it is staged in pinned memory and copied asynchronously (the stream runs the copy before any kernel
    that reads it, and the pinned buffer is kept until the copy is done)."""
    tensor = torch.as_tensor(data)
    if device.type == "cuda" and tensor.device.type == "cpu":
        return tensor.pin_memory().to(device, non_blocking=True)
    return tensor.to(device)


def fetch(*tensors: Tensor) -> tuple[Tensor, ...]:
    """``tensors`` on the host, with one wait for their device: the copies are queued together, then the device is
    waited for once. Host tensors come back as they are."""
    host = tuple(tensor.detach().to("cpu", non_blocking=True) for tensor in tensors)
    for device in {tensor.device for tensor in tensors if tensor.device.type != "cpu"}:
        synchronize(device)
    return host


def synchronize(device: torch.device) -> None:
    """Wait until ``device`` has done all the work queued on it (nothing to wait for on the CPU)."""
    if device.type == "cuda":
        torch.cuda.synchronize(device)
    elif device.type == "mps":
        torch.mps.synchronize()


def cuda_rng_state(device: torch.device) -> Tensor | None:
    """The random state of a CUDA ``device`` (its dropout draws), which a checkpoint keeps beside the CPU's; None
    elsewhere."""
    return torch.cuda.get_rng_state(device) if device.type == "cuda" else None


def restore_cuda_rng_state(device: torch.device, state: Tensor | None) -> None:
    """Put back a CUDA device's random state saved by ``cuda_rng_state`` (nothing for another device, or none)."""
    if device.type == "cuda" and state is not None:
        torch.cuda.set_rng_state(state, device)
