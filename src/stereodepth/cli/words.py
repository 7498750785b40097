"""The command line's words for an error written in the Python API's.

The package's errors name what the caller passed, so a message raised inside ``match()`` says ``max_disparity`` and
``memory_budget=``. A command's user typed ``-D`` and ``--memory-budget``: :func:`in_flags` rewrites a message into
the command's own flags, from the command's signature (:func:`flag_names`), so a message reads right in both
places without each function knowing who called it. :data:`API_PHRASES` covers the advice that has no flag.
"""

from __future__ import annotations

import inspect
import re
from typing import Callable

#: advice in API words that no option of any command gives, and what the command line says instead
API_PHRASES: tuple[tuple[str, str], ...] = (
    (r"; pass trusted=True only if you trust it", "; the command line loads checkpoints of plain tensors only"),
    (r" \(Weights only load failed\.[^)]*\)", ""),  # torch's advice for torch.load
    (r"needs value_range=\(lo, hi\)", "is read on the scale 0..255: drop --bit-depth"),
    (r"; use `usecols`[^;]*", ""),  # numpy's advice for its own loadtxt
)

_ANSI = re.compile(r"\x1b\[[0-9;]*m")
_NOT_PATH_BEFORE = r"(?<![\w./\-])"
_NOT_PATH_AFTER = r"(?![\w/\-]|\.\w)"
_CALLED = r"(?: (?:of|in) [\w.]+\(\)(?: or [\w.]+\(\))*| in Python)?"  # "memory_budget= of match() or Pipeline.run()"


def flag_names(command: Callable) -> dict[str, tuple[str, str | None]]:
    """Python parameter name -> (its long flag, its off flag or None) for each typer option of ``command``."""
    from typer.models import OptionInfo

    flags = {}
    for name, param in inspect.signature(command).parameters.items():
        if isinstance(param.default, OptionInfo) and param.default.param_decls:
            decls = param.default.param_decls
            on, _, off = next((d for d in decls if d.startswith("--")), decls[0]).partition("/")
            flags[name] = (on, off or None)
    return flags


def in_flags(message: str, flags: dict[str, tuple[str, str | None]]) -> str:
    """``message`` in the words of a command with ``flags`` (:func:`flag_names`): ``name=``, ``name=True`` (with an
    ``of f()`` or ``in Python`` after it) and a bare ``snake_case`` parameter name become the option's flag
    (``name=False`` / ``name=None`` its off flag); where the message names the flag already, a mention of the
    API's beside it in a list goes; then :data:`API_PHRASES`; terminal colour codes are dropped."""
    message = _ANSI.sub("", message)
    for name, (on, off) in sorted(flags.items(), key=lambda kv: -len(kv[0])):
        assigned = _NOT_PATH_BEFORE + re.escape(name) + r"=(True|False|None)?" + _CALLED + r"(?![\w(])"
        if on in message:  # "(--memory-budget on the command line, memory_budget= in Python)": one mention
            message = re.sub(", " + assigned + r"(?=[);]|$)", "", message)
            message = re.sub(assigned + ", ", "", message)
        message = re.sub(assigned, lambda m: (off or f"no {on}") if m.group(1) in ("False", "None") else on,
                         message)
        if "_" in name:  # one-word names (depth, method) are plain English too
            message = re.sub(_NOT_PATH_BEFORE + re.escape(name) + _NOT_PATH_AFTER, on, message)
        message = re.sub(re.escape(on) + r"(?:, | or | / )" + re.escape(on) + r"(?![\w-])", on, message)
    for pattern, replacement in API_PHRASES:
        message = re.sub(pattern, replacement, message)
    return message


__all__ = ["API_PHRASES", "flag_names", "in_flags"]
