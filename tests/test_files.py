import errno
import hashlib
import json
import os
import signal
import stat

import numpy as np
import pytest
import safetensors.numpy

from romannet.errors import RomannetError
from romannet.files import (
    LOCK_NAME,
    check_writable_folder,
    file_sha256,
    locked_folder,
    make_temp_dir,
    one_line,
    replace_atomically,
    whole_lines,
    write_new_file,
    write_with,
)


def test_file_sha256_is_the_sha256_of_the_bytes(tmp_path):
    path = tmp_path / "data.bin"
    data = bytes(range(256)) * 5000  # more than one read chunk
    path.write_bytes(data)
    assert file_sha256(path) == hashlib.sha256(data).hexdigest()


def test_write_new_file_refuses_an_existing_file(tmp_path):
    path = tmp_path / "new.json"
    write_new_file(path, b"{}\n")
    assert path.read_bytes() == b"{}\n"
    with pytest.raises(FileExistsError):
        write_new_file(path, b"[]\n")
    assert path.read_bytes() == b"{}\n"


def test_replace_atomically_writes_through_a_temporary_file_and_leaves_none(tmp_path):
    path = tmp_path / "index.json"
    path.write_text("old")
    seen = []
    replace_atomically(path, lambda tmp: seen.append(tmp.name) or tmp.write_text("new"))
    assert path.read_text() == "new" and seen == [".tmp-index.json"]
    replace_atomically(path, lambda tmp: tmp.write_text("newer"), tmp_path / ".mine")
    assert path.read_text() == "newer" and sorted(p.name for p in tmp_path.iterdir()) == ["index.json"]


def test_a_write_that_fails_leaves_the_old_file(tmp_path):
    path = tmp_path / "index.json"
    path.write_text("old")

    def broken(tmp):
        tmp.write_text("half")
        raise OSError("disk full")

    with pytest.raises(OSError):
        replace_atomically(path, broken)
    assert path.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["index.json"], "the temporary file is removed"


def test_one_line_joins_a_message_and_names_an_empty_one():
    assert one_line(ValueError("bad\n  header\tline")) == "bad header line"
    assert one_line(KeyError()) == "KeyError"


def test_whole_lines_drops_a_line_cut_off_mid_write():
    assert whole_lines('{"a": 1}\n{"b": 2}\n{"c"') == '{"a": 1}\n{"b": 2}\n'
    assert whole_lines('{"a": 1}\n') == '{"a": 1}\n'
    assert whole_lines('{"a"') == ""
    assert whole_lines("") == ""


@pytest.fixture
def umask_027():
    """The umask 0o027 while the test runs (files 0o640, folders 0o750)."""
    before = os.umask(0o027)
    yield
    os.umask(before)


def mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


def test_files_written_through_temporary_ones_follow_the_umask(tmp_path, umask_027):
    arrays = {"a": np.zeros(3, np.float32)}
    write_with(tmp_path / "direct.safetensors", lambda target: safetensors.numpy.save_file(arrays, target))
    replace_atomically(tmp_path / "replaced.safetensors", lambda tmp: safetensors.numpy.save_file(arrays, tmp))
    folder = make_temp_dir(".tmp-x-", tmp_path)
    assert mode(tmp_path / "direct.safetensors") == 0o640, "safetensors alone writes 0o600"
    assert mode(tmp_path / "replaced.safetensors") == 0o640
    assert mode(folder) == 0o750, "tempfile alone makes 0o700"


def test_a_folder_is_checked_writable_before_any_work(tmp_path, monkeypatch):
    a_file = tmp_path / "file"
    a_file.write_text("x")
    with pytest.raises(RomannetError, match="is a file, not a folder"):
        check_writable_folder(a_file)
    with pytest.raises(RomannetError, match="cannot create the folder .*sub"):
        check_writable_folder(a_file / "sub")
    assert check_writable_folder(tmp_path / "new" / "run") is True and (tmp_path / "new" / "run").is_dir()
    assert check_writable_folder(tmp_path / "new" / "run") is False
    assert list((tmp_path / "new" / "run").iterdir()) == [], "the probe file is removed"

    real_open = open

    def full_disk(path, *args, **kwargs):
        if str(path).endswith(".romannet-probe"):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        return real_open(path, *args, **kwargs)

    monkeypatch.setattr("builtins.open", full_disk)
    with pytest.raises(RomannetError, match="cannot write in the folder .*: No space left on device"):
        check_writable_folder(tmp_path / "new" / "run")


def test_a_live_holder_is_named_and_a_killed_ones_lock_is_taken_over(tmp_path, hold_lock):
    folder = tmp_path / "run"
    holder = hold_lock(folder)
    with pytest.raises(RomannetError) as refused, locked_folder(folder, "romannet evaluate"):
        pass
    message = str(refused.value)
    assert f"in use by process {holder.pid} on " in message and "(romannet train --out held)" in message
    assert len(message.splitlines()) == 1
    os.kill(holder.pid, signal.SIGKILL)
    holder.wait()
    left = json.loads((folder / LOCK_NAME).read_text())
    assert left["pid"] == holder.pid, "kill -9 leaves its lock file behind"
    with locked_folder(folder, "romannet evaluate"):
        assert json.loads((folder / LOCK_NAME).read_text())["pid"] == os.getpid(), "the stale lock is taken over"
    assert not (folder / LOCK_NAME).exists()


def test_a_lock_removes_its_file_and_the_empty_folder_it_created(tmp_path):
    folder = tmp_path / "new"
    with pytest.raises(RuntimeError), locked_folder(folder, "romannet train"):
        assert (folder / LOCK_NAME).exists()
        raise RuntimeError("the command failed before writing anything")
    assert not folder.exists(), "nothing is left of a command that wrote nothing"
    with locked_folder(folder, "romannet train"):
        (folder / "log.jsonl").write_text("")
    assert sorted(p.name for p in folder.iterdir()) == ["log.jsonl"]
    with locked_folder(folder, "romannet train"), locked_folder(folder / "inner", "romannet evaluate"):
        pass  # another folder is locked apart
