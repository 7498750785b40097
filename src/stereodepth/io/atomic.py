"""Atomic file writes: a failed write leaves neither a partial file nor a stray temp file behind, and a command's
outputs staged together (:func:`staged_outputs`) appear all at once or not at all.

The data goes to a temporary file in the target's own folder (same file system), is flushed to disk with fsync,
then renamed over the target with :func:`os.replace`, which is atomic on POSIX and Windows. Readers therefore see
either the old file or the complete new one, never a half-written one.
"""

from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator

from ..errors import FileFormatError


def why_not_writable(folder: str | os.PathLike) -> str | None:
    """Why ``folder`` cannot take a new file, or None: a probe file is created and removed, so a read-only mount or
    a folder without write permission fails here (as it would at the end of a run) even for root, whom
    ``os.access`` always answers yes."""
    try:
        fd, name = tempfile.mkstemp(dir=folder, prefix=".stereodepth-probe.")
    except OSError as exc:
        return exc.strerror or str(exc)
    os.close(fd)
    os.unlink(name)
    return None


def _current_umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_UMASK = _current_umask()


@contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on a clean exit it replaces ``path``, on an exception it is removed.

    The temporary name keeps the target's suffix (``.png``, ``.pfm``...) so that writers choosing the format from
    the extension (OpenCV) still work. Raises FileFormatError when the target folder does not exist.

    Example::

        with atomic_path("out.bin") as tmp:
            tmp.write_bytes(b"...")
    """
    target = Path(path)
    folder = target.parent if str(target.parent) else Path(".")
    if not folder.is_dir():
        raise FileFormatError(f"cannot write {target}: folder {folder} does not exist; create it first")
    if target.is_dir():
        raise FileFormatError(f"cannot write {target}: it is a folder")
    fd, tmp_name = tempfile.mkstemp(dir=folder, prefix=f".{target.name}.", suffix=f".tmp{target.suffix}")
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        if not tmp.is_file() or (tmp.stat().st_size == 0):
            raise FileFormatError(f"writing {target} produced no data")
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp creates 0600; give the usual permissions of a new file
        os.replace(tmp, target)
    except BaseException:
        try:
            tmp.unlink()
        except FileNotFoundError:
            pass
        raise


def atomic_write(path: str | os.PathLike, write_fn: Callable[[Path], object]) -> Path:
    """Call ``write_fn(tmp_path)`` to write the data, then atomically move it to ``path``; return ``Path(path)``.

    If ``write_fn`` raises (or writes nothing) the temporary file is removed and ``path`` is left as it was.
    """
    with atomic_path(path) as tmp:
        write_fn(tmp)
    return Path(path)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    return atomic_write(path, lambda tmp: tmp.write_bytes(data))


class StagedOutputs:
    """A command's outputs, written under temporary names in their own folders and renamed together at the end.

    :meth:`file` gives the temporary path of one output file, :meth:`folder` a temporary folder that replaces a
    whole output folder (so that no stale entry of an earlier run survives). Folders missing on the way are
    created, and removed again when the stage is discarded. Use it through :func:`staged_outputs`.
    """

    def __init__(self) -> None:
        self._files: list[tuple[Path, Path]] = []
        self._folders: list[tuple[Path, Path]] = []
        self._removed: list[Path] = []
        self._made: list[Path] = []

    def _parent(self, target: Path) -> Path:
        folder = target.parent if str(target.parent) else Path(".")
        missing = []
        probe = folder
        while not probe.exists():
            missing.append(probe)
            probe = probe.parent
        if not probe.is_dir():
            raise FileFormatError(f"cannot write {target}: {probe} is a file, not a folder")
        for made in reversed(missing):
            made.mkdir()
            self._made.append(made)
        return folder

    def file(self, target: str | os.PathLike) -> Path:
        """The temporary path to write ``target`` to (same folder, same suffix); renamed to ``target`` at commit."""
        target = Path(target)
        if target.is_dir():
            raise FileFormatError(f"cannot write {target}: it is a folder")
        folder = self._parent(target)
        fd, name = tempfile.mkstemp(dir=folder, prefix=f".{target.name}.", suffix=f".tmp{target.suffix}")
        os.close(fd)
        self._files.append((Path(name), target))
        return Path(name)

    def folder(self, target: str | os.PathLike) -> Path:
        """A new empty temporary folder beside ``target``; at commit it replaces ``target`` and all it held."""
        target = Path(target)
        if target.exists() and not target.is_dir():
            raise FileFormatError(f"cannot write folder {target}: a file has that name")
        tmp = Path(tempfile.mkdtemp(dir=self._parent(target), prefix=f".{target.name}.", suffix=".tmp"))
        self._folders.append((tmp, target))
        return tmp

    def remove(self, target: str | os.PathLike) -> None:
        """Remove ``target`` (a file or folder an earlier run wrote that this one does not) at commit, with the
        renames; a discarded stage leaves it."""
        self._removed.append(Path(target))

    def commit(self) -> None:
        """Rename every staged output to its target (files are fsynced first; each rename is atomic), then remove
        the targets given to :meth:`remove` (a folder is first renamed aside, so it vanishes at once)."""
        import shutil

        for tmp, target in self._files:
            if not tmp.is_file() or tmp.stat().st_size == 0:
                raise FileFormatError(f"writing {target} produced no data")
            with open(tmp, "rb+") as fh:
                os.fsync(fh.fileno())
            os.chmod(tmp, 0o666 & ~_UMASK)
        for tmp, target in self._files:
            os.replace(tmp, target)
        for tmp, target in self._folders:
            os.chmod(tmp, 0o777 & ~_UMASK)
            old = None
            if target.exists():
                old = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.", suffix=".old"))
                os.replace(target, old / target.name)
            os.replace(tmp, target)
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)
        for target in self._removed:
            if target.is_dir() and not target.is_symlink():
                old = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.", suffix=".old"))
                os.replace(target, old / target.name)
                shutil.rmtree(old, ignore_errors=True)
            elif target.exists() or target.is_symlink():
                target.unlink()
        self._files, self._folders, self._removed, self._made = [], [], [], []

    def discard(self) -> None:
        """Remove every temporary output and the folders this stage created."""
        import shutil

        for tmp, _ in self._files:
            tmp.unlink(missing_ok=True)
        for tmp, _ in self._folders:
            shutil.rmtree(tmp, ignore_errors=True)
        for made in reversed(self._made):
            try:
                made.rmdir()
            except OSError:
                pass
        self._files, self._folders, self._removed, self._made = [], [], [], []


@contextmanager
def staged_outputs() -> Iterator[StagedOutputs]:
    """Stage a command's outputs: all of them replace their targets on a clean exit, none on an exception.

    Example::

        with staged_outputs() as stage:
            write_pfm(stage.file("disp.pfm"), disp)
            write_ply(stage.file("cloud.ply"), points, colours)  # a failure here leaves no disp.pfm either
    """
    stage = StagedOutputs()
    try:
        yield stage
        stage.commit()
    except BaseException:
        stage.discard()
        raise


@contextmanager
def staged_folder(folder: str | os.PathLike) -> Iterator[Path]:
    """Yield an empty staging folder beside ``folder`` for a command's outputs. On a clean exit each entry of the
    staging folder replaces the entry of the same name in ``folder`` (created if needed; its other entries stay);
    on an exception ``folder`` is left as it was. The staging folder is removed either way.

    Example::

        with staged_folder("out") as stage:
            (stage / "result.txt").write_text("...")   # out/result.txt appears only if the block succeeds
    """
    import shutil

    out = Path(folder)
    if out.exists() and not out.is_dir():
        raise FileFormatError(f"output {out} exists and is not a folder")
    out.parent.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.partial-"))
    try:
        yield stage
        out.mkdir(exist_ok=True)
        for child in stage.iterdir():
            target = out / child.name
            if target.is_dir() and not target.is_symlink():
                shutil.rmtree(target)
            elif target.is_symlink() or (target.exists() and child.is_dir()):
                target.unlink()
            child.replace(target)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
