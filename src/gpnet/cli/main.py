"""``gpnet`` entry point: registers each stage's commands and turns errors into one line.

Each stage's CLI lives in its own module here and exposes ``register(app)``.

:func:`main` is the one top-level handler: no traceback reaches the user.

* bad input (a :class:`GpnetError`) or a bad command line (unknown option, value out of
  range): ``error: <message>``, exit code 1;
* anything unexpected: ``error: <type>: <message> (run with --debug for the traceback)``,
  exit code 1; ``gpnet --debug ...`` (or ``GPNET_DEBUG=1``) prints the traceback too;
* Ctrl-C: ``interrupted``, exit code 130.
"""

from __future__ import annotations

import importlib
import os
import sys
import traceback

import typer

try:  # typer >= 0.22 vendors click; older typer uses click itself
    from typer._click import exceptions as _click_errors
except ImportError:  # pragma: no cover
    from click import exceptions as _click_errors

from gpnet import __version__
from gpnet.errors import GpnetError, NoCheckpointError, RunExistsError

app = typer.Typer(
    name="gpnet",
    help="GPNet: grasp-dataset factory and Grasp Proposal Network.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)

# Stage CLIs, in pipeline order; each module defines register(app).
STAGE_MODULES = [
    "gpnet.cli.objects_cmd",
    "gpnet.cli.sample_cmd",
    "gpnet.cli.simulate_cmd",
    "gpnet.cli.render_cmd",
    "gpnet.cli.generate_cmd",
    "gpnet.cli.model_cmd",
    "gpnet.cli.evaluate_cmd",
    "gpnet.cli.demo_cmd",
]


def _version(value: bool) -> None:
    if value:
        typer.echo(f"gpnet {__version__}")
        raise typer.Exit()


_STATE = {"debug": False}


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, help="Print the version and exit."),
    debug: bool = typer.Option(False, "--debug", help="On an error, also print the full traceback (for bug reports)."),
) -> None:
    """GPNet: grasp-dataset factory and Grasp Proposal Network."""
    _STATE["debug"] = _STATE["debug"] or debug


for _module in STAGE_MODULES:
    importlib.import_module(_module).register(app)


MAX_MESSAGE = 600  # characters of an error line


def one_line(text: str) -> str:
    """``text`` on one line (whitespace runs collapsed), at most :data:`MAX_MESSAGE` characters."""
    text = " ".join(str(text).split())
    return text if len(text) <= MAX_MESSAGE else text[: MAX_MESSAGE - 1] + "…"


def _error(message: str) -> int:
    if _STATE["debug"]:
        traceback.print_exc()
    typer.echo(f"error: {one_line(message)}", err=True)
    return 1


def _interrupted() -> int:
    typer.echo("interrupted", err=True)
    return 130


def _in_flag_words(exc: GpnetError) -> str:
    """The message of a library error that names a call's argument (``checkpoint=FILE``,
    ``resume=True``), re-worded with the flag a ``gpnet`` user types instead."""
    if isinstance(exc, NoCheckpointError):
        return exc.worded(f"--{exc.argument.replace('_', '-')} FILE")
    if isinstance(exc, RunExistsError):
        return exc.worded("--resume", "--out")
    return str(exc)


def main(argv: list[str] | None = None) -> int:
    """Run the CLI and return its exit code; no exception escapes (module docstring)."""
    _STATE["debug"] = os.environ.get("GPNET_DEBUG", "") not in ("", "0")
    try:
        code = app(args=argv, prog_name="gpnet", standalone_mode=False)
    except _click_errors.NoArgsIsHelpError as exc:  # `gpnet objects`: its help, as with --help
        typer.echo(exc.ctx.get_help() if exc.ctx is not None else exc.format_message())
        return 0
    except _click_errors.UsageError as exc:
        where = f" (see '{exc.ctx.command_path} --help')" if exc.ctx is not None else ""
        return _error(f"{exc.format_message()}{where}")
    except typer.Abort:
        return _interrupted()
    except _click_errors.ClickException as exc:
        return _error(exc.format_message())
    except GpnetError as exc:
        return _error(_in_flag_words(exc))
    except KeyboardInterrupt:
        return _interrupted()
    except SystemExit as exc:
        if isinstance(exc.code, str):
            return _error(exc.code)
        return int(exc.code or 0)
    except MemoryError as exc:
        return _error(f"out of memory (MemoryError{': ' + str(exc) if str(exc) else ''}); ask for less "
                      f"(run with --debug for the traceback)")
    except Exception as exc:  # the one top-level handler: a bug or an unforeseen input
        text = str(exc).strip()
        return _error(f"{type(exc).__name__}{': ' + text if text else ''} (run with --debug for the traceback)")
    if code == 130:  # typer turns Ctrl-C inside a command into Exit(130)
        return _interrupted()
    return code if isinstance(code, int) else 0


if __name__ == "__main__":
    sys.exit(main())
