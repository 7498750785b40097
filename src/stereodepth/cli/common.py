"""What every CLI command shares: turning StereoDepthError into a one-line message and exit code 2, and checking
input and output paths before any work (so that a typo never costs a run)."""

from __future__ import annotations

import functools
import sys
from pathlib import Path
from typing import Callable, Iterable, Optional, TypeVar

import typer
from rich.console import Console

from ..errors import InvalidInputError, StereoDepthError

console = Console()
err_console = Console(stderr=True)

F = TypeVar("F", bound=Callable)


def fail(message: str) -> "typer.Exit":
    """Print ``error: message`` on stderr and return the Exit(2) to raise."""
    from rich.markup import escape  # a message may hold brackets: pip install "stereodepth[learned]"

    err_console.print(f"[bold red]error:[/] {escape(message)}", highlight=False, soft_wrap=True)
    return typer.Exit(code=2)


#: what third-party libraries would print on stderr in a command (the error line says what went wrong instead):
#: OpenCV's own log (imdecode_ on a truncated image), FFmpeg's decoder warnings (mjpeg), the hub's and
#: transformers' progress bars ("Loading weights") and their advisory warnings.
QUIET_ENVIRONMENT = {"OPENCV_LOG_LEVEL": "SILENT", "OPENCV_FFMPEG_LOGLEVEL": "-8", "HF_HUB_DISABLE_PROGRESS_BARS": "1",
                     "TRANSFORMERS_VERBOSITY": "error", "TRANSFORMERS_NO_ADVISORY_WARNINGS": "1"}


def quiet_libraries() -> None:
    """Silence the libraries' own stderr output for a command (a user's explicit setting of a variable wins)."""
    import os

    for name, value in QUIET_ENVIRONMENT.items():
        os.environ.setdefault(name, value)
    cv2 = sys.modules.get("cv2")
    if cv2 is not None and os.environ["OPENCV_LOG_LEVEL"] == "SILENT":
        try:
            cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)
        except AttributeError:  # an OpenCV build without the logging module
            pass


def guarded(fn: F) -> F:
    """Decorate a command so that a StereoDepthError (or a bad file) exits with one line and code 2, no traceback;
    the message in the command's flags, not the Python API's parameter names (:mod:`.words`)."""
    from .words import flag_names, in_flags

    flags = flag_names(fn)

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        quiet_libraries()
        try:
            return fn(*args, **kwargs)
        except StereoDepthError as exc:
            raise fail(in_flags(str(exc), flags)) from None
        except (FileNotFoundError, IsADirectoryError, PermissionError) as exc:
            raise fail(f"{exc.strerror}: {exc.filename}") from None
        except KeyboardInterrupt:
            sys.exit(130)

    return wrapper  # type: ignore[return-value]


def load_scipy_blas_directly() -> Callable[[], None]:
    """Load SciPy's ``cython_blas`` extension on its own, so that Numba's start-up check does not import all of
    ``scipy.linalg``; returns the function that puts the import system back once Numba has started.

    Numba's first dispatch (even of a cached kernel) imports ``numba.np.arraymath``, whose module-level
    ``_check_blas()`` runs ``import scipy.linalg.cython_blas``; that executes ``scipy/linalg/__init__.py`` and so
    SciPy's array-API layer, about 0.10 CPU-s of a ``stereodepth match`` that needs none of it (measured in
    benchmarks/cli_startup.py). Registered in ``sys.modules`` under its own name, the same compiled module (its
    ``__pyx_capi__``, which Numba reads for ``np.dot`` and ``np.linalg``) answers that import. The returned function
    drops the entry again (a later import gets the very same module object, with its package) or, when
    ``scipy.linalg`` was imported meanwhile, binds it there as its attribute. Does nothing when SciPy's linalg or
    Numba's array maths is already imported, and on any failure (Numba then imports ``scipy.linalg`` as before).
    """
    name = "scipy.linalg.cython_blas"
    if name in sys.modules or "scipy.linalg" in sys.modules or "numba.np.arraymath" in sys.modules:
        return lambda: None
    try:
        import importlib.machinery
        import importlib.util
        import os

        import scipy

        folder = os.path.join(os.path.dirname(scipy.__file__), "linalg")
        path = next((p for p in (os.path.join(folder, "cython_blas" + suffix)
                                 for suffix in importlib.machinery.EXTENSION_SUFFIXES) if os.path.isfile(p)), None)
        if path is None:
            return lambda: None
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[name]
            raise
    except Exception:  # no SciPy, another layout: Numba's own import path stays
        return lambda: None

    def restore() -> None:
        package = sys.modules.get("scipy.linalg")
        if package is not None:
            if not hasattr(package, "cython_blas"):
                package.cython_blas = module
        elif sys.modules.get(name) is module:
            del sys.modules[name]

    return restore


_SIZE_UNITS = {"": 1, "b": 1, "kb": 10**3, "mb": 10**6, "gb": 10**9, "tb": 10**12,
               "kib": 2**10, "mib": 2**20, "gib": 2**30, "tib": 2**40}


def parse_size(text: str, option: str) -> int:
    """A byte count from ``"1GB"``, ``"512MiB"``, ``"2.5 GiB"`` or ``"1000000"`` (SI and binary units).

    Hand-made on purpose: twelve lines against a dependency (humanfriendly, pint) for one option.
    """
    import re

    found = re.fullmatch(r"\s*(\d+(?:\.\d+)?)\s*([kmgt]i?b|b)?\s*", text, re.IGNORECASE)
    if not found:
        raise InvalidInputError(f"{option} {text!r}: give a size such as 1GB, 512MiB or 4000000 (bytes)")
    size = int(float(found.group(1)) * _SIZE_UNITS[(found.group(2) or "").lower()])
    if size <= 0:
        raise InvalidInputError(f"{option} {text!r}: the size must be more than 0 bytes")
    return size


def _existing_ancestor(path: Path) -> Path:
    probe = path
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    return probe


def rerun_option():
    """The ``--rerun FILE.rrd`` option of the commands that log to Rerun."""
    return typer.Option(None, "--rerun", help="Also log the inputs, maps, clouds, cameras and timings to this Rerun "
                        "recording (.rrd; the rerun extra; docs/rerun.md).")


def rerun_connect_option():
    """The ``--rerun-connect`` flag: stream to a running Rerun viewer (Rerun's local one unless ``--rerun-url``)."""
    return typer.Option(False, "--rerun-connect", help="Stream the same to a running Rerun viewer (local: "
                        "rerun+http://127.0.0.1:9876/proxy).")


def rerun_url_option():
    """The ``--rerun-url ADDR`` option: where ``--rerun-connect`` streams to (implies it)."""
    return typer.Option(None, "--rerun-url", metavar="ADDR", help="The viewer to stream to, e.g. "
                        "rerun+http://10.0.0.2:9876/proxy (implies --rerun-connect).")


# The options of the commands that run the stereo pipeline (match, batch, demo): one definition of each, so that
# their help texts say the same thing. typer reads an option from its own parameter of the command, so each command
# still lists the parameters one by one.
_SWAPPED = {"cost": "the matching cost (e.g. census, ad, zncc)", "aggregation": "the aggregation (e.g. box, none)",
            "optimizer": "the optimizer (e.g. sgm, wta)"}


def preset_option():
    """The ``--preset NAME`` option: a registered pipeline preset (default ``default``)."""
    from ..registry import presets

    return typer.Option("default", "--preset", "-p", help=f"One of: {', '.join(presets.builtin_names())}.")


def config_option():
    """The ``--config FILE.toml`` option: a pipeline configuration that replaces the preset."""
    return typer.Option(None, "--config", help="Pipeline configuration (TOML); overrides --preset.")


def swap_option(stage: str):
    """The ``--cost`` / ``--aggregation`` / ``--optimizer NAME`` option: that stage's method swapped for another."""
    return typer.Option(None, f"--{stage}", help=f"Swap {_SWAPPED[stage]}.")


def min_disparity_option():
    """The ``--min-disparity N`` option (default 0)."""
    return typer.Option(0, "--min-disparity", help="Smallest disparity searched.")


def network_method_option():
    """The ``--method`` option of the commands that run either the pipeline or a stereo network."""
    return typer.Option("pipeline", "--method", help="pipeline (--preset / --config), mccnn (the mccnn preset) or a "
                        "network: psmnet, gcnet, raft (needs the learned extra).")


def check_rerun(path: Optional[Path], connect: bool = False, url: Optional[str] = None) -> Optional[str]:
    """Check ``--rerun`` / ``--rerun-connect`` / ``--rerun-url`` before any work (the extra, a file or a viewer,
    a writable ``.rrd``, a Rerun address); return the URL to stream to, or None."""
    connect = connect or url is not None
    if path is None and not connect:
        return None
    if path is not None and connect:
        raise InvalidInputError("give --rerun FILE.rrd or --rerun-connect, not both")
    from ..interop.rerun import require_rerun, resolve_url

    require_rerun("--rerun" if path is not None else "--rerun-connect")
    if path is not None:
        check_output_file(path, "--rerun", (".rrd",))
        return None
    return resolve_url(url)


def check_output_file(path: Optional[Path], option: str, suffixes: Iterable[str] = ()) -> None:
    """Raise InvalidInputError unless ``path`` (given with ``option``) can be written: its extension is one of
    ``suffixes`` (when given), it is not a folder, and its folder exists and takes new files. None passes."""
    if path is None:
        return
    if path.is_dir():
        raise InvalidInputError(f"{option} {path} is a folder; give a file name")
    allowed = tuple(suffixes)
    if allowed and path.suffix.lower() not in allowed:
        raise InvalidInputError(f"{option} {path}: unsupported extension {path.suffix or '(none)'!r}; use "
                                f"{', '.join(allowed)}")
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.exists():
        above = _existing_ancestor(folder)
        if above.exists() and not above.is_dir():
            raise InvalidInputError(f"{option} {path}: {above} is a file, not a folder")
        raise InvalidInputError(f"{option} {path}: folder {folder} does not exist; create it first")
    if not folder.is_dir():
        raise InvalidInputError(f"{option} {path}: {folder} is a file, not a folder")
    from ..io.atomic import why_not_writable

    why = why_not_writable(folder)
    if why is not None:
        raise InvalidInputError(f"{option} {path}: cannot write in folder {folder} ({why})")


def check_output_folder(path: Path, option: str) -> None:
    """Raise InvalidInputError unless ``path`` is a folder that takes new files, or can be created (with its
    missing parents) in one that does."""
    if path.exists() and not path.is_dir():
        raise InvalidInputError(f"{option} {path} is a file, not a folder; give a folder name")
    above = _existing_ancestor(path)
    if not above.is_dir():
        raise InvalidInputError(f"{option} {path}: {above} is a file, not a folder")
    from ..io.atomic import why_not_writable

    why = why_not_writable(above)
    if why is not None:
        raise InvalidInputError(f"{option} {path}: cannot write in folder {above} ({why})")


def check_input_file(path: Optional[Path], option: str) -> None:
    """Raise InvalidInputError unless ``path`` (given as ``option``) is an existing, non-empty, readable file."""
    if path is None:
        return
    if not path.exists():
        raise InvalidInputError(f"{option} {path} does not exist")
    if not path.is_file():
        raise InvalidInputError(f"{option} {path} is not a file")
    if path.stat().st_size == 0:
        raise InvalidInputError(f"{option} {path} is empty (0 bytes)")


class _NoProgress:
    def update(self, **fields) -> None:
        pass


class progress_bar:
    """A rich progress bar on stderr for a long phase, shown only when stderr is a terminal (so that a script's
    stderr keeps the one-line error contract); ``update(completed=N, description=...)`` moves it.

    Example::

        with progress_bar("training", total=steps) as bar:
            bar.update(completed=step)
    """

    def __init__(self, description: str, total: Optional[float] = None) -> None:
        self.description, self.total = description, total
        self._progress = None

    def __enter__(self):
        if not err_console.is_terminal:
            return _NoProgress()
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

        self._progress = Progress(SpinnerColumn(), TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                  TimeElapsedColumn(), console=err_console, transient=True)
        self._progress.start()
        task = self._progress.add_task(self.description, total=self.total)
        progress = self._progress

        class _Bar:
            def update(self, **fields) -> None:
                progress.update(task, **fields)

        return _Bar()

    def __exit__(self, *exc) -> None:
        if self._progress is not None:
            self._progress.stop()
