"""Save and resume a training run: atomic, verified checkpoints with no pickle anywhere.

Layout, under `run_dir/checkpoints/`:

    ckpt-<iteration:08d>/
        model.safetensors       the module's state_dict (parameters and buffers)
        optimizer.safetensors   the tensors of the optimizer's state_dict, keyed by their path in it,
                                e.g. "state.0.momentum_buffer" (parameter 0's momentum) or "param_groups.0.lr"
        optimizer.json          the rest of the optimizer's state_dict (param_groups, non-tensor per-parameter
                                state); each tensor replaced by {"__tensor__": key}, tuples by {"__tuple__": [...]}
                                and dicts with int keys (the per-parameter "state") by {"__dict__": [[k, v], ...]}
        arrays.safetensors      numpy arrays (e.g. RankBasedReplay.state_dict())
        state.json              the JSON-able trainer state
        rng.safetensors         torch.get_rng_state() under "torch", and a CUDA run's device state under "cuda"
        manifest.json           format "romannet-checkpoint/1", the iteration, the sha256 and byte size of every
                                other file, and the names / shapes / dtypes of the model's and the arrays' entries
    latest                      one line: the name of the newest complete checkpoint directory

Every tensor is saved from the host and loads onto the host (``load_checkpoint``), so a checkpoint does not
depend on the device that wrote it: a run trained on a GPU resumes and is evaluated on a CPU, and the other way
round (``load_state_dict`` copies host tensors into a module on any device, and an optimiser's state follows its
parameters' device).

Everything loads with safetensors and json only: no `pickle`, `torch.load` or `np.load(allow_pickle=True)`.

Saving is atomic: the files are written and fsynced in a temporary directory `.tmp-ckpt-*` inside
`checkpoints/`, the directory is renamed into place, and only then is `latest` replaced (`os.replace` of a
fsynced temporary file). A crash at any moment leaves `latest` naming a complete checkpoint. The next save
deletes the temporary leftovers of a crash, then keeps the `keep` newest checkpoints: those of the highest
iterations up to the one just saved. Checkpoints of higher iterations than the one saved belong to a timeline
that was abandoned (a crash after they were written, and a resume from an earlier one): they are deleted too.

A resume loads the latest checkpoint; an evaluation may load any complete one that is kept
(``load_checkpoint(run_dir, iteration=N)``; ``checkpoint_iterations`` lists them), such as a learning curve's.

One process saves into a run directory at a time.
"""

import json
import os
import re
import shutil
import tempfile
from collections.abc import Callable, Collection, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import safetensors.numpy
import safetensors.torch
import torch

from romannet.errors import RomannetError
from romannet.files import (
    file_sha256,
    fsync_dir,
    make_temp_dir,
    one_line,
    os_problem,
    replace_atomically,
    write_new_file,
    write_with,
)

FORMAT = "romannet-checkpoint/1"
CHECKPOINTS = "checkpoints"
LATEST = "latest"
MANIFEST = "manifest.json"
MODEL_FILE = "model.safetensors"
OPTIMIZER_TENSORS_FILE = "optimizer.safetensors"
OPTIMIZER_JSON_FILE = "optimizer.json"
ARRAYS_FILE = "arrays.safetensors"
STATE_FILE = "state.json"
RNG_FILE = "rng.safetensors"
DATA_FILES = (MODEL_FILE, OPTIMIZER_TENSORS_FILE, OPTIMIZER_JSON_FILE, ARRAYS_FILE, STATE_FILE, RNG_FILE)

_DIR_PREFIX = "ckpt-"
_TMP_PREFIX = ".tmp-" + _DIR_PREFIX
_LATEST_TMP_PREFIX = ".latest-"
_FINAL_NAME = re.compile(r"ckpt-(\d{8,})")
_ANY_NAME = re.compile(r"(?:\.tmp-)?ckpt-(\d{8,})(?:-[A-Za-z0-9_]+)?")  # what `latest` may name
_TENSOR, _TUPLE, _DICT = "__tensor__", "__tuple__", "__dict__"
_TAGS = (_TENSOR, _TUPLE, _DICT)
_RNG_KEY = "torch"
_CUDA_RNG_KEY = "cuda"


@dataclass(frozen=True, eq=False)
class Checkpoint:
    """Everything a trainer needs to resume bit-identically (eq=False: tensors do not compare with ==).

    iteration: the training iteration the checkpoint was taken after (>= 0).
    model: a module's state_dict, name -> tensor of any shape and dtype (parameters and buffers).
    optimizer: an optimizer's state_dict ({"state": {param_index: {name: tensor | number}},
        "param_groups": [...]}); loads back with `optimizer.load_state_dict`.
    arrays: name -> numpy array of any shape (numeric or bool dtype), e.g. a replay buffer's state_dict.
    state: the JSON-able trainer state: dicts with str keys, lists, str, int (any size), float, bool, None
        (numpy Generator `bit_generator.state` dicts qualify; tuples and numpy scalars do not).
    torch_rng: torch.get_rng_state(), a uint8 tensor of shape (n,).
    cuda_rng: a CUDA run's ``torch.cuda.get_rng_state(device)`` (its dropout draws), or None: a resume on a CUDA
        device puts it back (``romannet.devices.restore_cuda_rng_state``); elsewhere it is not used.
    """

    iteration: int
    model: dict[str, torch.Tensor]
    optimizer: dict[str, Any]
    arrays: dict[str, np.ndarray]
    state: dict[str, Any]
    torch_rng: torch.Tensor
    cuda_rng: torch.Tensor | None = None


def has_checkpoint(run_dir: Path) -> bool:
    """True when `run_dir/checkpoints/latest` exists; `load_checkpoint` then loads it or says what is wrong."""
    return (Path(run_dir) / CHECKPOINTS / LATEST).is_file()


def checkpoint_iteration(run_dir: Path) -> int:
    """The iteration of the checkpoint `run_dir/checkpoints/latest` names (0 when there is none), read from its
    name without loading it: how far a run has got, for scripts that resume or skip runs."""
    name = _read_latest_name(Path(run_dir) / CHECKPOINTS)
    match = _ANY_NAME.fullmatch(name) if name else None
    return int(match.group(1)) if match else 0


def save_checkpoint(run_dir: Path, checkpoint: Checkpoint, keep: int = 2, keep_at: Collection[int] = ()) -> Path:
    """Write `checkpoint` atomically as `run_dir/checkpoints/ckpt-<iteration:08d>` and point `latest` at it.

    keep: how many checkpoints to keep (>= 1), the one just saved included; besides them, those of the iterations
    in `keep_at` are kept (a learning curve's points). Returns the checkpoint directory.
    Raises TypeError / ValueError for contents that cannot be stored exactly (a non-JSON state, an object array),
    and RomannetError, in one line, for a write that fails (a full disk, a folder that cannot be written): the
    latest complete checkpoint stays as it was, and the temporary directory of this one is removed.
    """
    if keep < 1:
        raise ValueError(f"keep must be >= 1, got {keep}")
    iteration = _check_iteration(checkpoint.iteration)
    # everything is converted before anything is written, so bad contents fail without touching the disk
    model = _cpu_tensors(checkpoint.model, "model")
    optimizer_tensors: dict[str, torch.Tensor] = {}
    optimizer_json = _encode(checkpoint.optimizer, "", optimizer_tensors)
    arrays = _contiguous_arrays(checkpoint.arrays)
    if not isinstance(checkpoint.state, dict):
        raise TypeError(f"state must be a dict, got {type(checkpoint.state).__name__}")
    _check_json(checkpoint.state, "state")
    rngs = {_RNG_KEY: checkpoint.torch_rng}
    if checkpoint.cuda_rng is not None:
        rngs[_CUDA_RNG_KEY] = checkpoint.cuda_rng
    for key, rng in rngs.items():
        if not isinstance(rng, torch.Tensor) or rng.dtype != torch.uint8 or rng.dim() != 1:
            raise TypeError(f"{key}_rng must be a generator's state (torch.get_rng_state()), a 1-d uint8 tensor")

    root = Path(run_dir) / CHECKPOINTS
    latest_name, tmp = None, None
    try:
        root.mkdir(parents=True, exist_ok=True)
        latest_name = _read_latest_name(root)
        if latest_name is not None and _resolve_latest(root, latest_name) != latest_name:
            latest_name = _resolve_latest(root, latest_name)
            _replace_latest(root, latest_name)
        _remove_strays(root, spare=latest_name)
        tmp = make_temp_dir(f"{_TMP_PREFIX}{iteration:08d}-", root)
        _save_torch(model, tmp / MODEL_FILE)
        _save_torch(optimizer_tensors, tmp / OPTIMIZER_TENSORS_FILE)
        write_new_file(tmp / OPTIMIZER_JSON_FILE, _json_bytes(optimizer_json))
        _save_numpy(arrays, tmp / ARRAYS_FILE)
        write_new_file(tmp / STATE_FILE, _json_bytes(checkpoint.state))
        _save_torch({key: rng.detach().to("cpu", copy=True).contiguous() for key, rng in rngs.items()},
                    tmp / RNG_FILE)
        manifest = {
            "format": FORMAT,
            "iteration": iteration,
            "files": {name: {"sha256": file_sha256(tmp / name), "bytes": (tmp / name).stat().st_size}
                      for name in DATA_FILES},
            "model": _describe(model.items()),
            "arrays": _describe(arrays.items()),
        }
        write_new_file(tmp / MANIFEST, _json_bytes(manifest))
        fsync_dir(tmp)

        final = root / f"{_DIR_PREFIX}{iteration:08d}"
        if final.exists():
            if latest_name == final.name:
                # re-saving the latest iteration: `latest` names the complete new copy while the old one goes (and,
                # should it be renamed before `latest` is updated, the loader finds it under the final name)
                _replace_latest(root, tmp.name)
            shutil.rmtree(final)
        os.rename(tmp, final)
        fsync_dir(root)
        _replace_latest(root, final.name)
        _prune(root, iteration, keep, keep_at)
        _remove_strays(root, spare=final.name)
        return final
    except OSError as exc:
        if tmp is not None and _read_latest_name(root) != tmp.name:  # `latest` may name it (a re-save, above)
            shutil.rmtree(tmp, ignore_errors=True)
        kept = f"the last good checkpoint, {latest_name}, is kept" if latest_name else "there is no earlier one"
        raise RomannetError(f"cannot save the checkpoint of iteration {iteration} in {root}: {os_problem(exc)} "
                            f"({kept})") from None


def checkpoint_iterations(run_dir: Path) -> list[int]:
    """The iterations of the complete checkpoints in `run_dir/checkpoints/` (the latest ones and those kept by
    `keep_at`), ascending, without loading them; [] when there is none."""
    root = Path(run_dir) / CHECKPOINTS
    if not root.is_dir():
        return []
    found = (_FINAL_NAME.fullmatch(entry.name) for entry in root.iterdir())
    return sorted(int(match.group(1)) for match in found
                  if match is not None and _looks_complete(root / match.group(0)))


def load_checkpoint(run_dir: Path, expected_model: dict[str, torch.Tensor] | None = None,
                    iteration: int | None = None) -> Checkpoint:
    """Load and verify a checkpoint of `run_dir` (tensors on the CPU): the one `checkpoints/latest` names, or with
    `iteration` the complete checkpoint of that training iteration (one `checkpoint_iterations` lists).

    expected_model: a state_dict of the model to resume (e.g. `module.state_dict()`); when given, a checkpoint
    whose model entries differ in names, shapes or dtypes is refused.
    Raises RomannetError, with one line naming the problem and the path, for a missing or corrupt checkpoint, and
    for an `iteration` the run has no complete checkpoint of (naming those it has).
    """
    root = Path(run_dir) / CHECKPOINTS
    directory = _latest_directory(root) if iteration is None else _kept_directory(root, iteration)

    def fail(problem: str) -> RomannetError:
        return RomannetError(f"checkpoint {directory}: {problem}")

    manifest = _load_manifest(directory, fail)
    if manifest.get("format") != FORMAT:
        raise fail(f"{MANIFEST} has format {manifest.get('format')!r}, expected {FORMAT!r}")
    saved = manifest.get("iteration")
    if type(saved) is not int or saved != int(_ANY_NAME.fullmatch(directory.name).group(1)):
        raise fail(f"{MANIFEST} gives iteration {saved!r}, which does not match the directory name")
    files = manifest.get("files")
    if not isinstance(files, dict):
        raise fail(f"{MANIFEST} is malformed: it has no 'files' table")
    for file_name in DATA_FILES:
        _verify_file(directory, file_name, files.get(file_name), fail)

    model = _read_safetensors(directory / MODEL_FILE, safetensors.torch.load_file, fail)
    model = _ordered(model, manifest.get("model"), MODEL_FILE, fail)
    optimizer_tensors = _read_safetensors(directory / OPTIMIZER_TENSORS_FILE, safetensors.torch.load_file, fail)
    optimizer = _decode(_read_json(directory / OPTIMIZER_JSON_FILE, fail), optimizer_tensors, fail)
    if not isinstance(optimizer, dict):
        raise fail(f"{OPTIMIZER_JSON_FILE} does not hold an optimizer state_dict")
    arrays = _read_safetensors(directory / ARRAYS_FILE, safetensors.numpy.load_file, fail)
    arrays = _ordered(arrays, manifest.get("arrays"), ARRAYS_FILE, fail)
    state = _read_json(directory / STATE_FILE, fail)
    if not isinstance(state, dict):
        raise fail(f"{STATE_FILE} does not hold a JSON object")
    rngs = _read_safetensors(directory / RNG_FILE, safetensors.torch.load_file, fail)
    rng, cuda_rng = rngs.get(_RNG_KEY), rngs.get(_CUDA_RNG_KEY)
    if rng is None or rng.dtype != torch.uint8 or rng.dim() != 1:
        raise fail(f"{RNG_FILE} holds no 1-d uint8 tensor {_RNG_KEY!r}")
    if expected_model is not None:
        problem = model_difference(model, expected_model)
        if problem is not None:
            raise fail(f"was saved for a different model: {problem}")
    return Checkpoint(iteration=saved, model=model, optimizer=optimizer, arrays=arrays, state=state, torch_rng=rng,
                      cuda_rng=cuda_rng)


def _latest_directory(root: Path) -> Path:
    """The checkpoint directory `root/latest` names, checked to exist."""
    latest = root / LATEST
    if not latest.is_file():
        raise RomannetError(f"no checkpoint in {root.parent}: {latest} is missing")
    name = _read_latest_name(root)
    if _ANY_NAME.fullmatch(name or "") is None:
        raise RomannetError(f"{latest} is corrupt: it names {name!r}, not a checkpoint directory")
    directory = root / _resolve_latest(root, name)
    if not directory.is_dir():
        raise RomannetError(f"checkpoint {directory} is missing (named by {latest})")
    return directory


def _kept_directory(root: Path, iteration: int) -> Path:
    """The directory of the complete checkpoint of `iteration` in `root`, or a one-line refusal naming those there
    are."""
    kept = checkpoint_iterations(root.parent)
    if iteration not in kept:
        have = f"its complete ones are of iterations {', '.join(map(str, kept))}" if kept else "it has none"
        raise RomannetError(f"{root.parent} has no complete checkpoint of iteration {iteration}: {have}")
    return root / f"{_DIR_PREFIX}{iteration:08d}"


# --- writing -----------------------------------------------------------------------------------------------


def _save_torch(tensors: dict[str, torch.Tensor], path: Path) -> None:
    """Write CPU, contiguous, unshared tensors as a safetensors file and fsync it."""
    write_with(path, lambda target: safetensors.torch.save_file(tensors, target, metadata={"format": "pt"}))


def _save_numpy(arrays: dict[str, np.ndarray], path: Path) -> None:
    """Write C-contiguous numpy arrays as a safetensors file and fsync it."""
    write_with(path, lambda target: safetensors.numpy.save_file(arrays, target, metadata={"format": "np"}))


def _json_bytes(obj: Any) -> bytes:
    return (json.dumps(obj, indent=1, ensure_ascii=False) + "\n").encode("utf-8")


def _replace_latest(root: Path, name: str) -> None:
    """Point `root/latest` at the directory `name`, atomically."""
    fd, tmp = tempfile.mkstemp(prefix=_LATEST_TMP_PREFIX, dir=root)
    os.close(fd)
    replace_atomically(root / LATEST, lambda path: path.write_bytes(name.encode("ascii") + b"\n"), Path(tmp))


def _read_latest_name(root: Path) -> str | None:
    """The directory name `root/latest` holds (stripped), or None when there is no readable `latest`."""
    try:
        return (root / LATEST).read_bytes().decode("utf-8", errors="replace").strip()
    except OSError:
        return None


def _resolve_latest(root: Path, name: str) -> str:
    """The directory `latest` means by `name`: a temporary directory of a re-save of the latest iteration that
    stopped after renaming it into place (and before updating `latest`) now has its final name."""
    match = _ANY_NAME.fullmatch(name)
    if match is not None and name.startswith(_TMP_PREFIX) and not (root / name).is_dir():
        final = f"{_DIR_PREFIX}{match.group(1)}"
        if (root / final).is_dir():
            return final
    return name


def _remove_strays(root: Path, spare: str | None) -> None:
    """Delete what a crashed save left behind (temporary directories and `latest` files), except `spare`."""
    for entry in root.iterdir():
        if entry.name == spare:
            continue
        if entry.name.startswith(_TMP_PREFIX) and entry.is_dir():
            shutil.rmtree(entry)
        elif entry.name.startswith(_LATEST_TMP_PREFIX) and entry.is_file():
            entry.unlink()


def _prune(root: Path, iteration: int, keep: int, keep_at: Collection[int] = ()) -> None:
    """Keep the `keep` highest complete checkpoints up to `iteration` and those of the iterations in `keep_at`;
    delete the rest (and any above it)."""
    kept: list[tuple[int, Path]] = []
    for entry in root.iterdir():
        match = _FINAL_NAME.fullmatch(entry.name)
        if match is None or not entry.is_dir():
            continue
        number = int(match.group(1))
        if number > iteration or (number < iteration and not _looks_complete(entry)):
            shutil.rmtree(entry)
        elif number not in keep_at:
            kept.append((number, entry))
    kept.sort(reverse=True)
    for _, entry in kept[keep:]:
        shutil.rmtree(entry)


def _looks_complete(directory: Path) -> bool:
    """A cheap check (no hashing) that a checkpoint directory has all its files at their manifest sizes."""
    try:
        files = json.loads((directory / MANIFEST).read_bytes())["files"]
        return all((directory / name).stat().st_size == files[name]["bytes"] for name in DATA_FILES)
    except (OSError, ValueError, KeyError, TypeError):
        return False


def _check_iteration(iteration: Any) -> int:
    if isinstance(iteration, bool) or not isinstance(iteration, int | np.integer):
        raise TypeError(f"iteration must be an int, got {type(iteration).__name__}")
    if iteration < 0:
        raise ValueError(f"iteration must be >= 0, got {iteration}")
    return int(iteration)


def _cpu_tensors(tensors: dict[str, torch.Tensor], what: str) -> dict[str, torch.Tensor]:
    """Copies on the CPU, contiguous and sharing no memory (safetensors refuses shared tensors)."""
    out = {}
    for key, value in tensors.items():
        if not isinstance(key, str) or not isinstance(value, torch.Tensor):
            raise TypeError(f"{what} must map str to torch.Tensor; {key!r} maps to {type(value).__name__}")
        out[key] = value.detach().to("cpu", copy=True).contiguous()
    return out


def _contiguous_arrays(arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    out = {}
    for key, value in arrays.items():
        a = np.asarray(value)
        if not isinstance(key, str) or a.dtype.kind not in "biuf":
            raise TypeError(f"arrays must map str to numeric or bool numpy arrays; {key!r} has dtype {a.dtype}")
        out[key] = np.ascontiguousarray(a)
    return out


def _describe(items: Iterable[tuple[str, torch.Tensor | np.ndarray]]) -> list[dict[str, Any]]:
    return [{"name": key, "shape": list(value.shape), "dtype": _dtype_name(value)} for key, value in items]


def _dtype_name(value: torch.Tensor | np.ndarray) -> str:
    return str(value.dtype).removeprefix("torch.")


def _encode(obj: Any, path: str, tensors: dict[str, torch.Tensor]) -> Any:
    """JSON for an optimizer state_dict; its tensors go into `tensors` under their dotted path."""
    if isinstance(obj, torch.Tensor):
        if path in tensors:
            raise ValueError(f"optimizer state: two entries share the path {path!r}")
        tensors[path] = obj.detach().to("cpu", copy=True).contiguous()
        return {_TENSOR: path}
    if isinstance(obj, dict):
        if all(isinstance(k, str) for k in obj) and not (len(obj) == 1 and next(iter(obj)) in _TAGS):
            return {k: _encode(v, _join(path, k), tensors) for k, v in obj.items()}
        for k in obj:
            if isinstance(k, bool) or not isinstance(k, int | str):
                raise TypeError(f"optimizer state: key {k!r} at {path or 'the top'} is neither int nor str")
        return {_DICT: [[k, _encode(v, _join(path, str(k)), tensors)] for k, v in obj.items()]}
    if isinstance(obj, list):
        return [_encode(v, _join(path, str(i)), tensors) for i, v in enumerate(obj)]
    if isinstance(obj, tuple):
        return {_TUPLE: [_encode(v, _join(path, str(i)), tensors) for i, v in enumerate(obj)]}
    if obj is None or isinstance(obj, bool | int | float | str):
        return obj
    raise TypeError(f"optimizer state: {path or 'the top'} is a {type(obj).__name__}, which cannot be stored")


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _check_json(obj: Any, path: str) -> None:
    """Raise TypeError unless `obj` comes back equal from JSON (no tuples, numpy scalars or non-str keys)."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            if not isinstance(k, str):
                raise TypeError(f"{path} has the key {k!r}; JSON keys are str")
            _check_json(v, f"{path}[{k!r}]")
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            _check_json(v, f"{path}[{i}]")
    elif not (obj is None or isinstance(obj, bool | int | float | str)):
        hint = "; use a list" if isinstance(obj, tuple) else ""
        raise TypeError(f"{path} is a {type(obj).__name__}, which JSON cannot hold exactly{hint}")


# --- reading -----------------------------------------------------------------------------------------------


def _load_manifest(directory: Path, fail: Callable[[str], RomannetError]) -> dict[str, Any]:
    path = directory / MANIFEST
    if not path.is_file():
        raise fail(f"{MANIFEST} is missing")
    try:
        manifest = json.loads(path.read_bytes())
    except OSError as e:
        raise fail(f"cannot read {MANIFEST}: {one_line(e)}") from e
    except ValueError as e:
        raise fail(f"{MANIFEST} is not valid JSON (truncated or corrupt): {one_line(e)}") from e
    if not isinstance(manifest, dict):
        raise fail(f"{MANIFEST} is malformed: not a JSON object")
    return manifest


def _verify_file(directory: Path, name: str, entry: Any, fail: Callable[[str], RomannetError]) -> None:
    if not isinstance(entry, dict) or not isinstance(entry.get("sha256"), str) or type(entry.get("bytes")) is not int:
        raise fail(f"{MANIFEST} is malformed: no sha256 and size for {name}")
    path = directory / name
    if not path.is_file():
        raise fail(f"{name} is missing")
    try:
        size = path.stat().st_size
        if size != entry["bytes"]:
            raise fail(f"{name} is corrupt (size {size} bytes, expected {entry['bytes']})")
        if file_sha256(path) != entry["sha256"]:
            raise fail(f"{name} is corrupt (sha256 mismatch)")
    except OSError as e:
        raise fail(f"cannot read {name}: {one_line(e)}") from e


def _read_safetensors(path: Path, load: Callable[[Path], dict[str, Any]], fail: Callable[[str], RomannetError]) -> Any:
    try:
        return load(path)
    except Exception as e:  # safetensors raises its own SafetensorError, or OSError
        raise fail(f"{path.name} cannot be read as safetensors: {one_line(e)}") from e


def _read_json(path: Path, fail: Callable[[str], RomannetError]) -> Any:
    try:
        return json.loads(path.read_bytes())
    except OSError as e:
        raise fail(f"cannot read {path.name}: {one_line(e)}") from e
    except ValueError as e:
        raise fail(f"{path.name} is not valid JSON: {one_line(e)}") from e


def _ordered(loaded: dict[str, Any], described: Any, file_name: str, fail: Callable[[str], RomannetError]) -> Any:
    """`loaded` in the manifest's order, after checking that the manifest describes it exactly."""
    try:
        names = [entry["name"] for entry in described]
        same = sorted(names) == sorted(loaded) and all(
            list(loaded[entry["name"]].shape) == entry["shape"] and _dtype_name(loaded[entry["name"]]) == entry["dtype"]
            for entry in described
        )
    except (TypeError, KeyError) as e:
        raise fail(f"{MANIFEST} is malformed: bad entry list for {file_name}") from e
    if not same:
        raise fail(f"{MANIFEST} does not describe the contents of {file_name}")
    return {name: loaded[name] for name in names}


def _decode(obj: Any, tensors: dict[str, torch.Tensor], fail: Callable[[str], RomannetError]) -> Any:
    """Undo `_encode`; every tensor in `tensors` must be used exactly once."""
    unused = set(tensors)

    def walk(node: Any) -> Any:
        if isinstance(node, list):
            return [walk(v) for v in node]
        if not isinstance(node, dict):
            return node
        if len(node) == 1 and next(iter(node)) in _TAGS:
            ((tag, value),) = node.items()
            if tag == _TENSOR:
                if value not in unused:
                    raise fail(
                        f"{OPTIMIZER_JSON_FILE} names the tensor {value!r}, absent from {OPTIMIZER_TENSORS_FILE}"
                    )
                unused.discard(value)
                return tensors[value]
            if tag == _TUPLE and isinstance(value, list):
                return tuple(walk(v) for v in value)
            if tag == _DICT and isinstance(value, list) and all(isinstance(p, list) and len(p) == 2 for p in value):
                return {k: walk(v) for k, v in value}
            raise fail(f"{OPTIMIZER_JSON_FILE} is malformed: bad {tag} entry")
        return {k: walk(v) for k, v in node.items()}

    try:
        out = walk(obj)
    except TypeError as e:  # an unhashable key or tensor name
        raise fail(f"{OPTIMIZER_JSON_FILE} is malformed: {one_line(e)}") from e
    if unused:
        raise fail(f"{OPTIMIZER_TENSORS_FILE} holds tensors {OPTIMIZER_JSON_FILE} does not name: {sorted(unused)[:3]}")
    return out


def model_difference(model: dict[str, torch.Tensor], expected: dict[str, torch.Tensor]) -> str | None:
    """The first difference in names, shapes or dtypes (with a count of the others), or None."""
    problems = []
    for name, want in expected.items():
        have = model.get(name)
        if have is None:
            problems.append(f"{name!r} is missing from the checkpoint")
        elif tuple(have.shape) != tuple(want.shape):
            problems.append(f"{name!r} has shape {tuple(have.shape)}, expected {tuple(want.shape)}")
        elif have.dtype != want.dtype:
            problems.append(f"{name!r} has dtype {_dtype_name(have)}, expected {_dtype_name(want)}")
    problems += [f"{name!r} is not in the expected model" for name in model if name not in expected]
    if not problems:
        return None
    more = f" (and {len(problems) - 1} more differences)" if len(problems) > 1 else ""
    return problems[0] + more

