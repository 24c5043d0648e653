"""files.py: atomic writes (no partial file on failure, the mode of a plain open) and the
output-folder check."""

import json
import os
import stat

import pytest

from hertzfix.errors import InvalidInput
from hertzfix.files import check_output_folder, write_bytes_atomic, write_json_atomic


def test_json_written_atomically_with_the_mode_of_open(tmp_path):
    path = tmp_path / "sub" / "out.json"
    write_json_atomic(path, {"a": [1, 2.5]})
    assert json.loads(path.read_text()) == {"a": [1, 2.5]}
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask
    assert [p.name for p in path.parent.iterdir()] == ["out.json"]     # no temporary left


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "out.json"
    write_bytes_atomic(path, b"old")
    with pytest.raises(ValueError):                       # NaN is refused: a result bug
        write_json_atomic(path, {"x": float("nan")})
    assert path.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["out.json"]


def test_output_folder_check(tmp_path):
    assert check_output_folder(tmp_path / "new") == tmp_path / "new"    # need not exist yet
    assert check_output_folder(tmp_path) == tmp_path
    blocker = tmp_path / "plan.json"
    blocker.write_text("{}")
    with pytest.raises(InvalidInput, match=r"^--out .*plan.json: exists and is not a folder$"):
        check_output_folder(blocker)
    with pytest.raises(InvalidInput, match=r"^out_dir .*: exists and is not a folder$"):
        check_output_folder(blocker, "out_dir")


def test_write_bytes_into_writes_into_the_open_folder_wherever_it_is(tmp_path):
    """files.write_bytes_into: the file lands in the folder open as the descriptor, even once
    the folder has been renamed; no temporary file is left; a path is refused as a name."""
    import os

    import pytest

    from hertzfix.files import write_bytes_into

    a = tmp_path / "a"
    a.mkdir()
    fd = os.open(a, os.O_RDONLY | os.O_DIRECTORY)
    try:
        write_bytes_into(fd, "x.bin", b"one")
        a.rename(tmp_path / "b")
        write_bytes_into(fd, "y.bin", b"two")
        write_bytes_into(fd, "x.bin", b"three")
        with pytest.raises(ValueError, match="not a file name"):
            write_bytes_into(fd, "../z.bin", b"")
    finally:
        os.close(fd)
    b = tmp_path / "b"
    assert sorted(p.name for p in b.iterdir()) == ["x.bin", "y.bin"]
    assert (b / "x.bin").read_bytes() == b"three" and (b / "y.bin").read_bytes() == b"two"
    assert not (tmp_path / "z.bin").exists()
