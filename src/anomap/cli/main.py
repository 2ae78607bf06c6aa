"""The ``anomap`` command: thin typer commands that validate, call one library function, and map
errors to exit codes (2 for bad input, with one line on stderr; a traceback only with --debug).
"""

from __future__ import annotations

import sys
import warnings
from typing import Annotated

import typer

from anomap.cli import align as align_cmd
from anomap.cli import calibrate as calibrate_cmd
from anomap.cli import catalog as catalog_cmd
from anomap.cli import catalog_assets as catalog_assets_cmd
from anomap.cli import catalog_query as catalog_query_cmd
from anomap.cli import catalog_status as catalog_status_cmd
from anomap.cli import change as change_cmd
from anomap.cli import change_dataset as change_dataset_cmd
from anomap.cli import change_sitemap as change_sitemap_cmd
from anomap.cli import demo as demo_cmd
from anomap.cli import history as history_cmd
from anomap.cli import info as info_cmd
from anomap.cli import inspect as inspect_cmd
from anomap.cli import keyframes as keyframes_cmd
from anomap.cli import map as map_cmd
from anomap.cli import repeat as repeat_cmd
from anomap.cli import rig as rig_cmd
from anomap.cli import serve as serve_cmd
from anomap.cli import sim as sim_cmd
from anomap.cli import thermal as thermal_cmd
from anomap.cli import train as train_cmd
from anomap.cli import user as user_cmd
from anomap.cli.common import STATE, print_error, print_warning
from anomap.cli.signals import (
    Interrupted,
    interrupted_exit_code,
    interrupted_message,
    interrupts_as_exceptions,
    received_signal,
)

app = typer.Typer(
    name="anomap",
    help="Robotic inspection: recordings to a 3D map of every fault, measured and compared.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)
app.command("info")(info_cmd.info)
app.command("align")(align_cmd.align)
app.command("demo")(demo_cmd.demo)
app.command("sim")(sim_cmd.sim)
app.command("map")(map_cmd.map_)
app.command("inspect")(inspect_cmd.inspect)
app.command("repeat")(repeat_cmd.repeat)
app.command("history")(history_cmd.history)
app.add_typer(rig_cmd.app, name="rig")
app.add_typer(change_cmd.app, name="change")
change_cmd.app.command("dataset")(change_dataset_cmd.dataset)
change_cmd.app.command("sitemap")(change_sitemap_cmd.sitemap)
app.add_typer(calibrate_cmd.app, name="calibrate")
app.command("thermal")(thermal_cmd.thermal)
app.command("keyframes")(keyframes_cmd.keyframes)
app.add_typer(catalog_cmd.app, name="catalog")
catalog_cmd.app.command("list")(catalog_query_cmd.list_)
catalog_cmd.app.command("show")(catalog_query_cmd.show)
catalog_cmd.app.command("export")(catalog_query_cmd.export)
catalog_cmd.app.command("status")(catalog_status_cmd.status)
catalog_cmd.app.command("merge")(catalog_assets_cmd.merge)
catalog_cmd.app.command("split")(catalog_assets_cmd.split)
app.command("serve")(serve_cmd.serve)
app.add_typer(user_cmd.app, name="user")
app.add_typer(train_cmd.app, name="train")


def _version(value: bool) -> None:
    if value:
        from anomap import __version__

        typer.echo(f"anomap {__version__}")
        raise typer.Exit


@app.callback()
def _root(
    debug: Annotated[
        bool, typer.Option("--debug", help="Show tracebacks and library warnings in full.")
    ] = False,
    version: Annotated[
        bool,
        typer.Option("--version", callback=_version, is_eager=True, help="Print the version."),
    ] = False,
) -> None:
    STATE.debug = debug


def _show_warning(
    message: Warning | str,
    category: type[Warning],
    filename: str,
    lineno: int,
    file: object = None,
    line: str | None = None,
) -> None:
    from anomap.errors import AnomapWarning

    if STATE.debug or not issubclass(category, AnomapWarning):
        if STATE.debug:
            sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))
        return
    print_warning(str(message))


def main(argv: list[str] | None = None) -> int:
    """Entry point: run the CLI; bad input and usage errors are one line and exit code 2."""
    from anomap.errors import AnomapError

    warnings.showwarning = _show_warning
    # library warnings are one line each; repeats of the same warning add nothing
    warnings.simplefilter("default")
    try:
        with interrupts_as_exceptions():
            # typer turns Ctrl-C into a returned 130 (and ctx.exit(n) into n) in this mode
            returned = app(args=argv, standalone_mode=False)
    except AnomapError as err:
        if STATE.debug:
            raise
        print_error(str(err))
        return err.exit_code
    except typer.Exit as err:
        return int(err.exit_code or 0)
    except (typer.Abort, KeyboardInterrupt, Interrupted) as err:
        print_error(interrupted_message(err))
        return interrupted_exit_code(err)
    except Exception as err:
        if received_signal() is not None and not STATE.debug:
            # an interrupt inside a C extension's import surfaces as that import's error
            print_error(interrupted_message())
            return interrupted_exit_code()
        if _is_usage_error(err):
            _print_usage_error(err)
            return 2
        if STATE.debug:
            raise
        # one line even for exceptions whose text spans many (pydantic's, numpy's)
        text = " ".join(str(err).split())
        text = text if len(text) <= 300 else text[:297] + "..."
        print_error(
            f"internal error: {type(err).__name__}: {text} (rerun with --debug and report it)"
        )
        return 1
    if received_signal() is not None:
        print_error(interrupted_message())
        return interrupted_exit_code()
    return returned if isinstance(returned, int) else 0


def _click_exception_type() -> type[Exception]:
    """click's ClickException, wherever this typer keeps it (typer >= 0.20 vendors click)."""
    for cls in typer.BadParameter.__mro__:
        if cls.__name__ == "ClickException":
            return cls
    return typer.BadParameter.__mro__[1]  # pragma: no cover


def _is_usage_error(err: Exception) -> bool:
    return isinstance(err, _click_exception_type())


def _print_usage_error(err: Exception) -> None:
    """One line: click's message and where the command's help is (never its multi-line usage)."""
    ctx = getattr(err, "ctx", None)
    command = getattr(ctx, "command_path", "anomap") if ctx is not None else "anomap"
    if type(err).__name__ == "NoArgsIsHelpError":
        # the help is what a bare command asks for: on stdout, then the one-line reason
        sys.stdout.write(ctx.get_help() + "\n" if ctx is not None else "")
        print_error(f"missing a command: pick one of those above (`{command} --help`)")
        return
    format_message = getattr(err, "format_message", None)
    text = format_message() if callable(format_message) else str(err)
    text = " ".join(str(text).split())
    print_error(f"{text} (see `{command} --help`)")


if __name__ == "__main__":
    sys.exit(main())
