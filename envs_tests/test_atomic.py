"""Atomic writes: all or nothing, with ordinary file permissions."""

import os
import stat

import pytest

from ipe_gym.atomic import atomic_path, write_bytes


def test_written_file_has_the_permissions_of_a_plain_open(tmp_path):
    write_bytes(tmp_path / "a.bin", b"abc")
    (tmp_path / "b.bin").write_bytes(b"abc")
    mode = lambda p: stat.S_IMODE(os.stat(p).st_mode)  # noqa: E731
    assert mode(tmp_path / "a.bin") == mode(tmp_path / "b.bin")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.bin", "b.bin"]


def test_a_failed_write_leaves_neither_file_nor_temporary(tmp_path):
    with pytest.raises(RuntimeError):
        with atomic_path(tmp_path / "c.bin") as tmp:
            tmp.write_bytes(b"half")
            raise RuntimeError("interrupted")
    assert list(tmp_path.iterdir()) == []


def test_a_long_run_checks_its_output_first_and_the_error_names_it(tmp_path):
    from ipe_gym.atomic import check_writable

    check_writable(tmp_path / "new" / "baseline.json")  # its folder is made, nothing is left in it
    assert (tmp_path / "new").is_dir() and not any((tmp_path / "new").iterdir())
    with pytest.raises(OSError) as error:
        check_writable("/proc/baseline.json")  # a folder no file can be made in
    assert error.value.filename == "/proc/baseline.json"
    with pytest.raises(OSError) as error:
        write_bytes("/proc/baseline.json", b"{}")
    assert error.value.filename == "/proc/baseline.json"  # not the hidden temporary file beside it
