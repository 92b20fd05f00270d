"""Devices: what --device resolves to on this machine, what Ray workers ask for, moving data to a device and back."""

import numpy as np
import pytest
import torch

from romannet.devices import (
    cuda_rng_state,
    device_record,
    fetch,
    resolve_device,
    restore_cuda_rng_state,
    to_device,
    worker_device,
)
from romannet.errors import RomannetError


def test_auto_is_the_cpu_without_cuda_and_cpu_is_always_there(no_cuda):
    assert resolve_device("auto") == torch.device("cpu")
    assert resolve_device("cpu") == torch.device("cpu")
    assert resolve_device(torch.device("cpu")) == torch.device("cpu")
    assert device_record("auto", resolve_device("auto")) == {"asked": "auto", "used": "cpu"}


@pytest.mark.parametrize("asked", ["cuda", "cuda:0", "cuda:1"])
def test_an_unavailable_cuda_device_is_refused_in_one_line(no_cuda, asked):
    with pytest.raises(RomannetError, match=f"^--device {asked}: CUDA is not available on this machine") as error:
        resolve_device(asked)
    assert "\n" not in str(error.value)


def test_a_cuda_index_beyond_the_machines_gpus_is_refused(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 2)
    with pytest.raises(RomannetError, match=r"--device cuda:2: this machine has 2 CUDA device\(s\), cuda:0 to cuda:1"):
        resolve_device("cuda:2")


def test_mps_without_apple_silicon_and_a_bad_name_are_refused(monkeypatch):
    monkeypatch.setattr(torch.backends.mps, "is_available", lambda: False)
    with pytest.raises(RomannetError, match="--device mps: MPS .* is not available"):
        resolve_device("mps")
    for bad in ("gpu", "cuda:", "cuda:x", "CPU", ""):
        with pytest.raises(RomannetError, match=r"--device must be auto \(CUDA if available, else the CPU\), cpu"):
            resolve_device(bad)
    with pytest.raises(RomannetError, match="^device must be"):
        resolve_device("tpu", flag="device")


@pytest.mark.parametrize(("asked", "gpus", "count", "expected"), [
    ("cpu", 4, 2, ("cpu", 0.0)),
    ("mps", 0, 2, ("mps", 0.0)),
    ("auto", 0, 2, ("cpu", 0.0)),  # Ray hides the GPUs of a worker that asks for none
    ("auto", 1, 4, ("auto", 0.25)),  # four workers share one GPU
    ("cuda", 1, 3, ("cuda", 0.3333)),  # shares Ray can add up within one GPU
    ("cuda:1", 2, 2, ("cuda", 1.0)),  # Ray assigns the GPU: each worker's is its cuda:0
    ("cuda", 8, 2, ("cuda", 1.0)),
])
def test_ray_workers_ask_for_a_share_of_the_clusters_gpus(asked, gpus, count, expected):
    assert worker_device(asked, gpus, count) == expected


def test_an_explicit_cuda_device_in_a_cluster_without_gpus_is_refused():
    with pytest.raises(RomannetError, match="--device cuda: the Ray cluster has no GPU for the workers"):
        worker_device("cuda", 0, 2)
    with pytest.raises(RomannetError, match="--device must be"):
        worker_device("gpu", 1, 2)


def test_host_data_on_the_cpu_is_shared_and_fetching_host_tensors_copies_nothing():
    array = np.arange(6, dtype=np.float32).reshape(2, 3)
    tensor = to_device(array, torch.device("cpu"))
    assert tensor.data_ptr() == array.ctypes.data, "shared, not copied"
    values = torch.tensor([1.5, 2.5])
    (back,) = fetch(values)
    assert back is values or back.data_ptr() == values.data_ptr()
    assert cuda_rng_state(torch.device("cpu")) is None
    restore_cuda_rng_state(torch.device("cpu"), torch.get_rng_state())  # nothing to restore on the CPU


@pytest.mark.cuda
def test_host_data_reaches_a_cuda_device_and_comes_back_in_one_wait():
    device = resolve_device("cuda")
    array = np.random.default_rng(0).random((3, 4), dtype=np.float32)
    tensor = to_device(array, device)
    assert tensor.device == device
    doubled, index = fetch(tensor * 2, torch.argmax(tensor))
    assert doubled.device.type == "cpu" and np.array_equal(doubled.numpy(), array * 2)
    assert int(index) == int(np.argmax(array))
    state = cuda_rng_state(device)
    first = torch.rand(4, device=device)
    restore_cuda_rng_state(device, state)
    assert torch.equal(torch.rand(4, device=device), first), "the device's random state is put back"
    assert device_record("auto", resolve_device("auto"))["used"].startswith("cuda:")
