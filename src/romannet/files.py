"""File helpers for the folders the package writes (run folders, checkpoints, demonstrations, evaluations): hashes,
fsyncs and atomic replacement, so that a crash at any moment leaves either the old file or the new one, whole;
modes that follow the umask; the check that a folder can be written before any work; and the lock that keeps a
folder to one command at a time."""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import shutil
import socket
import tempfile
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any

from romannet.errors import RomannetError

_HASH_CHUNK = 1 << 20
#: The lock file of a folder in use (see ``locked_folder``).
LOCK_NAME = ".romannet.lock"
_PROBE_NAME = ".romannet-probe"


def file_sha256(path: Path) -> str:
    """The hex sha256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(_HASH_CHUNK):
            digest.update(chunk)
    return digest.hexdigest()


def fsync_file(path: Path) -> None:
    """Make a file's contents durable."""
    with open(path, "rb+") as f:
        os.fsync(f.fileno())


def fsync_dir(path: Path) -> None:
    """Make a rename or a new entry in `path` durable (a no-op where directories cannot be opened)."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def umask() -> int:
    """The process's umask, read without changing it where /proc tells it (changing it, even back, races with
    other threads creating files)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def follow_umask(path: Path) -> None:
    """Give a file (0o666) or a folder (0o777) the mode the umask gives a new one: writers that make their files
    through temporary ones (safetensors, ``tempfile``) leave them 0o600 or 0o700 otherwise."""
    full = 0o777 if Path(path).is_dir() else 0o666
    os.chmod(path, full & ~umask())


def write_new_file(path: Path, data: bytes) -> None:
    """Write a new file (refused if `path` exists) and fsync it."""
    with open(path, "xb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


def write_with(path: Path, write: Callable[[Path], Any]) -> None:
    """``write(path)`` (a library's own writer, e.g. safetensors'), then the umask's mode and an fsync."""
    write(path)
    follow_umask(path)
    fsync_file(path)


def replace_atomically(path: Path, write: Callable[[Path], Any], tmp: Path | None = None) -> None:
    """Write `path` through the temporary file `tmp` in the same folder (default `.tmp-<name>`): `write(tmp)`,
    given the umask's mode, fsynced, renamed into place, the folder fsynced. A write that fails (a full disk)
    leaves `path` as it was and removes `tmp`."""
    tmp = path.with_name(f".tmp-{path.name}") if tmp is None else tmp
    try:
        write_with(tmp, write)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    fsync_dir(path.parent)


def write_text_atomically(path: Path, text: str) -> None:
    """``replace_atomically`` for a UTF-8 text."""
    data = text.encode("utf-8")
    replace_atomically(path, lambda tmp: tmp.write_bytes(data))


def make_temp_dir(prefix: str, parent: Path) -> Path:
    """A new empty folder in `parent` named `prefix` and a random suffix, with the umask's mode (``tempfile``
    makes it 0o700)."""
    path = Path(tempfile.mkdtemp(prefix=prefix, dir=parent))
    follow_umask(path)
    return path


def whole_lines(text: str) -> str:
    """``text`` up to and including its last newline: the lines of a JSONL file that were written to their end
    (a last line cut off mid-write, when a run stopped, is dropped)."""
    return text[: text.rfind("\n") + 1]


def read_json_format(path: Path, format_name: str, missing: str) -> dict[str, Any]:
    """The JSON table in ``path`` whose ``"format"`` is ``format_name``, refused in one line: ``missing`` where there
    is no file, else naming the file and what is wrong with it."""
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise RomannetError(missing) from None
    except (OSError, ValueError) as exc:
        raise RomannetError(f"cannot read {path}: {one_line(exc)}") from None
    if not isinstance(data, dict) or data.get("format") != format_name:
        raise RomannetError(f"{path} is not a {format_name} file")
    return data


def one_line(error: BaseException) -> str:
    """An exception's message on one line (its type's name when it has none)."""
    text = " ".join(str(error).split())
    return text if text else type(error).__name__


def os_problem(error: OSError) -> str:
    """What an OSError says, without its path (the caller names the path): "No space left on device"."""
    return error.strerror or one_line(error)


# --- folders ---------------------------------------------------------------------------------------------------


def check_writable_folder(folder: Path) -> bool:
    """Make sure files can be written in `folder` before any work is done: it is created (with its parents) if
    absent, and a probe file is written and removed. Returns whether it was created. Raises RomannetError, in one
    line naming the folder, for a path that is a file, a folder that cannot be created or written, a full disk."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise RomannetError(f"{folder} is a file, not a folder")
    created = not folder.exists()
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RomannetError(f"cannot create the folder {folder}: {os_problem(exc)}") from None
    probe = folder / _PROBE_NAME
    try:
        with open(probe, "wb") as f:
            f.write(b"romannet\n")
            f.flush()
            os.fsync(f.fileno())
    except OSError as exc:
        raise RomannetError(f"cannot write in the folder {folder}: {os_problem(exc)}") from None
    finally:
        probe.unlink(missing_ok=True)
    return created


def check_folder_entry(path: Path) -> None:
    """A sub-folder a command writes into later (a run's ``checkpoints``): refused now, in one line, if it is a
    file or cannot be written; left alone if absent (its parent has been checked)."""
    if path.exists() or path.is_symlink():
        check_writable_folder(path)


def present(folder: Path, names: Iterable[str]) -> list[str]:
    """Those of `names` that `folder` holds: files, and folders that are not empty."""
    found = []
    for name in names:
        path = Path(folder) / name
        if path.is_dir():
            if any(path.iterdir()):
                found.append(name)
        elif path.exists() or path.is_symlink():
            found.append(name)
    return found


def remove_entries(folder: Path, names: Iterable[str]) -> None:
    """Delete the files and folders `names` of `folder` (those absent are skipped)."""
    for name in names:
        path = Path(folder) / name
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        else:
            path.unlink(missing_ok=True)


@contextmanager
def locked_folder(folder: Path, command: str) -> Iterator[Path]:
    """Hold `folder` for one command: checked writable (``check_writable_folder``), then locked with an OS file
    lock (``flock`` on `folder`/.romannet.lock, which records this process's pid, host and `command`). The kernel
    releases the lock on any exit of the process, kill -9 included, so a lock file left behind by a dead process is
    stale and taken over; a live holder gets the second command refused in one line naming its pid and command.
    On leaving, the lock file is removed, and so is `folder` if this created it and nothing was written there."""
    folder = Path(folder)
    created = check_writable_folder(folder)
    path = folder / LOCK_NAME
    try:
        fd = _take_lock(path, folder)
    except BaseException:
        if created:
            _remove_if_empty(folder)
        raise
    try:
        record = {"pid": os.getpid(), "host": socket.gethostname(), "command": command}
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(record) + "\n").encode("utf-8"), 0)
        yield folder
    finally:
        with suppress(OSError):
            if os.stat(path).st_ino == os.fstat(fd).st_ino:
                path.unlink()
        os.close(fd)
        if created:
            _remove_if_empty(folder)


def _take_lock(path: Path, folder: Path) -> int:
    """An open descriptor of `path` holding its flock; refuses, in one line, a folder another process holds."""
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError as exc:
            raise RomannetError(f"cannot lock the folder {folder}: {os_problem(exc)}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise RomannetError(f"{folder} is in use by {lock_holder(path)}: wait for it to end, or stop it "
                                "(one romannet command at a time writes into a folder)") from None
        except BaseException:
            os.close(fd)
            raise
        # the holder before us may have removed the file between our open and our flock: the lock we hold is then
        # on a file no other process will see, so take the one now at the path
        try:
            if os.stat(path).st_ino == os.fstat(fd).st_ino:
                follow_umask(path)
                return fd
        except FileNotFoundError:
            pass
        os.close(fd)


def lock_holder(path: Path) -> str:
    """Who holds the lock file `path`, as it records: "process PID on HOST (COMMAND)"."""
    try:
        record = json.loads(Path(path).read_text(encoding="utf-8"))
        return f"process {int(record['pid'])} on {record['host']} ({record['command']})"
    except (OSError, ValueError, KeyError, TypeError):
        return "another process (its lock file does not say which yet)"


def _remove_if_empty(folder: Path) -> None:
    with suppress(OSError):
        folder.rmdir()
