import os

import pytest

from stereodepth.errors import FileFormatError
from stereodepth.io import atomic_path, atomic_write, atomic_write_bytes


def test_atomic_write_creates_file_and_no_temp(tmp_path):
    target = tmp_path / "out.bin"
    atomic_write_bytes(target, b"hello")
    assert target.read_bytes() == b"hello"
    assert os.listdir(tmp_path) == ["out.bin"]


def test_failed_write_leaves_old_file_and_no_temp(tmp_path):
    target = tmp_path / "out.bin"
    target.write_bytes(b"old")

    def broken(tmp):
        tmp.write_bytes(b"partial")
        raise RuntimeError("disk on fire")

    with pytest.raises(RuntimeError, match="disk on fire"):
        atomic_write(target, broken)
    assert target.read_bytes() == b"old"
    assert os.listdir(tmp_path) == ["out.bin"]


def test_failed_write_of_new_file_leaves_nothing(tmp_path):
    with pytest.raises(KeyboardInterrupt):
        with atomic_path(tmp_path / "new.png") as tmp:
            assert tmp.parent == tmp_path and tmp.suffix == ".png"
            tmp.write_bytes(b"x")
            raise KeyboardInterrupt
    assert os.listdir(tmp_path) == []


def test_empty_output_is_an_error_and_leaves_nothing(tmp_path):
    with pytest.raises(FileFormatError, match="no data"):
        atomic_write(tmp_path / "x.txt", lambda tmp: None)
    assert os.listdir(tmp_path) == []


def test_missing_folder_is_a_clear_error(tmp_path):
    with pytest.raises(FileFormatError, match="does not exist"):
        atomic_write_bytes(tmp_path / "nope" / "x.bin", b"1")


def test_permissions_are_not_private(tmp_path):
    target = tmp_path / "perm.bin"
    atomic_write_bytes(target, b"1")
    mask = os.umask(0)
    os.umask(mask)
    assert (target.stat().st_mode & 0o777) == (0o666 & ~mask)


def test_staged_outputs_appear_together_at_the_end(tmp_path):
    from stereodepth.io import staged_outputs

    (tmp_path / "b.txt").write_text("old")
    with staged_outputs() as stage:
        stage.file(tmp_path / "a.txt").write_text("new a")
        stage.file(tmp_path / "b.txt").write_text("new b")
        assert not (tmp_path / "a.txt").exists() and (tmp_path / "b.txt").read_text() == "old"
    assert (tmp_path / "a.txt").read_text() == "new a" and (tmp_path / "b.txt").read_text() == "new b"
    assert sorted(os.listdir(tmp_path)) == ["a.txt", "b.txt"]


def test_staged_outputs_failure_leaves_none_and_removes_the_folders_it_made(tmp_path):
    from stereodepth.io import staged_outputs

    (tmp_path / "keep.txt").write_text("old")
    with pytest.raises(RuntimeError):
        with staged_outputs() as stage:
            stage.file(tmp_path / "keep.txt").write_text("new")
            stage.file(tmp_path / "new" / "deeper" / "x.txt").write_text("x")
            raise RuntimeError("the fifth file failed")
    assert os.listdir(tmp_path) == ["keep.txt"] and (tmp_path / "keep.txt").read_text() == "old"
    with pytest.raises(KeyboardInterrupt):
        with staged_outputs() as stage:
            stage.folder(tmp_path / "frames")
            raise KeyboardInterrupt
    assert os.listdir(tmp_path) == ["keep.txt"]


def test_staged_folder_replaces_the_old_one_whole(tmp_path):
    from stereodepth.io import staged_outputs

    (tmp_path / "frames").mkdir()
    (tmp_path / "frames" / "000099.pfm").write_text("stale")
    with staged_outputs() as stage:
        (stage.folder(tmp_path / "frames") / "000000.pfm").write_text("new")
    assert os.listdir(tmp_path / "frames") == ["000000.pfm"] and os.listdir(tmp_path) == ["frames"]


def test_staged_outputs_refuse_a_file_in_the_way_and_empty_outputs(tmp_path):
    from stereodepth.io import staged_outputs

    (tmp_path / "afile").write_text("x")
    with pytest.raises(FileFormatError, match="is a file"):
        with staged_outputs() as stage:
            stage.file(tmp_path / "afile" / "out.pfm")
    with pytest.raises(FileFormatError, match="no data"):
        with staged_outputs() as stage:
            stage.file(tmp_path / "empty.pfm")
    assert os.listdir(tmp_path) == ["afile"]


def test_staged_folder_appears_whole_or_not_at_all(tmp_path):
    from stereodepth.io.atomic import staged_folder

    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("old")
    (out / "sub").mkdir()
    (out / "sub" / "stale.txt").write_text("old")
    with pytest.raises(RuntimeError):
        with staged_folder(out) as stage:
            (stage / "new.txt").write_text("new")
            raise RuntimeError("fails half way")
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt", "sub"]
    assert [p.name for p in tmp_path.iterdir()] == ["out"]  # no staging folder left
    with staged_folder(out) as stage:
        (stage / "sub").mkdir()
        (stage / "sub" / "fresh.txt").write_text("new")
        (stage / "keep.txt").write_text("new")
    assert (out / "keep.txt").read_text() == "new" and [p.name for p in (out / "sub").iterdir()] == ["fresh.txt"]
    assert [p.name for p in tmp_path.iterdir()] == ["out"]


def test_staged_remove_drops_stale_outputs_at_commit_only(tmp_path):
    from stereodepth.io.atomic import staged_outputs

    (tmp_path / "frames").mkdir()
    (tmp_path / "frames" / "000000.pfm").write_bytes(b"old")
    (tmp_path / "old.txt").write_text("old")
    with pytest.raises(RuntimeError):
        with staged_outputs() as stage:
            stage.remove(tmp_path / "frames")
            raise RuntimeError("failed run")
    assert (tmp_path / "frames" / "000000.pfm").read_bytes() == b"old"  # a failed run removes nothing
    with staged_outputs() as stage:
        stage.file(tmp_path / "new.txt").write_text("new")
        stage.remove(tmp_path / "frames")
        stage.remove(tmp_path / "old.txt")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["new.txt"]
