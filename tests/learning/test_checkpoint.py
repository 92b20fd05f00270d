import errno
import hashlib
import json
import os
import pickle
import stat
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from safetensors import safe_open
from torch import nn

from romannet.errors import RomannetError
from romannet.learning import checkpoint as ckpt_module
from romannet.learning.checkpoint import (
    DATA_FILES,
    FORMAT,
    MANIFEST,
    Checkpoint,
    checkpoint_iteration,
    checkpoint_iterations,
    has_checkpoint,
    load_checkpoint,
    save_checkpoint,
)
from romannet.learning.replay import PRIMITIVES, RankBasedReplay
from romannet.sim.actions import PixelAction


class _Net(nn.Module):
    """Two 3 x 3 convolutions with BatchNorm, 4 channels."""

    def __init__(self, in_channels: int = 4) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(in_channels, 4, 3, padding=1)
        self.bn1 = nn.BatchNorm2d(4)
        self.conv2 = nn.Conv2d(4, 4, 3, padding=1)
        self.bn2 = nn.BatchNorm2d(4)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.bn2(self.conv2(torch.relu(self.bn1(self.conv1(x)))))


def _sgd(net: nn.Module) -> torch.optim.Optimizer:
    return torch.optim.SGD(net.parameters(), lr=0.05, momentum=0.9, weight_decay=1e-3)


def _adam(net: nn.Module) -> torch.optim.Optimizer:
    return torch.optim.Adam(net.parameters(), lr=1e-3, betas=(0.8, 0.99), weight_decay=1e-4)


def _train(net: nn.Module, optimizer: torch.optim.Optimizer, start: int, steps: int) -> None:
    """`steps` training steps on inputs drawn from a generator seeded by the step number."""
    net.train()
    for step in range(start, start + steps):
        x = torch.randn(2, 4, 8, 8, generator=torch.Generator().manual_seed(step))
        loss = (net(x) - 0.5).square().mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()


def _make_net(seed: int, in_channels: int = 4) -> _Net:
    torch.manual_seed(seed)
    return _Net(in_channels)


def _small_checkpoint(iteration: int, state: dict[str, Any] | None = None) -> Checkpoint:
    net = _make_net(0)
    optimizer = _sgd(net)
    _train(net, optimizer, 0, 1)
    return Checkpoint(
        iteration=iteration,
        model=net.state_dict(),
        optimizer=optimizer.state_dict(),
        arrays={"x": np.arange(6, dtype=np.float32).reshape(2, 3)},
        state=state if state is not None else {"tag": iteration},
        torch_rng=torch.get_rng_state(),
    )


def _ckpt_dir(run: Path, iteration: int) -> Path:
    return run / "checkpoints" / f"ckpt-{iteration:08d}"


def _entries(run: Path) -> list[str]:
    return sorted(p.name for p in (run / "checkpoints").iterdir())


@pytest.mark.parametrize("make_optimizer", [_sgd, _adam], ids=["sgd", "adam"])
def test_resumed_training_is_bit_identical(tmp_path: Path, make_optimizer: Callable) -> None:
    net = _make_net(0)
    optimizer = make_optimizer(net)
    _train(net, optimizer, 0, 3)
    save_checkpoint(
        tmp_path,
        Checkpoint(3, net.state_dict(), optimizer.state_dict(), {}, {}, torch.get_rng_state()),
    )
    _train(net, optimizer, 3, 4)  # A

    fresh = _make_net(1)
    fresh_optimizer = make_optimizer(fresh)
    loaded = load_checkpoint(tmp_path, expected_model=fresh.state_dict())
    assert loaded.iteration == 3
    assert list(loaded.model) == list(net.state_dict())  # the module's order
    fresh.load_state_dict(loaded.model)
    fresh_optimizer.load_state_dict(loaded.optimizer)
    _train(fresh, fresh_optimizer, 3, 4)  # B

    a, b = net.state_dict(), fresh.state_dict()
    assert a.keys() == b.keys()
    for name in a:  # parameters, BatchNorm running stats and num_batches_tracked
        assert a[name].dtype == b[name].dtype
        assert torch.equal(a[name], b[name]), name
    state_a, state_b = optimizer.state_dict(), fresh_optimizer.state_dict()
    assert state_a["param_groups"] == state_b["param_groups"]
    for index, per_param in state_a["state"].items():
        for key, value in per_param.items():
            assert torch.equal(value, state_b["state"][index][key]), (index, key)


def test_optimizer_state_dict_structure_survives(tmp_path: Path) -> None:
    net = _make_net(0)
    optimizer = _adam(net)
    _train(net, optimizer, 0, 2)
    original = optimizer.state_dict()
    save_checkpoint(tmp_path, Checkpoint(2, net.state_dict(), original, {}, {}, torch.get_rng_state()))
    loaded = load_checkpoint(tmp_path).optimizer
    assert loaded["param_groups"] == original["param_groups"]
    assert loaded["param_groups"][0]["betas"] == (0.8, 0.99)  # a tuple again
    assert list(loaded["state"]) == list(original["state"])  # int keys again
    step = loaded["state"][0]["step"]
    assert isinstance(step, torch.Tensor) and torch.equal(step, original["state"][0]["step"])


def test_arrays_generator_state_and_torch_rng_round_trip(tmp_path: Path) -> None:
    rng = np.random.default_rng(12345)
    replay = RankBasedReplay(capacity=8)
    for i in range(11):
        replay.add(
            iteration=i,
            action=PixelAction(PRIMITIVES[i % len(PRIMITIVES)], i % 4, i, i + 1),
            success=bool(i % 2),
            label=float(rng.uniform(0.0, 1.5)),
            prediction=float(rng.uniform(0.0, 1.5)),
            payload={"observation": rng.normal(size=(4, 5, 5)).astype(np.float32)},
        )
    trial_rng = np.random.default_rng(2**70 + 3)
    trial_rng.integers(10, size=5)
    state = {
        "rng": rng.bit_generator.state,  # PCG64: 128-bit integers
        "trial": {
            "seed": 2**64 - 1,
            "actions": [["push", 3, 17, 40], ["pick", 0, 5, 6]],
            "rng": trial_rng.bit_generator.state,
        },
        "exploration": {"epsilon": 0.1 + 0.2, "losses": [1e-300, 2.5e-8, 0.0]},
        "done": False,
        "note": None,
    }
    torch.manual_seed(7)
    torch.rand(3)
    arrays = replay.state_dict()
    save_checkpoint(
        tmp_path, Checkpoint(11, {}, {"state": {}, "param_groups": []}, arrays, state, torch.get_rng_state())
    )
    dropout = nn.Dropout(0.5)
    masks_a = [dropout(torch.ones(64)) for _ in range(3)]
    draws_a = rng.random(5), rng.power(2.0, size=5), trial_rng.integers(1000, size=5)
    slot_a = replay.sample("pick", True, np.random.default_rng(3))
    assert slot_a is not None

    loaded = load_checkpoint(tmp_path)
    assert loaded.state == state
    assert list(loaded.arrays) == list(arrays)
    for key, value in arrays.items():
        assert loaded.arrays[key].dtype == value.dtype and loaded.arrays[key].shape == value.shape, key
        np.testing.assert_array_equal(loaded.arrays[key], value)
    restored = RankBasedReplay(capacity=8)
    restored.load_state_dict(loaded.arrays)
    assert restored.sample("pick", True, np.random.default_rng(3)) == slot_a
    rng_b, trial_rng_b = np.random.default_rng(), np.random.default_rng()
    rng_b.bit_generator.state = loaded.state["rng"]
    trial_rng_b.bit_generator.state = loaded.state["trial"]["rng"]
    draws_b = rng_b.random(5), rng_b.power(2.0, size=5), trial_rng_b.integers(1000, size=5)
    for a, b in zip(draws_a, draws_b, strict=True):
        np.testing.assert_array_equal(a, b)
    torch.manual_seed(99)
    torch.set_rng_state(loaded.torch_rng)
    masks_b = [dropout(torch.ones(64)) for _ in range(3)]
    for a, b in zip(masks_a, masks_b, strict=True):
        assert torch.equal(a, b)


def test_layout_files_are_safetensors_and_json(tmp_path: Path) -> None:
    checkpoint = _small_checkpoint(7)
    directory = save_checkpoint(tmp_path, checkpoint)
    assert directory == _ckpt_dir(tmp_path, 7)
    assert _entries(tmp_path) == ["ckpt-00000007", "latest"]
    assert (tmp_path / "checkpoints" / "latest").read_text().strip() == "ckpt-00000007"
    assert sorted(p.name for p in directory.iterdir()) == sorted([*DATA_FILES, MANIFEST])
    for path in directory.iterdir():
        assert not path.read_bytes().startswith(b"\x80")  # no pickle protocol header
        if path.suffix == ".json":
            json.loads(path.read_text())
        else:
            with safe_open(path, framework="numpy") as f:
                list(f.keys())
    with safe_open(directory / "optimizer.safetensors", framework="pt") as f:
        assert "state.0.momentum_buffer" in set(f.keys())

    manifest = json.loads((directory / MANIFEST).read_text())
    assert manifest["format"] == FORMAT == "romannet-checkpoint/1"
    assert manifest["iteration"] == 7
    assert sorted(manifest["files"]) == sorted(DATA_FILES)
    for name, entry in manifest["files"].items():
        data = (directory / name).read_bytes()
        assert entry == {"sha256": hashlib.sha256(data).hexdigest(), "bytes": len(data)}
    assert manifest["model"] == [
        {"name": k, "shape": list(v.shape), "dtype": str(v.dtype).removeprefix("torch.")}
        for k, v in checkpoint.model.items()
    ]
    assert {"name": "bn1.num_batches_tracked", "shape": [], "dtype": "int64"} in manifest["model"]


def test_loading_uses_no_pickle(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    save_checkpoint(tmp_path, _small_checkpoint(1))

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("pickle used")

    for owner, name in [(pickle, "load"), (pickle, "loads"), (pickle, "Unpickler"), (torch, "load"), (np, "load")]:
        monkeypatch.setattr(owner, name, refuse)
    assert load_checkpoint(tmp_path).iteration == 1


def test_has_checkpoint(tmp_path: Path) -> None:
    assert not has_checkpoint(tmp_path)
    assert not has_checkpoint(tmp_path / "absent")
    (tmp_path / "checkpoints").mkdir()
    assert not has_checkpoint(tmp_path)
    save_checkpoint(tmp_path, _small_checkpoint(0))
    assert has_checkpoint(tmp_path)


def test_keep_prunes_the_oldest(tmp_path: Path) -> None:
    for iteration in range(1, 6):
        save_checkpoint(tmp_path, _small_checkpoint(iteration), keep=2)
    assert _entries(tmp_path) == ["ckpt-00000004", "ckpt-00000005", "latest"]
    save_checkpoint(tmp_path, _small_checkpoint(6), keep=1)
    assert _entries(tmp_path) == ["ckpt-00000006", "latest"]
    assert load_checkpoint(tmp_path).iteration == 6
    with pytest.raises(ValueError, match="keep"):
        save_checkpoint(tmp_path, _small_checkpoint(7), keep=0)


def test_saving_an_earlier_iteration_drops_the_abandoned_later_ones(tmp_path: Path) -> None:
    for iteration in (100, 200, 300):
        save_checkpoint(tmp_path, _small_checkpoint(iteration), keep=3)
    save_checkpoint(tmp_path, _small_checkpoint(150), keep=3)
    assert _entries(tmp_path) == ["ckpt-00000100", "ckpt-00000150", "latest"]
    assert load_checkpoint(tmp_path).iteration == 150


def test_resaving_the_latest_iteration_replaces_it(tmp_path: Path) -> None:
    save_checkpoint(tmp_path, _small_checkpoint(5, {"tag": "old"}))
    save_checkpoint(tmp_path, _small_checkpoint(5, {"tag": "new"}))
    assert _entries(tmp_path) == ["ckpt-00000005", "latest"]
    assert load_checkpoint(tmp_path).state == {"tag": "new"}


def test_stray_temporary_files_are_removed_on_the_next_save(tmp_path: Path) -> None:
    save_checkpoint(tmp_path, _small_checkpoint(1))
    stray = tmp_path / "checkpoints" / ".tmp-ckpt-00000002-abc123"
    stray.mkdir()
    (stray / "model.safetensors").write_bytes(b"half")
    (tmp_path / "checkpoints" / ".latest-xyz").write_text("ckpt-0000")
    assert load_checkpoint(tmp_path).iteration == 1
    save_checkpoint(tmp_path, _small_checkpoint(2))
    assert _entries(tmp_path) == ["ckpt-00000001", "ckpt-00000002", "latest"]


class _Crash(Exception):
    pass


def _inject_crash(monkeypatch: pytest.MonkeyPatch, at: int) -> list[str]:
    """Make the `at`-th step of the next saves (0-based) fail halfway; returns the log of steps reached.

    Steps: each file written (half of it is written, then the crash), each replacement of `latest` (its
    temporary file half written), each directory rename and each directory deletion (one file deleted first).
    """
    log: list[str] = []

    def step(name: str) -> bool:
        log.append(name)
        return len(log) - 1 == at

    def wrap_file_writer(real: Callable) -> Callable:
        def writer(first: Any, second: Any) -> None:  # (tensors or arrays, path) or (path, data)
            path = first if isinstance(first, Path) else second
            real(first, second)
            if step(f"write {path.name}"):
                data = path.read_bytes()
                path.write_bytes(data[: len(data) // 2])
                raise _Crash(path.name)

        return writer

    def replace_latest(root: Path, name: str) -> None:
        if step(f"latest -> {name}"):
            (root / ".latest-crashed").write_bytes(name.encode()[:3])
            raise _Crash("latest")
        real_replace_latest(root, name)

    def rename(src: Any, dst: Any) -> None:
        if step(f"rename {Path(src).name}"):
            raise _Crash("rename")
        real_rename(src, dst)

    def rmtree(path: Any, *args: Any, **kwargs: Any) -> None:
        if step(f"rmtree {Path(path).name}"):
            next(p for p in sorted(Path(path).iterdir()) if p.is_file()).unlink()
            raise _Crash("rmtree")
        real_rmtree(path, *args, **kwargs)

    real_replace_latest = ckpt_module._replace_latest
    real_rename = ckpt_module.os.rename
    real_rmtree = ckpt_module.shutil.rmtree
    for name in ("_save_torch", "_save_numpy", "write_new_file"):
        monkeypatch.setattr(ckpt_module, name, wrap_file_writer(getattr(ckpt_module, name)))
    monkeypatch.setattr(ckpt_module, "_replace_latest", replace_latest)
    monkeypatch.setattr(ckpt_module.os, "rename", rename)
    monkeypatch.setattr(ckpt_module.shutil, "rmtree", rmtree)
    return log


@pytest.mark.parametrize("resave", [False, True], ids=["new-iteration", "same-iteration"])
def test_a_crash_at_any_step_leaves_a_loadable_checkpoint(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, resave: bool
) -> None:
    new_iteration = 2 if resave else 3
    crashed_steps = []
    for at in range(100):
        run = tmp_path / f"run{at}"
        save_checkpoint(run, _small_checkpoint(1, {"tag": "old"}))
        save_checkpoint(run, _small_checkpoint(2, {"tag": "old"}))
        with monkeypatch.context() as patch:
            log = _inject_crash(patch, at)
            try:
                save_checkpoint(run, _small_checkpoint(new_iteration, {"tag": "new"}))
            except _Crash:
                crashed_steps.append(log[-1])
            else:
                break
        loaded = load_checkpoint(run, expected_model=_Net().state_dict())
        assert (loaded.iteration, loaded.state["tag"]) in {(2, "old"), (new_iteration, "new")}, log
        if not any(s.startswith("latest") for s in log):  # `latest` untouched: the previous checkpoint
            assert (loaded.iteration, loaded.state["tag"]) == (2, "old"), log
        # the next save succeeds and cleans up after the crash
        save_checkpoint(run, _small_checkpoint(4, {"tag": "after"}))
        entries = _entries(run)
        assert len(entries) == 3 and entries[-2:] == ["ckpt-00000004", "latest"], (log, entries)
        assert load_checkpoint(run).state == {"tag": "after"}
    else:
        pytest.fail("the save never completed")
    assert len(crashed_steps) == at
    writes = [s for s in crashed_steps if s.startswith("write")]
    assert sorted(s.removeprefix("write ") for s in writes) == sorted([*DATA_FILES, MANIFEST])
    assert any(s.startswith("rename") for s in crashed_steps)
    assert any(s.startswith("rmtree") for s in crashed_steps)  # pruning (new) or the old copy (same)


def test_a_crash_while_resaving_after_an_interrupted_resave(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """`latest` names the temporary directory of a re-save that was renamed into place: resaving again is safe."""
    for at in range(100):
        run = tmp_path / f"run{at}"
        save_checkpoint(run, _small_checkpoint(2, {"tag": "old"}))
        (run / "checkpoints" / "latest").write_text(".tmp-ckpt-00000002-renamed\n")
        assert load_checkpoint(run).state == {"tag": "old"}
        with monkeypatch.context() as patch:
            log = _inject_crash(patch, at)
            try:
                save_checkpoint(run, _small_checkpoint(2, {"tag": "new"}))
            except _Crash:
                pass
            else:
                break
        assert load_checkpoint(run).state["tag"] in {"old", "new"}, log
    else:
        pytest.fail("the save never completed")
    assert load_checkpoint(run).state == {"tag": "new"}
    assert _entries(run) == ["ckpt-00000002", "latest"]
    assert log[0] == "latest -> ckpt-00000002"  # `latest` is repaired first


def test_a_crash_inside_safetensors_or_json_leaves_the_previous_checkpoint(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    save_checkpoint(tmp_path, _small_checkpoint(1, {"tag": "old"}))

    def broken_dumps(*args: object, **kwargs: object) -> str:
        raise _Crash("json")

    def broken_save_file(tensors: dict, path: Any, metadata: Any = None) -> None:
        Path(path).write_bytes(b"\x08\x00\x00\x00\x00\x00\x00\x00{")
        raise _Crash("safetensors")

    for owner, name, broken in [
        (ckpt_module.json, "dumps", broken_dumps),
        (ckpt_module.safetensors.torch, "save_file", broken_save_file),
        (ckpt_module.safetensors.numpy, "save_file", broken_save_file),
    ]:
        with monkeypatch.context() as patch:
            patch.setattr(owner, name, broken)
            with pytest.raises(_Crash):
                save_checkpoint(tmp_path, _small_checkpoint(2, {"tag": "new"}))
        assert load_checkpoint(tmp_path).state == {"tag": "old"}
        assert (tmp_path / "checkpoints" / "latest").read_text().strip() == "ckpt-00000001"


@pytest.mark.parametrize("failing", ["safetensors", "json", "latest"])
def test_a_write_that_fails_mid_save_is_one_line_and_keeps_the_last_good_checkpoint(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, failing: str
) -> None:
    save_checkpoint(tmp_path, _small_checkpoint(1, {"tag": "old"}))

    def full_disk(*args: object, **kwargs: object) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    owner, name = {"safetensors": (ckpt_module.safetensors.numpy, "save_file"),
                   "json": (ckpt_module, "write_new_file"), "latest": (ckpt_module, "replace_atomically")}[failing]
    with monkeypatch.context() as patch:
        patch.setattr(owner, name, full_disk)
        with pytest.raises(RomannetError) as refused:
            save_checkpoint(tmp_path, _small_checkpoint(2, {"tag": "new"}))
    message = str(refused.value)
    assert "cannot save the checkpoint of iteration 2" in message and "No space left on device" in message
    assert "ckpt-00000001, is kept" in message and len(message.splitlines()) == 1
    if failing != "latest":
        assert _entries(tmp_path) == ["ckpt-00000001", "latest"], "the temporary directory is removed"
    assert load_checkpoint(tmp_path).state == {"tag": "old"}


def test_checkpoint_files_and_folders_follow_the_umask(tmp_path: Path) -> None:
    before = os.umask(0o022)
    try:
        directory = save_checkpoint(tmp_path, _small_checkpoint(1))
    finally:
        os.umask(before)
    modes = {path.name: stat.S_IMODE(path.stat().st_mode) for path in [directory, *directory.iterdir()]}
    assert modes.pop(directory.name) == 0o755
    assert modes == {name: 0o644 for name in [*DATA_FILES, MANIFEST]}, "safetensors alone writes 0o600"
    assert stat.S_IMODE((tmp_path / "checkpoints" / "latest").stat().st_mode) == 0o644


@pytest.fixture
def saved(tmp_path: Path) -> Path:
    """A run directory holding checkpoint 100; returns that checkpoint's directory."""
    return save_checkpoint(tmp_path, _small_checkpoint(100))


def _refusal(run_dir: Path, expected_model: dict[str, torch.Tensor] | None = None) -> str:
    with pytest.raises(RomannetError) as info:
        load_checkpoint(run_dir, expected_model)
    message = str(info.value)
    assert "\n" not in message
    return message


@pytest.mark.parametrize("name", DATA_FILES)
def test_a_corrupt_file_is_refused(saved: Path, name: str) -> None:
    path = saved / name
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x01
    path.write_bytes(bytes(data))
    assert _refusal(saved.parents[1]) == f"checkpoint {saved}: {name} is corrupt (sha256 mismatch)"


def test_a_resized_or_missing_file_is_refused(saved: Path) -> None:
    size = (saved / "arrays.safetensors").stat().st_size
    with open(saved / "arrays.safetensors", "ab") as f:
        f.write(b"\0")
    message = _refusal(saved.parents[1])
    assert message == f"checkpoint {saved}: arrays.safetensors is corrupt (size {size + 1} bytes, expected {size})"
    with open(saved / "arrays.safetensors", "rb+") as f:
        f.truncate(size)
    assert load_checkpoint(saved.parents[1]).iteration == 100
    (saved / "state.json").unlink()
    assert _refusal(saved.parents[1]).endswith("state.json is missing")


def test_a_truncated_or_foreign_manifest_is_refused(saved: Path) -> None:
    manifest = saved / MANIFEST
    text = manifest.read_text()
    manifest.write_text(text[: len(text) // 2])
    assert _refusal(saved.parents[1]).startswith(f"checkpoint {saved}: manifest.json is not valid JSON (truncated")
    manifest.write_text(text.replace(FORMAT, "something-else/2"))
    assert "manifest.json has format 'something-else/2', expected 'romannet-checkpoint/1'" in _refusal(saved.parents[1])
    manifest.write_text(text.replace('"iteration": 100', '"iteration": 99'))
    assert "does not match the directory name" in _refusal(saved.parents[1])
    manifest.unlink()
    assert _refusal(saved.parents[1]) == f"checkpoint {saved}: manifest.json is missing"


def test_a_missing_or_bad_latest_is_refused(tmp_path: Path, saved: Path) -> None:
    latest = tmp_path / "checkpoints" / "latest"
    latest.write_text("../../elsewhere\n")
    assert "is corrupt: it names '../../elsewhere'" in _refusal(tmp_path)
    latest.write_text("ckpt-00000200\n")
    assert (
        _refusal(tmp_path) == f"checkpoint {tmp_path / 'checkpoints' / 'ckpt-00000200'} is missing (named by {latest})"
    )
    latest.unlink()
    assert _refusal(tmp_path) == f"no checkpoint in {tmp_path}: {latest} is missing"
    assert (
        _refusal(tmp_path / "empty")
        == f"no checkpoint in {tmp_path / 'empty'}: {tmp_path / 'empty'}/checkpoints/latest is missing"
    )


def test_undecodable_contents_with_matching_hashes_are_refused(saved: Path) -> None:
    manifest_path = saved / MANIFEST
    manifest = json.loads(manifest_path.read_text())
    for name, garbage, expected in [
        ("rng.safetensors", b"\xff" * 16, "rng.safetensors cannot be read as safetensors: "),
        ("optimizer.json", b'{"state": ', "optimizer.json is not valid JSON: "),
    ]:
        original = (saved / name).read_bytes()
        (saved / name).write_bytes(garbage)
        manifest["files"][name] = {"sha256": hashlib.sha256(garbage).hexdigest(), "bytes": len(garbage)}
        manifest_path.write_text(json.dumps(manifest))
        assert _refusal(saved.parents[1]).startswith(f"checkpoint {saved}: {expected}")
        (saved / name).write_bytes(original)
        manifest["files"][name] = {"sha256": hashlib.sha256(original).hexdigest(), "bytes": len(original)}
    manifest_path.write_text(json.dumps(manifest))
    assert load_checkpoint(saved.parents[1]).iteration == 100


def test_a_different_model_is_refused(saved: Path) -> None:
    run = saved.parents[1]
    assert load_checkpoint(run, expected_model=_Net().state_dict()).iteration == 100
    message = _refusal(run, _Net(in_channels=5).state_dict())
    assert message == (
        f"checkpoint {saved}: was saved for a different model: "
        "'conv1.weight' has shape (4, 4, 3, 3), expected (4, 5, 3, 3)"
    )
    assert _refusal(run, _Net().double().state_dict()).endswith(
        "'conv1.weight' has dtype float32, expected float64 (and 11 more differences)"
    )
    extended = {**_Net().state_dict(), "head.weight": torch.zeros(1)}
    assert _refusal(run, extended).endswith(
        "was saved for a different model: 'head.weight' is missing from the checkpoint"
    )
    reduced = {k: v for k, v in _Net().state_dict().items() if not k.startswith("bn2.")}
    assert "'bn2.weight' is not in the expected model (and 4 more differences)" in _refusal(run, reduced)


def test_contents_json_cannot_hold_exactly_are_refused_before_writing(tmp_path: Path) -> None:
    for state, expected in [
        ({"actions": [(1, 2)]}, r"state\['actions'\]\[0\] is a tuple"),
        ({"count": np.int64(3)}, r"state\['count'\] is a int64"),
        ({"by_slot": {0: 1.0}}, r"state\['by_slot'\] has the key 0"),
    ]:
        with pytest.raises(TypeError, match=expected):
            save_checkpoint(tmp_path, _small_checkpoint(1, state))
    good = _small_checkpoint(1)
    bad_arrays = Checkpoint(1, good.model, good.optimizer, {"o": np.array([None])}, {}, good.torch_rng)
    with pytest.raises(TypeError, match="'o' has dtype object"):
        save_checkpoint(tmp_path, bad_arrays)
    assert not (tmp_path / "checkpoints").exists()


def test_checkpoint_iteration_reads_how_far_a_run_got(tmp_path: Path) -> None:
    assert checkpoint_iteration(tmp_path) == 0
    save_checkpoint(tmp_path, _small_checkpoint(7))
    assert checkpoint_iteration(tmp_path) == 7
    save_checkpoint(tmp_path, _small_checkpoint(1234))
    assert checkpoint_iteration(tmp_path) == 1234
    (tmp_path / "checkpoints" / "latest").write_text("garbage\n")
    assert checkpoint_iteration(tmp_path) == 0


def test_a_kept_checkpoint_loads_by_its_iteration_and_an_absent_one_is_refused_naming_those_kept(
        tmp_path: Path) -> None:
    assert checkpoint_iterations(tmp_path) == []
    for iteration in range(1, 7):
        save_checkpoint(tmp_path, _small_checkpoint(iteration), keep=2, keep_at=(2, 4))
    assert checkpoint_iterations(tmp_path) == [2, 4, 5, 6]
    loaded = load_checkpoint(tmp_path, iteration=4)
    assert (loaded.iteration, loaded.state) == (4, {"tag": 4})
    assert load_checkpoint(tmp_path).iteration == 6, "without an iteration: the latest"
    (_ckpt_dir(tmp_path, 5) / "model.safetensors").write_bytes(b"cut")  # no longer complete
    assert checkpoint_iterations(tmp_path) == [2, 4, 6]
    for absent in (3, 5):
        with pytest.raises(RomannetError) as refused:
            load_checkpoint(tmp_path, iteration=absent)
        message = str(refused.value)
        assert "\n" not in message
        assert message.endswith(f"no complete checkpoint of iteration {absent}: its complete ones are of "
                                "iterations 2, 4, 6")
    with pytest.raises(RomannetError, match="of iteration 1: it has none$"):
        load_checkpoint(tmp_path / "empty", iteration=1)
