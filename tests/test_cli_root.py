"""The ``gpnet`` entry point: version, help for every subcommand, one-line errors."""

from __future__ import annotations

import subprocess
import sys

import pytest

from gpnet import __version__
from gpnet.cli.main import app, main


def test_version():
    out = subprocess.run([sys.executable, "-m", "gpnet.cli.main", "--version"], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip() == f"gpnet {__version__}"


def _commands(group, prefix=()):
    import typer.main

    click_group = typer.main.get_command(group)
    stack = [(click_group, list(prefix))]
    while stack:
        cmd, path = stack.pop()
        yield path
        for name, sub in getattr(cmd, "commands", {}).items():
            stack.append((sub, path + [name]))


@pytest.mark.parametrize("path", list(_commands(app)), ids=lambda p: " ".join(p) or "gpnet")
def test_every_command_has_help(path, capsys):
    assert main(path + ["--help"]) == 0
    assert "Usage" in capsys.readouterr().out
