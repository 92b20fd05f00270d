import hashlib

import pytest

from romannet.files import file_sha256, one_line, replace_atomically, write_new_file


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


def test_one_line_joins_a_message_and_names_an_empty_one():
    assert one_line(ValueError("bad\n  header\tline")) == "bad header line"
    assert one_line(KeyError()) == "KeyError"
