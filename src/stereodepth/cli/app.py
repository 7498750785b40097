"""The typer application, assembled here and only here.

Each command lives in its own module (``stereodepth.cli.<module>``) as a plain function, or as a ``typer.Typer`` for a
group of subcommands; the modules never import this one, so each can be imported on its own
(``python -c "import stereodepth.cli.evaluate"``). A command module imports only typer and light helpers at module
level and its heavy dependencies (the pipeline's kernels, torch, dask...) inside the command function, so that
``stereodepth --help`` and each command start fast.

To add a command: write ``stereodepth/cli/<name>.py`` and add one line to :data:`COMMANDS` (or :data:`GROUPS`).
"""

from __future__ import annotations

import sys
from importlib import import_module

import typer
from typer.core import TyperGroup

# the click that typer runs on (typer vendors its own copy): its exceptions, reached through typer's public names
_CLICK_ERRORS = sys.modules[typer.BadParameter.__module__]

#: command name -> (module in stereodepth.cli, function), in the order ``--help`` lists them.
COMMANDS: dict[str, tuple[str, str]] = {
    "match": ("match", "match_command"),
    "eval": ("evaluate", "eval_command"),
    "demo": ("demo", "demo_command"),
    "bench": ("bench", "bench"),
    "calibrate": ("geometry", "calibrate"),
    "rectify": ("geometry", "rectify"),
    "photometric": ("photometric", "photometric_command"),
    "morph": ("morph", "morph_command"),
    "mvs": ("mvs", "mvs_command"),
    "focus": ("focus", "focus_command"),
    "sfm": ("sfm", "sfm_command"),
    "reconstruct": ("reconstruct", "reconstruct_command"),
    "mono": ("mono", "mono_command"),
    "complete": ("complete", "complete_command"),
    "batch": ("batch", "batch_command"),
    "video": ("video", "video_command"),
    "fuse-tsdf": ("fuse_tsdf", "fuse_tsdf_command"),
    "view": ("view", "view_command"),
    "explore": ("view", "explore_command"),
}

#: group name -> (module in stereodepth.cli, its typer.Typer of subcommands).
GROUPS: dict[str, tuple[str, str]] = {
    "datasets": ("datasets", "datasets_app"),
    "weights": ("weights", "weights_app"),
    "train": ("train", "train_app"),
    "daemon": ("daemon", "daemon_app"),
}



class OneLineErrors(TyperGroup):
    """The app's top group: a usage error (an option of the wrong type, a missing argument, an unknown option) is
    one ``error:`` line on stderr and exit code 2, as every other bad input is, instead of click's usage box."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode, **extra)
        try:
            code = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except _CLICK_ERRORS.NoArgsIsHelpError:  # no arguments: the help, as before
            return super().main(args, prog_name, complete_var, standalone_mode=True, **extra)
        except typer.Abort:
            print("Aborted!", file=sys.stderr)
            sys.exit(1)
        except _CLICK_ERRORS.ClickException as exc:
            from .common import fail

            where = f" (see `{exc.ctx.command_path} --help`)" if getattr(exc, "ctx", None) is not None else ""
            raise SystemExit(fail(" ".join(exc.format_message().split()) + where).exit_code) from None
        sys.exit(code if isinstance(code, int) else 0)


app = typer.Typer(
    name="stereodepth",
    cls=OneLineErrors,
    help="Depth from stereo images: match rectified pairs, evaluate, calibrate, rectify and benchmark.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

for _name, (_module, _attribute) in COMMANDS.items():
    app.command(_name)(getattr(import_module(f"{__package__}.{_module}"), _attribute))
for _name, (_module, _attribute) in GROUPS.items():
    app.add_typer(getattr(import_module(f"{__package__}.{_module}"), _attribute), name=_name)
del _name, _module, _attribute


def main() -> None:
    app()
