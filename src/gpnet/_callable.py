"""Modules that can be called: ``gpnet.render(...)`` and ``gpnet.evaluate(...)`` are packages
*and* library calls.

A top-level function cannot share its name with a subpackage (importing the subpackage
rebinds the name), so where the job's name is a package's (``gpnet.render``,
``gpnet.evaluate``, ``gpnet.objects.prepare``), the package itself is made callable:
calling it calls the documented function ``"module:function"`` (imported on the first
call, so importing the package stays as cheap as it was).  ``inspect.signature`` and
``help(module.__wrapped__)`` give that function's signature and docstring.
"""

from __future__ import annotations

import importlib
import sys
import types


class CallableModule(types.ModuleType):
    """A module whose call is :attr:`__wrapped__` (the function named by ``__gpnet_call__``)."""

    @property
    def __wrapped__(self):
        module, _, name = self.__dict__["__gpnet_call__"].partition(":")
        return getattr(importlib.import_module(module), name)

    def __call__(self, *args, **kwargs):
        return self.__wrapped__(*args, **kwargs)


def make_callable(module_name: str, target: str) -> None:
    """Make the (imported) module ``module_name`` callable as ``target`` (``"module:function"``)."""
    module = sys.modules[module_name]
    module.__gpnet_call__ = target
    module.__class__ = CallableModule
