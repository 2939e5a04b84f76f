"""``gpnet`` entry point: registers each stage's commands and turns errors into one line.

Each stage's CLI lives in its own module here and exposes ``register(app)``.
"""

from __future__ import annotations

import importlib
import sys

import typer

from gpnet import __version__
from gpnet.errors import GpnetError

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


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, help="Print the version and exit."),
) -> None:
    """GPNet: grasp-dataset factory and Grasp Proposal Network."""


for _module in STAGE_MODULES:
    importlib.import_module(_module).register(app)


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; a :class:`GpnetError` becomes ``error: <message>`` and exit code 1."""
    try:
        app(args=argv, standalone_mode=True)
    except SystemExit as exc:
        return int(exc.code or 0) if not isinstance(exc.code, str) else 1
    except GpnetError as exc:
        typer.echo(f"error: {exc}", err=True)
        return 1
    except KeyboardInterrupt:
        typer.echo("interrupted", err=True)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
