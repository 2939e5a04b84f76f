"""What every command module shares: the ``--overwrite`` hint, the usage error and defaults
read from the library.

A command parses its flags, builds the library's configs, calls the library function and
prints; its defaults are the library's (read here from a function's signature or a
config's fields, so each default is written once; ``tests/test_api.py`` checks the rest).
"""

from __future__ import annotations

import dataclasses
import inspect

from gpnet.errors import GpnetError

#: How a command asks for a replacement of a foreign non-empty output folder.
OVERWRITE_HINT = "pass --overwrite to replace it"


class UsageError(GpnetError):
    """A command line whose flags do not go together, or a flag value only the command
    checks (the message names the flags); library calls raise :class:`~gpnet.errors.ConfigError`
    or :class:`~gpnet.errors.InputError` instead, naming their arguments."""


def default(owner, name: str):
    """The default of parameter ``name`` of function ``owner``, or of field ``name`` of the
    dataclass ``owner``."""
    if dataclasses.is_dataclass(owner):
        field = {f.name: f for f in dataclasses.fields(owner)}[name]
        if field.default is not dataclasses.MISSING:
            return field.default
        return field.default_factory()
    value = inspect.signature(owner).parameters[name].default
    if value is inspect.Parameter.empty:
        raise TypeError(f"{owner.__qualname__}: parameter {name!r} has no default")
    return value
