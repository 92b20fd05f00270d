"""What made a file: the romannet version, the git commit of a checkout, the command line, the date and the machine.

Every command that writes a folder's ``config.json`` (train, train-demos, evaluate, demos, render) records this
there under ``provenance`` (``romannet.typed_config.PROVENANCE``), which the readers of a saved configuration
drop; the benchmarks record the same machine beside their results. A command that runs networks records the device
it asked for and the one it used (``romannet.devices.device_record``), and its Ray workers' devices: a property of
the command and the machine, which no later command inherits.
"""

from __future__ import annotations

import datetime
import os
import platform
import subprocess
from pathlib import Path
from typing import Any

from romannet import __version__

_PACKAGE = Path(__file__).resolve().parent
_GIT_TIMEOUT_S = 5
#: The /proc/cpuinfo flags of CPUs with bfloat16 arithmetic: AVX512-BF16 (AMD Zen 4 on, Intel Cooper Lake on) and AMX.
BFLOAT16_FLAGS = frozenset({"avx512_bf16", "amx_bf16"})


def provenance(command: str, device: dict[str, Any] | None = None) -> dict[str, Any]:
    """The record of one command (``command``: its line as typed) run now, on this machine; ``device``: the
    device it asked for and used, for a command that runs networks."""
    record = {
        "romannet": __version__,
        "git_commit": git_commit(),
        "command": command,
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "machine": machine(),
    }
    if device is not None:
        record["device"] = device
    return record


def git_commit() -> str | None:
    """The commit of the git checkout the package runs from, or None (an installed package, no git): never fails.

    The package's own files must be tracked there, so that a package installed inside some other checkout (a
    virtual environment in a project's folder) does not report that project's commit."""
    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(["git", "-C", str(_PACKAGE), *args], capture_output=True, text=True,
                                  timeout=_GIT_TIMEOUT_S, check=False)
        except (OSError, subprocess.SubprocessError):
            return None
        return done.stdout.strip() if done.returncode == 0 else None

    if not git("ls-files", "--error-unmatch", "__init__.py"):
        return None
    return git("rev-parse", "HEAD") or None


def machine() -> dict[str, Any]:
    """What runs the command: the CPU model and cores, Python, NumPy and PyTorch versions, PyTorch's threads.

    ``cpu_id`` adds the CPU's family and model numbers where Linux reports them (None elsewhere): a model name
    such as "AMD EPYC" covers generations whose speeds differ several times, and timings compare only within one.
    ``bfloat16_units``: whether the CPU reports bfloat16 arithmetic (AVX512-BF16 or AMX), which decides whether
    ``model.precision = "bfloat16"`` runs faster or slower than float32 (None where Linux does not say).
    """
    import numpy
    import torch

    fields = cpuinfo_fields()
    cpu = fields.get("model name", platform.processor() or platform.machine())
    family, model = fields.get("cpu family"), fields.get("model")
    return {
        "cpu": cpu,
        "cpu_id": f"family {family} model {model}" if family and model else None,
        "bfloat16_units": bool(BFLOAT16_FLAGS & set(fields["flags"].split())) if "flags" in fields else None,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "torch": torch.__version__,
        "torch_threads": torch.get_num_threads(),
        "platform": platform.platform(),
    }


def cpuinfo_fields(path: Path = Path("/proc/cpuinfo")) -> dict[str, str]:
    """The first processor's ``key: value`` lines of ``path``, Linux's /proc/cpuinfo ({} where there is none)."""
    try:
        text = path.read_text()
    except OSError:
        return {}
    fields: dict[str, str] = {}
    for line in text.split("\n\n", 1)[0].splitlines():
        key, sep, value = line.partition(":")
        if sep:
            fields.setdefault(key.strip(), value.strip())
    return fields
